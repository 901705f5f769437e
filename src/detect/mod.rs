//! Stage `detect`: tag corners in an image, mapped to named board points.
//!
//! Corners come in [`crate::conventions::tag_corner_order`] and in the
//! pixel convention of [`crate::conventions::pixel_centre`]; the AprilTag
//! library's own convention is converted in exactly one place,
//! [`pixel_from_apriltag`].

mod apriltag;
mod great_circle;
mod kornia;
mod memo;
pub mod report;
pub mod track;

pub use self::apriltag::{
    pixel_from_apriltag, ApriltagDetector, ApriltagSearch, LARGE_TAG_QUAD_SIGMA,
    SIDE_PX_PER_DECIMATION,
};
pub use great_circle::{refine_tag, KeptRaw, Refined, MAX_EDGE_FIT_RMS};
pub use kornia::{pixel_from_kornia, KorniaConfig, KorniaDetector, KorniaSearch, TAG_FRAME_CORNER};
pub use memo::{Remembering, SearchMemo};
pub use track::{
    board_tags_found, smallest_tag_side, track_window, TrackCounts, Tracking, WindowSearch,
};

use crate::board::{Board, PointName};
use crate::camera::{CentralCamera, Pixel, PixelWindow};
use crate::observe::{ImagePoint, Observation};
use crate::render::GrayImage;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One detected tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagDetection {
    /// The tag id.
    pub id: u32,
    /// Corners k = 0..3 ([`crate::conventions::tag_corner_order`]).
    pub corners: [Pixel; 4],
    /// The tag centre.
    pub centre: Pixel,
    /// AprilTag's decision margin.
    pub decision_margin: f32,
    /// Bits corrected.
    pub hamming: u32,
}

/// Detects tags.
///
/// `Send`, so that a detector can move to the thread that runs it (a
/// worker, or a caller that released Python's GIL).
pub trait TagDetector: Send {
    /// Every tag found in `image`, unfiltered.
    fn detect(&mut self, image: &GrayImage) -> Vec<TagDetection>;

    /// Every tag found in `image` of a board whose tags have the ids
    /// `board_ids`: a detector may search harder when it finds fewer of
    /// them (by default it does not), and a tracking one tracks only them,
    /// not the other tags in view.
    fn detect_board(&mut self, image: &GrayImage, _board_ids: &[u32]) -> Vec<TagDetection> {
        self.detect(image)
    }

    /// With tracking ([`Tracking`]): the part of the next image that
    /// [`TagDetector::detect_tracked`]'s detections depend on. It searches
    /// this window [`track::aligned`], whose added rows and columns are
    /// beyond the search's reach of the tracked tags
    /// ([`WindowSearch::reach_px`]). None without tracking or before there
    /// is anything to track.
    fn tracking_window(&self, _width: usize, _height: usize) -> Option<PixelWindow> {
        None
    }

    /// With tracking: `image` searched only in its
    /// [`TagDetector::tracking_window`], Some (this image's detections)
    /// when that found every tracked tag. None otherwise; then the next
    /// [`TagDetector::detect_board`] or [`TagDetector::detect`] searches
    /// the whole image at once, without the window again.
    fn detect_tracked(&mut self, _image: &GrayImage) -> Option<Vec<TagDetection>> {
        None
    }

    /// The settings the detections used, for reports: the configured ones,
    /// and how often a harder search was made and helped.
    fn settings(&self) -> String;
}

/// How detected corners are refined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CornerRefinement {
    /// AprilTag's corners as they are.
    #[default]
    None,
    /// Sub-pixel edge points lifted to the sphere, one great circle fitted
    /// per side, corners at the circles' intersections ([`refine_tag`]).
    GreatCircle,
}

/// Options of the AprilTag detector (AprilTag 3, family tag36h11).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApriltagConfig {
    /// `quad_decimate`: detect quads on an image decimated by this factor.
    #[serde(default = "default_decimate")]
    pub decimate: f32,
    /// `quad_sigma`: Gaussian blur (px) before quad detection; 0 for none.
    /// The default, 0.8, was measured with `vsphere corners` (exp1, 20 poses):
    /// on σ = 2 noise it brings detection from 64.9 ms to 12.9 ms, on clean
    /// images it costs 5.3 → 8.8 ms, and corner RMS is unchanged to 1e-3 px.
    #[serde(default = "default_quad_sigma")]
    pub quad_sigma: f32,
    /// Worker threads of the detector.
    #[serde(default = "default_threads")]
    pub threads: u8,
    /// `refine_edges`: AprilTag's own edge refinement.
    #[serde(default = "default_true")]
    pub refine_edges: bool,
    /// vsphere's corner refinement on the sphere.
    #[serde(default)]
    pub refine: CornerRefinement,
    /// Search first around the tags of the previous image (a window made
    /// by [`track_window`]), and the whole image only when that misses one
    /// of them ([`Tracking`]). Unset: on in a simulated closed loop, where
    /// it finds what the whole image gives
    /// (`tracking_finds_what_the_whole_image_finds`), off for image
    /// sequences and stills, whose images may show tags far from the last
    /// ones.
    #[serde(default)]
    pub track: Option<bool>,
    /// With tracking, search the window at settings chosen from the
    /// tracked tags' size when they are coarser than the configured ones
    /// ([`ApriltagSearch::settings_for`]: decimate 4, 3 or 2 with at least
    /// a 0.8 px pre-blur for tags of 40, 30 or 20 px and more, decimate 1.5
    /// from 15 px), then at the configured ones when that misses a tag; and
    /// search a board's first image (or one after the tags were lost) whole
    /// at the settings for 20 px tags first ([`track::WHOLE_IMAGE_TAG_SIDE_PX`]),
    /// kept when it shows every tag. On by default.
    #[serde(default = "default_true")]
    pub adapt_window: bool,
    /// When an image shows fewer of the board's tags than it has, search it
    /// again at full resolution (decimate 1, no pre-blur) and keep that
    /// result when it finds more: small tags need it (a 12 px tag is lost at
    /// decimate 2). On by default; off only where a fixed cost per image
    /// matters more than the tags.
    #[serde(default = "default_true")]
    pub retry_full_resolution: bool,
    /// The most bits a code may differ from a tag36h11 code and still be
    /// decoded as that tag (AprilTag's `bits_corrected`), 0 to 2. vsphere's
    /// default is 1: a board's tags are large and clean, and each bit more
    /// lets more texture decode as a tag. AprilTag's own default, and its
    /// test options, use 2 (one of the 25 tags of its test photo
    /// 34085369442 decodes only with 2).
    #[serde(default = "default_max_hamming")]
    pub max_hamming: u8,
}

impl ApriltagConfig {
    /// Whether [`ApriltagConfig::retry_full_resolution`] can search harder:
    /// it is on and the settings decimate or blur.
    pub fn retries_at_full_resolution(&self) -> bool {
        self.retry_full_resolution && (self.decimate > 1.0 || self.quad_sigma > 0.0)
    }
}

pub(super) fn default_decimate() -> f32 {
    2.0
}
fn default_quad_sigma() -> f32 {
    0.8
}
fn default_threads() -> u8 {
    1
}
pub(super) fn default_true() -> bool {
    true
}
pub(super) fn default_max_hamming() -> u8 {
    1
}

impl Default for ApriltagConfig {
    fn default() -> Self {
        Self {
            decimate: default_decimate(),
            quad_sigma: default_quad_sigma(),
            threads: default_threads(),
            refine_edges: true,
            refine: CornerRefinement::None,
            track: None,
            adapt_window: true,
            retry_full_resolution: true,
            max_hamming: default_max_hamming(),
        }
    }
}

/// The detector of a scenario, by name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum DetectorConfig {
    /// AprilTag 3 through the `apriltag` crate ([`ApriltagDetector`]).
    Apriltag(ApriltagConfig),
    /// The pure-Rust AprilTag of kornia-rs ([`KorniaDetector`]).
    KorniaApriltag(KorniaConfig),
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig::Apriltag(ApriltagConfig::default())
    }
}

/// A detector option out of range, or a detector that could not be created.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectorError {
    /// An option is out of range.
    #[error("detector parameter `{field}` = {value} is invalid: expected {expected}")]
    Invalid {
        /// The option.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// The AprilTag library refused to create the detector.
    #[error("cannot create the AprilTag detector: {0}")]
    Create(String),
}

impl DetectorConfig {
    /// Check the options.
    pub fn validate(&self) -> Result<(), DetectorError> {
        let bad = |field, value, expected| {
            Err(DetectorError::Invalid {
                field,
                value,
                expected,
            })
        };
        let c = match self {
            DetectorConfig::Apriltag(c) => c,
            DetectorConfig::KorniaApriltag(k) => {
                if !(k.decimate.fract() == 0.0 && (1.0..=8.0).contains(&k.decimate)) {
                    return bad(
                        "decimate",
                        f64::from(k.decimate),
                        "a whole factor from 1 to 8 (kornia-apriltag has no fractional decimation)",
                    );
                }
                if k.quad_sigma != 0.0 {
                    return bad(
                        "quad_sigma",
                        f64::from(k.quad_sigma),
                        "0 (kornia-apriltag has no pre-blur)",
                    );
                }
                if k.max_hamming > 2 {
                    return bad("max_hamming", f64::from(k.max_hamming), "0, 1 or 2 bits");
                }
                return Ok(());
            }
        };
        if !(c.decimate.is_finite() && c.decimate >= 1.0) {
            return bad("decimate", c.decimate as f64, "a finite factor ≥ 1");
        }
        if !(c.quad_sigma.is_finite() && c.quad_sigma >= 0.0) {
            return bad("quad_sigma", c.quad_sigma as f64, "a finite σ ≥ 0 px");
        }
        if c.threads == 0 {
            return bad("threads", 0.0, "at least 1 thread");
        }
        if c.max_hamming > 2 {
            return bad("max_hamming", c.max_hamming as f64, "0, 1 or 2 bits");
        }
        Ok(())
    }

    /// The corner refinement chosen.
    pub fn refinement(&self) -> CornerRefinement {
        match self {
            DetectorConfig::Apriltag(c) => c.refine,
            DetectorConfig::KorniaApriltag(c) => c.refine,
        }
    }

    /// The same detector without tracking, searching each image whole at
    /// its configured settings and never again at finer ones: the bare
    /// pass that `vsphere bench-loop` compares the loop with.
    pub fn bare(&self) -> Self {
        match *self {
            DetectorConfig::Apriltag(c) => DetectorConfig::Apriltag(ApriltagConfig {
                track: Some(false),
                retry_full_resolution: false,
                ..c
            }),
            DetectorConfig::KorniaApriltag(c) => DetectorConfig::KorniaApriltag(KorniaConfig {
                track: Some(false),
                retry_full_resolution: false,
                ..c
            }),
        }
    }

    /// Build the raw detector for images that need not be alike (stills,
    /// sequences): tracking only when the configuration asks for it.
    pub fn build(&self) -> Result<Box<dyn TagDetector>, DetectorError> {
        self.build_tracking(false, None)
    }

    /// Build the raw detector for a simulated closed loop: tracking unless
    /// the configuration turns it off.
    pub fn build_for_loop(&self) -> Result<Box<dyn TagDetector>, DetectorError> {
        self.build_for_loop_remembering(None)
    }

    /// [`DetectorConfig::build_for_loop`], its whole-image searches
    /// remembered in `memo` when given ([`Remembering`]): what it finds is
    /// the same, and a search another detector of this configuration made
    /// of the same image is read back.
    pub fn build_for_loop_remembering(
        &self,
        memo: Option<&SearchMemo>,
    ) -> Result<Box<dyn TagDetector>, DetectorError> {
        self.build_tracking(true, memo)
    }

    fn build_tracking(
        &self,
        by_default: bool,
        memo: Option<&SearchMemo>,
    ) -> Result<Box<dyn TagDetector>, DetectorError> {
        self.validate()?;
        // The configuration written out names a remembered search's detector.
        let memo = memo.map(|m| (m, format!("{self:?}")));
        Ok(match self {
            DetectorConfig::Apriltag(c) => tracking(
                ApriltagSearch::new(c)?,
                c.track.unwrap_or(by_default),
                c.adapt_window,
                memo,
            ),
            DetectorConfig::KorniaApriltag(c) => tracking(
                KorniaSearch::new(c)?,
                c.track.unwrap_or(by_default),
                c.adapt_window,
                memo,
            ),
        })
    }
}

/// `search` behind [`Tracking`], through `memo` (with the detector's
/// identity) when given.
fn tracking<S: WindowSearch + 'static>(
    search: S,
    track: bool,
    adapt: bool,
    memo: Option<(&SearchMemo, String)>,
) -> Box<dyn TagDetector> {
    match memo {
        Some((memo, identity)) => Box::new(Tracking::with(
            Remembering::new(search, identity, memo.clone()),
            track,
            adapt,
        )),
        None => Box::new(Tracking::with(search, track, adapt)),
    }
}

/// What turning detections into an observation dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DropCounts {
    /// Detections whose id appeared more than once (all copies dropped).
    pub duplicates: usize,
    /// Detections whose id is not on the board.
    pub unknown: usize,
    /// Tags whose great-circle refinement failed (raw corners kept).
    pub unrefined: usize,
    /// Corners of refined tags kept as detected because a side's edge
    /// points strayed from their great circle ([`KeptRaw::PoorEdgeFit`]).
    pub raw_poor_fit: usize,
    /// Corners of refined tags kept as detected because their refinement
    /// moved them beyond its bound ([`KeptRaw::FarShift`]).
    pub raw_far_shift: usize,
}

impl std::ops::AddAssign for DropCounts {
    fn add_assign(&mut self, other: Self) {
        self.duplicates += other.duplicates;
        self.unknown += other.unknown;
        self.unrefined += other.unrefined;
        self.raw_poor_fit += other.raw_poor_fit;
        self.raw_far_shift += other.raw_far_shift;
    }
}

impl DropCounts {
    /// Corners kept as detected by the refinement: every corner of an
    /// unrefined tag, and each one refused by [`KeptRaw`].
    pub fn raw_corners(&self) -> usize {
        4 * self.unrefined + self.raw_poor_fit + self.raw_far_shift
    }

    /// "N corners kept as detected (…)", naming each reason that occurred;
    /// empty when none was.
    pub fn describe_raw_corners(&self) -> String {
        let mut reasons = Vec::new();
        if self.unrefined > 0 {
            reasons.push(format!(
                "{} tag(s) the refinement could not fit",
                self.unrefined
            ));
        }
        if self.raw_poor_fit > 0 {
            reasons.push(format!(
                "{} on a side whose edge strays from its great circle by more than {MAX_EDGE_FIT_RMS} px RMS",
                self.raw_poor_fit
            ));
        }
        if self.raw_far_shift > 0 {
            reasons.push(format!(
                "{} that moved beyond the shift bound",
                self.raw_far_shift
            ));
        }
        if reasons.is_empty() {
            return String::new();
        }
        format!(
            "{} corner(s) kept as detected ({})",
            self.raw_corners(),
            reasons.join("; ")
        )
    }
}

/// Map detections to named board points: each tag's centre `c{id}` and
/// corners `t{id}k{k}`. Ids seen more than once, and ids not on the board,
/// are dropped and counted in the observation's `dropped`. With [`CornerRefinement::GreatCircle`], corners
/// and centre are refined on the sphere through `camera` first.
pub fn observe_tags(
    board: &Board,
    detections: &[TagDetection],
    refinement: CornerRefinement,
    image: &GrayImage,
    camera: &dyn CentralCamera,
) -> Observation {
    let mut counts = DropCounts::default();
    let mut by_id: BTreeMap<u32, Vec<&TagDetection>> = BTreeMap::new();
    for d in detections {
        by_id.entry(d.id).or_default().push(d);
    }
    let known: Vec<u32> = board.tag_ids().collect();
    let mut observation = Observation::default();
    for (id, found) in by_id {
        if !known.contains(&id) {
            counts.unknown += found.len();
            continue;
        }
        if found.len() > 1 {
            counts.duplicates += found.len();
            continue;
        }
        let mut tag = *found[0];
        if refinement == CornerRefinement::GreatCircle {
            match refine_tag(image, camera, &tag) {
                Some(refined) => {
                    tag = refined.tag;
                    let mut kept = 0;
                    for (k, reason) in refined.kept_raw.iter().enumerate() {
                        match reason {
                            None => continue,
                            Some(KeptRaw::PoorEdgeFit { .. }) => counts.raw_poor_fit += 1,
                            Some(KeptRaw::FarShift { .. }) => counts.raw_far_shift += 1,
                        }
                        kept += 1;
                        observation.raw.push(PointName::Corner(id, k as u8));
                    }
                    if kept > 0 {
                        observation.raw.push(PointName::Centre(id));
                    }
                }
                None => {
                    counts.unrefined += 1;
                    observation.raw.push(PointName::Centre(id));
                    observation
                        .raw
                        .extend((0..4).map(|k| PointName::Corner(id, k as u8)));
                }
            }
        }
        observation.points.push(ImagePoint {
            name: PointName::Centre(id),
            pixel: tag.centre,
        });
        for (k, corner) in tag.corners.iter().enumerate() {
            observation.points.push(ImagePoint {
                name: PointName::Corner(id, k as u8),
                pixel: *corner,
            });
        }
    }
    observation.hidden = board.points().len() - observation.points.len();
    observation.dropped = counts;
    observation
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tag(id: u32, x: f64) -> TagDetection {
        let p = |dx: f64, dy: f64| Pixel::new(x + dx, 100.0 + dy);
        TagDetection {
            id,
            corners: [p(-5.0, 5.0), p(5.0, 5.0), p(5.0, -5.0), p(-5.0, -5.0)],
            centre: p(0.0, 0.0),
            decision_margin: 50.0,
            hamming: 0,
        }
    }

    #[test]
    fn duplicate_and_unknown_ids_are_dropped_and_counted() {
        let board = crate::testing::paper_board();
        let camera = crate::testing::camera(0.0, 900.0);
        let detections = [tag(4, 100.0), tag(3, 200.0), tag(3, 300.0), tag(100, 400.0)];
        let image = GrayImage::new(1304, 1022);
        let obs = observe_tags(
            &board,
            &detections,
            CornerRefinement::None,
            &image,
            camera.as_ref(),
        );
        assert_eq!(
            obs.dropped,
            DropCounts {
                duplicates: 2,
                unknown: 1,
                unrefined: 0,
                raw_poor_fit: 0,
                raw_far_shift: 0,
            }
        );
        let names: Vec<String> = obs.points.iter().map(|p| p.name.to_string()).collect();
        assert_eq!(names, ["c4", "t4k0", "t4k1", "t4k2", "t4k3"]);
        assert_eq!(obs.points[1].pixel, Pixel::new(95.0, 105.0));
        assert_eq!(obs.hidden, 40);
        // A blank image cannot be refined: the raw corners are kept, counted.
        let refined = observe_tags(
            &board,
            &detections,
            CornerRefinement::GreatCircle,
            &image,
            camera.as_ref(),
        );
        assert_eq!(refined.dropped.unrefined, 1);
    }
}
