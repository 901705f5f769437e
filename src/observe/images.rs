//! Observation through images: render, detect, map to board points.

use super::{projection::true_pixels, Frame, Observation, ObserveTimings, Observer};
use crate::board::Board;
use crate::camera::Camera;
use crate::detect::{board_tags_found, observe_tags, CornerRefinement, TagDetector};
use crate::geometry::Pose;
use crate::render::Renderer;
use std::sync::Arc;
use std::time::Instant;

/// Renders the current view with the true camera, detects the tags, and
/// refines their corners (if configured) with the controller's model, the
/// only one a real system would have.
pub struct ImagesObserver {
    renderer: Box<dyn Renderer>,
    detector: Box<dyn TagDetector>,
    refinement: CornerRefinement,
    camera: Camera,
    controller: Camera,
    board: Board,
    /// Render every frame whole ([`Observer::keep_whole_frames`]).
    whole_frames: bool,
}

impl ImagesObserver {
    /// An observer from its stages.
    pub fn new(
        renderer: Box<dyn Renderer>,
        detector: Box<dyn TagDetector>,
        refinement: CornerRefinement,
        camera: Camera,
        controller: Camera,
        board: Board,
    ) -> Self {
        Self {
            renderer,
            detector,
            refinement,
            camera,
            controller,
            board,
            whole_frames: false,
        }
    }
}

impl Observer for ImagesObserver {
    /// With a tracking detector, only the window it will search is
    /// rendered ([`Renderer::render_moving_window`]), and the rest only when
    /// that search misses a tag or the board shows fewer tags than it has;
    /// the frame in the observation is then partly blank, unless
    /// [`Observer::keep_whole_frames`] was called.
    fn observe_moving(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &nalgebra::Vector6<f64>,
    ) -> Observation {
        let clock = Instant::now();
        let board_ids: Vec<u32> = self.board.tag_ids().collect();
        let size = self.camera.size();
        let window = if self.whole_frames {
            None
        } else {
            self.detector
                .tracking_window(size.width as usize, size.height as usize)
        };
        let mut render = std::time::Duration::ZERO;
        let mut detect = std::time::Duration::ZERO;
        let lap = |total: &mut std::time::Duration, since: &mut Instant| {
            *total += since.elapsed();
            *since = Instant::now();
        };
        let mut since = clock;
        let (image, detections) = match window {
            Some(window) => {
                let mut image =
                    self.renderer
                        .render_moving_window(current_from_board, camera_velocity, window);
                lap(&mut render, &mut since);
                let tracked = self
                    .detector
                    .detect_tracked(&image)
                    .filter(|found| board_tags_found(found, &board_ids) == board_ids.len());
                lap(&mut detect, &mut since);
                match tracked {
                    Some(found) => (image, found),
                    None => {
                        self.renderer.complete_frame(&mut image);
                        lap(&mut render, &mut since);
                        let found = self.detector.detect_board(&image, &board_ids);
                        lap(&mut detect, &mut since);
                        (image, found)
                    }
                }
            }
            None => {
                let image = self
                    .renderer
                    .render_moving(current_from_board, camera_velocity);
                lap(&mut render, &mut since);
                let found = self.detector.detect_board(&image, &board_ids);
                lap(&mut detect, &mut since);
                (image, found)
            }
        };
        let mut observation = observe_tags(
            &self.board,
            &detections,
            self.refinement,
            &image,
            self.controller.as_ref(),
        );
        observation.timings = Some(ObserveTimings {
            render,
            detect,
            refine: since.elapsed(),
        });
        observation.frame = Some(Frame {
            image: Arc::new(image),
            truth: true_pixels(self.camera.as_ref(), &self.board, current_from_board),
        });
        observation
    }

    fn keep_whole_frames(&mut self) {
        self.whole_frames = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::DetectorConfig;
    use crate::render::{RaycastConfig, RendererConfig};

    fn observer(whole_frames: bool) -> ImagesObserver {
        let camera = crate::testing::camera(1.0, 303.0);
        let board = crate::testing::paper_board();
        let renderer = RendererConfig::Raycast(RaycastConfig {
            noise_sigma: 2.0,
            seed: 8,
            ..Default::default()
        })
        .build(camera.clone(), &board)
        .unwrap();
        let detector = DetectorConfig::Apriltag(crate::detect::ApriltagConfig {
            decimate: 1.0,
            quad_sigma: 0.0,
            refine: CornerRefinement::GreatCircle,
            ..Default::default()
        });
        let mut o = ImagesObserver::new(
            renderer,
            detector.build_for_loop().unwrap(),
            CornerRefinement::GreatCircle,
            camera.clone(),
            camera,
            board,
        );
        if whole_frames {
            o.keep_whole_frames();
        }
        o
    }

    /// Rendering only the tracked window changes nothing the loop sees:
    /// the same refined points, to the last bit, as rendering every frame
    /// whole; and the whole frames are whole (the windowed ones keep the
    /// blank view outside the window).
    #[test]
    fn windowed_frames_give_the_observations_of_whole_frames() {
        let (mut windowed, mut whole) = (observer(false), observer(true));
        let mut partial = 0;
        for i in 0..8 {
            let t = i as f64;
            let pose = crate::geometry::se3::exp(&nalgebra::Vector6::new(
                0.003 * t,
                -0.002 * t,
                0.01 * t,
                0.01 * t,
                -0.01 * t,
                0.03 * t,
            )) * Pose::translation(0.01, 0.02, 0.7);
            let (a, b) = (windowed.observe(&pose), whole.observe(&pose));
            assert_eq!(a.points, b.points, "view {i}");
            assert_eq!(b.points.len(), 45, "view {i}");
            let (fa, fb) = (a.frame.unwrap().image, b.frame.unwrap().image);
            if fa != fb {
                partial += 1;
            }
        }
        // The first view is searched whole; the others in windows.
        assert_eq!(partial, 7);
    }
}
