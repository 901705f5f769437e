//! Tracking: search each image first around the last image's tags, with
//! settings chosen from their size, for any detector that can search a
//! window of an image ([`WindowSearch`]).

use super::{TagDetection, TagDetector};
use crate::camera::PixelWindow;
use crate::render::GrayImage;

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
/// The shortest tag side (px) a board's whole-image search assumes first,
/// with nothing tracked to say how large its tags are
/// (`Tracking::search_whole_coarse`): 20 px, decimate 2 for AprilTag
/// ([`super::SIDE_PX_PER_DECIMATION`]). Tags too small for it are found by
/// the configured search that follows; larger windows, once tracked, are
/// searched coarser still.
pub const WHOLE_IMAGE_TAG_SIDE_PX: f64 = 20.0;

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

/// The shortest side (px) of any of `detections`' quads; None without any.
pub fn smallest_tag_side(detections: &[TagDetection]) -> Option<f64> {
    detections
        .iter()
        .flat_map(|d| (0..4).map(move |k| (d.corners[k] - d.corners[(k + 1) % 4]).norm()))
        .reduce(f64::min)
}

/// A detector that can search part of an image.
pub trait WindowSearch: Send {
    /// The tags in `window` of `image`, in whole-image coordinates. With
    /// `smallest_side` (the shortest side, px, of the tags expected there)
    /// the search may use settings cheaper than the configured ones that
    /// still find tags of that size; with None it uses the configured ones.
    fn search(
        &mut self,
        image: &GrayImage,
        window: PixelWindow,
        smallest_side: Option<f64>,
    ) -> Vec<TagDetection>;

    /// Whether tags whose shortest side is `smallest_side` px let
    /// [`WindowSearch::search`] use cheaper settings than the configured
    /// ones.
    fn adapts_to(&self, smallest_side: f64) -> bool;

    /// The whole of `image` searched again at settings that find smaller
    /// tags, for a board that showed fewer tags than it has; None when
    /// there are none finer than the configured ones.
    fn search_finer(&mut self, _image: &GrayImage) -> Option<Vec<TagDetection>> {
        None
    }

    /// The configured settings, for reports.
    fn describe(&self) -> String;
}

/// Counts of what a [`Tracking`] detector did, for reports and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TrackCounts {
    /// Images searched whole at the configured settings.
    pub whole: usize,
    /// Window searches at settings chosen from the tags' size, and how
    /// many of them missed a tracked tag.
    pub adapted: (usize, usize),
    /// Whole-image searches at coarse settings, and how many of them
    /// found fewer tags than the board has.
    pub coarse: (usize, usize),
    /// Images searched again at finer settings, and those where that
    /// found more tags.
    pub finer: (usize, usize),
}

/// A [`TagDetector`] from a [`WindowSearch`]: with tracking on, each
/// image is searched first in the [`track_window`] of the last image's
/// tags, at settings chosen from their size when
/// [`WindowSearch::adapts_to`] it (then again at the configured settings
/// when that misses a tag), and whole only when the window misses one of
/// the tracked tags. A tag that enters the image far from the tracked ones
/// is found at the next whole-image search. With tracking and adaptation
/// on, a whole-image search for a board ([`TagDetector::detect_board`]) is
/// made at coarse settings first and kept when it finds every tag of the
/// board. Searching for a board, it tracks the board's tags only: other
/// tags in view (a distractor) neither widen the window nor, when the
/// window loses them, force a whole-image search.
pub struct Tracking<S> {
    search: S,
    track: bool,
    adapt: bool,
    /// The last detections (with `track`), of the board's tags only once
    /// a board was searched for.
    last: Vec<TagDetection>,
    /// The ids of the board last searched for ([`TagDetector::detect_board`]);
    /// None after a plain [`TagDetector::detect`].
    board_ids: Option<Vec<u32>>,
    /// The window search of [`TagDetector::detect_tracked`] missed: the
    /// next whole-image call does not search the window again.
    window_missed: bool,
    counts: TrackCounts,
}

impl<S: WindowSearch> Tracking<S> {
    /// `search`, tracking when `track`, with settings from the tags' size
    /// in the window when `adapt`.
    pub fn with(search: S, track: bool, adapt: bool) -> Self {
        Self {
            search,
            track,
            adapt,
            last: Vec::new(),
            board_ids: None,
            window_missed: false,
            counts: TrackCounts::default(),
        }
    }

    /// What it did so far.
    pub fn counts(&self) -> TrackCounts {
        self.counts
    }

    fn covers_last(&self, found: &[TagDetection]) -> bool {
        self.last
            .iter()
            .all(|old| found.iter().any(|new| new.id == old.id))
    }

    /// The tracked window search: Some when it found every tracked tag.
    fn search_tracked(&mut self, image: &GrayImage) -> Option<Vec<TagDetection>> {
        let window = track_window(&self.last, image.width() as usize, image.height() as usize)?;
        let side =
            smallest_tag_side(&self.last).filter(|&side| self.adapt && self.search.adapts_to(side));
        if side.is_some() {
            self.counts.adapted.0 += 1;
            let found = self.search.search(image, window, side);
            if self.covers_last(&found) {
                return Some(found);
            }
            self.counts.adapted.1 += 1;
        }
        let found = self.search.search(image, window, None);
        self.covers_last(&found).then_some(found)
    }

    fn search_whole(&mut self, image: &GrayImage) -> Vec<TagDetection> {
        self.counts.whole += 1;
        let whole = PixelWindow::whole(image.width() as usize, image.height() as usize);
        self.search.search(image, whole, None)
    }

    /// With tracking and `adapt`, when a board is searched for, the whole
    /// image at the settings for [`WHOLE_IMAGE_TAG_SIDE_PX`] tags, kept
    /// when it finds every one of the board's ids: the first image of a
    /// loop, or one after the tags were lost, where no tracked size says
    /// which settings suffice.
    fn search_whole_coarse(&mut self, image: &GrayImage) -> Option<Vec<TagDetection>> {
        let board_ids = self.board_ids.as_deref()?;
        if !(self.track && self.adapt && self.search.adapts_to(WHOLE_IMAGE_TAG_SIDE_PX)) {
            return None;
        }
        self.counts.coarse.0 += 1;
        let whole = PixelWindow::whole(image.width() as usize, image.height() as usize);
        let found = self
            .search
            .search(image, whole, Some(WHOLE_IMAGE_TAG_SIDE_PX));
        if board_tags_found(&found, board_ids) >= board_ids.len() {
            Some(found)
        } else {
            self.counts.coarse.1 += 1;
            None
        }
    }

    /// [`TagDetector::detect`], with a coarse whole-image search first
    /// when there is nothing to track and the board's ids are known
    /// (`board_ids`, set by [`TagDetector::detect_board`]); only the
    /// board's tags are tracked then.
    fn detect_searching(&mut self, image: &GrayImage) -> Vec<TagDetection> {
        let window_missed = std::mem::take(&mut self.window_missed);
        let tracked = if !self.track || window_missed {
            None
        } else {
            self.search_tracked(image)
        };
        let detections = match tracked {
            Some(found) => found,
            None => match self.search_whole_coarse(image) {
                Some(found) => found,
                None => self.search_whole(image),
            },
        };
        if self.track {
            self.track_from(&detections);
        }
        detections
    }

    /// Track `detections`: only the board's tags when a board is searched
    /// for.
    fn track_from(&mut self, detections: &[TagDetection]) {
        self.last = match &self.board_ids {
            Some(ids) => detections
                .iter()
                .filter(|d| ids.contains(&d.id))
                .cloned()
                .collect(),
            None => detections.to_vec(),
        };
    }
}

/// How many of `detections` are tags of `board_ids` (each id once).
pub fn board_tags_found(detections: &[TagDetection], board_ids: &[u32]) -> usize {
    board_ids
        .iter()
        .filter(|id| detections.iter().any(|d| d.id == **id))
        .count()
}

impl<S: WindowSearch> TagDetector for Tracking<S> {
    fn detect(&mut self, image: &GrayImage) -> Vec<TagDetection> {
        self.board_ids = None;
        self.detect_searching(image)
    }

    /// [`TagDetector::detect`] (where a whole-image search is due, with
    /// `adapt` first at coarse settings, kept when it finds every tag of
    /// the board), then, with some of the board's tags missing, the whole
    /// image again at finer settings ([`WindowSearch::search_finer`]), kept
    /// when it finds more of them.
    fn detect_board(&mut self, image: &GrayImage, board_ids: &[u32]) -> Vec<TagDetection> {
        if self.board_ids.as_deref() != Some(board_ids) {
            self.board_ids = Some(board_ids.to_vec());
        }
        let found = self.detect_searching(image);
        let on_board = board_tags_found(&found, board_ids);
        if on_board >= board_ids.len() {
            return found;
        }
        let Some(more) = self.search.search_finer(image) else {
            return found;
        };
        self.counts.finer.0 += 1;
        if board_tags_found(&more, board_ids) > on_board {
            self.counts.finer.1 += 1;
            if self.track {
                self.track_from(&more);
            }
            more
        } else {
            found
        }
    }

    fn tracking_window(&self, width: usize, height: usize) -> Option<PixelWindow> {
        if self.track && !self.window_missed {
            track_window(&self.last, width, height)
        } else {
            None
        }
    }

    fn detect_tracked(&mut self, image: &GrayImage) -> Option<Vec<TagDetection>> {
        if !self.track {
            return None;
        }
        match self.search_tracked(image) {
            Some(found) => {
                self.track_from(&found);
                Some(found)
            }
            None => {
                self.window_missed = true;
                None
            }
        }
    }

    fn settings(&self) -> String {
        let c = &self.counts;
        let mut s = self.search.describe();
        if self.track {
            s += &format!("; tracked, {} whole-image search(es)", c.whole);
            if self.adapt {
                s += &format!(
                    ", {} window search(es) at settings from the tags' size ({} missed a tag), {} whole-image search(es) at coarse settings first ({} found too few tags)",
                    c.adapted.0, c.adapted.1, c.coarse.0, c.coarse.1
                );
            }
        }
        if c.finer.0 > 0 {
            s += &format!(
                "; searched again at finer settings on {} image(s) with missing tags, {} of them found more",
                c.finer.0, c.finer.1
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Pixel;

    /// A search over a fixed set of tags: it finds those whose four
    /// corners lie in the window, and counts the pixels it was asked to
    /// search.
    struct FixedTags {
        tags: Vec<TagDetection>,
        searched_px: usize,
    }

    fn tag(id: u32, x: f64, y: f64, side: f64) -> TagDetection {
        let corners = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)]
            .map(|(dx, dy)| Pixel::new(x + dx, y + dy));
        TagDetection {
            id,
            corners,
            centre: Pixel::new(x + 0.5 * side, y + 0.5 * side),
            decision_margin: 50.0,
            hamming: 0,
        }
    }

    impl WindowSearch for FixedTags {
        fn search(
            &mut self,
            _image: &GrayImage,
            window: PixelWindow,
            _smallest_side: Option<f64>,
        ) -> Vec<TagDetection> {
            self.searched_px += window.area();
            let inside = |p: &Pixel| {
                p.x >= window.x0 as f64
                    && p.x < window.x1 as f64
                    && p.y >= window.y0 as f64
                    && p.y < window.y1 as f64
            };
            self.tags
                .iter()
                .filter(|t| t.corners.iter().all(inside))
                .cloned()
                .collect()
        }

        fn adapts_to(&self, _smallest_side: f64) -> bool {
            false
        }

        fn describe(&self) -> String {
            "fixed".into()
        }
    }

    /// A 3 × 3 board of 40 px tags in the middle of a 1000 × 800 image and
    /// two other tags (ids 100, 101) in its opposite corners.
    fn scene() -> Tracking<FixedTags> {
        let mut tags: Vec<TagDetection> = (0..9)
            .map(|i| {
                tag(
                    i,
                    400.0 + 60.0 * f64::from(i % 3),
                    300.0 + 60.0 * f64::from(i / 3),
                    40.0,
                )
            })
            .collect();
        tags.push(tag(100, 10.0, 10.0, 40.0));
        tags.push(tag(101, 940.0, 740.0, 40.0));
        Tracking::with(
            FixedTags {
                tags,
                searched_px: 0,
            },
            true,
            false,
        )
    }

    /// Searching for the board tracks its tags only: the window holds the
    /// board and not the other tags in the image's corners, and every
    /// image after the first is searched in it, not whole.
    #[test]
    fn a_board_search_tracks_the_boards_tags_only() {
        let image = GrayImage::new(1000, 800);
        let board: Vec<u32> = (0..9).collect();
        let mut tracking = scene();
        let first = tracking.detect_board(&image, &board);
        assert_eq!(first.len(), 11, "the whole image shows every tag");
        let window = tracking.tracking_window(1000, 800).expect("a window");
        assert!(
            window.x0 >= 300 && window.x1 <= 620 && window.y0 >= 200 && window.y1 <= 520,
            "{window:?}"
        );
        for frame in 0..5 {
            let found = tracking
                .detect_tracked(&image)
                .expect("the window finds the board");
            assert_eq!(board_tags_found(&found, &board), 9, "frame {frame}");
        }
        assert_eq!(tracking.counts().whole, 1);
        assert_eq!(tracking.search.searched_px, 1000 * 800 + 5 * window.area());
    }

    /// A plain detection tracks every tag it found: the window then spans
    /// the other tags too, too much of the image to be worth a window.
    #[test]
    fn a_plain_detection_tracks_every_tag() {
        let image = GrayImage::new(1000, 800);
        let mut tracking = scene();
        assert_eq!(tracking.detect(&image).len(), 11);
        assert_eq!(tracking.tracking_window(1000, 800), None);
    }

    /// Counting a board's tags ignores other ids and repeated ones.
    #[test]
    fn board_tags_are_counted_by_id() {
        let found = vec![
            tag(1, 0.0, 0.0, 10.0),
            tag(1, 50.0, 0.0, 10.0),
            tag(7, 0.0, 0.0, 10.0),
        ];
        assert_eq!(board_tags_found(&found, &[0, 1, 2]), 1);
        assert_eq!(board_tags_found(&found, &[1, 7]), 2);
        assert_eq!(board_tags_found(&[], &[1]), 0);
    }
}
