//! Stage `render`: synthetic grey images of the board through the *true*
//! camera, and, when asked, what makes them look like a real camera's: a
//! scene around the board ([`scene`]), the optics ([`optics`]), motion blur
//! ([`motion`]) and the sensor ([`sensor`]). Every effect is off by
//! default; with all of them off a render is what it always was.

mod blur;
mod cone;
mod memo;
pub mod motion;
mod noise;
pub mod optics;
mod plane;
mod raycast;
pub mod scene;
pub mod sensor;
mod texture;

pub use memo::FrameMemo;
pub use raycast::RaycastRenderer;
pub use texture::{BoardTexture, Region, BACKGROUND, BLACK, NO_RAY, WHITE};

use crate::board::Board;
use crate::camera::{Camera, PixelWindow};
use crate::geometry::Pose;
use motion::{MotionConfig, MAX_SUBFRAMES};
use nalgebra::Vector6;
use optics::{OpticsConfig, Vignetting};
use scene::{DistractorsConfig, IlluminationConfig, SceneConfig, MAX_DISTRACTOR_TAGS};
use sensor::SensorConfig;
use serde::{Deserialize, Serialize};

/// An 8-bit grey image.
pub type GrayImage = image::GrayImage;

/// Renders the board seen from a camera pose.
pub trait Renderer: Send {
    /// The image of the board from `current_from_board`, taken by a camera
    /// that moved with `camera_velocity` (the screw τ,
    /// [`crate::conventions::frames`]) while its shutter was open (only a
    /// renderer with motion blur looks at it). Noise, if any, is drawn
    /// afresh for every call from the renderer's seeded generator.
    fn render_moving(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
    ) -> GrayImage;

    /// The next frame, as [`Renderer::render_moving`] would give it, but
    /// only `window` of it is sure to be rendered: elsewhere a renderer may
    /// leave the view without the board. For a closed loop whose detector
    /// searches only a window; [`Renderer::complete_frame`] renders the
    /// rest when that search fails. By default the whole frame.
    fn render_moving_window(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
        _window: PixelWindow,
    ) -> GrayImage {
        self.render_moving(current_from_board, camera_velocity)
    }

    /// Render the rest of the frame last made by
    /// [`Renderer::render_moving_window`] into `image`: afterwards it is,
    /// byte for byte, what [`Renderer::render_moving`] would have given for
    /// that frame (the same noise). Nothing to do by default, or when that
    /// frame was rendered whole.
    fn complete_frame(&mut self, _image: &mut GrayImage) {}

    /// The image of the board from `current_from_board` by a still camera.
    fn render(&mut self, current_from_board: &Pose) -> GrayImage {
        self.render_moving(current_from_board, &Vector6::zeros())
    }
}

/// The renderer of a scenario, by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// What the camera sees beyond the board; none: a plain grey.
    #[serde(default)]
    pub scene: Option<SceneConfig>,
    /// Tags of other ids and a checkerboard beside the board.
    #[serde(default)]
    pub distractors: Option<DistractorsConfig>,
    /// A light gradient across the board's wall.
    #[serde(default)]
    pub illumination: Option<IlluminationConfig>,
    /// Field of view, camera body, vignetting, defocus.
    #[serde(default)]
    pub optics: Option<OpticsConfig>,
    /// Motion blur.
    #[serde(default)]
    pub motion: Option<MotionConfig>,
    /// Shot and read noise, bit depth, response curve, JPEG.
    #[serde(default)]
    pub sensor: Option<SensorConfig>,
}

impl RaycastConfig {
    /// Whether any effect beyond blur and Gaussian noise is set.
    pub fn is_realistic(&self) -> bool {
        self.scene.is_some()
            || self.distractors.is_some()
            || self.illumination.is_some()
            || self.optics.is_some()
            || self.motion.is_some()
            || self.sensor.is_some()
    }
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
            scene: None,
            distractors: None,
            illumination: None,
            optics: None,
            motion: None,
            sensor: None,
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

/// Why a renderer cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RendererError {
    /// An option out of range.
    #[error(transparent)]
    Parameter(#[from] InvalidRendererParameter),
    /// The environment map cannot be read.
    #[error("scene.image = {path}: {message}")]
    EnvironmentMap {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        message: String,
    },
    /// The distractors do not fit.
    #[error(transparent)]
    Distractors(#[from] scene::DistractorError),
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
        let finite_in = |v: f64, lo: f64, hi: f64| v.is_finite() && v >= lo && v <= hi;
        if let Some(d) = &c.distractors {
            if d.tags > MAX_DISTRACTOR_TAGS {
                return bad("distractors.tags", d.tags as f64, "0..=24 tags");
            }
            if let Some(size) = d.tag_size {
                if !finite_in(size, 0.01, 1.0) {
                    return bad("distractors.tag_size", size, "a side in [0.01, 1] m");
                }
            }
        }
        if let Some(l) = &c.illumination {
            if !finite_in(l.gradient, -10.0, 10.0) {
                return bad(
                    "illumination.gradient",
                    l.gradient,
                    "a finite g in [−10, 10]",
                );
            }
            if !l.direction_deg.is_finite() {
                return bad(
                    "illumination.direction_deg",
                    l.direction_deg,
                    "a finite angle (degrees)",
                );
            }
        }
        if let Some(o) = &c.optics {
            if let Some(fov) = o.field_of_view_deg {
                if !finite_in(fov, 1.0, 360.0) {
                    return bad(
                        "optics.field_of_view_deg",
                        fov,
                        "a full angle in [1, 360] degrees",
                    );
                }
            }
            if !finite_in(o.body_radius_px, 0.0, 1e4) {
                return bad(
                    "optics.body_radius_px",
                    o.body_radius_px,
                    "a radius in [0, 10⁴] px",
                );
            }
            if !finite_in(o.body_level, 0.0, 255.0) {
                return bad(
                    "optics.body_level",
                    o.body_level,
                    "a grey level in [0, 255]",
                );
            }
            if let Some(Vignetting::Polynomial {
                coefficients,
                radius_px,
            }) = &o.vignetting
            {
                if !finite_in(*radius_px, 1.0, 1e5) {
                    return bad(
                        "optics.vignetting.radius_px",
                        *radius_px,
                        "a radius in [1, 10⁵] px",
                    );
                }
                if coefficients.len() > 8 {
                    return bad(
                        "optics.vignetting.coefficients",
                        coefficients.len() as f64,
                        "at most 8 coefficients",
                    );
                }
                if let Some(a) = coefficients.iter().find(|a| !a.is_finite()) {
                    return bad("optics.vignetting.coefficients", *a, "finite coefficients");
                }
            }
            if let Some(d) = &o.defocus {
                if !finite_in(d.focus_distance, 1e-3, 1e6) {
                    return bad(
                        "optics.defocus.focus_distance",
                        d.focus_distance,
                        "a distance in [0.001, 10⁶] m",
                    );
                }
                if !finite_in(d.circle_px_per_dioptre, 0.0, 1e3) {
                    return bad(
                        "optics.defocus.circle_px_per_dioptre",
                        d.circle_px_per_dioptre,
                        "a coefficient in [0, 1000] px m",
                    );
                }
            }
        }
        if let Some(m) = &c.motion {
            if !finite_in(m.exposure, 0.0, 1e3) {
                return bad(
                    "motion.exposure",
                    m.exposure,
                    "a duration in [0, 1000] s (the unit of sim.dt)",
                );
            }
            if !(1..=MAX_SUBFRAMES).contains(&m.subframes) {
                return bad(
                    "motion.subframes",
                    m.subframes as f64,
                    "an integer in 1..=64",
                );
            }
        }
        if let Some(s) = &c.sensor {
            if !finite_in(s.gain, 0.0, 255.0) {
                return bad(
                    "sensor.gain",
                    s.gain,
                    "grey levels per electron in [0, 255] (0: no shot noise)",
                );
            }
            if !finite_in(s.read_noise, 0.0, 255.0) {
                return bad(
                    "sensor.read_noise",
                    s.read_noise,
                    "a σ in [0, 255] grey levels",
                );
            }
            if !(1..=16).contains(&s.bit_depth) {
                return bad(
                    "sensor.bit_depth",
                    s.bit_depth as f64,
                    "an integer in 1..=16 bits",
                );
            }
            if !finite_in(s.gamma, 0.1, 10.0) {
                return bad("sensor.gamma", s.gamma, "a γ in [0.1, 10]");
            }
            if let Some(q) = s.jpeg_quality {
                if !(1..=100).contains(&q) {
                    return bad("sensor.jpeg_quality", q as f64, "a quality in 1..=100");
                }
            }
        }
        Ok(())
    }

    /// Build the renderer for the true `camera` and `board` (reading the
    /// environment map, if any).
    pub fn build(&self, camera: Camera, board: &Board) -> Result<Box<dyn Renderer>, RendererError> {
        self.build_remembering(camera, board, None)
    }

    /// [`RendererConfig::build`], its whole frames remembered in `memo`
    /// when given ([`FrameMemo`]): for renderers that make the same first
    /// frames (a sweep's laws from one start), which then render them once.
    pub fn build_remembering(
        &self,
        camera: Camera,
        board: &Board,
        memo: Option<&FrameMemo>,
    ) -> Result<Box<dyn Renderer>, RendererError> {
        self.validate()?;
        let RendererConfig::Raycast(c) = self;
        Ok(Box::new(match memo {
            Some(memo) => RaycastRenderer::remembering(camera, board, c.clone(), memo.clone())?,
            None => RaycastRenderer::new(camera, board, c.clone())?,
        }))
    }
}
