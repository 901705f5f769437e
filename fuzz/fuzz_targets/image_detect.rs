//! The frame reader and the detector on arbitrary bytes: decode (PNG, JPEG,
//! PNM, found by content; JPEG also by vsphere::jpeg), convert to grey, detect tags and refine their
//! corners on the sphere. Oracle: no panic, and every point it returns is
//! finite.

#![no_main]

use libfuzzer_sys::fuzz_target;
use vsphere::camera::{UnifiedCamera, UnifiedParams};
use vsphere::detect::{observe_tags, ApriltagConfig, CornerRefinement, DetectorConfig};

/// Larger images only slow the fuzzer down.
const MAX_PIXELS: u64 = 512 * 512;

fuzz_target!(|data: &[u8]| {
    // `detect --jpeg-decoder apriltag`: vsphere's AprilTag-rounding
    // decoder; an image it returns is never empty.
    if let Ok(image) = vsphere::jpeg::decode_luma(data) {
        assert!(image.width() > 0 && image.height() > 0);
    }
    let Ok(reader) = image::ImageReader::new(std::io::Cursor::new(data)).with_guessed_format()
    else {
        return;
    };
    let Ok((w, h)) = reader.into_dimensions() else {
        return;
    };
    if w as u64 * h as u64 > MAX_PIXELS {
        return;
    }
    let Ok(decoded) = image::load_from_memory(data) else {
        return;
    };
    let grey = decoded.to_luma8();
    let board = vsphere::testing::paper_board();
    let Ok(camera) = UnifiedCamera::new(UnifiedParams {
        fu: 300.0,
        fv: 300.0,
        skew: 0.0,
        u0: grey.width() as f64 / 2.0,
        v0: grey.height() as f64 / 2.0,
        xi: 1.0,
        width: grey.width().max(1),
        height: grey.height().max(1),
    }) else {
        return;
    };
    let config = DetectorConfig::Apriltag(ApriltagConfig {
        decimate: 1.0,
        refine: CornerRefinement::GreatCircle,
        ..ApriltagConfig::default()
    });
    let mut detector = config.build().expect("default detector");
    let detections = detector.detect(&grey);
    let observation = observe_tags(
        &board,
        &detections,
        CornerRefinement::GreatCircle,
        &grey,
        &camera,
    );
    for p in &observation.points {
        assert!(p.pixel.x.is_finite() && p.pixel.y.is_finite(), "{p:?}");
    }
});
