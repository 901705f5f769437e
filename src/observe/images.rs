//! Observation through images: render, detect, map to board points.

use super::{projection::true_pixels, Frame, Observation, ObserveTimings, Observer};
use crate::board::Board;
use crate::camera::Camera;
use crate::detect::{observe_tags, CornerRefinement, TagDetector};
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
        let expected = self.board.tag_ids().count();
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
                    .filter(|found| found.len() >= expected);
                lap(&mut detect, &mut since);
                match tracked {
                    Some(found) => (image, found),
                    None => {
                        self.renderer.complete_frame(&mut image);
                        lap(&mut render, &mut since);
                        let found = self.detector.detect_board(&image, expected);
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
                let found = self.detector.detect_board(&image, expected);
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
