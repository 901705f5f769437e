//! Stage `control`: from features to the velocity screw τ = (v, ω)
//! ([`crate::conventions::frames`]).

mod virtual_sphere;

pub use virtual_sphere::{LOmegaInverse, VirtualSphereConfig, VirtualSphereLaw};

use crate::board::Board;
use crate::features::FeatureError;
use crate::lift::SphereView;
use nalgebra::{Matrix6, Rotation3, Vector6};
use serde::{Deserialize, Serialize};

/// Everything a law computed in one step.
#[derive(Debug, Clone, PartialEq)]
pub struct LawOutput {
    /// The feature vector s = [s1, θu].
    pub features: Vector6<f64>,
    /// Its desired value s*.
    pub desired_features: Vector6<f64>,
    /// e = s − s*.
    pub error: Vector6<f64>,
    /// The commanded screw τ = (v, ω).
    pub velocity: Vector6<f64>,
    /// The approximated interaction matrix L̂ whose inverse the law applied.
    pub interaction: Matrix6<f64>,
    /// The radius r of the virtual sphere's image, eq. (6).
    pub radius: f64,
}

impl LawOutput {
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
pub trait ControlLaw {
    /// The screw for the current view, given the rotation c*Rc estimated
    /// from the homography.
    fn compute(
        &self,
        current: &SphereView,
        desired_from_current: &Rotation3<f64>,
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
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig::VirtualSphere(VirtualSphereConfig::default())
    }
}

impl ControlConfig {
    /// Build the law against the desired view, which fixes s* and resolves
    /// the pairing rule once.
    pub fn build(
        &self,
        board: &Board,
        desired: &SphereView,
    ) -> Result<Box<dyn ControlLaw>, ControlError> {
        match self {
            ControlConfig::VirtualSphere(config) => {
                Ok(Box::new(VirtualSphereLaw::new(config, board, desired)?))
            }
        }
    }
}

/// κ(m) = σ_max / σ_min, or `f64::MAX` for a singular matrix, so it stays finite.
pub fn condition_number(m: &Matrix6<f64>) -> f64 {
    let sv = m.singular_values();
    let max = sv.max();
    let min = sv.min();
    if min > 0.0 && (max / min).is_finite() {
        max / min
    } else {
        f64::MAX
    }
}
