//! Visual features of the 2½D scheme, §III: the virtual-sphere feature
//! s1 = S1/r (eqs. 5–12) and the rotation vector θu (eqs. 13–14). Each
//! feature owns its value and its interaction matrix L, with ṡ = L τ for the
//! camera screw τ = (v, ω) of [`crate::conventions::frames`].

mod pairing;
mod theta_u;
mod virtual_sphere;

pub use pairing::{resolve_pair, PairRule, PairSpec, TIE_TOLERANCE};
pub use theta_u::ThetaU;
pub use virtual_sphere::VirtualSphere;

/// Why a feature cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// The two points of the virtual sphere are (nearly) on one ray, so
    /// r → 0 and s1 = S1/r would blow up.
    #[error("pair degenerate: the virtual sphere's radius r = {r:.3e} is below min_radius = {min_radius:.3e}; choose two points further apart on the sphere")]
    DegeneratePair {
        /// The radius r of eq. (6).
        r: f64,
        /// The configured threshold.
        min_radius: f64,
    },
    /// A point named by the pairing rule is not on the board or not seen.
    #[error("point `{name}` of the virtual-sphere pair is not {reason}")]
    MissingPoint {
        /// The point name.
        name: String,
        /// "on the board" or "in the view".
        reason: &'static str,
    },
}

#[cfg(test)]
pub(crate) mod finite_difference {
    //! Shared finite-difference check: every feature's interaction matrix
    //! against central differences of the feature along each screw axis.

    use crate::geometry::{se3, Pose};
    use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

    /// Step of the central differences (rad or m).
    const STEP: f64 = 1e-5;

    /// The Jacobian of `feature(current_from_world)` with respect to the
    /// camera's screw, by central differences: column i is the feature's
    /// rate when the camera moves by exp(±h e_i).
    pub fn numeric_jacobian(
        current_from_world: &Pose,
        feature: impl Fn(&Pose) -> DVector<f64>,
    ) -> DMatrix<f64> {
        let basis = Matrix6::<f64>::identity();
        let columns: Vec<DVector<f64>> = (0..6)
            .map(|i| {
                let axis: Vector6<f64> = basis.column(i).into_owned();
                let moved = |h: f64| se3::exp(&(axis * h)).inverse() * current_from_world;
                (feature(&moved(STEP)) - feature(&moved(-STEP))) / (2.0 * STEP)
            })
            .collect();
        DMatrix::from_columns(&columns)
    }

    /// Compare `interaction` (rows × 6) column by column with
    /// [`numeric_jacobian`]: the relative error of every column must be ≤
    /// `tolerance`.
    pub fn check(
        name: &str,
        current_from_world: &Pose,
        feature: impl Fn(&Pose) -> DVector<f64>,
        interaction: &nalgebra::DMatrix<f64>,
        tolerance: f64,
    ) {
        assert_eq!(interaction.ncols(), 6);
        let jacobian = numeric_jacobian(current_from_world, feature);
        assert_eq!(jacobian.nrows(), interaction.nrows(), "{name}: rows");
        for i in 0..6 {
            let numeric = jacobian.column(i).into_owned();
            let analytic = interaction.column(i).into_owned();
            let scale = analytic.norm().max(numeric.norm()).max(1e-3);
            let error = (numeric.clone() - analytic.clone()).norm() / scale;
            assert!(
                error <= tolerance,
                "{name}: column {i} relative error {error:e}\nnumeric  {numeric}\nanalytic {analytic}"
            );
        }
    }
}
