//! Stage `render`: synthetic grey images of the board through the unified
//! model with the *true* camera parameters.

mod raycast;
mod texture;

pub use raycast::RaycastRenderer;
pub use texture::{BoardTexture, Region, BACKGROUND, BLACK, NO_RAY, WHITE};

use crate::board::Board;
use crate::camera::Camera;
use crate::geometry::Pose;
use serde::{Deserialize, Serialize};

/// An 8-bit grey image.
pub type GrayImage = image::GrayImage;

/// Renders the board seen from a camera pose.
pub trait Renderer: Send {
    /// The image of the board from `current_from_board`. Noise, if any, is
    /// drawn afresh for every call from the renderer's seeded generator.
    fn render(&mut self, current_from_board: &Pose) -> GrayImage;
}

/// The renderer of a scenario, by name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RendererConfig {
    /// One ray per sample, lifted through the camera, intersected with the
    /// board plane ([`RaycastRenderer`]).
    Raycast(RaycastConfig),
}

impl Default for RendererConfig {
    fn default() -> Self {
        RendererConfig::Raycast(RaycastConfig::default())
    }
}

/// Options of the ray-casting renderer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RaycastConfig {
    /// k: each pixel averages k × k samples (antialiasing); 1 is allowed.
    #[serde(default = "default_supersampling")]
    pub supersampling: u32,
    /// σ (grey levels) of the Gaussian intensity noise; 0 for none.
    #[serde(default)]
    pub noise_sigma: f64,
    /// Seed of the noise.
    #[serde(default)]
    pub seed: u64,
    /// σ (px) of an optional Gaussian blur, applied before the noise; 0 for none.
    #[serde(default)]
    pub blur_sigma: f64,
}

/// The default antialiasing. Measured on a tilted exp1 view (raw AprilTag
/// corners against ground truth, RMS): 0.22 px at k = 1, 0.073 at 2, 0.056
/// at 3, 0.054 at 4; adaptive supersampling makes k = 4 cost about 10% more
/// than k = 1.
pub const DEFAULT_SUPERSAMPLING: u32 = 4;

fn default_supersampling() -> u32 {
    DEFAULT_SUPERSAMPLING
}

impl Default for RaycastConfig {
    fn default() -> Self {
        Self {
            supersampling: DEFAULT_SUPERSAMPLING,
            noise_sigma: 0.0,
            seed: 0,
            blur_sigma: 0.0,
        }
    }
}

/// A renderer option out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("renderer parameter `{field}` = {value} is invalid: expected {expected}")]
pub struct InvalidRendererParameter {
    /// The parameter.
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What was expected.
    pub expected: &'static str,
}

impl RendererConfig {
    /// Check the options.
    pub fn validate(&self) -> Result<(), InvalidRendererParameter> {
        let RendererConfig::Raycast(c) = self;
        let bad = |field, value, expected| {
            Err(InvalidRendererParameter {
                field,
                value,
                expected,
            })
        };
        if !(1..=16).contains(&c.supersampling) {
            return bad(
                "supersampling",
                c.supersampling as f64,
                "an integer k in 1..=16 (k × k samples per pixel)",
            );
        }
        if !(c.noise_sigma.is_finite() && c.noise_sigma >= 0.0) {
            return bad("noise_sigma", c.noise_sigma, "a finite σ ≥ 0 grey levels");
        }
        if !(c.blur_sigma.is_finite() && (0.0..=20.0).contains(&c.blur_sigma)) {
            return bad("blur_sigma", c.blur_sigma, "a finite σ in [0, 20] px");
        }
        Ok(())
    }

    /// Build the renderer for the true `camera` and `board`.
    pub fn build(
        &self,
        camera: Camera,
        board: &Board,
    ) -> Result<Box<dyn Renderer>, InvalidRendererParameter> {
        self.validate()?;
        let RendererConfig::Raycast(c) = self;
        Ok(Box::new(RaycastRenderer::new(camera, board, *c)))
    }
}
