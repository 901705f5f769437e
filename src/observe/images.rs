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
        }
    }
}

impl Observer for ImagesObserver {
    fn observe_moving(
        &mut self,
        current_from_board: &Pose,
        camera_velocity: &nalgebra::Vector6<f64>,
    ) -> Observation {
        let clock = Instant::now();
        let image = self
            .renderer
            .render_moving(current_from_board, camera_velocity);
        let render = clock.elapsed();
        let detections = self
            .detector
            .detect_board(&image, self.board.tag_ids().count());
        let detect = clock.elapsed() - render;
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
            refine: clock.elapsed() - render - detect,
        });
        observation.frame = Some(Frame {
            image: Arc::new(image),
            truth: true_pixels(self.camera.as_ref(), &self.board, current_from_board),
        });
        observation
    }
}
