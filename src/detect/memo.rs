//! Whole-image searches remembered between detectors.
//!
//! A search of a whole image is a function of the image's bytes, the
//! detector's configuration and what was asked (the tag size it may assume,
//! or the finer retry) alone. The runs of a sweep that share a start and a
//! base see the same first images (the desired view and the start view,
//! with the same seeded noise) whatever their law, so each of those
//! searches is made once and the other runs read it back
//! ([`SearchMemo`], [`Remembering`]). Window searches, which follow each
//! run's own path, are never remembered.

use super::track::WindowSearch;
use super::TagDetection;
use crate::camera::PixelWindow;
use crate::memo::Recent;
use crate::render::GrayImage;
use std::sync::Arc;

/// What a remembered search was asked, besides its image.
#[derive(Debug, Clone, PartialEq)]
enum Query {
    /// [`WindowSearch::search`] over the whole image, with this
    /// `smallest_side` (by its bits: ∞ asks for the coarse settings).
    Whole(Option<u64>),
    /// [`WindowSearch::search_finer`].
    Finer,
}

/// One remembered search.
struct Remembered {
    /// The configuration of the detector that made it.
    detector: Arc<str>,
    query: Query,
    width: u32,
    height: u32,
    /// A hash of a sample of the bytes, compared first.
    sample_hash: u64,
    image: Vec<u8>,
    found: Option<Vec<TagDetection>>,
}

/// The most recent whole-image searches of the detectors that share it
/// (cloning shares it), at most `capacity` of them, the oldest forgotten
/// first. Each holds a copy of its image, to be compared byte for byte.
#[derive(Debug, Clone)]
pub struct SearchMemo(Recent<Remembered>);

impl SearchMemo {
    /// A memo of the last `capacity` searches.
    pub fn new(capacity: usize) -> Self {
        Self(Recent::new(capacity))
    }

    /// How many searches it holds.
    #[cfg(test)]
    fn len(&self) -> usize {
        self.0.len()
    }

    fn recall(
        &self,
        detector: &str,
        query: &Query,
        image: &GrayImage,
        sample_hash: u64,
    ) -> Option<Option<Vec<TagDetection>>> {
        self.0.find_map(|e| {
            (e.sample_hash == sample_hash
                && e.query == *query
                && (e.width, e.height) == image.dimensions()
                && *e.detector == *detector
                && e.image == image.as_raw().as_slice())
            .then(|| e.found.clone())
        })
    }

    fn remember(&self, entry: Remembered) {
        self.0.push(entry);
    }
}

/// A hash of every 61st byte of `image` and of its size: cheap to
/// compute, and it sets apart nearly every two images that differ (a
/// match is confirmed byte for byte).
fn sample_hash(image: &GrayImage) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    image.dimensions().hash(&mut hasher);
    for &byte in image.as_raw().iter().step_by(61) {
        hasher.write_u8(byte);
    }
    hasher.finish()
}

/// A [`WindowSearch`] whose whole-image searches go through a
/// [`SearchMemo`]: one asked before, of the same bytes, by a detector of
/// the same configuration, is read back instead of made again.
pub struct Remembering<S> {
    search: S,
    /// The detector's configuration, written out: the identity of its
    /// searches.
    detector: Arc<str>,
    memo: SearchMemo,
}

impl<S: WindowSearch> Remembering<S> {
    /// `search`, made from the configuration `detector` (its `Debug`
    /// text, which must hold every setting that changes what it finds),
    /// remembering in `memo`.
    pub fn new(search: S, detector: String, memo: SearchMemo) -> Self {
        Self {
            search,
            detector: detector.into(),
            memo,
        }
    }

    fn through_memo(
        &mut self,
        image: &GrayImage,
        query: Query,
        make: impl FnOnce(&mut S) -> Option<Vec<TagDetection>>,
    ) -> Option<Vec<TagDetection>> {
        let hash = sample_hash(image);
        if let Some(found) = self.memo.recall(&self.detector, &query, image, hash) {
            return found;
        }
        let found = make(&mut self.search);
        self.memo.remember(Remembered {
            detector: Arc::clone(&self.detector),
            query,
            width: image.width(),
            height: image.height(),
            sample_hash: hash,
            image: image.as_raw().clone(),
            found: found.clone(),
        });
        found
    }
}

impl<S: WindowSearch> WindowSearch for Remembering<S> {
    fn search(
        &mut self,
        image: &GrayImage,
        window: PixelWindow,
        smallest_side: Option<f64>,
    ) -> Vec<TagDetection> {
        let whole = PixelWindow::whole(image.width() as usize, image.height() as usize);
        if window != whole {
            return self.search.search(image, window, smallest_side);
        }
        let query = Query::Whole(smallest_side.map(f64::to_bits));
        self.through_memo(image, query, |s| {
            Some(s.search(image, window, smallest_side))
        })
        .unwrap_or_default()
    }

    fn adapts_to(&self, smallest_side: f64) -> bool {
        self.search.adapts_to(smallest_side)
    }

    fn reach_px(&self, smallest_side: Option<f64>) -> f64 {
        self.search.reach_px(smallest_side)
    }

    fn search_finer(&mut self, image: &GrayImage) -> Option<Vec<TagDetection>> {
        self.through_memo(image, Query::Finer, |s| s.search_finer(image))
    }

    fn describe(&self) -> String {
        self.search.describe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Pixel;

    /// A search that counts its calls and finds one tag whose id is the
    /// image's first byte (and, finer, one more).
    struct Counting {
        calls: usize,
    }

    impl WindowSearch for Counting {
        fn search(
            &mut self,
            image: &GrayImage,
            window: PixelWindow,
            smallest_side: Option<f64>,
        ) -> Vec<TagDetection> {
            self.calls += 1;
            let side = smallest_side.unwrap_or(0.0);
            let tag = TagDetection {
                id: u32::from(image.as_raw()[0]),
                corners: [Pixel::new(window.x0 as f64, side); 4],
                centre: Pixel::new(0.0, 0.0),
                decision_margin: 50.0,
                hamming: 0,
            };
            vec![tag]
        }

        fn adapts_to(&self, _smallest_side: f64) -> bool {
            true
        }

        fn reach_px(&self, _smallest_side: Option<f64>) -> f64 {
            0.0
        }

        fn search_finer(&mut self, image: &GrayImage) -> Option<Vec<TagDetection>> {
            let mut found = self.search(image, PixelWindow::whole(1, 1), None);
            found.push(found[0]);
            Some(found)
        }

        fn describe(&self) -> String {
            "counting".into()
        }
    }

    fn image(first: u8, last: u8) -> GrayImage {
        let mut image = GrayImage::from_pixel(64, 48, image::Luma([7]));
        image.as_mut()[0] = first;
        // A byte the sample hash skips: only the full comparison sees it.
        let n = image.as_raw().len();
        image.as_mut()[n - 2] = last;
        image
    }

    #[test]
    fn a_whole_image_search_is_made_once_and_read_back_the_same() {
        let memo = SearchMemo::new(8);
        let mut a = Remembering::new(Counting { calls: 0 }, "A".into(), memo.clone());
        let mut b = Remembering::new(Counting { calls: 0 }, "A".into(), memo.clone());
        let whole = PixelWindow::whole(64, 48);
        let first = a.search(&image(3, 0), whole, None);
        // The same bytes and query from another detector of the same
        // configuration: read back.
        assert_eq!(b.search(&image(3, 0), whole, None), first);
        assert_eq!((a.search.calls, b.search.calls), (1, 0));
        // Another query, other bytes (one the sample hash does not read),
        // another size: each made.
        let coarse = b.search(&image(3, 0), whole, Some(f64::INFINITY));
        assert_eq!(coarse[0].corners[0].y, f64::INFINITY);
        b.search(&image(3, 1), whole, None);
        b.search(
            &GrayImage::from_pixel(64, 47, image::Luma([3])),
            PixelWindow::whole(64, 47),
            None,
        );
        assert_eq!(b.search.calls, 3);
        // The finer search is remembered apart from the plain one.
        assert_eq!(a.search_finer(&image(3, 0)).map(|f| f.len()), Some(2));
        assert_eq!(b.search_finer(&image(3, 0)).map(|f| f.len()), Some(2));
        assert_eq!((a.search.calls, b.search.calls), (2, 3));
        assert_eq!(memo.len(), 5);
    }

    #[test]
    fn windows_and_other_configurations_are_searched_every_time() {
        let memo = SearchMemo::new(8);
        let mut a = Remembering::new(Counting { calls: 0 }, "A".into(), memo.clone());
        let mut other = Remembering::new(Counting { calls: 0 }, "B".into(), memo.clone());
        let window = PixelWindow {
            x0: 0,
            y0: 0,
            x1: 32,
            y1: 48,
        };
        a.search(&image(3, 0), window, None);
        a.search(&image(3, 0), window, None);
        assert_eq!(a.search.calls, 2);
        assert_eq!(memo.len(), 0);
        let whole = PixelWindow::whole(64, 48);
        a.search(&image(3, 0), whole, None);
        other.search(&image(3, 0), whole, None);
        assert_eq!((a.search.calls, other.search.calls), (3, 1));
    }

    #[test]
    fn the_oldest_search_is_forgotten_first() {
        let memo = SearchMemo::new(2);
        let mut a = Remembering::new(Counting { calls: 0 }, "A".into(), memo.clone());
        let whole = PixelWindow::whole(64, 48);
        for first in [1, 2, 3] {
            a.search(&image(first, 0), whole, None);
        }
        assert_eq!(memo.len(), 2);
        a.search(&image(3, 0), whole, None);
        a.search(&image(2, 0), whole, None);
        assert_eq!(a.search.calls, 3);
        a.search(&image(1, 0), whole, None);
        assert_eq!(a.search.calls, 4);
        let none = SearchMemo::new(0);
        let mut b = Remembering::new(Counting { calls: 0 }, "A".into(), none.clone());
        b.search(&image(1, 0), whole, None);
        b.search(&image(1, 0), whole, None);
        assert_eq!((b.search.calls, none.len()), (2, 0));
    }
}
