//! Whole frames remembered between renderers.
//!
//! A renderer's frame is a function of its configuration (seed included),
//! its camera and board, the pose, the camera's velocity and the frame's
//! number (which selects its noise) alone. The runs of a sweep that share
//! a start and a base render the same first frames whatever their law, so
//! each of those frames is made once and the other runs read it back
//! ([`FrameMemo`]). Frames made only in part (a tracking window) follow
//! each run's own path and are never remembered.

use super::GrayImage;
use crate::geometry::Pose;
use crate::memo::Recent;
use nalgebra::Vector6;
use std::sync::Arc;

/// What sets a frame apart among those of one renderer: the pose and the
/// velocity by their bits, and the frame's number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FrameKey {
    pose: [u64; 7],
    velocity: [u64; 6],
    shot: u64,
}

impl FrameKey {
    /// Frame `shot`, taken from `current_from_board` moving at
    /// `camera_velocity`.
    pub(crate) fn new(
        current_from_board: &Pose,
        camera_velocity: &Vector6<f64>,
        shot: u64,
    ) -> Self {
        let t = current_from_board.translation.vector;
        let q = current_from_board.rotation.coords;
        let pose = [t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(f64::to_bits);
        let mut velocity = [0u64; 6];
        for (bits, v) in velocity.iter_mut().zip(camera_velocity.iter()) {
            *bits = v.to_bits();
        }
        Self {
            pose,
            velocity,
            shot,
        }
    }
}

struct Remembered {
    /// The renderer that made it, written out.
    renderer: Arc<str>,
    key: FrameKey,
    frame: GrayImage,
}

/// The most recent whole frames of the renderers that share it (cloning
/// shares it), at most `capacity` of them, the oldest forgotten first.
#[derive(Debug, Clone)]
pub struct FrameMemo(Recent<Remembered>);

impl FrameMemo {
    /// A memo of the last `capacity` frames.
    pub fn new(capacity: usize) -> Self {
        Self(Recent::new(capacity))
    }

    /// How many frames it holds.
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.0.len()
    }

    /// The frame `key` of `renderer`, if remembered.
    pub(crate) fn recall(&self, renderer: &str, key: &FrameKey) -> Option<GrayImage> {
        self.0
            .find_map(|e| (e.key == *key && *e.renderer == *renderer).then(|| e.frame.clone()))
    }

    /// Remember `frame`, frame `key` of `renderer`.
    pub(crate) fn remember(&self, renderer: &Arc<str>, key: FrameKey, frame: &GrayImage) {
        if self.0.capacity() == 0 {
            return;
        }
        self.0.push(Remembered {
            renderer: Arc::clone(renderer),
            key,
            frame: frame.clone(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PixelWindow;
    use crate::render::{RaycastConfig, RaycastRenderer, Renderer};

    fn config(seed: u64) -> RaycastConfig {
        RaycastConfig {
            noise_sigma: 2.0,
            seed,
            ..Default::default()
        }
    }

    fn poses() -> [Pose; 2] {
        [
            Pose::from_parts(
                nalgebra::Translation3::new(0.0, 0.0, 0.8),
                nalgebra::UnitQuaternion::identity(),
            ),
            Pose::from_parts(
                nalgebra::Translation3::new(0.05, -0.03, 0.9),
                nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
            ),
        ]
    }

    /// The frames of a renderer that remembers, and of one that reads
    /// them back, are those of a renderer without a memo, to the byte:
    /// whole frames by number (the same pose twice is two frames, with two
    /// noises), window frames made each time, another seed made apart.
    #[test]
    fn remembered_frames_are_the_frames_the_renderer_makes() {
        let camera = crate::testing::camera(1.0, 303.0);
        let board = crate::testing::paper_board();
        let memo = FrameMemo::new(16);
        let mut plain = RaycastRenderer::new(camera.clone(), &board, config(9)).unwrap();
        let mut first =
            RaycastRenderer::remembering(camera.clone(), &board, config(9), memo.clone()).unwrap();
        let mut second =
            RaycastRenderer::remembering(camera.clone(), &board, config(9), memo.clone()).unwrap();
        let [desired, start] = poses();
        let still = Vector6::zeros();
        let moving = Vector6::new(0.01, 0.0, 0.0, 0.0, 0.02, 0.0);
        let window = PixelWindow {
            x0: 480,
            y0: 384,
            x1: 700,
            y1: 600,
        };
        let frames = |r: &mut RaycastRenderer| {
            vec![
                r.render(&desired),
                r.render(&desired),
                r.render_moving(&start, &moving),
                r.render_moving_window(&start, &still, window),
                r.render_moving(&start, &still),
            ]
        };
        let reference = frames(&mut plain);
        assert!(reference[0] != reference[1], "two frames, two noises");
        assert!(frames(&mut first) == reference);
        // Four whole frames remembered, the window frame not.
        assert_eq!(memo.len(), 4);
        assert!(frames(&mut second) == reference);
        assert_eq!(memo.len(), 4);
        let mut other =
            RaycastRenderer::remembering(camera, &board, config(10), memo.clone()).unwrap();
        assert!(other.render(&desired) != reference[0]);
        assert_eq!(memo.len(), 5);
    }

    /// A frame in the memo under the renderer's identity, pose, velocity
    /// and number is read back, not made; under another number it is not.
    #[test]
    fn a_remembered_frame_is_read_back_instead_of_made() {
        let camera = crate::testing::camera(0.0, 900.0);
        let board = crate::testing::paper_board();
        let memo = FrameMemo::new(4);
        let mut renderer =
            RaycastRenderer::remembering(camera.clone(), &board, config(3), memo.clone()).unwrap();
        let identity: Arc<str> = format!("{:?} {camera:?} {board:?}", config(3)).into();
        let [desired, _] = poses();
        let marked = GrayImage::from_pixel(1304, 1022, image::Luma([77]));
        memo.remember(
            &identity,
            FrameKey::new(&desired, &Vector6::zeros(), 0),
            &marked,
        );
        assert!(renderer.render(&desired) == marked);
        assert!(renderer.render(&desired) != marked);
        assert_eq!(memo.len(), 2);
    }

    #[test]
    fn the_key_sets_apart_every_coordinate_and_the_number() {
        let [pose, _] = poses();
        let key = FrameKey::new(&pose, &Vector6::zeros(), 2);
        assert_eq!(key, FrameKey::new(&pose, &Vector6::zeros(), 2));
        assert_ne!(key, FrameKey::new(&pose, &Vector6::zeros(), 3));
        for i in 0..6 {
            let mut v = Vector6::zeros();
            v[i] = 1e-300;
            assert_ne!(key, FrameKey::new(&pose, &v, 2), "velocity {i}");
        }
        for i in 0..3 {
            let mut moved = pose;
            moved.translation.vector[i] += 1e-12;
            assert_ne!(
                key,
                FrameKey::new(&moved, &Vector6::zeros(), 2),
                "translation {i}"
            );
        }
        let mut turned = pose;
        turned.rotation = nalgebra::UnitQuaternion::from_euler_angles(1e-9, 0.0, 0.0);
        assert_ne!(key, FrameKey::new(&turned, &Vector6::zeros(), 2));
        // −0 is not +0 by its bits: a key never matches a frame it is not.
        let mut negative = Vector6::zeros();
        negative[0] = -0.0;
        assert_ne!(key, FrameKey::new(&pose, &negative, 2));
    }
}
