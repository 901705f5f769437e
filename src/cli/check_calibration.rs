//! `vsphere check-calibration`: board views rendered with a scenario's
//! camera, calibrated, and servoed with the calibrated model.

use super::calibrate::{camera_json, usage};
use super::{progress_bar, Failure};
use super::{write_json, write_text};
use anyhow::Context;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::config::formats::CalibrationFormat;
use vsphere::config::Scenario;
use vsphere::shots::{self, CheckOptions};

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
        "truth": camera_json(report.truth.as_ref()),
        "vsphere": {"camera": camera_json(c.camera.as_ref()), "std_dev": c.std_dev,
                    "rms_px": c.rms_px, "views": c.views, "skipped": c.skipped},
        "opencv": match &report.opencv {
            Ok(o) => json!({"camera": camera_json(o.camera.as_ref()), "rms_px": o.rms_px, "used": o.used.len()}),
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
        c.camera.as_ref(),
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
        vsphere::config::save_calibration(
            o.camera.as_ref(),
            CalibrationFormat::Vsphere,
            &dir.join("calibration-opencv.toml"),
        )
        .map_err(Failure::runtime)?;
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
                if matches!(
                    report.servo.stop,
                    vsphere::sim::Stop::MaxIterations | vsphere::sim::Stop::Settled { .. }
                ) {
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
