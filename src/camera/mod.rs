//! Stage `camera`: the central camera models real cameras are calibrated
//! with, behind one small trait ([`CentralCamera`]), chosen in a
//! calibration file by `model = "…"` ([`CameraConfig`], the one place that
//! lists them).
//!
//! The paper's scheme needs only bearings on the unit sphere (§II-A): every
//! model here is central, so a pixel it can lift is a point of the sphere
//! and everything downstream (homography, decomposition, features, laws)
//! sees the sphere alone.
//!
//! | model | parameters | source |
//! |---|---|---|
//! | `unified` | fu, fv, skew, u0, v0, ξ | Geyer–Daniilidis, Barreto; the paper's §II-A |
//! | `unified-radtan` | fu, fv, skew, u0, v0, ξ, k1, k2, p1, p2 | Mei and Rives 2007 |
//! | `pinhole-radtan` | fu, fv, u0, v0, k1, k2, p1, p2, k3 | Brown–Conrady, OpenCV `calibrateCamera` |
//! | `kannala-brandt` | fu, fv, u0, v0, k1, k2, k3, k4 | Kannala and Brandt 2006 (KB4) |
//! | `double-sphere` | fu, fv, u0, v0, ξ, α | Usenko, Demmel, Cremers 2018 |
//! | `eucm` | fu, fv, u0, v0, α, β | Khomutenko, Garcia, Martinet 2016 |
//!
//! Pixels follow [`crate::conventions::pixel_centre`]; camera coordinates
//! follow [`crate::conventions::frames`]. How each calibration format's
//! conventions map onto these is written in [`crate::config::formats`].

pub mod conformance;
mod double_sphere;
mod eucm;
mod kannala_brandt;
mod pinhole_radtan;
mod radtan;
mod unified;
mod unified_radtan;

pub use double_sphere::{DoubleSphereCamera, DoubleSphereParams};
pub use eucm::{EucmCamera, EucmParams};
pub use kannala_brandt::{KannalaBrandtCamera, KannalaBrandtParams};
pub use pinhole_radtan::{PinholeRadtanCamera, PinholeRadtanParams};
pub use unified::{RayZBlendBound, UnifiedCamera, UnifiedParams};
pub use unified_radtan::{UnifiedRadtanCamera, UnifiedRadtanParams};

use nalgebra::{Dim, Dyn, Matrix, Matrix2x3, OMatrix, Point2, RawStorage, Vector3, U2};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A pixel position (u, v), see [`crate::conventions::pixel_centre`].
pub type Pixel = Point2<f64>;

/// A camera of any model, shared by the stages that use it.
pub type Camera = Arc<dyn CentralCamera>;

/// Why a 3D point has no image.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum NotVisible {
    /// The point is behind the projection centre: the model's denominator
    /// (Z + ξρ for the unified model, Z for a pinhole) is ≤ 0.
    #[error(
        "point ({x}, {y}, {z}) is behind the projection centre (denominator {denominator} ≤ 0)"
    )]
    BehindCentre {
        /// X of the point in the camera frame.
        x: f64,
        /// Y of the point in the camera frame.
        y: f64,
        /// Z of the point in the camera frame.
        z: f64,
        /// The model's denominator.
        denominator: f64,
    },
    /// ξ > 1 and Z/ρ < −1/ξ: the point lies beyond the fold of the mirror,
    /// where eq. (1) is not one-to-one and eq. (3) lifts to another point.
    #[error("point at Z/ρ = {cos_angle} lies beyond the fold of the ξ = {xi} model (Z/ρ must be ≥ −1/ξ)")]
    BeyondFold {
        /// Z/ρ, the cosine of the angle to the optical axis.
        cos_angle: f64,
        /// The mirror parameter.
        xi: f64,
    },
    /// The point lies outside the region where the model is one-to-one
    /// (the condition its doc comment states).
    #[error("point ({x}, {y}, {z}) is outside the {model} model's valid region: {condition}")]
    OutsideModel {
        /// X of the point in the camera frame.
        x: f64,
        /// Y of the point in the camera frame.
        y: f64,
        /// Z of the point in the camera frame.
        z: f64,
        /// The model's name.
        model: &'static str,
        /// The condition the point fails.
        condition: &'static str,
    },
    /// The point is at the centre of projection, or not finite.
    #[error("point ({x}, {y}, {z}) is at the projection centre or not finite")]
    Degenerate {
        /// X of the point in the camera frame.
        x: f64,
        /// Y of the point in the camera frame.
        y: f64,
        /// Z of the point in the camera frame.
        z: f64,
    },
}

/// Why a pixel cannot be lifted to the unit sphere.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LiftError {
    /// 1 + (1 − ξ²) r² < 0 in eq. (3): the pixel is outside the image of the
    /// mirror (only possible for ξ > 1).
    #[error("pixel ({u}, {v}) is outside the mirror: 1 + (1 − ξ²) r² < 0 with r² = {r2}, ξ = {xi} (r² must be ≤ 1/(ξ² − 1))")]
    Unliftable {
        /// Pixel column.
        u: f64,
        /// Pixel row.
        v: f64,
        /// x² + y² on the normalised plane.
        r2: f64,
        /// The mirror parameter.
        xi: f64,
    },
    /// The pixel is outside the image of the model's valid region (the
    /// condition its doc comment states).
    #[error(
        "pixel ({u}, {v}) is outside the image of the {model} model's valid region: {condition}"
    )]
    OutsideModel {
        /// Pixel column.
        u: f64,
        /// Pixel row.
        v: f64,
        /// The model's name.
        model: &'static str,
        /// The condition the pixel fails.
        condition: &'static str,
    },
    /// The iterative inverse of the model's distortion did not converge.
    #[error("pixel ({u}, {v}): the {model} model's inverse did not converge in {iterations} Newton steps (residual {residual:e}, needed ≤ 1e-12)")]
    NotConverged {
        /// Pixel column.
        u: f64,
        /// Pixel row.
        v: f64,
        /// The model's name.
        model: &'static str,
        /// Steps taken.
        iterations: usize,
        /// The last residual, in normalised units.
        residual: f64,
    },
    /// The pixel is not finite.
    #[error("pixel ({u}, {v}) is not finite")]
    NonFinite {
        /// Pixel column.
        u: f64,
        /// Pixel row.
        v: f64,
    },
}

/// An invalid camera parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("camera parameter `{field}` = {value} is invalid: expected {expected}")]
pub struct InvalidCameraParameter {
    /// The parameter's name.
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What was expected.
    pub expected: &'static str,
}

/// Where calibration starts a parameter ([`Parameter::start`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// A focal length: searched over a range of the image diagonal, fu = fv.
    Focal,
    /// The principal point column: the image's centre column.
    CentreU,
    /// The principal point row: the image's centre row.
    CentreV,
    /// This value (distortion coefficients start at 0).
    Value(f64),
    /// Searched among these values, with the focal length.
    Search(&'static [f64]),
    /// Held at this value: not calibrated (the skew).
    Held(f64),
}

/// One intrinsic parameter of a model: its name (as in calibration files),
/// the closed range calibration keeps it in, and where calibration starts
/// it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameter {
    /// The name, as in a vsphere calibration file.
    pub name: &'static str,
    /// The smallest value calibration may reach.
    pub min: f64,
    /// The largest value calibration may reach.
    pub max: f64,
    /// What the model requires of it, for messages.
    pub expected: &'static str,
    /// Where calibration starts it.
    pub start: Start,
}

impl Parameter {
    /// Whether `value` is finite and in [min, max].
    pub fn accepts(&self, value: f64) -> bool {
        value.is_finite() && value >= self.min && value <= self.max
    }

    /// `value`, or the error that names it.
    pub fn check(&self, value: f64) -> Result<f64, InvalidCameraParameter> {
        if self.accepts(value) {
            Ok(value)
        } else {
            Err(InvalidCameraParameter {
                field: self.name,
                value,
                expected: self.expected,
            })
        }
    }
}

/// Smallest focal length a camera accepts (px).
pub const MIN_FOCAL: f64 = 1e-6;

/// A focal length (px), `fu` or `fv`.
pub(crate) const fn focal(name: &'static str) -> Parameter {
    Parameter {
        name,
        min: MIN_FOCAL,
        max: f64::MAX,
        expected: "a finite focal length > 0 px",
        start: Start::Focal,
    }
}

/// The principal point column `u0` (px).
pub(crate) const fn centre_u() -> Parameter {
    Parameter {
        name: "u0",
        min: -f64::MAX,
        max: f64::MAX,
        expected: "a finite principal point column in px",
        start: Start::CentreU,
    }
}

/// The principal point row `v0` (px).
pub(crate) const fn centre_v() -> Parameter {
    Parameter {
        name: "v0",
        min: -f64::MAX,
        max: f64::MAX,
        expected: "a finite principal point row in px",
        start: Start::CentreV,
    }
}

/// The skew (px), held at 0 by calibration.
pub(crate) const fn skew() -> Parameter {
    Parameter {
        name: "skew",
        min: -f64::MAX,
        max: f64::MAX,
        expected: "a finite skew in px",
        start: Start::Held(0.0),
    }
}

/// A distortion coefficient (any finite value), starting at 0.
pub(crate) const fn coefficient(name: &'static str) -> Parameter {
    Parameter {
        name,
        min: -f64::MAX,
        max: f64::MAX,
        expected: "a finite distortion coefficient",
        start: Start::Value(0.0),
    }
}

/// The shapes calibration tries for a model's main shape parameter
/// (ξ of the unified model, α of the double sphere and EUCM), with every
/// focal length.
/// The least slope of a lens's radial map (r_d against r for radial-
/// tangential distortion, r against θ for Kannala–Brandt) inside a model's
/// valid region. Where a lens squeezes radii harder than this a pixel no
/// longer fixes a direction: a rounding error of 1e-15 in r_d moves the
/// lifted ray by more than 1e-11, and at the map's fold (slope 0) two
/// directions share a pixel.
pub(crate) const MIN_RADIAL_SLOPE: f64 = 1e-4;

pub(crate) const XI_SEARCH: [f64; 9] = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5, 2.0];
/// α tried by calibration (α = 0 is a pinhole, ½ a parabolic mirror).
pub(crate) const ALPHA_SEARCH: [f64; 8] = [0.0, 0.2, 0.4, 0.5, 0.55, 0.6, 0.65, 0.7];
/// The double sphere's ξ tried by calibration with each α: ξ and α trade
/// against each other and the focal length, and a start at ξ = 0 alone can
/// end in the wrong one of two nearly equal fits.
pub(crate) const DS_XI_SEARCH: [f64; 5] = [-0.4, -0.2, 0.0, 0.2, 0.4];

/// A camera of model `model` (one of [`MODELS`]) on an image of `size`,
/// every parameter at its [`Parameter::start`] (focal lengths at the image
/// diagonal, searched values at their first), or `None` for an unknown name.
pub fn prototype(model: &str, size: ImageSize) -> Option<Camera> {
    let (width, height) = (size.width, size.height);
    let f = f64::from(width).hypot(f64::from(height));
    let (u0, v0) = (
        0.5 * (f64::from(width) - 1.0),
        0.5 * (f64::from(height) - 1.0),
    );
    let config = match model {
        "unified" => CameraConfig::Unified(UnifiedParams {
            fu: f,
            fv: f,
            skew: 0.0,
            u0,
            v0,
            xi: 0.0,
            width,
            height,
        }),
        "unified-radtan" => CameraConfig::UnifiedRadtan(UnifiedRadtanParams {
            fu: f,
            fv: f,
            skew: 0.0,
            u0,
            v0,
            xi: 0.0,
            k1: 0.0,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            width,
            height,
        }),
        "pinhole-radtan" => CameraConfig::PinholeRadtan(PinholeRadtanParams {
            fu: f,
            fv: f,
            u0,
            v0,
            k1: 0.0,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
            width,
            height,
        }),
        "kannala-brandt" => CameraConfig::KannalaBrandt(KannalaBrandtParams {
            fu: f,
            fv: f,
            u0,
            v0,
            k1: 0.0,
            k2: 0.0,
            k3: 0.0,
            k4: 0.0,
            width,
            height,
        }),
        "double-sphere" => CameraConfig::DoubleSphere(DoubleSphereParams {
            fu: f,
            fv: f,
            u0,
            v0,
            xi: 0.0,
            alpha: 0.0,
            width,
            height,
        }),
        "eucm" => CameraConfig::Eucm(EucmParams {
            fu: f,
            fv: f,
            u0,
            v0,
            alpha: 0.0,
            beta: 1.0,
            width,
            height,
        }),
        _ => return None,
    };
    config.build().ok()
}

/// Check `values` against `parameters` (same length, each accepted).
pub(crate) fn check_values(
    parameters: &[Parameter],
    values: &[f64],
) -> Result<(), InvalidCameraParameter> {
    if values.len() != parameters.len() {
        return Err(InvalidCameraParameter {
            field: "parameters",
            value: values.len() as f64,
            expected: "one value per parameter of the model",
        });
    }
    for (p, &v) in parameters.iter().zip(values) {
        p.check(v)?;
    }
    Ok(())
}

/// Check the image size.
pub(crate) fn check_size(width: u32, height: u32) -> Result<ImageSize, InvalidCameraParameter> {
    for (field, value) in [("width", width), ("height", height)] {
        if value == 0 {
            return Err(InvalidCameraParameter {
                field,
                value: 0.0,
                expected: "an image side ≥ 1 px",
            });
        }
    }
    Ok(ImageSize { width, height })
}

/// ∂pixel/∂P of a model without skew, pixel = (fu m_x + u0, fv m_y + v0),
/// from ∂m/∂P.
pub(crate) fn d_point_through_focal(dm_dp: &Matrix2x3<f64>, fu: f64, fv: f64) -> Matrix2x3<f64> {
    Matrix2x3::from_rows(&[dm_dp.row(0) * fu, dm_dp.row(1) * fv])
}

/// ∂pixel/∂(fu, fv, u0, v0, own parameters…) of a model without skew,
/// pixel = (fu m_x + u0, fv m_y + v0), from the normalised point `m` and
/// its derivatives in the model's own parameters, `dm_d_own` (2 × k).
pub(crate) fn d_parameters_through_focal<C: Dim, S: RawStorage<f64, U2, C>>(
    m: (f64, f64),
    fu: f64,
    fv: f64,
    dm_d_own: &Matrix<f64, U2, C, S>,
) -> OMatrix<f64, U2, Dyn> {
    let own = dm_d_own.ncols();
    let mut d = OMatrix::<f64, U2, Dyn>::zeros(4 + own);
    d[(0, 0)] = m.0;
    d[(1, 1)] = m.1;
    d[(0, 2)] = 1.0;
    d[(1, 3)] = 1.0;
    for col in 0..own {
        d[(0, 4 + col)] = fu * dm_d_own[(0, col)];
        d[(1, 4 + col)] = fv * dm_d_own[(1, col)];
    }
    d
}

/// A projection and its Jacobians.
#[derive(Debug, Clone, PartialEq)]
pub struct Projection {
    /// The pixel of the point.
    pub pixel: Pixel,
    /// ∂(u, v)/∂(X, Y, Z).
    pub d_point: Matrix2x3<f64>,
    /// ∂(u, v)/∂(parameters), one column per entry of
    /// [`CentralCamera::parameters`].
    pub d_parameters: OMatrix<f64, U2, Dyn>,
}

/// How the ray through an image point depends on the point, for renderers
/// that cast a ray per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RayLayout {
    /// The camera is (equivalent to) this unified one: the ray through
    /// (u, v) is (x, y, z) with (x, y, 1)ᵀ = K⁻¹ (u, v, 1)ᵀ (affine in the
    /// pixel) and z = [`UnifiedCamera::ray_z`]`(x, y)`, 1 for ξ = 0, where
    /// the rays through a convex set of pixels are the cone of its
    /// vertices' rays. A concrete camera, so that renderers compute z
    /// without a virtual call a sample.
    Unified(UnifiedCamera),
    /// No such structure: the ray through each sample is
    /// [`CentralCamera::lift`].
    General,
}

/// A calibrated central camera: a projection to pixels, its inverse onto
/// the unit sphere, their valid regions, and the Jacobians calibration
/// needs. Every stage sees cameras through this trait alone.
pub trait CentralCamera: Send + Sync + std::fmt::Debug {
    /// The model's name, as `model = "…"` in a calibration file.
    fn model(&self) -> &'static str;

    /// The image size.
    fn size(&self) -> ImageSize;

    /// The intrinsic parameters, in the order of [`CentralCamera::values`].
    fn parameters(&self) -> &'static [Parameter];

    /// Their values.
    fn values(&self) -> Vec<f64>;

    /// The same model and image size with other parameter values, checked.
    fn with_values(&self, values: &[f64]) -> Result<Camera, InvalidCameraParameter>;

    /// The plain parameters, for writing files.
    fn config(&self) -> CameraConfig;

    /// The pixel of a point given in the camera frame, or why it has none.
    /// Never a non-finite pixel.
    fn project(&self, p_camera: &Vector3<f64>) -> Result<Pixel, NotVisible> {
        self.project_with_jacobians(p_camera).map(|p| p.pixel)
    }

    /// [`CentralCamera::project`] with its Jacobians.
    fn project_with_jacobians(&self, p_camera: &Vector3<f64>) -> Result<Projection, NotVisible>;

    /// The unit vector of the ray through `pixel`, in the camera frame.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError>;

    /// [`CentralCamera::lift`], told `near`: the ray through a nearby
    /// point (a neighbour's, or a blend of them). Models whose lift is
    /// iterative start there, which saves them most of their steps; the
    /// ray is the same, to the lift's tolerance, whatever `near` is, and
    /// so is the error of a pixel with no ray. Others ignore it.
    fn lift_near(&self, pixel: &Pixel, near: &Vector3<f64>) -> Result<Vector3<f64>, LiftError> {
        let _ = near;
        self.lift(pixel)
    }

    /// Whether every point the camera sees has Z > 0 (no ray at or beyond
    /// 90° from the optical axis): what image-plane laws need.
    fn sees_only_ahead(&self) -> bool;

    /// How rays depend on image points ([`RayLayout`]).
    fn ray_layout(&self) -> RayLayout {
        RayLayout::General
    }
}

/// The plain parameters of a camera of any model, as read from a vsphere
/// calibration file: `model = "…"` (default `unified`) and the model's
/// fields. The one place that lists the models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum CameraConfig {
    /// [`UnifiedCamera`].
    Unified(UnifiedParams),
    /// [`UnifiedRadtanCamera`].
    UnifiedRadtan(UnifiedRadtanParams),
    /// [`PinholeRadtanCamera`].
    PinholeRadtan(PinholeRadtanParams),
    /// [`KannalaBrandtCamera`].
    KannalaBrandt(KannalaBrandtParams),
    /// [`DoubleSphereCamera`].
    DoubleSphere(DoubleSphereParams),
    /// [`EucmCamera`].
    Eucm(EucmParams),
}

/// Every model name, as written in files.
pub const MODELS: [&str; 6] = [
    "unified",
    "unified-radtan",
    "pinhole-radtan",
    "kannala-brandt",
    "double-sphere",
    "eucm",
];

impl CameraConfig {
    /// Validate into a camera.
    pub fn build(&self) -> Result<Camera, InvalidCameraParameter> {
        Ok(match *self {
            CameraConfig::Unified(p) => Arc::new(UnifiedCamera::new(p)?),
            CameraConfig::UnifiedRadtan(p) => Arc::new(UnifiedRadtanCamera::new(p)?),
            CameraConfig::PinholeRadtan(p) => Arc::new(PinholeRadtanCamera::new(p)?),
            CameraConfig::KannalaBrandt(p) => Arc::new(KannalaBrandtCamera::new(p)?),
            CameraConfig::DoubleSphere(p) => Arc::new(DoubleSphereCamera::new(p)?),
            CameraConfig::Eucm(p) => Arc::new(EucmCamera::new(p)?),
        })
    }
}

/// Image size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ImageSize {
    /// Number of columns.
    pub width: u32,
    /// Number of rows.
    pub height: u32,
}

impl ImageSize {
    /// Whether `pixel` lies on the image, edges included
    /// ([`crate::conventions::pixel_centre`]: the image covers
    /// [−½, W − ½] × [−½, H − ½]).
    pub fn contains(&self, pixel: &Pixel) -> bool {
        self.border_distance(pixel) >= 0.0
    }

    /// Signed distance (px) from `pixel` to the nearest image edge, positive
    /// inside.
    pub fn border_distance(&self, pixel: &Pixel) -> f64 {
        let left = pixel.x + 0.5;
        let right = self.width as f64 - 0.5 - pixel.x;
        let top = pixel.y + 0.5;
        let bottom = self.height as f64 - 0.5 - pixel.y;
        left.min(right).min(top).min(bottom)
    }
}

/// A rectangle of whole pixels of an image, columns [x0, x1) × rows
/// [y0, y1): the part of an image a stage works on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelWindow {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl PixelWindow {
    /// No pixel.
    pub const EMPTY: PixelWindow = PixelWindow {
        x0: 0,
        y0: 0,
        x1: 0,
        y1: 0,
    };

    /// Every pixel of a `width` × `height` image.
    pub fn whole(width: usize, height: usize) -> Self {
        Self {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// The pixels of a `width` × `height` image from ⌊lo − margin⌋ to
    /// ⌈hi + margin⌉, both included, per axis (pixel centres at integers,
    /// [`crate::conventions::pixel_centre`]); [`PixelWindow::EMPTY`] when
    /// none of them is on the image. NaN bounds give no pixel.
    pub fn around(lo: [f64; 2], hi: [f64; 2], margin: f64, width: usize, height: usize) -> Self {
        let clamp = |v: f64, max: usize| v.clamp(0.0, max as f64) as usize;
        let window = Self {
            x0: clamp((lo[0] - margin).floor(), width),
            y0: clamp((lo[1] - margin).floor(), height),
            x1: clamp((hi[0] + margin).ceil() + 1.0, width),
            y1: clamp((hi[1] + margin).ceil() + 1.0, height),
        };
        if window.is_empty() {
            Self::EMPTY
        } else {
            window
        }
    }

    /// Whether it holds no pixel.
    pub fn is_empty(&self) -> bool {
        self.x0 >= self.x1 || self.y0 >= self.y1
    }

    /// The pixels in both windows ([`PixelWindow::EMPTY`] when none).
    pub fn intersection(&self, other: &PixelWindow) -> Self {
        let window = Self {
            x0: self.x0.max(other.x0),
            y0: self.y0.max(other.y0),
            x1: self.x1.min(other.x1),
            y1: self.y1.min(other.y1),
        };
        if window.is_empty() {
            Self::EMPTY
        } else {
            window
        }
    }

    /// How many pixels it holds.
    pub fn area(&self) -> usize {
        if self.is_empty() {
            0
        } else {
            (self.x1 - self.x0) * (self.y1 - self.y0)
        }
    }

    /// The index ranges of its rows in a row-major image `width` pixels
    /// wide.
    pub fn rows(&self, width: usize) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        (self.y0..self.y1).map(move |row| row * width + self.x0..row * width + self.x1)
    }

    /// Its width (0 when empty).
    pub fn width(&self) -> usize {
        self.x1.saturating_sub(self.x0)
    }

    /// Its height (0 when empty).
    pub fn height(&self) -> usize {
        self.y1.saturating_sub(self.y0)
    }

    /// Whether pixel (x, y) is in it.
    pub fn contains(&self, x: usize, y: usize) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }

    /// Grown by `margin` pixels on every side, within a `width` × `height`
    /// image (an empty window stays empty).
    pub fn grown(&self, margin: usize, width: usize, height: usize) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        Self {
            x0: self.x0.saturating_sub(margin),
            y0: self.y0.saturating_sub(margin),
            x1: (self.x1 + margin).min(width),
            y1: (self.y1 + margin).min(height),
        }
    }

    /// The smallest window of whole `block` × `block` tiles of a `width` ×
    /// `height` image (tiles from its top-left pixel, cut short at its right
    /// and bottom edges) that holds this one.
    pub fn to_blocks(&self, block: usize, width: usize, height: usize) -> Self {
        if self.is_empty() || block == 0 {
            return *self;
        }
        Self {
            x0: self.x0 - self.x0 % block,
            y0: self.y0 - self.y0 % block,
            x1: self.x1.div_ceil(block).saturating_mul(block).min(width),
            y1: self.y1.div_ceil(block).saturating_mul(block).min(height),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{ImageSize, Pixel, PixelWindow};

    #[test]
    fn border_distance_is_signed_and_the_image_spans_half_a_pixel_past_the_centres() {
        // Regression (cargo-mutants): `pixel.x + 0.5` → `- 0.5` survived.
        let size = ImageSize {
            width: 640,
            height: 480,
        };
        let d = |u, v| size.border_distance(&Pixel::new(u, v));
        assert_eq!(d(0.0, 240.0), 0.5);
        assert_eq!(d(-0.5, 240.0), 0.0);
        assert_eq!(d(639.5, 240.0), 0.0);
        assert_eq!(d(320.0, 0.0), 0.5);
        assert_eq!(d(320.0, 479.5), 0.0);
        assert_eq!(d(320.0, 240.0), 239.5);
        assert_eq!(d(-2.5, 240.0), -2.0);
        assert!(size.contains(&Pixel::new(-0.5, -0.5)) && size.contains(&Pixel::new(639.5, 479.5)));
        assert!(
            !size.contains(&Pixel::new(-0.6, 10.0)) && !size.contains(&Pixel::new(10.0, 479.6))
        );
    }

    #[test]
    fn a_window_around_a_box_holds_its_pixels_clamped_to_the_image() {
        // [10.2, 20.7] × [5.0, 6.0] grown by 2: columns 8..=23, rows 3..=8.
        let w = PixelWindow::around([10.2, 5.0], [20.7, 6.0], 2.0, 100, 50);
        assert_eq!((w.x0, w.y0, w.x1, w.y1), (8, 3, 24, 9));
        assert_eq!(w.area(), 16 * 6);
        let ranges: Vec<_> = w.rows(100).take(2).collect();
        assert_eq!(ranges, [308..324, 408..424]);
        // Clamped at the edges.
        let w = PixelWindow::around([-5.0, 40.0], [3.0, 70.0], 1.0, 100, 50);
        assert_eq!((w.x0, w.y0, w.x1, w.y1), (0, 39, 5, 50));
        // Off the image, or NaN: empty.
        for (lo, hi) in [
            ([200.0, 0.0], [300.0, 10.0]),
            ([f64::NAN, 0.0], [f64::NAN, 1.0]),
        ] {
            let w = PixelWindow::around(lo, hi, 1.0, 100, 50);
            assert_eq!(w, PixelWindow::EMPTY);
            assert!(w.is_empty() && w.area() == 0);
        }
        assert_eq!(PixelWindow::whole(100, 50).area(), 5000);
    }

    #[test]
    fn windows_grow_within_the_image_and_snap_to_tiles() {
        let w = PixelWindow {
            x0: 10,
            y0: 3,
            x1: 21,
            y1: 9,
        };
        assert_eq!((w.width(), w.height()), (11, 6));
        assert!(w.contains(10, 3) && w.contains(20, 8) && !w.contains(21, 8) && !w.contains(9, 5));
        let g = w.grown(4, 24, 50);
        assert_eq!((g.x0, g.y0, g.x1, g.y1), (6, 0, 24, 13));
        assert_eq!(PixelWindow::EMPTY.grown(3, 10, 10), PixelWindow::EMPTY);
        // 8 × 8 tiles of a 100 × 50 image: the last ones are 4 × 2.
        let t = w.to_blocks(8, 100, 50);
        assert_eq!((t.x0, t.y0, t.x1, t.y1), (8, 0, 24, 16));
        let edge = PixelWindow {
            x0: 97,
            y0: 49,
            x1: 100,
            y1: 50,
        }
        .to_blocks(8, 100, 50);
        assert_eq!((edge.x0, edge.y0, edge.x1, edge.y1), (96, 48, 100, 50));
    }
}
