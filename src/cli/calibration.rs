//! `vsphere calibrate` and `vsphere check-calibration`.

use super::{create_parent, write_json, write_text};
use crate::{progress_bar, Failure};
use anyhow::Context;
use clap::{Args, ValueEnum};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::baseline::opencv_calibration;
use vsphere::calibrate::{CameraModel, SkippedView};
use vsphere::camera::ImageSize;
use vsphere::config::formats::CalibrationFormat;
use vsphere::config::Scenario;
use vsphere::shots::{self, CheckOptions, Shot};

/// The model to fit.
#[derive(Clone, Copy, ValueEnum)]
pub enum ModelArg {
    /// fu, fv, u0, v0 and ξ (the unified central model).
    Unified,
    /// fu, fv, u0, v0 with ξ = 0.
    Pinhole,
}

/// The calibration file format to write.
#[derive(Clone, Copy, ValueEnum)]
pub enum FormatArg {
    /// vsphere TOML (calib/*.toml).
    Vsphere,
    /// Kalibr camchain YAML.
    Kalibr,
    /// OpenCV omnidir FileStorage YAML.
    Opencv,
    /// basalt JSON (UCM).
    Basalt,
}

/// Which solver's result is written.
#[derive(Clone, Copy, ValueEnum)]
pub enum SolverArg {
    /// vsphere's: sphere-homography start, then Levenberg–Marquardt.
    Vsphere,
    /// OpenCV's omnidir::calibrate (unified) or calibrateCamera (pinhole).
    Opencv,
}

#[derive(Args)]
pub struct CalibrateArgs {
    /// A folder of board images, or a glob such as 'shots/*.png'.
    #[arg(long, value_name = "DIR_OR_GLOB")]
    images: String,
    /// The board file (datasets/boards/*.toml).
    #[arg(long, value_name = "BOARD.toml")]
    board: PathBuf,
    /// The model to fit.
    #[arg(long, value_enum, default_value = "unified")]
    model: ModelArg,
    /// The calibration file to write.
    #[arg(long, value_name = "CAL")]
    out: PathBuf,
    /// Its format.
    #[arg(long, value_enum, default_value = "vsphere")]
    format: FormatArg,
    /// The detector: a file with a [stages] table (a scenario works) or a
    /// [detector] table; with refine = "great-circle" the corners are
    /// refined through a first calibration and calibrated again.
    #[arg(long, value_name = "STAGES.toml")]
    config: Option<PathBuf>,
    /// Whose result is written; the other is printed beside it.
    #[arg(long, value_enum, default_value = "vsphere")]
    solver: SolverArg,
    /// Also write the full report (per view, σ, skipped views) as JSON.
    #[arg(long, value_name = "REPORT.json")]
    report: Option<PathBuf>,
}

#[derive(Args)]
pub struct CheckCalibrationArgs {
    /// The scenario: its true camera renders the views and observes the
    /// servo; its detector and stages are used.
    scenario: PathBuf,
    /// Board views to render and calibrate from.
    #[arg(long, default_value_t = 20)]
    views: usize,
    /// σ (grey levels) of the views' image noise.
    #[arg(long, default_value_t = 2.0)]
    noise: f64,
    /// Seed of the views' poses and noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder: report.md, report.json, calibration files, figures, servo/.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Override a scenario value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Also write the rendered views into OUT/views/ (input for `calibrate`).
    #[arg(long)]
    save_views: bool,
}

fn usage(error: anyhow::Error) -> Failure {
    Failure { code: 2, error }
}

fn format_of(arg: FormatArg) -> CalibrationFormat {
    match arg {
        FormatArg::Vsphere => CalibrationFormat::Vsphere,
        FormatArg::Kalibr => CalibrationFormat::Kalibr,
        FormatArg::Opencv => CalibrationFormat::OpenCv,
        FormatArg::Basalt => CalibrationFormat::Basalt,
    }
}

/// Read every image; the first readable one sets the size. Unreadable and
/// other-size images are skipped with the reason.
fn read_shots(pattern: &str) -> Result<(Vec<Shot>, ImageSize, Vec<SkippedView>), Failure> {
    let paths = vsphere::sequence::list_frames(pattern).map_err(|e| usage(e.into()))?;
    let mut shots = Vec::new();
    let mut skipped = Vec::new();
    let mut size: Option<ImageSize> = None;
    let bar = progress_bar(paths.len() as u64, "reading");
    for path in &paths {
        bar.inc(1);
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        match vsphere::sequence::read_grey(path) {
            Ok(image) => {
                let this = ImageSize {
                    width: image.width(),
                    height: image.height(),
                };
                let expected = *size.get_or_insert(this);
                if this != expected {
                    skipped.push(SkippedView {
                        name,
                        reason: format!(
                            "{}×{} px, but the first image is {}×{} px",
                            this.width, this.height, expected.width, expected.height
                        ),
                    });
                } else {
                    shots.push(Shot { name, image });
                }
            }
            Err(e) => skipped.push(SkippedView {
                name,
                reason: e.to_string(),
            }),
        }
    }
    bar.finish_and_clear();
    let Some(size) = size else {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{pattern}: none of the {} image(s) could be read: {}",
            paths.len(),
            skipped
                .iter()
                .map(|s| s.reason.as_str())
                .collect::<Vec<_>>()
                .join("; ")
        )));
    };
    Ok((shots, size, skipped))
}

fn params_json(p: &vsphere::camera::UnifiedParams) -> serde_json::Value {
    json!({"fu": p.fu, "fv": p.fv, "u0": p.u0, "v0": p.v0, "xi": p.xi,
           "width": p.width, "height": p.height})
}

pub fn calibrate(args: CalibrateArgs) -> Result<ExitCode, Failure> {
    let board = vsphere::config::load_board(&args.board)?;
    let stages = match &args.config {
        Some(path) => vsphere::config::load_stages(path)?,
        None => vsphere::pipeline::StagesConfig::default(),
    };
    let model = match args.model {
        ModelArg::Unified => CameraModel::Unified,
        ModelArg::Pinhole => CameraModel::Pinhole,
    };
    let (shots, size, mut unread) = read_shots(&args.images)?;
    let bar = progress_bar(1, "calibrating");
    let result = shots::calibrate_shots(&shots, &board, &stages.detector, model, size)
        .with_context(|| format!("calibrating from {}", args.images))
        .map_err(Failure::runtime)?;
    bar.finish_and_clear();
    let c = &result.calibration;
    let opencv = opencv_calibration::calibrate(&result.views, model, size);
    let mut skipped = c.skipped.clone();
    skipped.append(&mut unread);

    let p = c.camera.params();
    let s = c.std_dev;
    println!(
        "vsphere: {} of {} views used, RMS {:.4} px ({}; {} evaluations)",
        c.views.len(),
        shots.len() + skipped.len() - c.skipped.len(),
        c.rms_px,
        c.termination,
        c.evaluations
    );
    println!(
        "  fu = {:.4} ± {:.4} px, fv = {:.4} ± {:.4} px",
        p.fu, s.fu, p.fv, s.fv
    );
    println!(
        "  u0 = {:.4} ± {:.4} px, v0 = {:.4} ± {:.4} px",
        p.u0, s.u0, p.v0, s.v0
    );
    println!("  xi = {:.5} ± {:.5}", p.xi, s.xi);
    match &opencv {
        Ok(o) => println!(
            "OpenCV: {} views used, RMS {:.4} px: fu = {:.4}, fv = {:.4}, u0 = {:.4}, v0 = {:.4}, xi = {:.5}",
            o.used.len(),
            o.rms_px,
            o.params.fu,
            o.params.fv,
            o.params.u0,
            o.params.v0,
            o.params.xi
        ),
        Err(e) => println!("OpenCV: failed: {e}"),
    }
    println!("per view (px):");
    for v in &c.views {
        println!(
            "  {:<28} {:>3} points  RMS {:.4}",
            v.name, v.points, v.rms_px
        );
    }
    for k in &skipped {
        println!("  {:<28} skipped: {}", k.name, k.reason);
    }
    let camera = match args.solver {
        SolverArg::Vsphere => c.camera,
        SolverArg::Opencv => {
            let o = opencv.as_ref().map_err(|e| {
                Failure::runtime(anyhow::anyhow!("--solver opencv, but OpenCV failed: {e}"))
            })?;
            vsphere::camera::UnifiedCamera::new(o.params).map_err(Failure::runtime)?
        }
    };
    create_parent(&args.out)?;
    vsphere::config::save_calibration(&camera, format_of(args.format), &args.out)
        .map_err(Failure::runtime)?;
    println!("calibration written to {}", args.out.display());
    if let Some(path) = &args.report {
        let report = json!({
            "images": args.images,
            "model": model,
            "refined_corners": result.refined,
            "vsphere": {
                "camera": params_json(p),
                "std_dev": s,
                "rms_px": c.rms_px,
                "views": c.views,
                "termination": c.termination,
            },
            "skipped": skipped,
            "opencv": match &opencv {
                Ok(o) => json!({"camera": params_json(&o.params), "rms_px": o.rms_px,
                                "used": o.used.iter().map(|&i| result.views[i].name.clone()).collect::<Vec<_>>()}),
                Err(e) => json!({"error": e.to_string()}),
            },
        });
        write_json(path, &report)?;
        println!("report written to {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

pub fn check_calibration(args: CheckCalibrationArgs) -> Result<ExitCode, Failure> {
    if args.views < vsphere::calibrate::MIN_VIEWS {
        return Err(usage(anyhow::anyhow!(
            "--views {}: at least {} views are needed",
            args.views,
            vsphere::calibrate::MIN_VIEWS
        )));
    }
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        return Err(usage(anyhow::anyhow!(
            "--noise {}: expected a finite σ ≥ 0 grey levels",
            args.noise
        )));
    }
    let scenario = Scenario::load(&args.scenario, &args.overrides)?;
    let bar = progress_bar(scenario.sim.max_iterations as u64, &scenario.name);
    let options = CheckOptions {
        views: args.views,
        noise_sigma: args.noise,
        seed: args.seed,
        save_views: args.save_views,
    };
    let report = shots::check_calibration(&scenario, &options, &args.out, &bar)
        .with_context(|| format!("scenario {}", args.scenario.display()))
        .map_err(Failure::runtime)?;
    bar.finish_and_clear();
    let dir = &args.out;
    let markdown = report.markdown();
    write_text(&dir.join("report.md"), &markdown)?;
    let c = &report.calibration.calibration;
    let json = json!({
        "scenario": scenario.name,
        "views": args.views,
        "noise_sigma": args.noise,
        "truth": params_json(report.truth.params()),
        "vsphere": {"camera": params_json(c.camera.params()), "std_dev": c.std_dev,
                    "rms_px": c.rms_px, "views": c.views, "skipped": c.skipped},
        "opencv": match &report.opencv {
            Ok(o) => json!({"camera": params_json(&o.params), "rms_px": o.rms_px, "used": o.used.len()}),
            Err(e) => json!({"error": e}),
        },
        "parameters": report.rows.iter().map(|r| {
            let mut row = json!({
                "name": r.name, "truth": r.truth, "vsphere": r.vsphere, "std_dev": r.std_dev,
                "vsphere_error": r.vsphere_error(), "relative": r.relative, "target": r.target,
                "met": r.met()});
            // OpenCV's columns only where it ran: JSON carries no null.
            if let (Some(value), Some(error)) = (r.opencv, r.opencv_error()) {
                row["opencv"] = json!(value);
                row["opencv_error"] = json!(error);
            }
            row
        }).collect::<Vec<_>>(),
        "servo": report.servo,
        "passed": report.passed(),
    });
    write_json(&dir.join("report.json"), &json)?;
    vsphere::config::save_calibration(
        &c.camera,
        CalibrationFormat::Vsphere,
        &dir.join("calibration.toml"),
    )
    .map_err(Failure::runtime)?;
    let mut series = vec![(
        "vsphere".to_string(),
        c.residuals(&report.calibration.views),
    )];
    if let Ok(o) = &report.opencv {
        series.push(("OpenCV".to_string(), o.residuals.clone()));
        if let Ok(camera) = vsphere::camera::UnifiedCamera::new(o.params) {
            vsphere::config::save_calibration(
                &camera,
                CalibrationFormat::Vsphere,
                &dir.join("calibration-opencv.toml"),
            )
            .map_err(Failure::runtime)?;
        }
    }
    vsphere::plot::write_residual_figure(dir, &scenario.name, &series).map_err(
        |(path, message)| Failure::runtime(anyhow::anyhow!("{}: {message}", path.display())),
    )?;
    print!("{markdown}");
    println!("report, calibrations and figures in {}", dir.display());
    if !report.passed() {
        let missed: Vec<String> = report
            .rows
            .iter()
            .filter(|r| !r.met())
            .map(|r| r.name.to_string())
            .chain((!report.servo.converged).then(|| {
                if report.servo.stop == vsphere::sim::Stop::MaxIterations {
                    format!(
                        "servo convergence (‖e‖ < sim.tol = {} not reached in {} iterations; the scenario's observation noise keeps ‖e‖ above a small tol: use an -ideal scenario or a larger --set sim.tol=…)",
                        scenario.sim.tol, report.servo.iterations
                    )
                } else {
                    format!("servo convergence ({})", serde_json::to_string(&report.servo.stop).unwrap_or_default())
                }
            }))
            .collect();
        return Err(Failure::runtime(anyhow::anyhow!(
            "targets missed: {}",
            missed.join(", ")
        )));
    }
    Ok(ExitCode::SUCCESS)
}
