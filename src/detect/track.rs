//! Tracking: search each image first around the last image's tags, with
//! settings chosen from their size, for any detector that can search a
//! window of an image ([`WindowSearch`]).

use super::{TagDetection, TagDetector};
use crate::camera::PixelWindow;
use crate::render::GrayImage;

/// Pixels added around the tracked tags' bounding box, beyond an eighth
/// of its larger side: room for the motion between two images while it is
/// unknown (a window from the tags' last motion replaces it when smaller,
/// [`MOTION_ALLOWANCE`]). In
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

/// How many times the tracked tags' last motion between two images a
/// window leaves room for ([`Tracking`]): at the paper's gain the loop's
/// motion shrinks by a tenth an iteration, so this holds a motion that
/// doubled from one image to the next.
pub const MOTION_ALLOWANCE: f64 = 2.0;

/// The window tracked after `detections` in a `width` × `height` image:
/// the bounding box of their corners grown by an eighth of its larger side
/// plus [`TRACK_MARGIN`], or by `grow` px when that is less, clamped to
/// the image. It is searched [`aligned`]. `None` without detections, when
/// none of the window is on the image, or when the aligned window would
/// cover most (¾) of the image anyway.
pub fn track_window(
    detections: &[TagDetection],
    grow: Option<f64>,
    width: usize,
    height: usize,
) -> Option<PixelWindow> {
    let (lo, hi) = corner_box(detections);
    if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
        return None;
    }
    let most = 0.125 * (hi[0] - lo[0]).max(hi[1] - lo[1]) + TRACK_MARGIN;
    // A NaN `grow` fails the comparison: the larger margin stays.
    let grow = grow.filter(|g| *g < most).unwrap_or(most);
    let window = PixelWindow::around(lo, hi, grow, width, height);
    if window.is_empty() {
        return None;
    }
    (aligned(window).area() * 4 < width * height * 3).then_some(window)
}

/// `window` with its origin moved down to multiples of [`TRACK_ALIGN`].
pub fn aligned(window: PixelWindow) -> PixelWindow {
    PixelWindow {
        x0: window.x0 - window.x0 % TRACK_ALIGN,
        y0: window.y0 - window.y0 % TRACK_ALIGN,
        ..window
    }
}

/// The largest distance (px) any corner of a tag in both `before` and
/// `after` (matched by id) moved between them; None when no tag is in
/// both, NaN when a corner is.
pub fn largest_motion(before: &[TagDetection], after: &[TagDetection]) -> Option<f64> {
    // `f64::max` would drop a NaN.
    let max = |m: f64, d: f64| {
        if m.is_nan() || d.is_nan() {
            f64::NAN
        } else {
            m.max(d)
        }
    };
    after
        .iter()
        .filter_map(|new| {
            let old = before.iter().find(|old| old.id == new.id)?;
            Some(
                (0..4)
                    .map(|k| (new.corners[k] - old.corners[k]).norm())
                    .fold(0.0, max),
            )
        })
        .reduce(max)
}

/// Whether `tag`, with its white border (an eighth of its largest side
/// beyond its corners' bounding box), lies inside `window` of a `width` ×
/// `height` image; sides of the window on the image's edges hold anything
/// (a tag can be found cut by the image's edge, never by a window's).
pub fn holds_tag(window: PixelWindow, tag: &TagDetection, width: usize, height: usize) -> bool {
    if !tag
        .corners
        .iter()
        .all(|p| p.x.is_finite() && p.y.is_finite())
    {
        return false;
    }
    let tag = std::slice::from_ref(tag);
    let border = largest_tag_side(tag).unwrap_or(0.0) / 8.0;
    let (lo, hi) = corner_box(tag);
    let (lo, hi) = (lo.map(|v| v - border), hi.map(|v| v + border));
    // Pixel centres at integers: the window holds [x0 − ½, x1 − ½).
    let within = |lo: f64, hi: f64, start: usize, end: usize, size: usize| {
        (start == 0 || lo >= start as f64 - 0.5) && (end == size || hi <= end as f64 - 0.5)
    };
    within(lo[0], hi[0], window.x0, window.x1, width)
        && within(lo[1], hi[1], window.y0, window.y1, height)
}

/// The bounding box (lowest and highest x and y) of `detections`'
/// corners; empty (lo > hi) without any.
fn corner_box(detections: &[TagDetection]) -> ([f64; 2], [f64; 2]) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in detections.iter().flat_map(|d| d.corners) {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    (lo, hi)
}

/// The sides (px) of `detections`' quads.
fn tag_sides(detections: &[TagDetection]) -> impl Iterator<Item = f64> + '_ {
    detections
        .iter()
        .flat_map(|d| (0..4).map(move |k| (d.corners[k] - d.corners[(k + 1) % 4]).norm()))
}

/// The largest side (px) of any of `detections`' quads; None without any.
fn largest_tag_side(detections: &[TagDetection]) -> Option<f64> {
    tag_sides(detections).reduce(f64::max)
}

/// The shortest side (px) of any of `detections`' quads; None without any.
pub fn smallest_tag_side(detections: &[TagDetection]) -> Option<f64> {
    tag_sides(detections).reduce(f64::min)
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

    /// How far (px) beyond a tag's outline the image decides what
    /// [`WindowSearch::search`] finds of it, at the settings it uses for
    /// `smallest_side` (as there): with nothing else in a window that
    /// reaches this far around each tag (and its white border), the
    /// search finds what it finds in the whole image.
    fn reach_px(&self, smallest_side: Option<f64>) -> f64;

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
/// tags (once their motion is known, only as large as twice it, their
/// border and the search's reach need), at settings chosen from their size when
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
    /// How far (px) the tracked tags moved into `last` from the image
    /// before ([`largest_motion`]); None unless `last` was found in the
    /// tracked window.
    motion: Option<f64>,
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
            motion: None,
            board_ids: None,
            window_missed: false,
            counts: TrackCounts::default(),
        }
    }

    /// What it did so far.
    pub fn counts(&self) -> TrackCounts {
        self.counts
    }

    /// Whether `found` in `window` (of a `width` × `height` image) has
    /// every tracked tag, each with its white border inside the window
    /// ([`holds_tag`]): one beyond it was made partly from pixels the
    /// window did not have.
    fn covers_last(
        &self,
        found: &[TagDetection],
        window: PixelWindow,
        width: usize,
        height: usize,
    ) -> bool {
        self.last.iter().all(|old| {
            found
                .iter()
                .any(|new| new.id == old.id && holds_tag(window, new, width, height))
        })
    }

    /// The settings' tag side for a window search around `last`
    /// ([`WindowSearch::search`]'s `smallest_side`).
    fn window_side(&self) -> Option<f64> {
        smallest_tag_side(&self.last).filter(|&side| self.adapt && self.search.adapts_to(side))
    }

    /// The window around the tracked tags ([`track_window`]), the part of
    /// the image its search needs: once their motion between two images
    /// is known, grown by [`MOTION_ALLOWANCE`] times it, their white
    /// border (an eighth of the largest side: tag36h11, the family
    /// searched for) and the search's reach ([`WindowSearch::reach_px`]),
    /// when that is less than the margin for an unknown motion; the rows
    /// and columns that [`aligned`] adds are then beyond that reach. While
    /// the motion is unknown, the aligned window itself.
    fn window(&self, width: usize, height: usize) -> Option<PixelWindow> {
        let Some(motion) = self.motion else {
            return track_window(&self.last, None, width, height).map(aligned);
        };
        let border = largest_tag_side(&self.last).unwrap_or(f64::NAN) / 8.0;
        let grow = MOTION_ALLOWANCE * motion + border + self.search.reach_px(self.window_side());
        track_window(&self.last, Some(grow), width, height)
    }

    /// The tracked window search, in the [`aligned`] window: Some when it
    /// found every tracked tag within the window ([`Tracking::window`]).
    fn search_tracked(&mut self, image: &GrayImage) -> Option<Vec<TagDetection>> {
        let (width, height) = (image.width() as usize, image.height() as usize);
        let needed = self.window(width, height)?;
        let window = aligned(needed);
        let side = self.window_side();
        if side.is_some() {
            self.counts.adapted.0 += 1;
            let found = self.search.search(image, window, side);
            if self.covers_last(&found, needed, width, height) {
                return Some(found);
            }
            self.counts.adapted.1 += 1;
        }
        let found = self.search.search(image, window, None);
        self.covers_last(&found, needed, width, height)
            .then_some(found)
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
        let in_window = tracked.is_some();
        let detections = match tracked {
            Some(found) => found,
            None => match self.search_whole_coarse(image) {
                Some(found) => found,
                None => self.search_whole(image),
            },
        };
        if self.track {
            self.track_from(&detections, in_window);
        }
        detections
    }

    /// Track `detections` (found in the tracked window when `in_window`):
    /// only the board's tags when a board is searched for. Their motion
    /// from the last ones is kept only when they were found in the window:
    /// a whole-image search follows a window that missed, or an image
    /// with nothing tracked, after which the motion is unknown.
    fn track_from(&mut self, detections: &[TagDetection], in_window: bool) {
        let last = match &self.board_ids {
            Some(ids) => detections
                .iter()
                .filter(|d| ids.contains(&d.id))
                .cloned()
                .collect(),
            None => detections.to_vec(),
        };
        self.motion = largest_motion(&self.last, &last).filter(|_| in_window);
        self.last = last;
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
                self.track_from(&more, false);
            }
            more
        } else {
            found
        }
    }

    fn tracking_window(&self, width: usize, height: usize) -> Option<PixelWindow> {
        if self.track && !self.window_missed {
            self.window(width, height)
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
                self.track_from(&found, true);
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
        reach: f64,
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

        fn reach_px(&self, _smallest_side: Option<f64>) -> f64 {
            self.reach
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
                reach: 0.0,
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
        let mut searched = 1000 * 800;
        for frame in 0..5 {
            searched += aligned(tracking.tracking_window(1000, 800).unwrap()).area();
            let found = tracking
                .detect_tracked(&image)
                .expect("the window finds the board");
            assert_eq!(board_tags_found(&found, &board), 9, "frame {frame}");
        }
        assert_eq!(tracking.counts().whole, 1);
        assert_eq!(tracking.search.searched_px, searched);
    }

    /// Once the tags' motion between two images is known, the window
    /// leaves room for twice it, their white border (5 px for 40 px tags)
    /// and the search's reach (3 px here); a motion beyond that loses them,
    /// the image is searched whole, and the next window is the one for an
    /// unknown motion again.
    #[test]
    fn the_window_leaves_room_for_twice_the_last_motion() {
        let image = GrayImage::new(1000, 800);
        let board: Vec<u32> = (0..9).collect();
        let mut tracking = scene();
        tracking.search.reach = 3.0;
        let shift = |tracking: &mut Tracking<FixedTags>, dx: f64| {
            for t in tracking.search.tags.iter_mut().filter(|t| t.id < 9) {
                t.corners.iter_mut().for_each(|c| c.x += dx);
            }
        };
        tracking.detect_board(&image, &board);
        let unknown = track_window(&tracking.last, None, 1000, 800).map(aligned);
        assert_eq!(tracking.tracking_window(1000, 800), unknown);
        for (dx, grow) in [(3.0, 2.0 * 3.0 + 5.0 + 3.0), (6.0, 2.0 * 6.0 + 5.0 + 3.0)] {
            shift(&mut tracking, dx);
            assert!(
                tracking.detect_tracked(&image).is_some(),
                "a shift of {dx} px"
            );
            assert_eq!(tracking.motion, Some(dx));
            let expected = track_window(&tracking.last, Some(grow), 1000, 800);
            assert_eq!(tracking.tracking_window(1000, 800), expected, "{dx}");
            assert!(expected.unwrap().area() < unknown.unwrap().area());
        }
        // 16 px to the left is within the searched window (its origin
        // aligned from 389 down to 384, the tags now from 393) but takes
        // their white border out of the window the search needs: a miss.
        let needed = tracking.tracking_window(1000, 800).unwrap();
        assert_eq!((needed.x0, aligned(needed).x0), (389, 384));
        shift(&mut tracking, -16.0);
        assert_eq!(tracking.detect_tracked(&image), None);
        assert_eq!(
            board_tags_found(&tracking.detect_board(&image, &board), &board),
            9
        );
        assert_eq!(tracking.counts().whole, 2);
        assert_eq!(tracking.motion, None);
        let unknown = track_window(&tracking.last, None, 1000, 800).map(aligned);
        assert_eq!(tracking.tracking_window(1000, 800), unknown);
    }

    /// A window holds a tag with its white border (an eighth of its side)
    /// inside; on the image's edges it holds what crosses them; NaN
    /// corners are never held.
    #[test]
    fn a_window_holds_a_tag_with_its_border() {
        let window = PixelWindow {
            x0: 100,
            y0: 100,
            x1: 300,
            y1: 300,
        };
        // A 40 px tag: 5 px of border; the window spans [99.5, 299.5).
        assert!(holds_tag(window, &tag(1, 104.5, 104.5, 40.0), 1000, 800));
        assert!(!holds_tag(window, &tag(1, 104.4, 150.0, 40.0), 1000, 800));
        assert!(holds_tag(window, &tag(1, 254.5, 254.5, 40.0), 1000, 800));
        assert!(!holds_tag(window, &tag(1, 150.0, 254.6, 40.0), 1000, 800));
        // The same window at the image's top-left and bottom-right edges.
        let corner = PixelWindow {
            x0: 0,
            y0: 0,
            ..window
        };
        assert!(holds_tag(corner, &tag(1, -10.0, -10.0, 40.0), 1000, 800));
        assert!(holds_tag(window, &tag(1, 280.0, 280.0, 40.0), 300, 300));
        let mut broken = tag(1, 150.0, 150.0, 40.0);
        broken.corners[1].y = f64::NAN;
        assert!(!holds_tag(window, &broken, 1000, 800));
    }

    /// The largest motion is over the tags in both sets, matched by id;
    /// none without a common tag; NaN when a corner is.
    #[test]
    fn the_largest_motion_is_over_common_tags() {
        let before = [tag(1, 0.0, 0.0, 10.0), tag(2, 100.0, 0.0, 10.0)];
        let after = [tag(2, 104.0, 3.0, 10.0), tag(3, 0.0, 0.0, 10.0)];
        assert_eq!(largest_motion(&before, &after), Some(5.0));
        assert_eq!(largest_motion(&before, &[tag(3, 0.0, 0.0, 10.0)]), None);
        let mut broken = tag(1, 0.0, 0.0, 10.0);
        broken.corners[2].x = f64::NAN;
        let moved = largest_motion(&before, &[broken, tag(2, 130.0, 0.0, 10.0)]);
        assert!(moved.is_some_and(f64::is_nan), "{moved:?}");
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
