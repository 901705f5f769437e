//! AprilTag 3 (bundled 3.4.5, linked statically) through the `apriltag` crate.

use super::track::{Tracking, WindowSearch};
use super::{ApriltagConfig, CornerRefinement, DetectorError, TagDetection};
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

/// A window of tags whose shortest side spans at least this many px per
/// unit of decimation d is searched at decimate d when the configured
/// decimation is finer ([`ApriltagSearch::settings_for`]): 10 d px is
/// 1.25 d px per bit of tag36h11's 8-bit black square, 1.25 px per bit
/// after decimation. Measured on the tracked windows of exp2-images-paper
/// (σ = 2 noise, 20.5–22.7 px tags): at decimate 2, all 9 tags found at
/// 0.7 ms against 4.3–8.8 ms at decimate 1, the raw corners within 0.19 px
/// of decimate 1's (at 18.6 px one tag of 9 was lost); at decimate 1.5,
/// all 9 from 18.6 px up in 1.5–3.0 ms, within 0.11 px. On exp1-images-
/// paper (40–60 px tags, decimate 2 configured) decimate 3 and 4 took the
/// loop's detection from 3.2 to 2.1 ms with the loop's corner RMS
/// unchanged (0.0272 px).
pub const SIDE_PX_PER_DECIMATION: f64 = 10.0;
/// The pre-blur (px) used with decimate 2 and coarser on large tags.
pub const LARGE_TAG_QUAD_SIGMA: f32 = 0.8;
/// The decimations a window search adapts to, coarsest first, each with
/// the least pre-blur it uses (the configured one if more) and whether it
/// needs the corners refined afterwards. Decimate 3 and 4 only then
/// (`refine = "great-circle"`, which re-locates every edge at full
/// resolution): `vsphere corners` on exp1-images-paper's 50 poses, σ = 2,
/// whole images, read AprilTag's own corners at 0.043 px RMS at decimate
/// 2, 0.048 at 3 and 0.145 at 4 (max 1.6 px, 12 of 1800 corners missed), and
/// the refined ones at 0.0331, 0.0330 and 0.0329. Decimate 6 also falls
/// on [`super::track::TRACK_ALIGN`] but is left out: at decimate 4 the
/// quad search is already a small share of AprilTag's time (decoding
/// samples the full image).
const ADAPTED_SETTINGS: [(f32, f32, bool); 4] = [
    (4.0, LARGE_TAG_QUAD_SIGMA, true),
    (3.0, LARGE_TAG_QUAD_SIGMA, true),
    (2.0, LARGE_TAG_QUAD_SIGMA, false),
    (1.5, 0.0, false),
];

/// How far (px of the decimated image) AprilTag's threshold reads around
/// a pixel: it compares each pixel with the extremes of the 3 × 3 tiles
/// of 4 px around its own, so with pixels at most 7 away; 8 with the
/// decimated pixel's own extent. Kornia's detector thresholds alike.
pub const THRESHOLD_REACH: f64 = 8.0;

/// [`WindowSearch::reach_px`] at decimate `decimate` and pre-blur
/// `quad_sigma` (px of the decimated image, whose kernel has 4σ taps,
/// made odd): the threshold's reach and the blur's, in image pixels.
pub fn search_reach_px(decimate: f32, quad_sigma: f32) -> f64 {
    let taps = (4.0 * f64::from(quad_sigma)).floor();
    let blur = (taps + if taps % 2.0 == 0.0 { 1.0 } else { 0.0 }) / 2.0;
    f64::from(decimate) * (THRESHOLD_REACH + blur.floor())
}

/// AprilTag's search for tag36h11 ([`WindowSearch`]); [`ApriltagDetector`]
/// tracks with it.
pub struct ApriltagSearch {
    // Declared first: dropped before the family it points to.
    detector: Detector,
    _family: OwnedTag36h11,
    /// The configuration, for [`WindowSearch::describe`].
    config: ApriltagConfig,
    /// The decimation and pre-blur the C detector is set to.
    current: (f32, f32),
}

/// AprilTag 3 with vsphere's tracking ([`Tracking`]).
pub type ApriltagDetector = Tracking<ApriltagSearch>;

impl Tracking<ApriltagSearch> {
    /// A detector with `config`'s options, tracking as
    /// [`ApriltagConfig::track`] says (off when it says nothing).
    pub fn new(config: &ApriltagConfig) -> Result<Self, DetectorError> {
        Self::with_tracking(config, config.track.unwrap_or(false))
    }

    /// A detector with `config`'s options, tracking when `track`.
    pub fn with_tracking(config: &ApriltagConfig, track: bool) -> Result<Self, DetectorError> {
        Ok(Tracking::with(
            ApriltagSearch::new(config)?,
            track,
            config.adapt_window,
        ))
    }
}

impl ApriltagSearch {
    /// A search with `config`'s options.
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
            config: *config,
            current: (config.decimate, config.quad_sigma),
        })
    }

    /// The decimation and pre-blur for tags whose shortest side is `side`
    /// px: the coarsest of decimate 4, 3 (both only for refined corners:
    /// [`CornerRefinement::GreatCircle`]), 2 and 1.5 that is coarser than
    /// the configured one and has at least [`SIDE_PX_PER_DECIMATION`] px of
    /// side per unit, with at least [`LARGE_TAG_QUAD_SIGMA`] of pre-blur
    /// from decimate 2 up; else the configured settings.
    pub fn settings_for(&self, side: f64) -> (f32, f32) {
        let c = &self.config;
        let refined = c.refine == CornerRefinement::GreatCircle;
        ADAPTED_SETTINGS
            .iter()
            .find(|&&(d, _, needs_refinement)| {
                d > c.decimate
                    && side >= SIDE_PX_PER_DECIMATION * f64::from(d)
                    && (refined || !needs_refinement)
            })
            .map_or((c.decimate, c.quad_sigma), |&(d, sigma, _)| {
                (d, c.quad_sigma.max(sigma))
            })
    }

    fn set(&mut self, settings: (f32, f32)) {
        if self.current != settings {
            self.detector.set_decimation(settings.0);
            self.detector.set_sigma(settings.1);
            self.current = settings;
        }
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
        for (line, range) in target.chunks_exact_mut(w).zip(window.rows(width)) {
            line.copy_from_slice(&source[range]);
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
// `Sync`: searching takes `&mut self`.
unsafe impl Send for ApriltagSearch {}

impl WindowSearch for ApriltagSearch {
    /// Windows smaller than `MIN_SIDE` (16 px) or larger than `MAX_SIDE`
    /// (32767 px) a side give no detections: the C library divides by a
    /// zero stride on empty images (found by the fuzzer) and asserts on
    /// sides of 32768 px.
    fn search(
        &mut self,
        image: &GrayImage,
        window: PixelWindow,
        smallest_side: Option<f64>,
    ) -> Vec<TagDetection> {
        let settings = match smallest_side {
            Some(side) => self.settings_for(side),
            None => (self.config.decimate, self.config.quad_sigma),
        };
        self.set(settings);
        self.detect_in(image, window)
    }

    fn adapts_to(&self, smallest_side: f64) -> bool {
        self.settings_for(smallest_side) != (self.config.decimate, self.config.quad_sigma)
    }

    fn reach_px(&self, smallest_side: Option<f64>) -> f64 {
        let (decimate, quad_sigma) = match smallest_side {
            Some(side) => self.settings_for(side),
            None => (self.config.decimate, self.config.quad_sigma),
        };
        search_reach_px(decimate, quad_sigma)
    }

    /// With [`ApriltagConfig::retry_full_resolution`]: the whole image at
    /// decimate 1 without pre-blur.
    fn search_finer(&mut self, image: &GrayImage) -> Option<Vec<TagDetection>> {
        if !self.config.retries_at_full_resolution() {
            return None;
        }
        self.set((1.0, 0.0));
        let whole = PixelWindow::whole(image.width() as usize, image.height() as usize);
        Some(self.detect_in(image, whole))
    }

    fn describe(&self) -> String {
        let c = &self.config;
        let mut s = format!(
            "AprilTag decimate {}, quad_sigma {}",
            c.decimate, c.quad_sigma
        );
        if c.retries_at_full_resolution() {
            s += "; images with missing tags searched again at decimate 1, quad_sigma 0";
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::track::{aligned, smallest_tag_side, track_window, TRACK_ALIGN};
    use crate::detect::TagDetector;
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
            track: Some(track),
            adapt_window: false,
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
            assert_eq!(tracked.counts().whole, 1, "ξ = {xi}, decimate {decimate}");
        }
    }

    /// The reach: two threshold tiles of 4 decimated pixels, and the
    /// pre-blur's half-kernel (4σ taps made odd: 3 for σ = 0.8, 5 for 1.0,
    /// none for σ = 0), all in decimated pixels.
    #[test]
    fn the_search_reach_is_the_thresholds_and_the_blurs() {
        for (decimate, sigma, reach) in [
            (1.0, 0.0, 8.0),
            (1.5, 0.0, 12.0),
            (2.0, 0.0, 16.0),
            (2.0, 0.8, 18.0),
            (3.0, 0.8, 27.0),
            (4.0, 0.8, 36.0),
            (2.0, 1.0, 20.0),
        ] {
            assert_eq!(
                search_reach_px(decimate, sigma),
                reach,
                "{decimate}, {sigma}"
            );
        }
        let search = ApriltagSearch::new(&ApriltagConfig {
            decimate: 2.0,
            quad_sigma: 0.0,
            refine: CornerRefinement::GreatCircle,
            ..Default::default()
        })
        .unwrap();
        // The configured settings, and those for 54 px tags (decimate 4).
        assert_eq!(search.reach_px(None), 16.0);
        assert_eq!(search.reach_px(Some(54.0)), 36.0);
    }

    /// The ladder of window settings: the coarsest rung coarser than the
    /// configured decimation with 10 px of tag side per unit of it (above
    /// 2, only for refined corners); the pre-blur at least 0.8 px from
    /// decimate 2 up, the configured one if more; the configured settings
    /// when no rung is coarser.
    #[test]
    fn window_settings_climb_with_the_tags_side() {
        let search_refining = |decimate: f32, quad_sigma: f32, refine: CornerRefinement| {
            ApriltagSearch::new(&ApriltagConfig {
                decimate,
                quad_sigma,
                refine,
                ..Default::default()
            })
            .unwrap()
        };
        let search = |d, s| search_refining(d, s, CornerRefinement::GreatCircle);
        let fine = search(1.0, 0.0);
        for (side, expected) in [
            (0.0, (1.0, 0.0)),
            (14.99, (1.0, 0.0)),
            (15.0, (1.5, 0.0)),
            (19.99, (1.5, 0.0)),
            (20.0, (2.0, 0.8)),
            (29.99, (2.0, 0.8)),
            (30.0, (3.0, 0.8)),
            (39.99, (3.0, 0.8)),
            (40.0, (4.0, 0.8)),
            (1e6, (4.0, 0.8)),
            (f64::INFINITY, (4.0, 0.8)),
            (f64::NAN, (1.0, 0.0)),
        ] {
            assert_eq!(fine.settings_for(side), expected, "side {side}");
        }
        // Configured at decimate 2 with more blur: only 3 and 4 are
        // coarser, and the blur is kept.
        let coarse = search(2.0, 1.2);
        assert_eq!(coarse.settings_for(29.0), (2.0, 1.2));
        assert_eq!(coarse.settings_for(30.0), (3.0, 1.2));
        assert_eq!(coarse.settings_for(45.0), (4.0, 1.2));
        assert!(!coarse.adapts_to(29.0) && coarse.adapts_to(30.0));
        // Configured at 4: nothing coarser.
        assert!(!search(4.0, 0.0).adapts_to(f64::INFINITY));
        // AprilTag's own corners: decimate 2 at most.
        let raw = search_refining(1.0, 0.0, CornerRefinement::None);
        assert_eq!(raw.settings_for(19.0), (1.5, 0.0));
        assert_eq!(raw.settings_for(35.0), (2.0, 0.8));
        assert_eq!(raw.settings_for(f64::INFINITY), (2.0, 0.8));
        assert!(!search_refining(2.0, 0.0, CornerRefinement::None).adapts_to(f64::INFINITY));
    }

    /// Tracked windows of large tags at coarse settings, on σ = 2 noise:
    /// through the catadioptric camera (configured for 12 px tags:
    /// decimate 1, no pre-blur; its 21–23 px tags searched at decimate 2)
    /// and the perspective one (configured at decimate 2, as
    /// exp1-images-paper; 36 px tags at decimate 3, 54 px at 4). Every tag
    /// of every image found; each corner, refined on the sphere, within
    /// 0.05 px of the whole image's at the configured settings refined
    /// alike (AprilTag's own within 0.3 px at decimate 2, 1 px at 3 and 4);
    /// the first image searched whole at the
    /// settings for 20 px tags (the catadioptric camera's: the perspective
    /// search is configured there already) and the others in windows at
    /// the coarse settings.
    #[test]
    fn adapted_windows_find_the_configured_searchs_tags() {
        // Measured: refined within 0.029 px; AprilTag's own corners within
        // 0.13 px at decimate 2, 0.64 at 3 and 0.81 at 4.
        const REFINED_BOUND_PX: f64 = 0.05;
        for (xi, f, depth, decimate, quad_sigma, window_settings, raw_bound) in [
            (1.0, 303.0, 0.6, 1.0, 0.0, (2.0, 0.8), 0.3),
            (0.0, 900.0, 3.0, 2.0, 0.8, (3.0, 0.8), 1.0),
            (0.0, 900.0, 2.0, 2.0, 0.8, (4.0, 0.8), 1.0),
        ] {
            let context = format!("ξ = {xi}, depth {depth} m");
            let camera = crate::testing::camera(xi, f);
            let mut renderer = RaycastRenderer::new(
                camera.clone(),
                &crate::testing::paper_board(),
                RaycastConfig {
                    noise_sigma: 2.0,
                    seed: 4,
                    ..Default::default()
                },
            )
            .unwrap();
            let images: Vec<GrayImage> =
                drift(depth, 6).iter().map(|p| renderer.render(p)).collect();
            let configured = ApriltagConfig {
                decimate,
                quad_sigma,
                refine: CornerRefinement::GreatCircle,
                ..Default::default()
            };
            let settings = ApriltagSearch::new(&configured).unwrap();
            let mut adapted = ApriltagDetector::with_tracking(&configured, true).unwrap();
            let mut whole = ApriltagDetector::with_tracking(&configured, false).unwrap();
            for (i, image) in images.iter().enumerate() {
                let b = whole.detect(image);
                let side = smallest_tag_side(&b).unwrap();
                assert_eq!(
                    settings.settings_for(side),
                    window_settings,
                    "{context}, image {i}: {side} px tags"
                );
                let a = adapted.detect_board(image, &(0..9).collect::<Vec<_>>());
                assert_eq!(a.len(), 9, "{context}, image {i}");
                let refined = |t: &TagDetection| {
                    crate::detect::refine_tag(image, camera.as_ref(), t)
                        .map(|r| r.tag.corners)
                        .unwrap()
                };
                for x in &a {
                    let y = b.iter().find(|y| y.id == x.id).unwrap();
                    let (rx, ry) = (refined(x), refined(y));
                    for k in 0..4 {
                        let raw = (x.corners[k] - y.corners[k]).norm();
                        let d = (rx[k] - ry[k]).norm();
                        assert!(
                            raw < raw_bound && d < REFINED_BOUND_PX,
                            "{context}, image {i}, tag {}, corner {k}: {raw} px raw, {d} px refined",
                            x.id
                        );
                    }
                }
            }
            let c = adapted.counts();
            let coarse_first = if decimate < 2.0 { (1, 0) } else { (0, 0) };
            assert_eq!(
                (c.whole, c.coarse),
                (1 - coarse_first.0, coarse_first),
                "{context}: {c:?}"
            );
            assert_eq!(c.adapted, (5, 0), "{context}: {c:?}");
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
        assert_eq!(tracked.counts().whole, 4);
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
            None,
            1304,
            1022,
        )
        .unwrap();
        assert_eq!((w.x0, w.y0, w.x1, w.y1), (455, 355, 646, 486));
        let a = aligned(w);
        assert_eq!((a.x0, a.y0, a.x1, a.y1), (432, 336, 646, 486));
        assert_eq!((a.x0 % TRACK_ALIGN, a.y0 % TRACK_ALIGN), (0, 0));
        // A smaller `grow` is taken (10 px: [490, 610] × [390, 450]); a
        // larger or NaN one is not.
        let pair = [tag(500.0, 400.0, 40.0), tag(560.0, 400.0, 40.0)];
        let w = track_window(&pair, Some(10.0), 1304, 1022).unwrap();
        assert_eq!((w.x0, w.y0, w.x1, w.y1), (490, 390, 611, 451));
        let a = aligned(w);
        assert_eq!((a.x0, a.y0, a.x1, a.y1), (480, 384, 611, 451));
        for grow in [44.5, 100.0, f64::NAN] {
            let w = track_window(&pair, Some(grow), 1304, 1022).unwrap();
            assert_eq!((w.x0, w.y0, w.x1, w.y1), (455, 355, 646, 486), "{grow}");
        }
        // Clamped to the image.
        let w = track_window(&[tag(1250.0, 980.0, 40.0)], None, 1304, 1022).unwrap();
        assert_eq!((w.x1, w.y1), (1304, 1022));
        // Nothing to track, or a window as large as the image: none.
        assert_eq!(track_window(&[], None, 1304, 1022), None);
        assert_eq!(
            track_window(&[tag(100.0, 100.0, 800.0)], None, 1304, 1022),
            None
        );
    }
}
