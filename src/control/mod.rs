//! Stage `control`: from features to the velocity screw τ = (v, ω)
//! ([`crate::conventions::frames`]).

mod baselines;
mod ibvs;
mod virtual_sphere;
mod virtual_sphere_2d;

pub use baselines::{Classic25dConfig, Classic25dLaw, PbvsConfig, PbvsLaw};
pub use ibvs::{DepthChoice, IbvsConfig, IbvsLaw, PointFeature};
pub use virtual_sphere::{LOmegaInverse, VirtualSphereConfig, VirtualSphereLaw};
pub use virtual_sphere_2d::{VirtualSphere2dConfig, VirtualSphere2dLaw};

use crate::board::Board;
use crate::decompose::PlanarMotion;
use crate::features::FeatureError;
use crate::lift::SphereView;
use nalgebra::{DMatrix, DVector, Matrix6, Vector6};
use serde::{Deserialize, Serialize};

/// The paper's gain λ (§IV), every law's default (1/s).
pub(crate) fn default_lambda() -> f64 {
    0.1
}

/// Check a gain λ: finite and > 0; every law's `lambda`.
pub(crate) fn check_gain(lambda: f64) -> Result<(), ControlError> {
    if lambda.is_finite() && lambda > 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            field: "lambda",
            value: lambda,
            expected: "a finite gain λ > 0 (the paper uses 0.1)",
        })
    }
}

/// Everything a law computed in one step.
#[derive(Debug, Clone, PartialEq)]
pub struct LawOutput {
    /// The feature vector s (six entries for the 2½D-family laws, [s1, θu]
    /// for the paper's; 2N or 3N for the image-based ones).
    pub features: DVector<f64>,
    /// Its desired value s*.
    pub desired_features: DVector<f64>,
    /// e = s − s*.
    pub error: DVector<f64>,
    /// The commanded screw τ = (v, ω).
    pub velocity: Vector6<f64>,
    /// The approximated interaction matrix L̂ (rows of s × 6) whose inverse
    /// or pseudo-inverse the law applied.
    pub interaction: DMatrix<f64>,
    /// The radius r of the virtual sphere's image, eq. (6), for the laws
    /// that use one.
    pub radius: Option<f64>,
}

impl LawOutput {
    /// The output of a law with six features.
    pub fn six(
        features: Vector6<f64>,
        desired_features: Vector6<f64>,
        velocity: Vector6<f64>,
        interaction: Matrix6<f64>,
        radius: Option<f64>,
    ) -> Self {
        let dynamic = |v: Vector6<f64>| DVector::from_column_slice(v.as_slice());
        Self {
            features: dynamic(features),
            desired_features: dynamic(desired_features),
            error: dynamic(features - desired_features),
            velocity,
            interaction: DMatrix::from_column_slice(6, 6, interaction.as_slice()),
            radius,
        }
    }

    /// e as six numbers, for the laws that have six features (the columns
    /// e0..e5 of the logs).
    pub fn error6(&self) -> Option<Vector6<f64>> {
        (self.error.len() == 6).then(|| Vector6::from_column_slice(self.error.as_slice()))
    }

    /// s as six numbers, for the laws that have six features.
    pub fn features6(&self) -> Option<Vector6<f64>> {
        (self.features.len() == 6).then(|| Vector6::from_column_slice(self.features.as_slice()))
    }

    /// Condition number of L̂ (ratio of extreme singular values), computed on
    /// demand: the law itself does not need it.
    pub fn condition_number(&self) -> f64 {
        condition_number(&self.interaction)
    }
}

/// Why a law produced no velocity.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A feature could not be built.
    #[error(transparent)]
    Feature(#[from] FeatureError),
    /// P1 and P2 are the same point, so the virtual sphere has no radius.
    #[error("pair: p1 and p2 are both `{name}`; the virtual sphere needs two distinct points")]
    SamePoint {
        /// The point named twice.
        name: String,
    },
    /// The desired view does not give what the law needs from it.
    #[error("desired view: {message}")]
    DesiredView {
        /// What is missing.
        message: String,
    },
    /// A point's perspective coordinates are needed but it is behind the
    /// image plane (S_z of its bearing below 10⁻³, or a depth ratio ≤ 0).
    #[error("point `{name}` is behind the perspective image plane (z = {z:.3e}); the classic-2.5d law needs its reference point in front of the camera")]
    BehindImagePlane {
        /// The point.
        name: String,
        /// The offending S_z or depth ratio.
        z: f64,
    },
    /// The virtual spheres seen in both views cannot fix a rotation
    /// (`virtual-sphere-2d`): fewer than three, or centred on one line.
    #[error("{spheres} virtual spheres seen in both views do not fix a rotation (spread {spread:.3e}); the virtual-sphere-2d law needs at least 3 whose centres are not on one line")]
    DegenerateAlignment {
        /// Virtual spheres seen in both views.
        spheres: usize,
        /// The smallest eigenvalue of tr P · I − P over tr P (0 if none).
        spread: f64,
    },
    /// An image-plane law on a camera that sees at or beyond 90° from its
    /// axis, where perspective coordinates do not exist.
    #[error("ibvs-points needs a camera that sees only ahead (Z > 0: a pinhole, or the unified model with ξ = 0), and the {model} camera does not; use ibvs-sphere")]
    WideCamera {
        /// The camera's model.
        model: &'static str,
    },
    /// L̂ has no inverse, or its inverse gives no finite screw.
    #[error("the interaction matrix of `{law}` is singular at this view")]
    SingularInteraction {
        /// The law's stage name.
        law: &'static str,
    },
    /// A parameter is out of range.
    #[error("control parameter `{field}` = {value} is invalid: expected {expected}")]
    InvalidParameter {
        /// The parameter.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
}

/// A visual servoing control law.
pub trait ControlLaw: Send + Sync {
    /// The screw for the current view, given the motion chosen from the
    /// homography's decomposition (cRc*, ctc*/d*, n*); laws take what they
    /// need of it (the 2½D laws the rotation, position-based laws all).
    fn compute(
        &self,
        current: &SphereView,
        motion: &PlanarMotion,
    ) -> Result<LawOutput, ControlError>;

    /// The pair of points (P1, P2) defining the virtual sphere, if the law
    /// uses one.
    fn pair(&self) -> Option<(crate::board::PointName, crate::board::PointName)>;
}

/// The control law of a scenario, by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ControlConfig {
    /// The paper's 2½D law on virtual-sphere features, eq. (16).
    VirtualSphere(VirtualSphereConfig),
    /// Position-based servoing on (c*tc, θu) from the homography ([`PbvsLaw`]).
    Pbvs(PbvsConfig),
    /// Malis et al.'s 2½D law on (x, y, log Z/Z*, θu) ([`Classic25dLaw`]).
    #[serde(rename = "classic-2.5d")]
    Classic25d(Classic25dConfig),
    /// Classical point IBVS on (x, y) of every board point; perspective
    /// cameras only ([`IbvsLaw`]).
    IbvsPoints(IbvsConfig),
    /// Point IBVS on the unit sphere, eq. (10) stacked; any ξ ([`IbvsLaw`]).
    IbvsSphere(IbvsConfig),
    /// Research: s1 = S1/r with rotational features from the alignment of
    /// the image points, no homography ([`VirtualSphere2dLaw`]).
    #[serde(rename = "virtual-sphere-2d")]
    VirtualSphere2d(VirtualSphere2dConfig),
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig::VirtualSphere(VirtualSphereConfig::default())
    }
}

impl ControlConfig {
    /// Build the law against the desired view, which fixes s* and resolves
    /// the pairing rule once; `camera` is the controller's model (what
    /// image-plane laws need to know of it:
    /// [`crate::camera::CentralCamera::sees_only_ahead`]).
    pub fn build(
        &self,
        board: &Board,
        desired: &SphereView,
        camera: &dyn crate::camera::CentralCamera,
    ) -> Result<Box<dyn ControlLaw>, ControlError> {
        match self {
            ControlConfig::VirtualSphere(config) => {
                Ok(Box::new(VirtualSphereLaw::new(config, board, desired)?))
            }
            ControlConfig::Pbvs(config) => Ok(Box::new(PbvsLaw::new(config, board, desired)?)),
            ControlConfig::Classic25d(config) => {
                Ok(Box::new(Classic25dLaw::new(config, board, desired)?))
            }
            ControlConfig::IbvsPoints(config) => Ok(Box::new(IbvsLaw::new(
                PointFeature::Perspective,
                config,
                board,
                desired,
                camera,
            )?)),
            ControlConfig::IbvsSphere(config) => Ok(Box::new(IbvsLaw::new(
                PointFeature::Sphere,
                config,
                board,
                desired,
                camera,
            )?)),
            ControlConfig::VirtualSphere2d(config) => {
                Ok(Box::new(VirtualSphere2dLaw::new(config, board, desired)?))
            }
        }
    }

    /// The law's stage name, as written in the config (`kind`).
    pub fn kind(&self) -> &'static str {
        match self {
            ControlConfig::VirtualSphere(_) => "virtual-sphere",
            ControlConfig::Pbvs(_) => "pbvs",
            ControlConfig::Classic25d(_) => "classic-2.5d",
            ControlConfig::IbvsPoints(_) => "ibvs-points",
            ControlConfig::IbvsSphere(_) => "ibvs-sphere",
            ControlConfig::VirtualSphere2d(_) => "virtual-sphere-2d",
        }
    }

    /// The stage name, with the option that tells two configurations of
    /// the same law apart in tables (`ibvs-points/mean`).
    pub fn label(&self) -> String {
        let depth = |d: DepthChoice| match d {
            DepthChoice::Current => "current",
            DepthChoice::Desired => "desired",
            DepthChoice::Mean => "mean",
        };
        match self {
            ControlConfig::IbvsPoints(c) | ControlConfig::IbvsSphere(c) => {
                format!("{}/{}", self.kind(), depth(c.depth))
            }
            _ => self.kind().to_string(),
        }
    }

    /// Check the parameters without building the law.
    pub fn validate(&self) -> Result<(), ControlError> {
        match self {
            ControlConfig::VirtualSphere(config) => config.validate(),
            ControlConfig::Pbvs(config) => config.validate(),
            ControlConfig::Classic25d(config) => config.validate(),
            ControlConfig::IbvsPoints(config) | ControlConfig::IbvsSphere(config) => {
                config.validate()
            }
            ControlConfig::VirtualSphere2d(config) => config.validate(),
        }
    }
}

/// κ(m) = σ_max / σ_min over its min(rows, 6) singular values, or
/// `f64::MAX` for a rank-deficient matrix, so it stays finite.
pub fn condition_number(m: &DMatrix<f64>) -> f64 {
    let sv = m.singular_values();
    let max = sv.max();
    let min = sv.min();
    if min > 0.0 && (max / min).is_finite() {
        max / min
    } else {
        f64::MAX
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_feature_outputs_expose_their_vectors_and_others_do_not() {
        // Regression (cargo-mutants): `features6` → None survived; process's
        // s0..s5 columns read it.
        let s = Vector6::new(0.1, 0.2, 0.3, 0.4, 0.5, 0.6);
        let s_desired = Vector6::new(0.0, 0.2, 0.0, 0.0, 0.0, 0.1);
        let out = LawOutput::six(
            s,
            s_desired,
            Vector6::zeros(),
            Matrix6::identity() * 2.0,
            None,
        );
        assert_eq!(out.features6(), Some(s));
        assert_eq!(out.error6(), Some(s - s_desired));
        assert_eq!(out.condition_number(), 1.0);
        let mut wide = out.clone();
        wide.features = DVector::zeros(90);
        wide.error = DVector::zeros(90);
        assert_eq!((wide.features6(), wide.error6()), (None, None));
    }

    #[test]
    fn condition_number_is_the_singular_value_ratio_and_finite_when_singular() {
        let m = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, 1.0, 0.5, 2.0, 1.0, 1.0]));
        assert!((condition_number(&m) - 8.0).abs() < 1e-12);
        assert_eq!(condition_number(&DMatrix::zeros(6, 6)), f64::MAX);
    }
}
