//! Stage `lift`: pixels to the unit sphere with the controller's calibrated
//! camera, whatever its model (for the unified model, eqs. (2)–(3)).

mod camera;

pub use camera::CameraLifter;

use crate::board::PointName;
use crate::camera::{Camera, CameraConfig, LiftError, Pixel, UnifiedCamera};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Named points on the unit sphere of one view, in name order, each name
/// once. A sorted vector rather than a map: a view is built once a frame
/// from a few dozen points and then read by merges and binary searches;
/// building a `BTreeMap` took a sixth of the control step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SphereView {
    points: Vec<(PointName, Vector3<f64>)>,
}

impl SphereView {
    /// An empty view.
    pub fn new() -> Self {
        Self::default()
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the view has no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn position(&self, name: &PointName) -> Result<usize, usize> {
        self.points.binary_search_by(|(n, _)| n.cmp(name))
    }

    /// The point named `name`.
    pub fn get(&self, name: &PointName) -> Option<&Vector3<f64>> {
        self.position(name).ok().map(|i| &self.points[i].1)
    }

    /// Whether the view has a point named `name`.
    pub fn contains_key(&self, name: &PointName) -> bool {
        self.position(name).is_ok()
    }

    /// Add or replace the point `name`; returns the point it replaced.
    pub fn insert(&mut self, name: PointName, s: Vector3<f64>) -> Option<Vector3<f64>> {
        match self.position(&name) {
            Ok(i) => Some(std::mem::replace(&mut self.points[i].1, s)),
            Err(i) => {
                self.points.insert(i, (name, s));
                None
            }
        }
    }

    /// The points in name order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = (&PointName, &Vector3<f64>)> + Clone {
        self.points.iter().map(|(n, s)| (n, s))
    }

    /// The names in order.
    pub fn keys(&self) -> impl ExactSizeIterator<Item = &PointName> + Clone {
        self.points.iter().map(|(n, _)| n)
    }

    /// The points in name order.
    pub fn values(&self) -> impl ExactSizeIterator<Item = &Vector3<f64>> + Clone {
        self.points.iter().map(|(_, s)| s)
    }
}

/// Sorted by name; of two points with one name the later wins, as with
/// [`SphereView::insert`].
impl FromIterator<(PointName, Vector3<f64>)> for SphereView {
    fn from_iter<I: IntoIterator<Item = (PointName, Vector3<f64>)>>(iter: I) -> Self {
        // Sized by the upper bound (a filtered observation's length): no
        // regrowth.
        let iter = iter.into_iter();
        let mut points = Vec::with_capacity(iter.size_hint().1.unwrap_or(0).min(1 << 16));
        points.extend(iter);
        // Points in board order are already sorted, each name once
        // (`PointName`'s order): one pass, no sort and no dedup.
        if points.is_sorted_by(|a, b| a.0 < b.0) {
            return Self { points };
        }
        points.sort_by_key(|(n, _)| *n);
        // Of equal names the later value stays, in the earlier's slot.
        points.dedup_by(|later, kept| {
            let same = later.0 == kept.0;
            if same {
                kept.1 = later.1;
            }
            same
        });
        Self { points }
    }
}

/// Lifts pixels to unit vectors in the camera frame.
pub trait Lifter: Send + Sync {
    /// The unit vector of the ray through `pixel`.
    fn lift(&self, pixel: &Pixel) -> Result<Vector3<f64>, LiftError>;
}

/// The lifter of a scenario, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LifterConfig {
    /// Through the controller's camera model (`unified`, the name this
    /// stage had when the unified model of §II-A was the only one, is
    /// accepted too).
    #[default]
    #[serde(alias = "unified")]
    Camera,
}

impl LifterConfig {
    /// Build the lifter for `camera`, the model the controller believes in.
    pub fn build(&self, camera: Camera) -> Box<dyn Lifter> {
        match self {
            // The paper's model through its concrete type, so that its lift
            // inlines; every other model through the trait object.
            LifterConfig::Camera => match camera.config() {
                CameraConfig::Unified(params) => match UnifiedCamera::new(params) {
                    Ok(unified) => Box::new(CameraLifter::new(std::sync::Arc::new(unified))),
                    Err(_) => Box::new(CameraLifter::new(camera)),
                },
                _ => Box::new(CameraLifter::new(camera)),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::collections::BTreeMap;

    /// Against a BTreeMap fed the same points: same order, same lookups,
    /// later duplicates winning, for collected and inserted views.
    #[test]
    fn a_view_behaves_as_a_map_of_its_points() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let n = rng.random_range(0..60);
            let points: Vec<(PointName, Vector3<f64>)> = (0..n)
                .map(|_| {
                    let id = rng.random_range(0..6);
                    let name = if rng.random_bool(0.2) {
                        PointName::Centre(id)
                    } else {
                        PointName::Corner(id, rng.random_range(0..4))
                    };
                    (name, Vector3::new(rng.random(), rng.random(), rng.random()))
                })
                .collect();
            let map: BTreeMap<_, _> = points.iter().copied().collect();
            let collected: SphereView = points.iter().copied().collect();
            let mut inserted = SphereView::new();
            for &(name, s) in &points {
                let replaced = inserted.get(&name).copied();
                assert_eq!(inserted.insert(name, s), replaced);
            }
            for view in [&collected, &inserted] {
                assert_eq!(view.len(), map.len());
                assert!(view.iter().eq(map.iter()));
                assert!(view.keys().eq(map.keys()) && view.values().eq(map.values()));
                for id in 0..7 {
                    for name in [PointName::Centre(id), PointName::Corner(id, 2)] {
                        assert_eq!(view.get(&name), map.get(&name));
                        assert_eq!(view.contains_key(&name), map.contains_key(&name));
                    }
                }
            }
        }
    }
}
