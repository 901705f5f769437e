//! Board poses for calibration shots: spread over the image, at varied
//! distance, tilt and spin, as a careful user would take them.

use crate::board::Board;
use crate::camera::{CentralCamera, Pixel};
use crate::geometry::{so3, Pose};
use nalgebra::{Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Every board point stays this far (px) inside the image.
const BORDER_MARGIN_PX: f64 = 12.0;
/// Largest tilt of the board away from facing the camera.
const MAX_TILT_DEG: f64 = 50.0;
/// The board subtends between these angles (deg).
const SUBTENDED_DEG: (f64, f64) = (25.0, 65.0);

/// `count` camera_from_board poses ([`crate::conventions::frames`]): the
/// board centre on the ray of a pixel drawn uniformly over the inner 80% of
/// the image, at the distance where the board subtends 25°–65°, tilted up to
/// 50° about a random axis across that ray and spun at random about it.
/// Kept only when every board point is visible, at least 12 px inside the
/// image, and seen from its front. Deterministic in `seed`; fewer than
/// `count` come back only if the camera cannot see the board whole.
pub fn calibration_poses(
    camera: &dyn CentralCamera,
    board: &Board,
    count: usize,
    seed: u64,
) -> Vec<Pose> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let size = camera.size();
    let extent = board
        .points()
        .iter()
        .map(|p| p.p_board.norm())
        .fold(0.0, crate::finite::max_or_nan)
        * 2.0;
    let mut poses = Vec::with_capacity(count);
    let mut attempts = 0;
    while poses.len() < count && attempts < 2000 * count.max(1) {
        attempts += 1;
        let pixel = Pixel::new(
            size.width as f64 * rng.random_range(0.1..0.9),
            size.height as f64 * rng.random_range(0.1..0.9),
        );
        let Ok(ray) = camera.lift(&pixel) else {
            continue;
        };
        let angle = rng
            .random_range(SUBTENDED_DEG.0..SUBTENDED_DEG.1)
            .to_radians();
        let distance = extent / (2.0 * (0.5 * angle).tan());
        // Face the camera: board +z (away from its printed side) along the ray.
        let facing = Rotation3::rotation_between(&Vector3::z(), &ray)
            .unwrap_or_else(|| so3::exp(&(Vector3::x() * std::f64::consts::PI)));
        let spin = so3::exp(&(ray * rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)));
        let across = ray.cross(&Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ));
        let Some(across) = across.try_normalize(1e-6) else {
            continue;
        };
        let tilt = so3::exp(&(across * rng.random_range(0.0..MAX_TILT_DEG.to_radians())));
        let rotation = tilt * spin * facing;
        let pose = Pose::from_parts(
            Translation3::from(ray * distance),
            UnitQuaternion::from_rotation_matrix(&rotation),
        );
        let normal = rotation * Vector3::z();
        let usable = board.points().iter().all(|p| {
            let p_camera = (pose * Point3::from(p.p_board)).coords;
            // Front side: the camera centre is on the board's −z side.
            normal.dot(&p_camera) > 0.15 * p_camera.norm()
                && camera
                    .project(&p_camera)
                    .is_ok_and(|px| size.border_distance(&px) > BORDER_MARGIN_PX)
        });
        if usable {
            poses.push(pose);
        }
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{camera, paper_board};

    #[test]
    fn poses_keep_the_board_inside_and_facing_for_both_cameras() {
        let board = paper_board();
        for (xi, f) in [(0.0, 900.0), (1.0, 303.0)] {
            let cam = camera(xi, f);
            let poses = calibration_poses(cam.as_ref(), &board, 25, 4);
            assert_eq!(poses.len(), 25);
            let mut tilts = Vec::new();
            for pose in &poses {
                for p in board.points() {
                    let px = cam
                        .project(&(pose * Point3::from(p.p_board)).coords)
                        .unwrap();
                    assert!(cam.size().border_distance(&px) > BORDER_MARGIN_PX);
                }
                let normal = pose.rotation * Vector3::z();
                let ray = pose.translation.vector.normalize();
                tilts.push(normal.angle(&ray).to_degrees());
            }
            // Varied tilt: some near-frontal, some strongly tilted.
            assert!(tilts.iter().any(|&t| t < 15.0), "{tilts:?}");
            assert!(tilts.iter().any(|&t| t > 30.0), "{tilts:?}");
            assert_eq!(poses, calibration_poses(cam.as_ref(), &board, 25, 4));
        }
    }
}
