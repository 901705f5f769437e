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
}
