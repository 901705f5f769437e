//! The initial guess: a search over (ξ, f) with the principal point at the
//! image centre, scoring each candidate by the reprojection error of poses
//! recovered from homographies estimated on the sphere: for a candidate
//! camera, each pixel is lifted to S on the unit sphere (eqs. 2–3) and the
//! view's pose comes from [`crate::homography::plane_pose`], valid for any ξ.

use super::{CalibrationOptions, CameraModel, View};
use crate::camera::{CentralCamera, UnifiedCamera, UnifiedParams};
use crate::geometry::Pose;
use crate::homography::plane_pose;

/// ξ tried for the unified model.
const XI_CANDIDATES: [f64; 9] = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5, 2.0];
/// Focal lengths tried, log-spaced over this range of the image diagonal.
const FOCAL_RANGE: (f64, f64) = (0.05, 4.0);
/// Focal lengths tried per ξ (about 5% apart).
const FOCAL_STEPS: usize = 90;
/// A point that does not reproject costs this (px), as does a wild one.
const MISS_PX: f64 = 50.0;

/// The starting point of the bundle adjustment.
pub(super) struct InitialGuess {
    /// Intrinsics.
    pub params: UnifiedParams,
    /// Per view, its camera_from_board pose or why none was found.
    pub poses: Vec<Result<Pose, String>>,
}

/// Pose of one view under `camera`, from the sphere homography
/// ([`crate::homography::plane_pose`]).
pub(super) fn pose_from_view(camera: &UnifiedCamera, view: &View) -> Result<Pose, String> {
    let mut plane = Vec::with_capacity(view.points.len());
    let mut sphere = Vec::with_capacity(view.points.len());
    for c in &view.points {
        if let Ok(s) = camera.lift(&c.pixel) {
            plane.push(c.board);
            sphere.push(s);
        }
    }
    plane_pose(&plane, &sphere).map_err(|e| format!("no pose from the board's homography: {e}"))
}

/// Mean squared reprojection error of `view` at `pose`, misses at [`MISS_PX`].
fn view_cost(camera: &UnifiedCamera, view: &View, pose: &Pose) -> f64 {
    let miss = MISS_PX * MISS_PX;
    let total: f64 = view
        .residuals(camera, pose)
        .map(|r| r.map_or(miss, |r| r.norm_squared().min(miss)))
        .sum();
    total / view.points.len() as f64
}

/// Search ξ and f (fu = fv, principal point at the image centre) for the
/// lowest median per-view cost.
pub(super) fn initial_guess(views: &[&View], options: &CalibrationOptions) -> InitialGuess {
    let size = options.size;
    let (w, h) = (size.width as f64, size.height as f64);
    let diagonal = w.hypot(h);
    let xis: &[f64] = match options.model {
        CameraModel::Pinhole => &[0.0],
        CameraModel::Unified => &XI_CANDIDATES,
    };
    let params_for = |xi: f64, f: f64| UnifiedParams {
        fu: f,
        fv: f,
        skew: 0.0,
        u0: 0.5 * (w - 1.0),
        v0: 0.5 * (h - 1.0),
        xi,
        width: size.width,
        height: size.height,
    };
    let ratio = (FOCAL_RANGE.1 / FOCAL_RANGE.0).powf(1.0 / (FOCAL_STEPS - 1) as f64);
    let mut best: Option<(f64, UnifiedParams)> = None;
    for &xi in xis {
        for step in 0..FOCAL_STEPS {
            let f = diagonal * FOCAL_RANGE.0 * ratio.powi(step as i32);
            let Ok(camera) = UnifiedCamera::new(params_for(xi, f)) else {
                continue;
            };
            let mut costs: Vec<f64> = views
                .iter()
                .map(|view| {
                    pose_from_view(&camera, view)
                        .map_or(MISS_PX * MISS_PX, |pose| view_cost(&camera, view, &pose))
                })
                .collect();
            costs.sort_by(f64::total_cmp);
            let cost = costs[costs.len() / 2];
            if best.is_none_or(|(b, _)| cost < b) {
                best = Some((cost, params_for(xi, f)));
            }
        }
    }
    // At least one candidate is a valid camera: f > 0 and ξ ≥ 0 throughout.
    let params = best.map_or(params_for(xis[0], diagonal), |(_, p)| p);
    let poses = match UnifiedCamera::new(params) {
        Ok(camera) => views.iter().map(|v| pose_from_view(&camera, v)).collect(),
        Err(e) => views.iter().map(|_| Err(e.to_string())).collect(),
    };
    InitialGuess { params, poses }
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::paper_views;
    use super::*;
    use crate::testing::camera;

    #[test]
    fn the_sphere_homography_gives_the_exact_pose_for_any_xi() {
        for (xi, f) in [(0.0, 900.0), (1.0, 303.0), (1.6, 500.0)] {
            let truth = camera(xi, f);
            let (views, poses) = super::super::synthetic::paper_views_with_poses(&truth, 6, 2);
            for (view, pose) in views.iter().zip(&poses) {
                let got = pose_from_view(&truth, view).unwrap();
                assert!((got.translation.vector - pose.translation.vector).norm() < 1e-9);
                assert!(got.rotation.angle_to(&pose.rotation) < 1e-9);
            }
        }
    }

    #[test]
    fn the_search_lands_near_the_truth() {
        for (xi, f, model) in [
            (0.0, 900.0, CameraModel::Pinhole),
            (1.0, 303.0, CameraModel::Unified),
            (0.0, 900.0, CameraModel::Unified),
        ] {
            let truth = camera(xi, f);
            let views = paper_views(&truth, 10, 9);
            let refs: Vec<&View> = views.iter().collect();
            let guess = initial_guess(
                &refs,
                &CalibrationOptions {
                    model,
                    size: truth.size(),
                },
            );
            // The generalised focal f(1 + ξ) is what the grid pins down.
            let gamma = guess.params.fu * (1.0 + guess.params.xi);
            let relative = (gamma - f * (1.0 + xi)).abs() / (f * (1.0 + xi));
            assert!(relative < 0.3, "{model:?} ξ={xi}: {:?}", guess.params);
            assert!(guess.poses.iter().all(|p| p.is_ok()));
        }
    }
}
