//! AprilTag 3 (bundled 3.4.5, linked statically) through the `apriltag` crate.

use super::{ApriltagConfig, DetectorError, TagDetection, TagDetector};
use crate::camera::Pixel;
use crate::render::GrayImage;
use apriltag::families::Tag36h11;
use apriltag::{Detector, DetectorBuilder, Image};

/// The one conversion from AprilTag's pixel coordinates to vsphere's
/// ([`crate::conventions::pixel_centre`]). AprilTag puts the centre of
/// pixel i at i + ½ (its `value_for_pixel` and quad fitting add 0.5 to
/// integer positions); vsphere puts it at i. So p_vsphere = p_apriltag − ½.
pub fn pixel_from_apriltag(p: [f64; 2]) -> Pixel {
    Pixel::new(p[0] - 0.5, p[1] - 0.5)
}

/// The AprilTag detector for tag36h11.
pub struct ApriltagDetector {
    detector: Detector,
}

impl ApriltagDetector {
    /// A detector with `config`'s options.
    pub fn new(config: &ApriltagConfig) -> Result<Self, DetectorError> {
        let mut detector = DetectorBuilder::new()
            .add_family_bits(Tag36h11::default(), 1)
            .build()
            .map_err(|e| DetectorError::Create(e.to_string()))?;
        detector.set_decimation(config.decimate);
        detector.set_sigma(config.quad_sigma);
        detector.set_thread_number(config.threads);
        detector.set_refine_edges(config.refine_edges);
        Ok(Self { detector })
    }
}

impl TagDetector for ApriltagDetector {
    fn detect(&mut self, image: &GrayImage) -> Vec<TagDetection> {
        let (w, h) = (image.width() as usize, image.height() as usize);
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
