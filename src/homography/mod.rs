//! Stage `homography`: the homography of the board plane between the desired
//! and the current view, estimated from points on the unit sphere, so that it
//! works for any ξ ([`crate::conventions::frames`]):
//!
//! ```text
//! S ∝ H S*,   H = cRc* + (ctc* / d*) n*ᵀ
//! ```

mod angular;
mod sphere_dlt;

pub use angular::{refine, AngularRefinement};
pub use sphere_dlt::SphereDlt;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Fewest correspondences a homography needs.
pub const MIN_POINTS: usize = 4;

/// Why no homography was estimated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HomographyError {
    /// Fewer than [`MIN_POINTS`] correspondences.
    #[error("a homography needs at least {needed} point correspondences, got {got}")]
    TooFewPoints {
        /// Correspondences given.
        got: usize,
        /// Correspondences needed.
        needed: usize,
    },
    /// The two lists differ in length.
    #[error("{desired} desired points but {current} current points: correspondences must pair up")]
    Mismatch {
        /// Desired points given.
        desired: usize,
        /// Current points given.
        current: usize,
    },
    /// The points do not determine a homography (e.g. three are collinear
    /// and the rest coincide), or are not finite.
    #[error("the points do not determine a homography: the second-smallest singular value of the DLT system is about {ratio:.2e} of the largest (needs > {threshold:.0e})")]
    Degenerate {
        /// σ₈ / σ₁ of the DLT system.
        ratio: f64,
        /// The threshold on that ratio.
        threshold: f64,
    },
}

/// Estimates H from matched unit vectors.
pub trait HomographyEstimator: Send + Sync {
    /// H with S ∝ H S* for each pair (`desired[i]`, `current[i]`), up to
    /// scale and sign. The decomposer normalises it (as [`normalise`]), so
    /// the pipeline asks for this.
    fn estimate_up_to_scale(
        &self,
        desired: &[Vector3<f64>],
        current: &[Vector3<f64>],
    ) -> Result<Matrix3<f64>, HomographyError>;

    /// H of [`HomographyEstimator::estimate_up_to_scale`] scaled so that its
    /// middle singular value is 1 and signed so that Sᵀ H S* > 0 (both views
    /// in front of the plane): [`normalise`].
    fn estimate(
        &self,
        desired: &[Vector3<f64>],
        current: &[Vector3<f64>],
    ) -> Result<Matrix3<f64>, HomographyError> {
        let h = self.estimate_up_to_scale(desired, current)?;
        Ok(normalise(&h, desired, current))
    }
}

/// The homography estimator of a scenario: the `[stages.homography]`
/// table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HomographyConfig {
    /// The estimator, by name.
    #[serde(default)]
    pub kind: HomographyKind,
    /// Gauss–Newton steps on the angular error after the estimate
    /// ([`AngularRefinement`]; 0, the paper's method, by default).
    #[serde(default)]
    pub refine_steps: u32,
}

/// The homography estimators, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HomographyKind {
    /// Normalised DLT on bearing vectors ([`SphereDlt`]).
    #[default]
    SphereDlt,
}

impl HomographyConfig {
    /// Build the estimator.
    pub fn build(&self) -> Box<dyn HomographyEstimator> {
        match (self.kind, self.refine_steps) {
            (HomographyKind::SphereDlt, 0) => Box::new(SphereDlt),
            (HomographyKind::SphereDlt, steps) => Box::new(AngularRefinement { steps }),
        }
    }
}

/// Scale `h` so that its middle singular value is 1 and sign it so that
/// Σ Sᵢᵀ H S*ᵢ > 0. Shared by every estimator and by the decomposer, which
/// may be handed an H from elsewhere.
pub fn normalise(
    h: &Matrix3<f64>,
    desired: &[Vector3<f64>],
    current: &[Vector3<f64>],
) -> Matrix3<f64> {
    // σ₂² is the middle eigenvalue of HᵀH (cheaper than an SVD).
    let mut lambda = (h.transpose() * h).symmetric_eigenvalues();
    lambda.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    scale_and_sign(h, lambda[1].sqrt(), desired, current)
}

/// [`normalise`] for a caller that already has σ₂: H/σ₂, signed so that
/// Σ S_iᵀ H S*_i > 0 (H maps the desired bearings onto the current ones
/// with their sign).
pub(crate) fn scale_and_sign(
    h: &Matrix3<f64>,
    middle_singular_value: f64,
    desired: &[Vector3<f64>],
    current: &[Vector3<f64>],
) -> Matrix3<f64> {
    let scaled = h / middle_singular_value;
    let agreement: f64 = desired
        .iter()
        .zip(current)
        .map(|(d, c)| c.dot(&(scaled * d)))
        .sum();
    if agreement < 0.0 {
        -scaled
    } else {
        scaled
    }
}

/// The pose camera_from_plane of a plane z = 0 from points on it, given by
/// their plane coordinates (X, Y) and their bearings S on the unit sphere:
///
/// ```text
/// S ∝ R (X, Y, 0)ᵀ + t = [r1 r2 t] (X, Y, 1)ᵀ
/// ```
///
/// so the sphere DLT from b = (X, Y, 1) to S gives H ∝ [r1 r2 t] for any
/// central camera. With λ = (|h1| + |h2|)/2, R is the rotation nearest
/// [h1 h2 h1×h2/λ]/λ and t = h3/λ; H's sign already puts the plane in
/// front (Sᵀ H b > 0).
pub fn plane_pose(
    plane: &[nalgebra::Point2<f64>],
    sphere: &[Vector3<f64>],
) -> Result<crate::geometry::Pose, HomographyError> {
    use nalgebra::{Rotation3, Translation3, UnitQuaternion};
    let rays: Vec<Vector3<f64>> = plane.iter().map(|p| Vector3::new(p.x, p.y, 1.0)).collect();
    let h = SphereDlt.estimate(&rays, sphere)?;
    let (h1, h2, h3) = (h.column(0), h.column(1), h.column(2));
    let scale = 0.5 * (h1.norm() + h2.norm());
    let degenerate = HomographyError::Degenerate {
        ratio: 0.0,
        threshold: 0.0,
    };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(degenerate);
    }
    let (r1, r2) = (h1 / scale, h2 / scale);
    let svd = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]).svd(true, true);
    let (Some(mut u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(degenerate);
    };
    if (u * v_t).determinant() < 0.0 {
        u.column_mut(2).neg_mut();
    }
    let rotation = Rotation3::from_matrix_unchecked(u * v_t);
    Ok(crate::geometry::Pose::from_parts(
        Translation3::from(h3 / scale),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

#[cfg(test)]
pub(crate) mod test_scenes {
    //! Synthetic planar scenes shared by the homography and decomposition tests.

    use crate::geometry::Pose;
    use nalgebra::{Point3, Vector3};

    /// Board points of the paper's 3×3 layout in the desired frame at depth `depth`.
    pub fn plane_points(depth: f64, half_width: f64, n: usize) -> Vec<Point3<f64>> {
        let mut out = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let x = -half_width + 2.0 * half_width * i as f64 / (n - 1) as f64;
                let y = -half_width + 2.0 * half_width * j as f64 / (n - 1) as f64;
                out.push(Point3::new(x, y, depth));
            }
        }
        out
    }

    pub fn views(
        current_from_desired: &Pose,
        points: &[Point3<f64>],
    ) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let desired = points.iter().map(|p| p.coords.normalize()).collect();
        let current = points
            .iter()
            .map(|p| (current_from_desired * p).coords.normalize())
            .collect();
        (desired, current)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{se3, Pose};
    use nalgebra::{Point2, Point3, Vector6};
    use rand::{Rng, SeedableRng};

    /// The 3 × 3 layout of the paper's board (tag centres, 0.25 m pitch)
    /// and its bearings from `camera_from_plane`.
    fn scene(camera_from_plane: &Pose) -> (Vec<Point2<f64>>, Vec<Vector3<f64>>) {
        let plane: Vec<Point2<f64>> = (0..9)
            .map(|k| Point2::new(0.25 * (k % 3) as f64 - 0.25, 0.25 * (k / 3) as f64 - 0.25))
            .collect();
        let sphere = plane
            .iter()
            .map(|p| {
                (camera_from_plane * Point3::new(p.x, p.y, 0.0))
                    .coords
                    .normalize()
            })
            .collect();
        (plane, sphere)
    }

    fn poses() -> Vec<Pose> {
        vec![
            Pose::translation(0.0, 0.0, 2.0),
            se3::exp(&Vector6::new(0.3, -0.2, 0.1, 0.4, -0.3, 2.0))
                * Pose::translation(0.0, 0.0, 0.8),
            // Seen from far off the optical axis, as a catadioptric camera does.
            se3::exp(&Vector6::new(1.5, 0.2, -1.0, 0.1, 1.2, 0.0))
                * Pose::translation(0.0, 0.0, 1.0),
        ]
    }

    #[test]
    fn plane_pose_recovers_the_pose_exactly_without_noise() {
        // Regression (cargo-mutants): `t = h3 / λ` → `h3 * λ` survived.
        for truth in poses() {
            let (plane, sphere) = scene(&truth);
            let pose = plane_pose(&plane, &sphere).unwrap();
            let dt = (pose.translation.vector - truth.translation.vector).norm();
            let dr = pose.rotation.angle_to(&truth.rotation);
            assert!(
                dt < 1e-10 && dr < 1e-10,
                "{truth:?}: Δt {dt:e} m, ΔR {dr:e} rad"
            );
        }
    }

    #[test]
    fn plane_pose_degrades_gracefully_with_noisy_bearings() {
        // 1e-3 rad of noise on each bearing (about 0.9 px at f = 900).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for truth in poses() {
            let (plane, sphere) = scene(&truth);
            let noisy: Vec<Vector3<f64>> = sphere
                .iter()
                .map(|s| {
                    let e = Vector3::from_fn(|_, _| rng.random_range(-1e-3..1e-3));
                    (s + e).normalize()
                })
                .collect();
            let pose = plane_pose(&plane, &noisy).unwrap();
            let distance = truth.translation.vector.norm();
            let dt = (pose.translation.vector - truth.translation.vector).norm();
            let dr = pose.rotation.angle_to(&truth.rotation);
            // A 0.5 m board at 1–2 m spans about 0.3 rad: 1e-3 rad of
            // noise moves its tilt by a few hundredths of a radian.
            assert!(
                dt < 0.02 * distance && dr < 0.05,
                "Δt {dt} m of {distance}, ΔR {dr} rad"
            );
            assert!(dt > 0.0, "the noise must move the estimate");
        }
    }
}
