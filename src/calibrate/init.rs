//! The initial guess: a search over the focal length (fu = fv) and the
//! model's searched shape parameter ([`Start::Search`]: ξ of the unified
//! models, α of the double sphere and EUCM), with the principal point at
//! the image centre and every distortion coefficient at its start (0),
//! scoring each candidate by the reprojection error of poses recovered from
//! homographies estimated on the sphere: for a candidate camera, each pixel
//! is lifted to S on the unit sphere and the view's pose comes from
//! [`crate::homography::plane_pose`], valid for every central camera.

use super::{CalibrationOptions, View};
use crate::camera::{prototype, Camera, CentralCamera, Start};
use crate::geometry::Pose;
use crate::homography::plane_pose;

/// Focal lengths tried, log-spaced over this range of the image diagonal.
const FOCAL_RANGE: (f64, f64) = (0.05, 4.0);
/// Focal lengths tried per shape (about 5% apart).
const FOCAL_STEPS: usize = 90;
/// A point that does not reproject costs this (px), as does a wild one.
const MISS_PX: f64 = 50.0;

/// The starting point of the bundle adjustment.
pub(super) struct InitialGuess {
    /// The camera.
    pub camera: Camera,
    /// Per view, its camera_from_board pose or why none was found.
    pub poses: Vec<Result<Pose, String>>,
}

impl InitialGuess {
    /// `camera`, with each view's pose from its sphere homography.
    pub(super) fn from_camera(camera: Camera, views: &[&View]) -> Self {
        let poses = views
            .iter()
            .map(|v| pose_from_view(camera.as_ref(), v))
            .collect();
        Self { camera, poses }
    }
}

/// Pose of one view under `camera`, from the sphere homography
/// ([`crate::homography::plane_pose`]).
pub(super) fn pose_from_view(camera: &dyn CentralCamera, view: &View) -> Result<Pose, String> {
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
fn view_cost(camera: &dyn CentralCamera, view: &View, pose: &Pose) -> f64 {
    let miss = MISS_PX * MISS_PX;
    let total: f64 = view
        .residuals(camera, pose)
        .map(|r| r.map_or(miss, |r| r.norm_squared().min(miss)))
        .sum();
    total / view.points.len() as f64
}

/// The start values of `options.model`'s parameters for focal `f` and the
/// searched values `shape` (in parameter order), the held ones at 0.
fn start_values(
    camera: &dyn CentralCamera,
    options: &CalibrationOptions,
    f: f64,
    shape: &[f64],
) -> Vec<f64> {
    let size = options.size;
    let mut shape = shape.iter();
    camera
        .parameters()
        .iter()
        .map(|p| {
            if options.model.held.contains(&p.name) {
                return 0.0;
            }
            match p.start {
                Start::Focal => f,
                Start::CentreU => 0.5 * (f64::from(size.width) - 1.0),
                Start::CentreV => 0.5 * (f64::from(size.height) - 1.0),
                Start::Value(v) | Start::Held(v) => v,
                Start::Search(_) => shape.next().copied().unwrap_or(0.0),
            }
        })
        .collect()
}

/// Every combination of the searched parameters' candidates (one empty
/// combination when none is searched).
fn shapes(camera: &dyn CentralCamera, options: &CalibrationOptions) -> Vec<Vec<f64>> {
    let mut all = vec![Vec::new()];
    for p in camera.parameters() {
        if let (Start::Search(candidates), false) = (p.start, options.model.held.contains(&p.name))
        {
            all = all
                .into_iter()
                .flat_map(|s| {
                    candidates.iter().map(move |&c| {
                        let mut s = s.clone();
                        s.push(c);
                        s
                    })
                })
                .collect();
        }
    }
    all
}

/// Search the focal length for each combination of the searched shape
/// parameters: one start per shape, its best focal length, ordered by the
/// median per-view cost (best first). `None` when the model is unknown.
///
/// The bundle adjustment runs from several of them because some models
/// have more than one minimum on ordinary views: the double sphere's
/// (f, ξ, α) = (230, −0.2, 0.59) and (357, 0.25, 0.72) give the same
/// image radius to 0.3 px up to 90° off the axis, and a start from the
/// wrong side of that valley stops at its bottom (0.08 px RMS on exact
/// views, against 0 at the truth).
pub(super) fn initial_guesses(
    views: &[&View],
    options: &CalibrationOptions,
) -> Option<Vec<InitialGuess>> {
    let size = options.size;
    let base = prototype(options.model.name, size)?;
    let diagonal = f64::from(size.width).hypot(f64::from(size.height));
    let ratio = (FOCAL_RANGE.1 / FOCAL_RANGE.0).powf(1.0 / (FOCAL_STEPS - 1) as f64);
    let mut starts: Vec<(f64, Camera)> = Vec::new();
    for shape in shapes(base.as_ref(), options) {
        let mut best: Option<(f64, Camera)> = None;
        for step in 0..FOCAL_STEPS {
            let f = diagonal * FOCAL_RANGE.0 * ratio.powi(step as i32);
            let Ok(camera) = base.with_values(&start_values(base.as_ref(), options, f, &shape))
            else {
                continue;
            };
            let mut costs: Vec<f64> = views
                .iter()
                .map(|view| {
                    pose_from_view(camera.as_ref(), view).map_or(MISS_PX * MISS_PX, |pose| {
                        view_cost(camera.as_ref(), view, &pose)
                    })
                })
                .collect();
            costs.sort_by(f64::total_cmp);
            let cost = costs[costs.len() / 2];
            if best.as_ref().is_none_or(|(b, _)| cost < *b) {
                best = Some((cost, camera));
            }
        }
        starts.extend(best);
    }
    // Stable: among equal costs the earlier shape stays first.
    starts.sort_by(|a, b| a.0.total_cmp(&b.0));
    if starts.is_empty() {
        starts.push((f64::INFINITY, base));
    }
    Some(
        starts
            .into_iter()
            .map(|(_, camera)| InitialGuess::from_camera(camera, views))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::paper_views;
    use super::super::CameraModel;
    use super::*;
    use crate::testing::camera;

    #[test]
    fn the_sphere_homography_gives_the_exact_pose_for_any_xi() {
        for (xi, f) in [(0.0, 900.0), (1.0, 303.0), (1.6, 500.0)] {
            let truth = camera(xi, f);
            let (views, poses) =
                super::super::synthetic::paper_views_with_poses(truth.as_ref(), 6, 2);
            for (view, pose) in views.iter().zip(&poses) {
                let got = pose_from_view(truth.as_ref(), view).unwrap();
                assert!((got.translation.vector - pose.translation.vector).norm() < 1e-9);
                assert!(got.rotation.angle_to(&pose.rotation) < 1e-9);
            }
        }
    }

    #[test]
    fn the_search_lands_near_the_truth() {
        for (xi, f, model) in [
            (0.0, 900.0, CameraModel::PINHOLE),
            (1.0, 303.0, CameraModel::UNIFIED),
            (0.0, 900.0, CameraModel::UNIFIED),
        ] {
            let truth = camera(xi, f);
            let views = paper_views(truth.as_ref(), 10, 9);
            let refs: Vec<&View> = views.iter().collect();
            let guesses = initial_guesses(
                &refs,
                &CalibrationOptions {
                    model,
                    size: truth.size(),
                },
            )
            .unwrap();
            let guess = &guesses[0];
            // The generalised focal f(1 + ξ) is what the grid pins down.
            let v = guess.camera.values();
            let gamma = v[0] * (1.0 + v[5]);
            let relative = (gamma - f * (1.0 + xi)).abs() / (f * (1.0 + xi));
            assert!(relative < 0.3, "{model:?} ξ={xi}: {v:?}");
            assert!(guess.poses.iter().all(|p| p.is_ok()));
        }
    }
}
