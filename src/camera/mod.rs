//! Central camera models: the small trait every model implements, and the
//! unified (ξ) model of the paper, §II-A.
//!
//! Pixels follow [`crate::conventions::pixel_centre`]; camera coordinates
//! follow [`crate::conventions::frames`].

pub mod conformance;
mod unified;

pub use unified::{InvalidCameraParameter, UnifiedCamera, UnifiedParams};

use nalgebra::{Point2, Vector3};

/// A pixel position (u, v), see [`crate::conventions::pixel_centre`].
pub type Pixel = Point2<f64>;

/// Why a 3D point has no image.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum NotVisible {
    /// Z + ξρ ≤ 0: the point is behind the projection centre of eq. (1).
    #[error("point ({x}, {y}, {z}) is behind the projection centre (Z + ξρ = {denominator} ≤ 0)")]
    BehindCentre {
        /// X of the point in the camera frame.
        x: f64,
        /// Y of the point in the camera frame.
        y: f64,
        /// Z of the point in the camera frame.
        z: f64,
        /// Z + ξρ.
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
    /// The pixel is not finite.
    #[error("pixel ({u}, {v}) is not finite")]
    NonFinite {
        /// Pixel column.
        u: f64,
        /// Pixel row.
        v: f64,
    },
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

/// A calibrated central camera: a projection to pixels and its inverse onto
/// the unit sphere.
pub trait CentralCamera {
    /// The pixel of a point given in the camera frame, or why it has none.
    fn project(&self, p_camera: &Vector3<f64>) -> Result<Pixel, NotVisible>;

    /// The unit vector of the ray through `pixel`, in the camera frame.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError>;

    /// The image size.
    fn size(&self) -> ImageSize;
}
