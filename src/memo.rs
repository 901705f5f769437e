//! What the runs of a sweep that share a start remember for each other.
//!
//! The runs of one start and base differ only in their law, so their first
//! frames (the desired view and the start view, whose noise is seeded per
//! start and base) are the same images, and so are the whole-image
//! searches of those images. [`StartMemo`] holds the most recent of both:
//! frames ([`crate::render::FrameMemo`]) and searches
//! ([`crate::detect::SearchMemo`]), each compared in full before it is
//! read back, so a run reads exactly what it would have made.

use crate::detect::SearchMemo;
use crate::render::FrameMemo;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

/// The frames and whole-image searches a sweep's runs share (cloning
/// shares them).
#[derive(Debug, Clone)]
pub struct StartMemo {
    /// Whole frames, by renderer, pose, velocity and frame number.
    pub frames: FrameMemo,
    /// Whole-image searches, by detector, query and image.
    pub searches: SearchMemo,
}

impl StartMemo {
    /// A memo of the last `frames` frames and the last `searches` searches.
    pub fn new(frames: usize, searches: usize) -> Self {
        Self {
            frames: FrameMemo::new(frames),
            searches: SearchMemo::new(searches),
        }
    }
}

/// The most recent entries pushed by any of its clones, at most
/// `capacity`, the oldest forgotten first.
pub(crate) struct Recent<T> {
    entries: Arc<Mutex<VecDeque<T>>>,
    capacity: usize,
}

// Derived, Debug and Clone would ask the same of T; a clone shares the
// entries, and only the capacity is shown.
impl<T> std::fmt::Debug for Recent<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recent")
            .field("capacity", &self.capacity)
            .finish_non_exhaustive()
    }
}

impl<T> Clone for Recent<T> {
    fn clone(&self) -> Self {
        Self {
            entries: Arc::clone(&self.entries),
            capacity: self.capacity,
        }
    }
}

impl<T> Recent<T> {
    /// Room for `capacity` entries (0: nothing is kept).
    pub(crate) fn new(capacity: usize) -> Self {
        Self {
            entries: Arc::new(Mutex::new(VecDeque::with_capacity(capacity))),
            capacity,
        }
    }

    /// How many it may hold.
    pub(crate) fn capacity(&self) -> usize {
        self.capacity
    }

    /// How many it holds.
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.lock().len()
    }

    fn lock(&self) -> MutexGuard<'_, VecDeque<T>> {
        // A thread that panicked holding the lock left whole entries only
        // (each is pushed complete), so the entries stay usable.
        self.entries.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// What `read` gives of the first entry it reads something from.
    pub(crate) fn find_map<R>(&self, read: impl FnMut(&T) -> Option<R>) -> Option<R> {
        self.lock().iter().find_map(read)
    }

    /// Keep `entry`, forgetting the oldest if it is full.
    pub(crate) fn push(&self, entry: T) {
        if self.capacity == 0 {
            return;
        }
        let mut entries = self.lock();
        while entries.len() >= self.capacity {
            entries.pop_front();
        }
        entries.push_back(entry);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clones_share_the_entries_and_the_oldest_goes_first() {
        let a = Recent::new(2);
        let b = a.clone();
        a.push(1);
        b.push(2);
        assert_eq!(a.len(), 2);
        assert_eq!(a.find_map(|&e| (e == 2).then_some(e * 10)), Some(20));
        b.push(3);
        assert_eq!(a.len(), 2);
        assert_eq!(a.find_map(|&e| (e == 1).then_some(e)), None);
        assert_eq!(b.find_map(|&e| (e == 3).then_some(e)), Some(3));
        let none = Recent::new(0);
        none.push(1);
        assert_eq!((none.len(), none.capacity()), (0, 0));
    }
}
