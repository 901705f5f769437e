//! Synthetic calibration views for the tests: exact projections of the
//! paper board from [`super::poses::calibration_poses`], with optional noise.

use super::poses::calibration_poses;
use super::{Correspondence, View};
use crate::camera::CentralCamera;
use crate::geometry::Pose;
use crate::testing::paper_board;
use nalgebra::{Point2, Point3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// `count` exact views of the paper board, with their camera_from_board poses.
pub(crate) fn paper_views_with_poses(
    camera: &dyn CentralCamera,
    count: usize,
    seed: u64,
) -> (Vec<View>, Vec<Pose>) {
    let board = paper_board();
    let poses = calibration_poses(camera, &board, count, seed);
    assert_eq!(poses.len(), count, "the fixture camera sees the board");
    let views = poses
        .iter()
        .enumerate()
        .map(|(i, pose)| View {
            name: format!("view-{i:02}"),
            points: board
                .points()
                .iter()
                .map(|p| Correspondence {
                    board: Point2::new(p.p_board.x, p.p_board.y),
                    pixel: camera
                        .project(&(pose * Point3::from(p.p_board)).coords)
                        .expect("calibration poses keep the board visible"),
                })
                .collect(),
        })
        .collect();
    (views, poses)
}

/// `count` exact views of the paper board.
pub(crate) fn paper_views(camera: &dyn CentralCamera, count: usize, seed: u64) -> Vec<View> {
    paper_views_with_poses(camera, count, seed).0
}

/// `views` with Gaussian noise of `sigma` px on each pixel coordinate.
pub(crate) fn noisy_views(views: &[View], sigma: f64, seed: u64) -> Vec<View> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).expect("σ ≥ 0");
    views
        .iter()
        .map(|v| View {
            name: v.name.clone(),
            points: v
                .points
                .iter()
                .map(|c| Correspondence {
                    board: c.board,
                    pixel: c.pixel
                        + nalgebra::Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
                })
                .collect(),
        })
        .collect()
}
