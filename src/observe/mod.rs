//! Stage `observe`: what the camera sees of the board at a pose: the true
//! board points projected with the true camera (`projection`), or tags
//! detected in rendered images (`images`).

mod images;
mod projection;

pub use images::ImagesObserver;
pub use projection::{true_pixels, ProjectionObserver};

use crate::board::{Board, PointName};
use crate::camera::{Camera, Pixel};
use crate::detect::{DetectorConfig, DetectorError, DropCounts};
use crate::geometry::Pose;
use crate::render::{GrayImage, InvalidRendererParameter, RendererConfig, RendererError};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One observed board point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagePoint {
    /// Which point.
    pub name: PointName,
    /// Where it was seen ([`crate::conventions::pixel_centre`]).
    pub pixel: Pixel,
}

/// A rendered frame with its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The image.
    pub image: Arc<GrayImage>,
    /// The exact pixel of every visible board point (true camera, no noise).
    pub truth: Vec<ImagePoint>,
}

/// What one frame showed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Observation {
    /// The points seen, in board order.
    pub points: Vec<ImagePoint>,
    /// How many board points were not seen (behind the camera, beyond the
    /// mirror, outside the image, or not detected).
    pub hidden: usize,
    /// Detections dropped as duplicate or unknown ids, or left unrefined.
    pub dropped: DropCounts,
    /// With a corner refinement, the points it left as detected (every
    /// point of a tag whose refinement failed; a corner it refused,
    /// [`crate::detect::KeptRaw`], and its tag's centre): users that need
    /// refined points leave them out.
    pub raw: Vec<crate::board::PointName>,
    /// The image the points were detected in, for image observers.
    pub frame: Option<Frame>,
    /// Wall time of rendering and of detection (refinement included), for
    /// image observers.
    pub timings: Option<ObserveTimings>,
}

/// Wall time of an image observation's stages.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObserveTimings {
    /// Rendering.
    pub render: std::time::Duration,
    /// Detection.
    pub detect: std::time::Duration,
    /// Corner refinement and mapping to board points.
    pub refine: std::time::Duration,
}

/// Produces observations of the board.
pub trait Observer: Send {
    /// Observe the board from the camera pose `current_from_board`, by a
    /// camera that moved with `camera_velocity` (the screw τ,
    /// [`crate::conventions::frames`]) while it took the view (an image
    /// observer with motion blur sees it; projection does not).
    fn observe_moving(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &nalgebra::Vector6<f64>,
    ) -> Observation;

    /// Observe the board from the camera pose `current_from_board`, by a
    /// still camera.
    fn observe(&mut self, current_from_board: &Pose) -> Observation {
        self.observe_moving(current_from_board, &nalgebra::Vector6::zeros())
    }

    /// Make every observation's frame whole, for a caller that writes or
    /// shows them (an image observer may otherwise render only the part
    /// its detector reads). Nothing to do by default.
    fn keep_whole_frames(&mut self) {}
}

/// The observer of a scenario, by name.
// A configuration, built once per run: the size of its variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// Render the board through the true camera and detect its tags with
    /// the scenario's `[stages.detector]` ([`ImagesObserver`]).
    Images {
        /// The renderer.
        #[serde(default)]
        renderer: RendererConfig,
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
    /// The parameter's path below `[observer]`, e.g. `renderer.noise_sigma`.
    pub field: String,
    /// The value given.
    pub value: f64,
    /// What was expected.
    pub expected: &'static str,
}

impl From<InvalidRendererParameter> for InvalidObserverParameter {
    fn from(e: InvalidRendererParameter) -> Self {
        Self {
            field: format!("renderer.{}", e.field),
            value: e.value,
            expected: e.expected,
        }
    }
}

/// Why an observer could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObserverBuildError {
    /// A parameter is out of range.
    #[error(transparent)]
    Invalid(#[from] InvalidObserverParameter),
    /// The detector could not be built.
    #[error(transparent)]
    Detector(#[from] DetectorError),
    /// The renderer could not be built (its environment map, its
    /// distractors).
    #[error(transparent)]
    Renderer(RendererError),
}

impl From<RendererError> for ObserverBuildError {
    fn from(e: RendererError) -> Self {
        match e {
            RendererError::Parameter(p) => ObserverBuildError::Invalid(p.into()),
            other => ObserverBuildError::Renderer(other),
        }
    }
}

impl ObserverConfig {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), InvalidObserverParameter> {
        match self {
            &ObserverConfig::Projection {
                noise_variance_px2, ..
            } => {
                if noise_variance_px2.is_finite() && noise_variance_px2 >= 0.0 {
                    Ok(())
                } else {
                    Err(InvalidObserverParameter {
                        field: "noise_variance_px2".into(),
                        value: noise_variance_px2,
                        expected: "a finite variance ≥ 0 px² (the paper uses 2)",
                    })
                }
            }
            ObserverConfig::Images { renderer } => Ok(renderer.validate()?),
        }
    }

    /// Build the observer. The true `camera` projects or renders; the
    /// `controller` model and `detector` serve the image observer.
    pub fn build(
        &self,
        camera: Camera,
        controller: Camera,
        board: Board,
        detector: &DetectorConfig,
    ) -> Result<Box<dyn Observer>, ObserverBuildError> {
        self.build_remembering(camera, controller, board, detector, None)
    }

    /// [`ObserverConfig::build`], the image observer's whole frames and
    /// whole-image searches remembered in `memo` when given
    /// ([`crate::render::RendererConfig::build_remembering`],
    /// [`DetectorConfig::build_for_loop_remembering`]).
    pub fn build_remembering(
        &self,
        camera: Camera,
        controller: Camera,
        board: Board,
        detector: &DetectorConfig,
        memo: Option<&crate::memo::StartMemo>,
    ) -> Result<Box<dyn Observer>, ObserverBuildError> {
        self.validate()?;
        match self {
            &ObserverConfig::Projection {
                noise_variance_px2,
                seed,
            } => Ok(Box::new(ProjectionObserver::new(
                camera,
                board,
                noise_variance_px2,
                seed,
            ))),
            ObserverConfig::Images { renderer } => Ok(Box::new(ImagesObserver::new(
                renderer.build_remembering(camera.clone(), &board, memo.map(|m| &m.frames))?,
                detector.build_for_loop_remembering(memo.map(|m| &m.searches))?,
                detector.refinement(),
                camera,
                controller,
                board,
            ))),
        }
    }
}
