//! AprilTag 3 (bundled 3.4.5, linked statically) through the `apriltag` crate.

use super::{ApriltagConfig, DetectorError, TagDetection, TagDetector};
use crate::camera::{Pixel, PixelWindow};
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

/// Pixels added around the tracked tags' bounding box, beyond an eighth
/// of its larger side: room for the motion between two images. In
/// exp1-images-fast (300 iterations) an eighth, a quarter and a half of the
/// side all searched the whole image twice (the first image, and the
/// first after the desired one) and took about 1.8, 2.1 and 2.4 ms.
pub const TRACK_MARGIN: f64 = 32.0;
/// The window's first row and column are multiples of this: then
/// decimation by 1, 1.5, 2, 3, 4 or 6 and the 4-pixel threshold tiles of
/// AprilTag fall on the window as they fall on the whole image, so the
/// window gives the whole image's detections, to AprilTag's f32 rounding
/// (`tracking_finds_what_the_whole_image_finds`: within 2e-4 px).
pub const TRACK_ALIGN: usize = 48;

/// The window searched after `detections` in a `width` × `height` image:
/// the bounding box of their corners grown by an eighth of its larger side plus
/// [`TRACK_MARGIN`], its origin moved down to multiples of [`TRACK_ALIGN`],
/// clamped to the image. `None` without detections, when none of the window
/// is on the image, or when it would cover most (¾) of the image anyway.
pub fn track_window(
    detections: &[TagDetection],
    width: usize,
    height: usize,
) -> Option<PixelWindow> {
    let points = detections.iter().flat_map(|d| d.corners);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
        return None;
    }
    let grow = 0.125 * (hi[0] - lo[0]).max(hi[1] - lo[1]) + TRACK_MARGIN;
    let mut window = PixelWindow::around(lo, hi, grow, width, height);
    if window.is_empty() {
        return None;
    }
    window.x0 -= window.x0 % TRACK_ALIGN;
    window.y0 -= window.y0 % TRACK_ALIGN;
    (window.area() * 4 < width * height * 3).then_some(window)
}

/// The AprilTag detector for tag36h11.
///
/// With `track` ([`ApriltagConfig::track`]) it keeps the last image's
/// detections: the next image is first searched in their
/// [`track_window`] only, and searched whole when that search misses any
/// tag id the last one found. A tag that enters the image far from the
/// tracked ones is found at the next whole-image search.
pub struct ApriltagDetector {
    // Declared first: dropped before the family it points to.
    detector: Detector,
    _family: OwnedTag36h11,
    track: bool,
    /// The last detections (with `track`).
    last: Vec<TagDetection>,
    /// How many calls searched the whole image.
    whole_searches: usize,
    /// The configuration, for [`TagDetector::settings`].
    config: ApriltagConfig,
    /// The full-resolution detector of
    /// [`ApriltagConfig::retry_full_resolution`], made on first need.
    full_resolution: Option<Box<ApriltagDetector>>,
    /// Images searched again at full resolution, and those where that
    /// found more tags.
    retries: (usize, usize),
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
            apriltag_sys::apriltag_detector_add_family_bits(
                raw.as_ptr(),
                family.0.as_ptr(),
                i32::from(config.max_hamming),
            );
            Detector::from_raw(raw.as_ptr().cast())
        };
        detector.set_decimation(config.decimate);
        detector.set_sigma(config.quad_sigma);
        detector.set_thread_number(config.threads);
        detector.set_refine_edges(config.refine_edges);
        Ok(Self {
            detector,
            _family: family,
            track: config.track,
            last: Vec::new(),
            whole_searches: 0,
            config: *config,
            full_resolution: None,
            retries: (0, 0),
        })
    }

    /// The tags in `window` of `image` (copied into AprilTag's buffer),
    /// in whole-image coordinates.
    fn detect_in(&mut self, image: &GrayImage, window: PixelWindow) -> Vec<TagDetection> {
        let (w, h) = (window.x1 - window.x0, window.y1 - window.y0);
        if w.min(h) < MIN_SIDE || w.max(h) > MAX_SIDE {
            return Vec::new();
        }
        let Ok(mut buffer) = Image::zeros_with_stride(w, h, w) else {
            return Vec::new();
        };
        let (width, source) = (image.width() as usize, image.as_raw());
        let target = buffer.as_slice_mut();
        for (r, row) in (window.y0..window.y1).enumerate() {
            target[r * w..][..w].copy_from_slice(&source[row * width + window.x0..][..w]);
        }
        let offset = [window.x0 as f64, window.y0 as f64];
        let to_image = |p: [f64; 2]| pixel_from_apriltag([p[0] + offset[0], p[1] + offset[1]]);
        self.detector
            .detect(&buffer)
            .into_iter()
            .map(|d| TagDetection {
                id: d.id() as u32,
                corners: d.corners().map(to_image),
                centre: to_image(d.center()),
                decision_margin: d.decision_margin(),
                hamming: d.hamming() as u32,
            })
            .collect()
    }
}

// SAFETY: the detector and the family it points to are owned by this
// value alone and move together; AprilTag keeps no thread-local state (its
// worker threads are its own, woken through the detector's mutex), so the
// detector may be used from whichever one thread holds it. It is not
// `Sync`: `detect` takes `&mut self`.
unsafe impl Send for ApriltagDetector {}

impl TagDetector for ApriltagDetector {
    /// Images smaller than `MIN_SIDE` (16 px) or larger than `MAX_SIDE` (32767 px) a side
    /// give no detections: the C library divides by a zero stride on empty
    /// images (found by the fuzzer) and asserts on sides of 32768 px.
    fn detect(&mut self, image: &GrayImage) -> Vec<TagDetection> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let whole = PixelWindow::whole(w, h);
        if !self.track {
            self.whole_searches += 1;
            return self.detect_in(image, whole);
        }
        let tracked = track_window(&self.last, w, h).map(|window| {
            let found = self.detect_in(image, window);
            let all = self
                .last
                .iter()
                .all(|old| found.iter().any(|new| new.id == old.id));
            (found, all)
        });
        let detections = match tracked {
            Some((found, true)) => found,
            _ => {
                self.whole_searches += 1;
                self.detect_in(image, whole)
            }
        };
        self.last = detections.clone();
        detections
    }

    /// [`TagDetector::detect`], then, with
    /// [`ApriltagConfig::retry_full_resolution`] and fewer than `expected`
    /// tags found, the whole image again at decimate 1 without pre-blur,
    /// kept when it finds more.
    fn detect_board(&mut self, image: &GrayImage, expected: usize) -> Vec<TagDetection> {
        let found = self.detect(image);
        let c = &self.config;
        if found.len() >= expected || !c.retries_at_full_resolution() {
            return found;
        }
        let fine_config = ApriltagConfig {
            decimate: 1.0,
            quad_sigma: 0.0,
            track: false,
            retry_full_resolution: false,
            ..*c
        };
        let fine = match &mut self.full_resolution {
            Some(fine) => fine,
            None => match ApriltagDetector::new(&fine_config) {
                Ok(fine) => self.full_resolution.insert(Box::new(fine)),
                Err(_) => return found,
            },
        };
        self.retries.0 += 1;
        let more = fine.detect(image);
        if more.len() > found.len() {
            self.retries.1 += 1;
            self.last = more.clone();
            more
        } else {
            found
        }
    }

    fn settings(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "AprilTag decimate {}, quad_sigma {}",
            c.decimate, c.quad_sigma
        );
        if c.retries_at_full_resolution() {
            s += &format!(
                "; searched again at decimate 1, quad_sigma 0 on {} image(s) with missing tags, {} of them found more",
                self.retries.0, self.retries.1
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::render::{RaycastConfig, RaycastRenderer, Renderer};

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

    fn render(xi: f64, f: f64, poses: &[Pose]) -> Vec<GrayImage> {
        let mut renderer = RaycastRenderer::new(
            crate::testing::camera(xi, f),
            &crate::testing::paper_board(),
            RaycastConfig::default(),
        )
        .unwrap();
        poses.iter().map(|p| renderer.render(p)).collect()
    }

    fn config(track: bool) -> ApriltagConfig {
        ApriltagConfig {
            quad_sigma: 0.0,
            track,
            ..Default::default()
        }
    }

    /// A slow drift and turn of the board, as between servo iterations.
    fn drift(depth: f64, steps: usize) -> Vec<Pose> {
        (0..steps)
            .map(|i| {
                let t = i as f64;
                crate::geometry::se3::exp(&nalgebra::Vector6::new(
                    0.004 * t,
                    -0.003 * t,
                    0.01 * t,
                    0.01 * t,
                    -0.008 * t,
                    0.02 * t,
                )) * Pose::translation(0.02, -0.03, depth)
            })
            .collect()
    }

    fn assert_same(a: &[TagDetection], b: &[TagDetection], context: &str) {
        let sorted = |d: &[TagDetection]| {
            let mut d = d.to_vec();
            d.sort_by_key(|t| t.id);
            d
        };
        let (a, b) = (sorted(a), sorted(b));
        assert_eq!(a.len(), b.len(), "{context}");
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.id, y.id, "{context}");
            for (p, q) in x
                .corners
                .iter()
                .chain([&x.centre])
                .zip(y.corners.iter().chain([&y.centre]))
            {
                // AprilTag fits quads in f32, whose spacing is 6e-5 px at
                // 512 px: moving the origin moves the rounding (measured
                // up to 4.3e-5 px here).
                let d = (p - q).norm();
                assert!(
                    d < 2e-4,
                    "{context}: tag {} moved {p} → {q} ({d:e} px)",
                    x.id
                );
            }
        }
    }

    #[test]
    fn tracking_finds_what_the_whole_image_finds() {
        for (xi, f, depth, decimate) in [
            (0.0, 900.0, 2.0, 2.0),
            (0.0, 900.0, 2.0, 1.0),
            (1.0, 303.0, 0.8, 1.0),
        ] {
            let images = render(xi, f, &drift(depth, 8));
            let (mut tracked, mut whole) = (
                ApriltagDetector::new(&ApriltagConfig {
                    decimate,
                    ..config(true)
                })
                .unwrap(),
                ApriltagDetector::new(&ApriltagConfig {
                    decimate,
                    ..config(false)
                })
                .unwrap(),
            );
            for (i, image) in images.iter().enumerate() {
                let (a, b) = (tracked.detect(image), whole.detect(image));
                assert_eq!(b.len(), 9, "ξ = {xi}, image {i}: the board is in view");
                assert_same(&a, &b, &format!("ξ = {xi}, decimate {decimate}, image {i}"));
            }
            // Only the first image was searched whole.
            assert_eq!(tracked.whole_searches, 1, "ξ = {xi}, decimate {decimate}");
        }
    }

    #[test]
    fn tracking_searches_the_whole_image_when_the_window_misses_a_tag() {
        // The board jumps 0.6 m sideways (about 270 px), then out of view,
        // then back.
        let poses = [
            Pose::translation(0.0, 0.0, 2.0),
            Pose::translation(0.6, 0.1, 2.0),
            Pose::translation(20.0, 0.0, 2.0),
            Pose::translation(0.0, 0.0, 2.0),
        ];
        let images = render(0.0, 900.0, &poses);
        let (mut tracked, mut whole) = (
            ApriltagDetector::new(&config(true)).unwrap(),
            ApriltagDetector::new(&config(false)).unwrap(),
        );
        let found: Vec<usize> = images
            .iter()
            .map(|image| {
                let (a, b) = (tracked.detect(image), whole.detect(image));
                assert_same(&a, &b, "after a jump");
                a.len()
            })
            .collect();
        assert_eq!(found, [9, 9, 0, 9]);
        // Every image: the first, the jump, the empty one (nothing to
        // track after it) and the return.
        assert_eq!(tracked.whole_searches, 4);
    }

    #[test]
    fn the_track_window_grows_the_tags_box_and_aligns_its_origin() {
        let tag = |x: f64, y: f64, side: f64| TagDetection {
            id: 0,
            corners: [
                Pixel::new(x, y + side),
                Pixel::new(x + side, y + side),
                Pixel::new(x + side, y),
                Pixel::new(x, y),
            ],
            centre: Pixel::new(x + 0.5 * side, y + 0.5 * side),
            decision_margin: 50.0,
            hamming: 0,
        };
        // Box [500, 600] × [400, 440]: grown by 12.5 + 32 = 44.5 px.
        let w = track_window(
            &[tag(500.0, 400.0, 40.0), tag(560.0, 400.0, 40.0)],
            1304,
            1022,
        )
        .unwrap();
        assert_eq!((w.x0, w.y0, w.x1, w.y1), (432, 336, 646, 486));
        assert_eq!((w.x0 % TRACK_ALIGN, w.y0 % TRACK_ALIGN), (0, 0));
        // Clamped to the image.
        let w = track_window(&[tag(1250.0, 980.0, 40.0)], 1304, 1022).unwrap();
        assert_eq!((w.x1, w.y1), (1304, 1022));
        // Nothing to track, or a window as large as the image: none.
        assert_eq!(track_window(&[], 1304, 1022), None);
        assert_eq!(track_window(&[tag(100.0, 100.0, 800.0)], 1304, 1022), None);
    }
}
