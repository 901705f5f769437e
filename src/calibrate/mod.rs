//! Calibration of any camera model ([`crate::camera`]) from views of a
//! planar board.
//!
//! The solver is pure Rust and sees only the camera trait: an initial guess
//! from a search over the focal length and the model's shape parameter
//! (ξ or α; distortion at 0), scored by poses from homographies estimated
//! on the sphere (`init.rs`), then Levenberg–Marquardt (the
//! `levenberg-marquardt` crate) on the reprojection error of every view,
//! intrinsics and poses together, with the camera's analytic Jacobians
//! (`bundle.rs`). OpenCV's calibrations are the cross-checks
//! (`crate::baseline::opencv_calibration`).
//!
//! Each view's pose is `camera_from_board`
//! ([`crate::conventions::frames`]); pixels follow
//! [`crate::conventions::pixel_centre`]. The skew is held at 0.

mod bundle;
mod init;
mod poses;

pub use poses::calibration_poses;

use crate::camera::{Camera, CentralCamera, ImageSize, InvalidCameraParameter, Pixel, MODELS};
use crate::geometry::{so3, Pose};
use nalgebra::{DMatrix, DVector, Point2, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::Serialize;

/// Fewest board points a view needs to count.
pub const MIN_POINTS_PER_VIEW: usize = 8;
/// Fewest usable views: five intrinsics need three views of a plane (Zhang).
pub const MIN_VIEWS: usize = 3;

/// Which model is fitted: a camera model ([`crate::camera::MODELS`]) and
/// the parameters held at 0 besides those its parameters hold
/// ([`crate::camera::Start::Held`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CameraModel {
    /// The camera model's name.
    pub name: &'static str,
    /// Parameters held at 0.
    pub held: &'static [&'static str],
}

impl CameraModel {
    /// The unified model: fu, fv, u0, v0 and ξ.
    pub const UNIFIED: CameraModel = CameraModel {
        name: "unified",
        held: &[],
    };
    /// The unified model with ξ held at 0: a distortion-free pinhole.
    pub const PINHOLE: CameraModel = CameraModel {
        name: "unified",
        held: &["xi"],
    };

    /// The model called `name`: `pinhole`, or one of
    /// [`crate::camera::MODELS`].
    pub fn from_name(name: &str) -> Option<CameraModel> {
        if name == "pinhole" {
            return Some(Self::PINHOLE);
        }
        MODELS
            .iter()
            .find(|m| **m == name)
            .map(|&name| CameraModel { name, held: &[] })
    }

    /// Every name [`CameraModel::from_name`] takes.
    pub fn names() -> Vec<&'static str> {
        std::iter::once("pinhole").chain(MODELS).collect()
    }

    /// Its name as given to [`CameraModel::from_name`].
    pub fn label(&self) -> &'static str {
        if *self == Self::PINHOLE {
            "pinhole"
        } else {
            self.name
        }
    }

    /// The model a camera is calibrated with: its own, ξ held at 0 for a
    /// unified camera with ξ = 0.
    pub fn of(camera: &dyn CentralCamera) -> CameraModel {
        let model = CameraModel::from_name(camera.model()).unwrap_or(Self::UNIFIED);
        let xi_zero = camera
            .parameters()
            .iter()
            .zip(camera.values())
            .any(|(p, v)| p.name == "xi" && v == 0.0);
        if model == Self::UNIFIED && xi_zero {
            Self::PINHOLE
        } else {
            model
        }
    }
}

impl Serialize for CameraModel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.label())
    }
}

/// One board point seen in one view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correspondence {
    /// Its board coordinates (m) on the plane z = 0.
    pub board: Point2<f64>,
    /// Where it was detected.
    pub pixel: Pixel,
}

/// The board points seen in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// The image's name, for reports.
    pub name: String,
    /// Its correspondences.
    pub points: Vec<Correspondence>,
}

impl View {
    /// Detected minus reprojected pixel (px) of each point, through
    /// `camera` at `camera_from_board`; None for a point that does not
    /// project. The one reprojection every report and cost uses.
    pub fn residuals<'a>(
        &'a self,
        camera: &'a dyn CentralCamera,
        camera_from_board: &'a Pose,
    ) -> impl Iterator<Item = Option<nalgebra::Vector2<f64>>> + 'a {
        self.points.iter().map(move |c| {
            let p = camera_from_board * nalgebra::Point3::new(c.board.x, c.board.y, 0.0);
            camera.project(&p.coords).ok().map(|px| c.pixel - px)
        })
    }
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationOptions {
    /// The model fitted.
    pub model: CameraModel,
    /// Image size of every view.
    pub size: ImageSize,
}

/// A view left out, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkippedView {
    /// The view's name.
    pub name: String,
    /// Why it was left out.
    pub reason: String,
}

/// One view's share of the result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewReport {
    /// The view's name.
    pub name: String,
    /// Points used.
    pub points: usize,
    /// RMS reprojection error (px).
    pub rms_px: f64,
    /// camera_from_board: translation (m).
    pub t: [f64; 3],
    /// camera_from_board: rotation θu (rad, [`crate::conventions::theta_u_sign`]).
    pub theta_u: [f64; 3],
}

/// One standard deviation of each intrinsic, from the Gauss–Newton
/// covariance σ² (JᵀJ)⁻¹ at the solution, σ² = ‖r‖² / (m − n); 0 for a
/// parameter held fixed. In the camera's parameter order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterStdDev(pub Vec<(&'static str, f64)>);

impl ParameterStdDev {
    /// σ of the parameter `name`, 0 when it was held or the model has none.
    pub fn get(&self, name: &str) -> f64 {
        self.0
            .iter()
            .find(|(n, _)| *n == name)
            .map_or(0.0, |(_, s)| *s)
    }
}

/// A map from parameter name to σ.
impl Serialize for ParameterStdDev {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (name, sd) in &self.0 {
            map.serialize_entry(name, sd)?;
        }
        map.end()
    }
}

/// The result of [`calibrate`].
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The calibrated camera.
    pub camera: Camera,
    /// The initial guess the kept solution started from.
    pub initial: Camera,
    /// Starts the solver ran from (one per searched shape whose poses
    /// exist, [`Calibration::initial`] the one with the lowest final cost).
    pub starts: usize,
    /// Standard deviations of the intrinsics.
    pub std_dev: ParameterStdDev,
    /// RMS reprojection error over all points (px).
    pub rms_px: f64,
    /// Views used, in input order.
    pub views: Vec<ViewReport>,
    /// Views left out, in input order.
    pub skipped: Vec<SkippedView>,
    /// How the solver stopped.
    pub termination: String,
    /// Residual evaluations the solver made.
    pub evaluations: usize,
}

impl Calibration {
    /// Detected minus reprojected pixel (px) of every point of the used
    /// views among `views` (matched by name).
    pub fn residuals(&self, views: &[View]) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for (report, pose) in self.views.iter().zip(self.poses()) {
            let Some(view) = views.iter().find(|v| v.name == report.name) else {
                continue;
            };
            out.extend(
                view.residuals(self.camera.as_ref(), &pose)
                    .flatten()
                    .map(|r| (r.x, r.y)),
            );
        }
        out
    }

    /// Each used view's camera_from_board pose.
    pub fn poses(&self) -> Vec<Pose> {
        self.views
            .iter()
            .map(|v| pose_from_parts(&Vector3::from(v.theta_u), &Vector3::from(v.t)))
            .collect()
    }
}

/// Why no calibration was computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Too few views were usable.
    #[error("{used} usable view(s), but a calibration needs at least {needed}: {skipped}")]
    TooFewViews {
        /// Views usable.
        used: usize,
        /// Views needed.
        needed: usize,
        /// Why the others were left out, one clause per view.
        skipped: String,
    },
    /// A board point does not lie on z = 0, or a value is not finite.
    #[error("view `{view}`, point {index}: {what}")]
    BadInput {
        /// The view.
        view: String,
        /// The point's index in the view.
        index: usize,
        /// What is wrong with it.
        what: String,
    },
    /// The solver failed.
    #[error("the least-squares solver stopped without a solution: {reason}")]
    Solver {
        /// The solver's termination reason.
        reason: String,
    },
    /// The solution is not a valid camera.
    #[error("the solution is not a valid camera: {0}")]
    InvalidCamera(#[from] InvalidCameraParameter),
    /// The model is not one of [`crate::camera::MODELS`].
    #[error("camera model `{name}` is unknown: expected one of {}", CameraModel::names().join(", "))]
    UnknownModel {
        /// The name given.
        name: String,
    },
    /// [`calibrate_from`] was given a start of another model.
    #[error("the start is a `{start}` camera, but the model to fit is `{model}`")]
    StartOfAnotherModel {
        /// The start's model.
        start: String,
        /// The model to fit.
        model: String,
    },
    /// JᵀJ is singular: the views do not determine the parameters.
    #[error("the views do not determine the parameters (JᵀJ is singular); add views with more varied tilt")]
    Undetermined,
}

/// camera_from_board from (θu, t).
pub(crate) fn pose_from_parts(theta_u: &Vector3<f64>, t: &Vector3<f64>) -> Pose {
    Pose::from_parts(
        Translation3::from(*t),
        UnitQuaternion::from_rotation_matrix(&so3::exp(theta_u)),
    )
}

/// Calibrate from `views`: views with fewer than [`MIN_POINTS_PER_VIEW`]
/// points, or whose initial pose cannot be recovered, are skipped and
/// reported; at least [`MIN_VIEWS`] must remain. The start needs no hint:
/// the solver runs from the best focal length of every searched shape
/// ([`crate::camera::Start::Search`]) and keeps the lowest cost.
pub fn calibrate(
    views: &[View],
    options: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    calibrate_with(views, options, None)
}

/// [`calibrate`] from one start, `start` (of `options.model`'s model),
/// instead of the search: for views close to an earlier calibration's,
/// such as the same views with refined corners.
pub fn calibrate_from(
    views: &[View],
    options: &CalibrationOptions,
    start: &Camera,
) -> Result<Calibration, CalibrationError> {
    calibrate_with(views, options, Some(start))
}

fn calibrate_with(
    views: &[View],
    options: &CalibrationOptions,
    start: Option<&Camera>,
) -> Result<Calibration, CalibrationError> {
    for view in views {
        for (index, c) in view.points.iter().enumerate() {
            let finite = [c.board.x, c.board.y, c.pixel.x, c.pixel.y]
                .iter()
                .all(|v| v.is_finite());
            if !finite {
                return Err(CalibrationError::BadInput {
                    view: view.name.clone(),
                    index,
                    what: format!(
                        "board ({}, {}) ↔ pixel ({}, {}) is not finite",
                        c.board.x, c.board.y, c.pixel.x, c.pixel.y
                    ),
                });
            }
        }
    }
    let mut skipped = Vec::new();
    let mut candidates = Vec::new();
    for view in views {
        if view.points.len() < MIN_POINTS_PER_VIEW {
            skipped.push(SkippedView {
                name: view.name.clone(),
                reason: format!(
                    "{} board point(s) seen, {MIN_POINTS_PER_VIEW} needed",
                    view.points.len()
                ),
            });
        } else {
            candidates.push(view);
        }
    }
    let too_few = |used: usize, skipped: &[SkippedView]| CalibrationError::TooFewViews {
        used,
        needed: MIN_VIEWS,
        skipped: if skipped.is_empty() {
            "no view was skipped".into()
        } else {
            skipped
                .iter()
                .map(|s| format!("`{}`: {}", s.name, s.reason))
                .collect::<Vec<_>>()
                .join("; ")
        },
    };
    if candidates.len() < MIN_VIEWS {
        return Err(too_few(candidates.len(), &skipped));
    }
    let guesses = match start {
        Some(camera) if camera.model() == options.model.name => {
            vec![init::InitialGuess::from_camera(camera.clone(), &candidates)]
        }
        Some(camera) => {
            return Err(CalibrationError::StartOfAnotherModel {
                start: camera.model().to_string(),
                model: options.model.name.to_string(),
            })
        }
        None => init::initial_guesses(&candidates, options).ok_or_else(|| {
            CalibrationError::UnknownModel {
                name: options.model.name.to_string(),
            }
        })?,
    };
    let guess = &guesses[0];
    let mut used = Vec::new();
    let mut poses = Vec::new();
    for (view, pose) in candidates.iter().zip(&guess.poses) {
        match pose {
            Ok(pose) => {
                used.push(*view);
                poses.push(*pose);
            }
            Err(reason) => skipped.push(SkippedView {
                name: view.name.clone(),
                reason: reason.clone(),
            }),
        }
    }
    if used.len() < MIN_VIEWS {
        return Err(too_few(used.len(), &skipped));
    }
    // Keep the skipped list in input order.
    skipped.sort_by_key(|s| views.iter().position(|v| v.name == s.name));

    // The best start first; every other one whose poses exist for the same
    // views runs too, and the lowest cost wins (by more than rounding, so
    // that a single-minimum model keeps the best start's answer exactly).
    let first = bundle::solve(&used, options, &guess.camera, &poses)?;
    let first_cost = bundle::cost(&used, first.camera.as_ref(), &first.poses);
    // The other starts, in parallel; the ones without a pose for every
    // used view are not run.
    let others: Vec<(usize, Option<(f64, bundle::Solution)>)> = guesses[1..]
        .par_iter()
        .enumerate()
        .filter_map(|(i, other)| {
            let poses: Option<Vec<Pose>> = candidates
                .iter()
                .zip(&other.poses)
                .filter(|(view, _)| used.iter().any(|u| std::ptr::eq(*u, **view)))
                .map(|(_, pose)| pose.as_ref().ok().copied())
                .collect();
            let poses = poses?;
            let solution = bundle::solve(&used, options, &other.camera, &poses).ok();
            Some((
                i + 1,
                solution.map(|s| (bundle::cost(&used, s.camera.as_ref(), &s.poses), s)),
            ))
        })
        .collect();
    let starts = 1 + others.len();
    let mut best = (first_cost, first, 0);
    for (i, solution) in others {
        if let Some((cost, solution)) = solution {
            if cost < best.0 * (1.0 - 1e-9) {
                best = (cost, solution, i);
            }
        }
    }
    let (_, best, from) = best;
    let initial = guesses[from].camera.clone();
    let solution = best;
    let camera = solution.camera;
    let (rms_px, per_view) = bundle::reprojection_rms(&used, camera.as_ref(), &solution.poses);
    let views = used
        .iter()
        .zip(&solution.poses)
        .zip(per_view)
        .map(|((view, pose), rms)| ViewReport {
            name: view.name.clone(),
            points: view.points.len(),
            rms_px: rms,
            t: pose.translation.vector.into(),
            theta_u: so3::log(&pose.rotation.to_rotation_matrix()).into(),
        })
        .collect();
    Ok(Calibration {
        camera,
        initial,
        starts,
        std_dev: solution.std_dev,
        rms_px,
        views,
        skipped,
        termination: solution.termination,
        evaluations: solution.evaluations,
    })
}

/// σ (JᵀJ)⁻¹ diagonal: the standard deviations of every parameter.
pub(crate) fn std_devs(
    jacobian: &DMatrix<f64>,
    residuals: &DVector<f64>,
) -> Result<DVector<f64>, CalibrationError> {
    let (m, n) = jacobian.shape();
    let dof = m.saturating_sub(n).max(1) as f64;
    let sigma2 = residuals.norm_squared() / dof;
    let normal = jacobian.transpose() * jacobian;
    let inverse = normal
        .cholesky()
        .ok_or(CalibrationError::Undetermined)?
        .inverse();
    Ok(inverse.diagonal().map(|v| (sigma2 * v.max(0.0)).sqrt()))
}

#[cfg(test)]
pub(crate) mod synthetic;

#[cfg(test)]
mod tests {
    use super::synthetic::{noisy_views, paper_views};
    use super::*;
    use crate::camera::CentralCamera;
    use crate::testing::camera;

    fn relative(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    fn options(model: CameraModel, camera: &dyn CentralCamera) -> CalibrationOptions {
        CalibrationOptions {
            model,
            size: camera.size(),
        }
    }

    /// Regression: exact views of the shipped double-sphere lens used to
    /// calibrate to f = 357.2, ξ = 0.248, α = 0.716 (0.078 px RMS, a true
    /// local minimum) from the single best start; every searched shape now
    /// runs and the lowest cost wins.
    #[test]
    fn the_double_sphere_calibrates_to_its_global_minimum() {
        let truth = crate::camera::CameraConfig::DoubleSphere(crate::camera::DoubleSphereParams {
            fu: 230.0,
            fv: 230.0,
            u0: 652.0,
            v0: 511.0,
            xi: -0.2,
            alpha: 0.59,
            width: 1304,
            height: 1022,
        })
        .build()
        .unwrap();
        let views = paper_views(truth.as_ref(), 20, 7);
        let result = calibrate(
            &views,
            &options(CameraModel::of(truth.as_ref()), truth.as_ref()),
        )
        .unwrap();
        for (got, want) in result.camera.values().iter().zip(truth.values()) {
            assert!(
                (got - want).abs() < 1e-8 * want.abs().max(1.0),
                "{:?}",
                result.camera.values()
            );
        }
        assert!(result.rms_px < 1e-9, "{}", result.rms_px);
        assert!(result.starts > 1);
    }

    #[test]
    fn exact_views_give_the_camera_back_for_each_model() {
        let mut cases: Vec<(Camera, CameraModel)> = vec![
            (camera(0.0, 900.0), CameraModel::PINHOLE),
            (camera(0.0, 900.0), CameraModel::UNIFIED),
            (camera(1.0, 303.0), CameraModel::UNIFIED),
            (camera(0.6, 500.0), CameraModel::UNIFIED),
        ];
        for c in crate::camera::conformance::examples() {
            // The skew is held at 0 by calibration.
            let values: Vec<f64> = c
                .parameters()
                .iter()
                .zip(c.values())
                .map(|(p, v)| if p.name == "skew" { 0.0 } else { v })
                .collect();
            let c = c.with_values(&values).unwrap();
            let model = CameraModel::of(c.as_ref());
            cases.push((c, model));
        }
        for (truth, model) in cases {
            let views = paper_views(truth.as_ref(), 15, 3);
            let result = calibrate(&views, &options(model, truth.as_ref())).unwrap();
            let name = truth.model();
            assert_eq!(result.camera.model(), name);
            for ((p, got), want) in truth
                .parameters()
                .iter()
                .zip(result.camera.values())
                .zip(truth.values())
            {
                let tolerance = match p.name {
                    "fu" | "fv" => 1e-6 * want,
                    "u0" | "v0" => 1e-4,
                    _ => 1e-6,
                };
                assert!(
                    (got - want).abs() < tolerance,
                    "{name} {}: {} = {got}, truth {want}",
                    model.label(),
                    p.name
                );
            }
            assert!(result.rms_px < 1e-5, "{name}: rms {}", result.rms_px);
            assert_eq!(result.views.len(), 15, "{name}: {:?}", result.skipped);
        }
    }

    #[test]
    fn noisy_views_land_within_a_few_standard_deviations() {
        for truth in [camera(0.0, 900.0), camera(1.0, 303.0)] {
            let views = noisy_views(&paper_views(truth.as_ref(), 20, 5), 0.3, 11);
            let result = calibrate(&views, &options(CameraModel::UNIFIED, truth.as_ref())).unwrap();
            // Gaussian noise σ = 0.3 px per axis: RMS distance ≈ 0.3·√2.
            assert!(
                (result.rms_px - 0.3 * 2f64.sqrt()).abs() < 0.1,
                "rms {}",
                result.rms_px
            );
            for ((p, got), want) in truth
                .parameters()
                .iter()
                .zip(result.camera.values())
                .zip(truth.values())
            {
                let sd = result.std_dev.get(p.name);
                if p.name == "skew" {
                    assert_eq!((got, sd), (0.0, 0.0));
                    continue;
                }
                if p.name == "xi" && want == 0.0 && got == 0.0 {
                    // ξ held at its bound, the truth here.
                    continue;
                }
                assert!(sd > 0.0 && sd.is_finite(), "{}: σ {sd}", p.name);
                assert!(
                    (got - want).abs() < 5.0 * sd,
                    "{}: {got} vs {want}, σ {sd}",
                    p.name
                );
            }
            assert!(relative(result.camera.values()[0], truth.values()[0]) < 0.01);
        }
    }

    #[test]
    fn sparse_views_are_skipped_and_named() {
        let truth = camera(0.0, 900.0);
        let mut views = paper_views(truth.as_ref(), 5, 7);
        views[1].points.truncate(5);
        let result = calibrate(
            &views,
            &CalibrationOptions {
                model: CameraModel::PINHOLE,
                size: truth.size(),
            },
        )
        .unwrap();
        assert_eq!(result.views.len(), 4);
        assert_eq!(result.skipped.len(), 1);
        assert_eq!(result.skipped[0].name, views[1].name);
        assert!(result.skipped[0].reason.contains("5 board point(s)"));
    }

    #[test]
    fn too_few_views_is_an_error_listing_why() {
        let truth = camera(0.0, 900.0);
        let mut views = paper_views(truth.as_ref(), 3, 7);
        views[2].points.clear();
        let err = calibrate(
            &views,
            &CalibrationOptions {
                model: CameraModel::PINHOLE,
                size: truth.size(),
            },
        )
        .unwrap_err();
        let text = err.to_string();
        assert!(
            matches!(err, CalibrationError::TooFewViews { used: 2, .. }),
            "{text}"
        );
        assert!(text.contains(&views[2].name), "{text}");
    }

    #[test]
    fn non_finite_input_is_rejected_with_its_place() {
        let truth = camera(0.0, 900.0);
        let mut views = paper_views(truth.as_ref(), 3, 7);
        views[0].points[4].pixel.x = f64::NAN;
        let err = calibrate(
            &views,
            &CalibrationOptions {
                model: CameraModel::PINHOLE,
                size: truth.size(),
            },
        )
        .unwrap_err();
        assert!(
            matches!(err, CalibrationError::BadInput { index: 4, .. }),
            "{err}"
        );
    }
}
