//! Stage `observe`: what the camera sees of the board at a pose. Here the
//! true board points projected with the true camera (`projection`); rendered
//! images come as another observer.

mod projection;

pub use projection::ProjectionObserver;

use crate::board::{Board, PointName};
use crate::camera::{Pixel, UnifiedCamera};
use crate::geometry::Pose;
use serde::{Deserialize, Serialize};

/// One observed board point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagePoint {
    /// Which point.
    pub name: PointName,
    /// Where it was seen ([`crate::conventions::pixel_centre`]).
    pub pixel: Pixel,
}

/// What one frame showed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Observation {
    /// The points seen, in board order.
    pub points: Vec<ImagePoint>,
    /// How many board points were not seen (behind the camera, beyond the
    /// mirror, or outside the image).
    pub hidden: usize,
}

/// Produces observations of the board.
pub trait Observer {
    /// Observe the board from the camera pose `current_from_board`.
    fn observe(&mut self, current_from_board: &Pose) -> Observation;
}

/// The observer of a scenario, by name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ObserverConfig {
    /// Project the true board points with the true camera, then add uniform
    /// pixel noise ([`ProjectionObserver`]).
    Projection {
        /// Variance (px²) of the uniform noise added to each coordinate; the
        /// paper uses 2.
        #[serde(default)]
        noise_variance_px2: f64,
        /// Seed of the noise.
        #[serde(default)]
        seed: u64,
    },
}

impl Default for ObserverConfig {
    fn default() -> Self {
        ObserverConfig::Projection {
            noise_variance_px2: 0.0,
            seed: 0,
        }
    }
}

/// An observer parameter out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("observer parameter `{field}` = {value} is invalid: expected {expected}")]
pub struct InvalidObserverParameter {
    /// The parameter.
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What was expected.
    pub expected: &'static str,
}

impl ObserverConfig {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), InvalidObserverParameter> {
        match *self {
            ObserverConfig::Projection {
                noise_variance_px2, ..
            } => {
                if noise_variance_px2.is_finite() && noise_variance_px2 >= 0.0 {
                    Ok(())
                } else {
                    Err(InvalidObserverParameter {
                        field: "noise_variance_px2",
                        value: noise_variance_px2,
                        expected: "a finite variance ≥ 0 px² (the paper uses 2)",
                    })
                }
            }
        }
    }

    /// Build the observer for the true `camera` and `board`.
    pub fn build(
        &self,
        camera: UnifiedCamera,
        board: Board,
    ) -> Result<Box<dyn Observer>, InvalidObserverParameter> {
        self.validate()?;
        match *self {
            ObserverConfig::Projection {
                noise_variance_px2,
                seed,
            } => Ok(Box::new(ProjectionObserver::new(
                camera,
                board,
                noise_variance_px2,
                seed,
            ))),
        }
    }
}
