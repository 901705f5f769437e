//! Stage `lift`: pixels to the unit sphere with the controller's calibrated
//! model, eqs. (2)–(3).

mod unified;

pub use unified::UnifiedLifter;

use crate::board::PointName;
use crate::camera::{LiftError, Pixel, UnifiedCamera};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Named points on the unit sphere of one view.
pub type SphereView = BTreeMap<PointName, Vector3<f64>>;

/// Lifts pixels to unit vectors in the camera frame.
pub trait Lifter {
    /// The unit vector of the ray through `pixel`.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError>;
}

/// The lifter of a scenario, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LifterConfig {
    /// The unified model of §II-A, eqs. (2)–(3).
    #[default]
    Unified,
}

impl LifterConfig {
    /// Build the lifter for `camera`, the model the controller believes in.
    pub fn build(&self, camera: UnifiedCamera) -> Box<dyn Lifter> {
        match self {
            LifterConfig::Unified => Box::new(UnifiedLifter::new(camera)),
        }
    }
}
