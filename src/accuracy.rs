//! Corner accuracy against ground truth: render the board from random poses,
//! detect, optionally refine, and compare every corner with its exact pixel.

use crate::board::{Board, PointName};
use crate::camera::{Camera, CentralCamera};
use crate::detect::{observe_tags, CornerRefinement, DetectorConfig, DetectorError};
use crate::geometry::{so3, Pose};
use crate::observe::true_pixels;
use crate::render::{RaycastConfig, RaycastRenderer, Renderer};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::time::Instant;

/// Tags spanning more than this (px) count as large (issue #3's criterion).
pub const LARGE_TAG_PX: f64 = 30.0;
/// Random poses keep every board point this far (px) inside the image.
const BORDER_MARGIN_PX: f64 = 20.0;

/// One corner's error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerError {
    /// Pose index.
    pub pose: usize,
    /// Tag id.
    pub tag: u32,
    /// Corner index.
    pub corner: u8,
    /// Distance (px) from the exact pixel.
    pub error_px: f64,
    /// Whether every tag of the frame spans more than [`LARGE_TAG_PX`].
    pub large_tags: bool,
}

/// One row of `corners.csv`: a corner's error in one configuration.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[allow(missing_docs)] // the fields of AccuracyRun and CornerError
pub struct CornerRow {
    pub noise_sigma: f64,
    pub refine: String,
    pub pose: usize,
    pub tag: u32,
    pub corner: u8,
    pub error_px: f64,
    pub large_tags: bool,
}

/// Errors of one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct AccuracyRun {
    /// σ of the image noise (grey levels).
    pub noise_sigma: f64,
    /// The refinement.
    pub refinement: CornerRefinement,
    /// Every matched corner.
    pub errors: Vec<CornerError>,
    /// Board corners never detected, over all poses.
    pub missed: usize,
    /// Wall time (ms) of each frame's render.
    pub render_ms: Vec<f64>,
    /// Wall time (ms) of each frame's detection, refinement included.
    pub detect_ms: Vec<f64>,
}

impl AccuracyRun {
    /// RMS of the errors (px), optionally over large-tag frames only.
    pub fn rms(&self, large_only: bool) -> Option<f64> {
        let e: Vec<f64> = self
            .errors
            .iter()
            .filter(|e| !large_only || e.large_tags)
            .map(|e| e.error_px)
            .collect();
        (!e.is_empty()).then(|| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt())
    }

    /// Median of `values`, if any.
    pub fn median(values: &[f64]) -> Option<f64> {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        (!v.is_empty()).then(|| v[v.len() / 2])
    }

    /// The rows of `corners.csv` for this configuration.
    pub fn rows(&self) -> Vec<CornerRow> {
        self.errors
            .iter()
            .map(|e| CornerRow {
                noise_sigma: self.noise_sigma,
                refine: format!("{:?}", self.refinement),
                pose: e.pose,
                tag: e.tag,
                corner: e.corner,
                error_px: e.error_px,
                large_tags: e.large_tags,
            })
            .collect()
    }

    /// Largest error (px).
    pub fn max(&self) -> f64 {
        self.errors
            .iter()
            .map(|e| e.error_px)
            .fold(0.0, crate::finite::max_or_nan)
    }
}

/// `count` random camera poses (current_from_board) around the desired pose
/// at `depth`: distance × [0.55, 1.4], rotation up to 35°, offsets up to
/// 0.25 d*; kept only when every board point is visible and at least
/// 20 px inside the image. Deterministic in `seed`.
pub fn random_poses(
    camera: &dyn CentralCamera,
    board: &Board,
    depth: f64,
    count: usize,
    seed: u64,
) -> Vec<Pose> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut poses = Vec::with_capacity(count);
    let mut attempts = 0;
    while poses.len() < count && attempts < 1000 * count {
        attempts += 1;
        let axis = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let Some(axis) = axis.try_normalize(1e-6) else {
            continue;
        };
        let angle = rng.random_range(0.0..35f64.to_radians());
        let distance = depth * rng.random_range(0.55..1.4);
        let offset = Vector3::new(
            rng.random_range(-0.25..0.25),
            rng.random_range(-0.25..0.25),
            0.0,
        ) * depth;
        let rotation = UnitQuaternion::from_rotation_matrix(&so3::exp(&(axis * angle)));
        let pose = Pose::from_parts(
            Translation3::from(offset + Vector3::new(0.0, 0.0, distance)),
            rotation,
        );
        let size = camera.size();
        let all_inside = board.points().iter().all(|p| {
            camera
                .project(&(pose * nalgebra::Point3::from(p.p_board)).coords)
                .is_ok_and(|px| size.border_distance(&px) > BORDER_MARGIN_PX)
        });
        if all_inside {
            poses.push(pose);
        }
    }
    poses
}

/// Why corners could not be measured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeasureError {
    /// The detector could not be built.
    #[error(transparent)]
    Detector(#[from] DetectorError),
    /// The renderer could not be built.
    #[error(transparent)]
    Renderer(#[from] crate::render::RendererError),
}

/// Measure corner errors over `poses` for each noise level and each
/// refinement, with `detector`'s other options, rendering with `renderer`
/// (its noise σ and seed replaced by each level's and `seed`) through a
/// camera that moves with `camera_velocity` while the shutter is open
/// (only motion blur sees it). The refinement lifts with the true camera
/// here: this measures the detector, not the calibration.
#[allow(clippy::too_many_arguments)]
pub fn measure(
    camera: &Camera,
    board: &Board,
    poses: &[Pose],
    noise_sigmas: &[f64],
    detector: &DetectorConfig,
    renderer: &RaycastConfig,
    camera_velocity: &nalgebra::Vector6<f64>,
    seed: u64,
) -> Result<Vec<AccuracyRun>, MeasureError> {
    let mut runs = Vec::new();
    for &sigma in noise_sigmas {
        let mut renderer = RaycastRenderer::new(
            camera.clone(),
            board,
            RaycastConfig {
                noise_sigma: sigma,
                seed,
                ..renderer.clone()
            },
        )?;
        let mut raw_detector = detector.build()?;
        let refinements = [CornerRefinement::None, CornerRefinement::GreatCircle];
        let mut per_refinement: Vec<AccuracyRun> = refinements
            .iter()
            .map(|&refinement| AccuracyRun {
                noise_sigma: sigma,
                refinement,
                errors: Vec::new(),
                missed: 0,
                render_ms: Vec::new(),
                detect_ms: Vec::new(),
            })
            .collect();
        for (index, pose) in poses.iter().enumerate() {
            let started = Instant::now();
            let image = renderer.render_moving(pose, camera_velocity);
            let render_ms = started.elapsed().as_secs_f64() * 1e3;
            let started = Instant::now();
            let detections = raw_detector.detect(&image);
            let raw_ms = started.elapsed().as_secs_f64() * 1e3;
            let truth: BTreeMap<PointName, _> = true_pixels(camera.as_ref(), board, pose)
                .into_iter()
                .map(|p| (p.name, p.pixel))
                .collect();
            let large_tags = board.tag_ids().all(|id| {
                let corner = |k| truth.get(&PointName::Corner(id, k));
                match (corner(0), corner(2), corner(1), corner(3)) {
                    (Some(a), Some(b), Some(c), Some(d)) => {
                        (a - b).norm().min((c - d).norm()) > LARGE_TAG_PX
                    }
                    _ => false,
                }
            });
            for run in per_refinement.iter_mut() {
                let started = Instant::now();
                let observation =
                    observe_tags(board, &detections, run.refinement, &image, camera.as_ref());
                run.render_ms.push(render_ms);
                run.detect_ms
                    .push(raw_ms + started.elapsed().as_secs_f64() * 1e3);
                let mut found = 0;
                for p in &observation.points {
                    let PointName::Corner(tag, corner) = p.name else {
                        continue;
                    };
                    let Some(exact) = truth.get(&p.name) else {
                        continue;
                    };
                    found += 1;
                    run.errors.push(CornerError {
                        pose: index,
                        tag,
                        corner,
                        error_px: (p.pixel - exact).norm(),
                        large_tags,
                    });
                }
                run.missed += 4 * board.tag_ids().count() - found;
            }
        }
        runs.extend(per_refinement);
    }
    Ok(runs)
}
