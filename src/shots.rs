//! Calibration shots: board views detected in images, calibrated with
//! [`crate::calibrate`], and the calibration-to-control check (render views
//! with the true camera, calibrate from them, servo with the result).
//!
//! Detection runs once per image. With the great-circle refinement
//! ([`crate::detect::CornerRefinement::GreatCircle`]), which lifts through a
//! camera, the first calibration uses the raw AprilTag corners; the corners
//! are then refined through that calibration and the camera is calibrated
//! again from them.

use crate::baseline::opencv_calibration::{self, OpenCvCalibration};
use crate::board::{Board, PointName};
use crate::calibrate::{
    calibrate, calibrate_from, calibration_poses, Calibration, CalibrationError,
    CalibrationOptions, CameraModel, Correspondence, View,
};
use crate::camera::{Camera, CentralCamera, ImageSize};
use crate::config::Scenario;
use crate::detect::{
    observe_tags, CornerRefinement, DetectorConfig, DetectorError, DropCounts, TagDetection,
};
use crate::observe::ObserverConfig;
use crate::render::{RaycastConfig, RaycastRenderer, Renderer, RendererConfig};
use crate::sim::{write_run, RunError, RunOptions, RunSummary};
use image::GrayImage;
use nalgebra::Point2;
use serde::Serialize;
use std::path::Path;

/// A named grey image.
pub struct Shot {
    /// Its name (file name, or `view-07` for a rendered one).
    pub name: String,
    /// The pixels.
    pub image: GrayImage,
}

/// Why a calibration from images failed.
#[derive(Debug, thiserror::Error)]
pub enum ShotError {
    /// The detector could not be built.
    #[error(transparent)]
    Detector(#[from] DetectorError),
    /// The calibration failed.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// The renderer could not be built.
    #[error(transparent)]
    Renderer(#[from] crate::render::RendererError),
    /// No image was given.
    #[error("no calibration image was given")]
    NoImages,
    /// The servo run failed to start or write.
    #[error("servo run: {0}")]
    Run(#[from] RunError),
    /// A rendered view could not be written.
    #[error("cannot write {path}: {message}")]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        message: String,
    },
}

/// A calibration from images, with the views it was computed from.
#[derive(Debug, Clone)]
pub struct ImageCalibration {
    /// The result.
    pub calibration: Calibration,
    /// The views of the final calibration (refined corners when refining).
    pub views: Vec<View>,
    /// Whether the corners were refined through a first calibration.
    pub refined: bool,
    /// What the refinement left as detected over every view, left out of
    /// the final calibration ([`crate::observe::Observation::raw`]), by
    /// reason ([`DropCounts::raw_corners`] corners in all).
    pub left_raw: DropCounts,
    /// The detector's settings as used ([`crate::detect::TagDetector::settings`]).
    pub detector: String,
}

fn view_from(board: &Board, name: &str, points: &[crate::observe::ImagePoint]) -> View {
    View {
        name: name.to_string(),
        points: points
            .iter()
            .filter_map(|p| {
                let b = board.point(p.name)?;
                // Tag centres come from AprilTag's homography, which is the
                // true centre only for ξ = 0: calibrate from corners.
                matches!(p.name, PointName::Corner(..)).then(|| Correspondence {
                    board: Point2::new(b.p_board.x, b.p_board.y),
                    pixel: p.pixel,
                })
            })
            .collect(),
    }
}

/// Detect the board in every shot and calibrate. `shots` must all have
/// `size`; skipped views (too few tags, no pose) are reported in the result.
pub fn calibrate_shots(
    shots: &[Shot],
    board: &Board,
    detector: &DetectorConfig,
    model: CameraModel,
    size: ImageSize,
) -> Result<ImageCalibration, ShotError> {
    if shots.is_empty() {
        return Err(ShotError::NoImages);
    }
    let mut tag_detector = detector.build()?;
    let board_ids: Vec<u32> = board.tag_ids().collect();
    let detections: Vec<Vec<TagDetection>> = shots
        .iter()
        .map(|s| tag_detector.detect_board(&s.image, &board_ids))
        .collect();
    let options = CalibrationOptions { model, size };
    // observe_tags needs a camera only to refine; none is refined here.
    let placeholder =
        crate::camera::prototype("unified", size).ok_or(CalibrationError::UnknownModel {
            name: "unified".into(),
        })?;
    // The views, and how many points the refinement left as detected (left
    // out: a calibration from refined corners uses refined corners only).
    let views_with = |refinement: CornerRefinement, camera: &dyn CentralCamera| {
        let mut left_raw = DropCounts::default();
        let views: Vec<View> = shots
            .iter()
            .zip(&detections)
            .map(|(shot, found)| {
                let mut observation = observe_tags(board, found, refinement, &shot.image, camera);
                left_raw += observation.dropped;
                let raw = std::mem::take(&mut observation.raw);
                observation.points.retain(|p| !raw.contains(&p.name));
                view_from(board, &shot.name, &observation.points)
            })
            .collect();
        (views, left_raw)
    };
    let (raw, _) = views_with(CornerRefinement::None, placeholder.as_ref());
    let first = calibrate(&raw, &options)?;
    if detector.refinement() != CornerRefinement::GreatCircle {
        return Ok(ImageCalibration {
            calibration: first,
            views: raw,
            refined: false,
            left_raw: DropCounts::default(),
            detector: tag_detector.settings(),
        });
    }
    let (refined, left_raw) = views_with(CornerRefinement::GreatCircle, first.camera.as_ref());
    Ok(ImageCalibration {
        calibration: calibrate_from(&refined, &options, &first.camera)?,
        views: refined,
        refined: true,
        left_raw,
        detector: tag_detector.settings(),
    })
}

/// Options of [`check_calibration`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckOptions {
    /// Views rendered.
    pub views: usize,
    /// σ (grey levels) of their image noise.
    pub noise_sigma: f64,
    /// Seed of the poses and the noise.
    pub seed: u64,
    /// Also write the rendered views as `views/view-NN.png` in the output folder.
    pub save_views: bool,
}

/// One intrinsic: truth, estimates and errors.
#[derive(Debug, Clone, Serialize)]
pub struct ParameterRow {
    /// The parameter's name ([`crate::camera::Parameter::name`]).
    pub name: &'static str,
    /// The true value.
    pub truth: f64,
    /// vsphere's estimate.
    pub vsphere: f64,
    /// Its standard deviation.
    pub std_dev: f64,
    /// OpenCV's estimate, when it ran.
    pub opencv: Option<f64>,
    /// The target, as a bound on the error (relative for focal lengths).
    pub target: f64,
    /// Whether the error is relative (focal lengths) or absolute.
    pub relative: bool,
}

impl ParameterRow {
    fn error(&self, value: f64) -> f64 {
        let e = (value - self.truth).abs();
        if self.relative {
            e / self.truth.abs()
        } else {
            e
        }
    }

    /// vsphere's error (relative or absolute, as the target).
    pub fn vsphere_error(&self) -> f64 {
        self.error(self.vsphere)
    }

    /// OpenCV's error, when it ran.
    pub fn opencv_error(&self) -> Option<f64> {
        self.opencv.map(|v| self.error(v))
    }

    /// Whether vsphere meets the target.
    pub fn met(&self) -> bool {
        self.vsphere_error() < self.target
    }
}

/// What [`check_calibration`] found.
#[derive(Debug, Clone)]
pub struct CheckReport {
    /// The camera the views were rendered with.
    pub truth: Camera,
    /// vsphere's calibration.
    pub calibration: ImageCalibration,
    /// OpenCV's, on the same corners, or why it failed.
    pub opencv: Result<OpenCvCalibration, String>,
    /// One row per intrinsic.
    pub rows: Vec<ParameterRow>,
    /// The servo run with the calibrated model controlling.
    pub servo: RunSummary,
}

impl CheckReport {
    /// Whether every parameter target is met and the servo converged.
    pub fn passed(&self) -> bool {
        self.rows.iter().all(ParameterRow::met) && self.servo.converged
    }

    /// The report as Markdown.
    pub fn markdown(&self) -> String {
        let c = &self.calibration.calibration;
        let mut s = String::new();
        s += &format!(
            "# check-calibration: {}\n\n{} views used, {} skipped; corners {}; RMS {:.4} px (vsphere)",
            self.servo.scenario,
            c.views.len(),
            c.skipped.len(),
            if !self.calibration.refined {
                "as detected".to_string()
            } else if self.calibration.left_raw.raw_corners() == 0 {
                "refined on the sphere".to_string()
            } else {
                format!(
                    "refined on the sphere, but {}, left out",
                    self.calibration.left_raw.describe_raw_corners()
                )
            },
            c.rms_px,
        );
        match &self.opencv {
            Ok(o) => {
                s += &format!(
                    ", {:.4} px (OpenCV, {} of {} views used)",
                    o.rms_px,
                    o.used.len(),
                    self.calibration.views.len()
                );
                if let Some(why) = &o.held_back {
                    s += &format!("; not given to OpenCV: {why}");
                }
                if o.used.len() < c.views.len() {
                    s += &format!(
                        "\n\n**OpenCV used {} of the {} views vsphere used: its estimate rests on fewer views.**",
                        o.used.len(),
                        c.views.len()
                    );
                }
                s += "\n\n";
            }
            Err(e) => s += &format!("; OpenCV failed: {e}\n\n"),
        }
        s += "| parameter | truth | vsphere | σ | error | OpenCV | error | target | met |\n";
        s += "|---|---|---|---|---|---|---|---|---|\n";
        for r in &self.rows {
            let show = |e: f64| {
                if r.relative {
                    format!("{:.3}%", 100.0 * e)
                } else {
                    format!("{e:.4}")
                }
            };
            s += &format!(
                "| {} | {} | {:.4} | {:.2e} | {} | {} | {} | {} | {} |\n",
                r.name,
                r.truth,
                r.vsphere,
                r.std_dev,
                show(r.vsphere_error()),
                r.opencv.map_or("—".into(), |v| format!("{v:.4}")),
                r.opencv_error().map_or("—".into(), show),
                if r.relative {
                    format!("< {}%", 100.0 * r.target)
                } else {
                    format!("< {:.3e}", r.target)
                },
                if r.met() { "yes" } else { "**no**" },
            );
        }
        let v = &self.servo;
        s += &format!(
            "\nServo with the calibrated model: {} after {} iterations, ‖e‖ = {}, final pose error {} m, {}°\n",
            if v.converged { "converged" } else { "did not converge" },
            v.iterations,
            v.final_e_norm.map_or("—".into(), |e| format!("{e:.3e}")),
            v.final_t_err_m.map_or("—".into(), |e| format!("{e:.3e}")),
            v.final_r_err_deg.map_or("—".into(), |e| format!("{e:.3e}")),
        );
        if !c.skipped.is_empty() {
            s += "\nSkipped views:\n";
            for k in &c.skipped {
                s += &format!("- {}: {}\n", k.name, k.reason);
            }
        }
        s
    }
}

/// Relative focal error allowed, for every model.
const FOCAL_TARGET: f64 = 0.002;
/// Principal point error allowed (px).
const CENTRE_TARGET_PX: f64 = 1.0;
/// ξ error allowed for the unified models.
const XI_TARGET: f64 = 0.01;
/// Any other parameter: within this many of its standard deviations.
const OTHER_TARGET_SIGMAS: f64 = 3.0;

/// One row per calibrated (not held) parameter of `truth`, with its target:
/// the focal lengths relative ([`FOCAL_TARGET`]), the principal point
/// within [`CENTRE_TARGET_PX`], the unified models' ξ within [`XI_TARGET`],
/// every other parameter within [`OTHER_TARGET_SIGMAS`] σ.
fn parameter_rows(
    truth: &dyn CentralCamera,
    calibration: &Calibration,
    opencv: Option<&OpenCvCalibration>,
    model: CameraModel,
) -> Vec<ParameterRow> {
    let ours = calibration.camera.values();
    let theirs = opencv
        .filter(|o| o.camera.model() == truth.model())
        .map(|o| o.camera.values());
    truth
        .parameters()
        .iter()
        .zip(truth.values())
        .enumerate()
        .filter(|(_, (p, _))| {
            !matches!(p.start, crate::camera::Start::Held(_)) && !model.held.contains(&p.name)
        })
        .map(|(i, (p, value))| {
            let std_dev = calibration.std_dev.get(p.name);
            let (target, relative) = match p.start {
                crate::camera::Start::Focal => (FOCAL_TARGET, true),
                crate::camera::Start::CentreU | crate::camera::Start::CentreV => {
                    (CENTRE_TARGET_PX, false)
                }
                _ if p.name == "xi" && truth.model().starts_with("unified") => (XI_TARGET, false),
                _ => (OTHER_TARGET_SIGMAS * std_dev, false),
            };
            ParameterRow {
                name: p.name,
                truth: value,
                vsphere: ours[i],
                std_dev,
                opencv: theirs.as_ref().map(|t| t[i]),
                target,
                relative,
            }
        })
        .collect()
}

/// Render `options.views` views of the scenario's board with its true
/// camera (with its renderer settings and `options.noise_sigma`), calibrate
/// (the model is pinhole when the true ξ is 0, unified otherwise), cross-check
/// with OpenCV on the same corners, then run the scenario into `dir` with the
/// calibrated model controlling and the true camera observing.
pub fn check_calibration(
    scenario: &Scenario,
    options: &CheckOptions,
    dir: &Path,
    progress: &indicatif::ProgressBar,
) -> Result<CheckReport, ShotError> {
    let truth = scenario.true_camera.clone();
    let raycast = match &scenario.observer {
        ObserverConfig::Images {
            renderer: RendererConfig::Raycast(config),
        } => config.clone(),
        ObserverConfig::Projection { .. } => RaycastConfig::default(),
    };
    let mut renderer = RaycastRenderer::new(
        truth.clone(),
        &scenario.board,
        RaycastConfig {
            noise_sigma: options.noise_sigma,
            seed: options.seed,
            ..raycast
        },
    )?;
    let poses = calibration_poses(truth.as_ref(), &scenario.board, options.views, options.seed);
    let shots: Vec<Shot> = poses
        .iter()
        .enumerate()
        .map(|(i, pose)| Shot {
            name: format!("view-{i:02}"),
            image: renderer.render(pose),
        })
        .collect();
    if options.save_views {
        let views = dir.join("views");
        std::fs::create_dir_all(&views).map_err(|e| ShotError::Write {
            path: views.clone(),
            message: e.to_string(),
        })?;
        for shot in &shots {
            let path = views.join(format!("{}.png", shot.name));
            shot.image.save(&path).map_err(|e| ShotError::Write {
                path: path.clone(),
                message: e.to_string(),
            })?;
        }
    }
    let model = CameraModel::of(truth.as_ref());
    let size = truth.size();
    let calibration = calibrate_shots(
        &shots,
        &scenario.board,
        &scenario.stages.detector,
        model,
        size,
    )?;
    let opencv = opencv_calibration::calibrate(
        &calibration.views,
        model,
        size,
        Some(calibration.calibration.camera.as_ref()),
    )
    .map_err(|e| e.to_string());
    let rows = parameter_rows(
        truth.as_ref(),
        &calibration.calibration,
        opencv.as_ref().ok(),
        model,
    );
    let mut servo_scenario = scenario.clone();
    servo_scenario.controller_camera = calibration.calibration.camera.clone();
    let servo = write_run(
        &servo_scenario,
        &dir.join("servo"),
        progress,
        RunOptions::default(),
    )?;
    Ok(CheckReport {
        truth,
        calibration,
        opencv,
        rows,
        servo,
    })
}
