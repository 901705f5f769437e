//! AprilTag 3 (bundled 3.4.5, linked statically) through the `apriltag` crate.

use super::{ApriltagConfig, DetectorError, TagDetection, TagDetector};
use crate::camera::Pixel;
use crate::render::GrayImage;
use apriltag::{Detector, Image};
use std::ptr::NonNull;

/// The one conversion from AprilTag's pixel coordinates to vsphere's
/// ([`crate::conventions::pixel_centre`]). AprilTag puts the centre of
/// pixel i at i + ½ (its `value_for_pixel` and quad fitting add 0.5 to
/// integer positions); vsphere puts it at i. So p_vsphere = p_apriltag − ½.
pub fn pixel_from_apriltag(p: [f64; 2]) -> Pixel {
    Pixel::new(p[0] - 0.5, p[1] - 0.5)
}

/// A tag family owned by vsphere. The `apriltag` crate (0.4) hands the
/// family to the detector and never frees it (`apriltag_detector_destroy`
/// does not own its families), which the fuzzer's leak checker reported on
/// every detector built; so the family is created here and destroyed after
/// the detector.
struct OwnedTag36h11(NonNull<apriltag_sys::apriltag_family_t>);

// The family is read-only once created; the C library shares it between
// its worker threads too.
unsafe impl Send for OwnedTag36h11 {}

impl Drop for OwnedTag36h11 {
    fn drop(&mut self) {
        // SAFETY: created by tag36h11_create and destroyed once, after the
        // detector that used it (field order of ApriltagDetector).
        unsafe { apriltag_sys::tag36h11_destroy(self.0.as_ptr()) }
    }
}

/// The smallest image side (px) handed to AprilTag; no tag fits in less.
pub const MIN_SIDE: usize = 16;
/// The largest image side (px) AprilTag accepts.
pub const MAX_SIDE: usize = 32767;

/// The AprilTag detector for tag36h11.
pub struct ApriltagDetector {
    // Declared first: dropped before the family it points to.
    detector: Detector,
    _family: OwnedTag36h11,
}

impl ApriltagDetector {
    /// A detector with `config`'s options.
    pub fn new(config: &ApriltagConfig) -> Result<Self, DetectorError> {
        let failed = |what: &str| DetectorError::Create(format!("{what} returned null"));
        // SAFETY: plain constructors of the C library; null is checked.
        let family = NonNull::new(unsafe { apriltag_sys::tag36h11_create() })
            .map(OwnedTag36h11)
            .ok_or_else(|| failed("tag36h11_create"))?;
        let raw = NonNull::new(unsafe { apriltag_sys::apriltag_detector_create() })
            .ok_or_else(|| failed("apriltag_detector_create"))?;
        // SAFETY: both pointers are valid; the detector keeps the family
        // pointer, which outlives it. Detector::from_raw takes ownership of
        // the detector and destroys it on drop. The cast is between the
        // bindings of apriltag-sys 0.4 (ours, AprilTag 3.4.5) and 0.3 (the
        // `apriltag` crate's, 3.2.0): the same C struct, whose only change,
        // `int` to `bool` for refine_edges and debug, keeps every offset, and
        // one C library (3.4.5) is linked.
        let mut detector = unsafe {
            apriltag_sys::apriltag_detector_add_family_bits(raw.as_ptr(), family.0.as_ptr(), 1);
            Detector::from_raw(raw.as_ptr().cast())
        };
        detector.set_decimation(config.decimate);
        detector.set_sigma(config.quad_sigma);
        detector.set_thread_number(config.threads);
        detector.set_refine_edges(config.refine_edges);
        Ok(Self {
            detector,
            _family: family,
        })
    }
}

impl TagDetector for ApriltagDetector {
    /// Images smaller than `MIN_SIDE` (16 px) or larger than `MAX_SIDE` (32767 px) a side
    /// give no detections: the C library divides by a zero stride on empty
    /// images (found by the fuzzer) and asserts on sides of 32768 px.
    fn detect(&mut self, image: &GrayImage) -> Vec<TagDetection> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        if w.min(h) < MIN_SIDE || w.max(h) > MAX_SIDE {
            return Vec::new();
        }
        let Ok(mut buffer) = Image::zeros_with_stride(w, h, w) else {
            return Vec::new();
        };
        buffer.as_slice_mut()[..w * h].copy_from_slice(image.as_raw());
        self.detector
            .detect(&buffer)
            .into_iter()
            .map(|d| {
                let corners = d.corners().map(pixel_from_apriltag);
                TagDetection {
                    id: d.id() as u32,
                    corners,
                    centre: pixel_from_apriltag(d.center()),
                    decision_margin: d.decision_margin(),
                    hamming: d.hamming() as u32,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fuzzer's crash: a 0 × 0 PGM reached the C library, which divided
    /// by its zero stride. Tiny and empty images now give no detections.
    #[test]
    fn empty_and_tiny_images_give_no_detections() {
        let decoded = image::load_from_memory(b"P2\x0b\x0b0\x0b\x0b0\x0b\x0b1\x0b\x0b").unwrap();
        assert_eq!((decoded.width(), decoded.height()), (0, 0));
        let mut detector = ApriltagDetector::new(&ApriltagConfig::default()).unwrap();
        assert!(detector.detect(&decoded.to_luma8()).is_empty());
        for (w, h) in [(1, 1), (1, 500), (15, 15)] {
            assert!(detector.detect(&GrayImage::new(w, h)).is_empty());
        }
        // From the minimum up, the library runs (and finds nothing in grey).
        assert!(detector
            .detect(&GrayImage::from_pixel(16, 16, image::Luma([128])))
            .is_empty());
    }
}
