//! `vsphere simulate`: closed-loop runs of one scenario or of a folder of them, their logs, figures and summary table.

use super::{interrupt_flag, progress_bar, Failure};
use anyhow::Context;
use clap::Args;
use indicatif::ProgressBar;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use vsphere::config::{ConfigError, Scenario};
use vsphere::sim::{write_run, RunOptions, RunSummary};

#[derive(Args)]
pub struct SimulateArgs {
    /// The scenario file (datasets/scenarios/*.toml).
    #[arg(required_unless_present = "all", conflicts_with = "all")]
    scenario: Option<PathBuf>,
    /// Run every scenario (*.toml) in this folder, each into OUT/<name>.
    #[arg(long, value_name = "DIR")]
    all: Option<PathBuf>,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Override a scenario value, e.g. --set sim.tol=1e-8 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Write every rendered frame and its ground truth into OUT/frames/.
    #[arg(long)]
    save_frames: bool,
    /// Also write a video of the run (.mp4, .avi or .mkv): every iteration's
    /// image (a white frame for geometry runs) with the points seen, their
    /// desired positions and their trails drawn.
    #[arg(long, value_name = "RUN.mp4", conflicts_with = "all")]
    video: Option<PathBuf>,
    /// The video's frame rate.
    #[arg(long, value_name = "FPS", default_value_t = 25.0, requires = "video")]
    fps: f64,
}

pub fn simulate(args: SimulateArgs) -> Result<ExitCode, Failure> {
    match (&args.scenario, &args.all) {
        (Some(path), None) => {
            let scenario = Scenario::load(path, &args.overrides)?;
            let bar = progress_bar(scenario.sim.max_iterations as u64, &scenario.name);
            let options = RunOptions {
                save_frames: args.save_frames,
                interrupt: Some(interrupt_flag()),
                video: args.video.as_deref().map(|path| (path, args.fps)),
            };
            let summary = write_run(&scenario, &args.out, &bar, options)
                .with_context(|| format!("scenario {}", path.display()))
                .map_err(Failure::runtime)?;
            bar.finish_and_clear();
            print_summary(&summary, &args.out);
            if summary.is_fault() {
                return Err(Failure::runtime(anyhow::anyhow!(
                    "{}; logs and figures written so far are in {}",
                    summary.stop.message(),
                    args.out.display()
                )));
            }
            Ok(ExitCode::SUCCESS)
        }
        (None, Some(dir)) => simulate_all(
            dir,
            &args.out,
            &args.overrides,
            RunOptions {
                save_frames: args.save_frames,
                interrupt: Some(interrupt_flag()),
                video: None,
            },
        ),
        _ => Err(Failure {
            code: 2,
            error: anyhow::anyhow!("give either a SCENARIO file or --all DIR"),
        }),
    }
}

/// `yes`, `no`, or `-` when there is nothing to say.
pub fn yes_no(flag: Option<bool>) -> &'static str {
    match flag {
        Some(true) => "yes",
        Some(false) => "no",
        None => "-",
    }
}

pub fn print_summary(summary: &RunSummary, dir: &Path) {
    let fmt = |x: Option<f64>| x.map(|v| format!("{v:.3e}")).unwrap_or_else(|| "-".into());
    let status = match &summary.stop {
        vsphere::sim::Stop::Converged => "converged (‖e‖ < tol)",
        vsphere::sim::Stop::Settled { .. } => "settled at its noise floor",
        vsphere::sim::Stop::MaxIterations => "not converged, ‖e‖ still falling,",
        _ => "stopped",
    };
    println!(
        "{}: {} after {} iterations; ‖e‖ = {}, translation error {} m, rotation error {} deg, max |ω| = {:.3e} rad/s, every board point seen at every iteration: {}",
        summary.scenario,
        status,
        summary.iterations,
        fmt(summary.final_e_norm),
        fmt(summary.final_t_err_m),
        fmt(summary.final_r_err_deg),
        summary.max_abs_w,
        yes_no(summary.board_always_seen),
    );
    if let Some(floor) = &summary.floor {
        println!(
            "floor over the last {} iterations: median ‖e‖ = {:.3e}, mean translation error {:.3e} m, mean rotation error {:.3e} deg",
            floor.window, floor.e_norm_median, floor.t_err_m_mean, floor.r_err_deg_mean
        );
    }
    if summary.pair_predicted_iterations > 0 {
        println!(
            "in {} iterations P1 or P2 was not seen and its bearing was predicted through the homography",
            summary.pair_predicted_iterations
        );
    }
    println!("figures (PNG and SVG) and logs in {}", dir.display());
    if summary.dropped_duplicate_ids + summary.dropped_unknown_ids + summary.unrefined_tags > 0 {
        eprintln!(
            "warning: over the run, {} detections were dropped for duplicate ids, {} for ids not on the board, and {} tags kept unrefined corners",
            summary.dropped_duplicate_ids, summary.dropped_unknown_ids, summary.unrefined_tags
        );
    }
    if summary.raw_corners_poor_fit + summary.raw_corners_far_shift > 0 {
        eprintln!(
            "note: over the run, {} corners of refined tags were used as detected (a side off its great circle) and {} (refined beyond the shift bound)",
            summary.raw_corners_poor_fit, summary.raw_corners_far_shift
        );
    }
}

pub fn simulate_all(
    dir: &Path,
    out: &Path,
    overrides: &[String],
    options: RunOptions<'_>,
) -> Result<ExitCode, Failure> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| ConfigError::Read {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!(
                "{}: no scenario files (*.toml) in this folder",
                dir.display()
            ),
        });
    }
    // Validate every file before running any.
    let scenarios: Vec<Scenario> = paths
        .iter()
        .map(|p| Scenario::load(p, overrides))
        .collect::<Result<_, _>>()?;
    let bar = progress_bar(scenarios.len() as u64, "scenarios");
    let mut rows = Vec::new();
    let (mut faults, mut expected) = (0, 0);
    for scenario in &scenarios {
        bar.set_message(scenario.name.clone());
        let hidden = ProgressBar::hidden();
        match write_run(scenario, &out.join(&scenario.name), &hidden, options) {
            Ok(summary) => {
                let as_declared = summary.stop.is_expected(scenario.sim.expect);
                if summary.is_fault() && as_declared {
                    expected += 1;
                } else if summary.is_fault() {
                    faults += 1;
                }
                rows.push((summary, as_declared));
            }
            Err(e) => {
                // One scenario whose files cannot be written does not stop the others.
                bar.suspend(|| eprintln!("error: scenario {}: {e}", scenario.path.display()));
                faults += 1;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let width = rows
        .iter()
        .map(|(s, _)| s.scenario.len())
        .max()
        .unwrap_or(0)
        .max(26);
    println!(
        "{:<width$} {:<27} {:>6} {:>10} {:>10} {:>10} {:>10} {:>7}",
        "scenario", "status", "iters", "‖e‖", "t_err m", "r_err deg", "max|ω|", "all seen"
    );
    let fmt = |x: Option<f64>| x.map(|v| format!("{v:.2e}")).unwrap_or_else(|| "-".into());
    for (s, as_declared) in &rows {
        let status = if *as_declared {
            format!("{} (expected)", s.stop.name())
        } else {
            s.stop.name().to_string()
        };
        println!(
            "{:<width$} {:<27} {:>6} {:>10} {:>10} {:>10} {:>10.2e} {:>7}",
            s.scenario,
            status,
            s.iterations,
            fmt(s.final_e_norm),
            fmt(s.final_t_err_m),
            fmt(s.final_r_err_deg),
            s.max_abs_w,
            yes_no(s.board_always_seen)
        );
    }
    let names: Vec<String> = rows.iter().map(|(s, _)| s.scenario.clone()).collect();
    match vsphere::sim::write_distance_figure(out, &names) {
        Ok(files) if !files.is_empty() => println!(
            "logs and figures in {}/<scenario>/; distances to the goal per experiment in {}/distance_to_goal_*.png",
            out.display(),
            out.display()
        ),
        Ok(_) => println!("logs and figures in {}/<scenario>/", out.display()),
        Err(e) => eprintln!("warning: no comparison figure: {e}"),
    }
    if expected > 0 {
        println!(
            "{expected} scenarios ended in the fault their file declares ([sim] expect): a documented limitation, not a failure"
        );
    }
    if faults > 0 {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{faults} of {} scenarios stopped on a fault they do not declare (see their summary.json)",
            scenarios.len()
        )));
    }
    Ok(ExitCode::SUCCESS)
}
