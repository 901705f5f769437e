//! The `vsphere` command line: a thin layer over the library.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use vsphere::config::{ConfigError, Scenario};
use vsphere::sim::{write_run, RunOptions, RunSummary};

/// Visual servoing from the spherical projection of a set of points.
#[derive(Parser)]
#[command(name = "vsphere", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run closed-loop simulations and write logs and figures.
    Simulate(SimulateArgs),
}

#[derive(Args)]
struct SimulateArgs {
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
}

/// An error with the exit code it maps to: 2 for usage and configuration,
/// 1 for runtime failures.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl Failure {
    fn runtime(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: 1,
            error: error.into(),
        }
    }
}

impl From<ConfigError> for Failure {
    fn from(e: ConfigError) -> Self {
        Self {
            code: 2,
            error: e.into(),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("error: {}", error_chain(&failure.error));
            ExitCode::from(failure.code)
        }
    }
}

/// The error and its causes, outermost first, each once: library errors
/// that already quote their cause are not followed by it again.
fn error_chain(error: &anyhow::Error) -> String {
    let mut message = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if message.contains(&text) {
            continue;
        }
        if !message.is_empty() {
            message.push_str(": ");
        }
        message.push_str(&text);
    }
    message
}

fn run(cli: Cli) -> Result<ExitCode, Failure> {
    match cli.command {
        Command::Simulate(args) => simulate(args),
    }
}

fn progress_bar(len: u64, label: &str) -> ProgressBar {
    // indicatif draws to stderr and hides itself when stderr is not a terminal.
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>18} [{bar:40}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

fn simulate(args: SimulateArgs) -> Result<ExitCode, Failure> {
    match (&args.scenario, &args.all) {
        (Some(path), None) => {
            let scenario = Scenario::load(path, &args.overrides)?;
            let bar = progress_bar(scenario.sim.max_iterations as u64, &scenario.name);
            let options = RunOptions {
                save_frames: args.save_frames,
            };
            let summary = write_run(&scenario, &args.out, &bar, options)
                .with_context(|| format!("scenario {}", path.display()))
                .map_err(Failure::runtime)?;
            bar.finish_and_clear();
            print_summary(&summary, &args.out);
            if summary.is_fault() {
                return Err(Failure::runtime(anyhow::anyhow!(
                    "{}; logs and figures written so far are in {}",
                    stop_message(&summary),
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
            },
        ),
        _ => Err(Failure {
            code: 2,
            error: anyhow::anyhow!("give either a SCENARIO file or --all DIR"),
        }),
    }
}

fn stop_message(summary: &RunSummary) -> String {
    match &summary.stop {
        vsphere::sim::Stop::TargetLost { message, .. }
        | vsphere::sim::Stop::Failed { message, .. } => message.clone(),
        other => format!("{other:?}"),
    }
}

fn print_summary(summary: &RunSummary, dir: &Path) {
    let fmt = |x: Option<f64>| x.map(|v| format!("{v:.3e}")).unwrap_or_else(|| "-".into());
    println!(
        "{}: {} after {} iterations; ‖e‖ = {}, translation error {} m, rotation error {} deg, max |ω| = {:.3e} rad/s, board always in view: {}",
        summary.scenario,
        if summary.converged { "converged" } else { "not converged" },
        summary.iterations,
        fmt(summary.final_e_norm),
        fmt(summary.final_t_err_m),
        fmt(summary.final_r_err_deg),
        summary.max_abs_w,
        summary.board_always_in_view,
    );
    println!("figures (PNG and SVG) and logs in {}", dir.display());
}

fn simulate_all(
    dir: &Path,
    out: &Path,
    overrides: &[String],
    options: RunOptions,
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
    let mut faults = 0;
    for scenario in &scenarios {
        bar.set_message(scenario.name.clone());
        let hidden = ProgressBar::hidden();
        match write_run(scenario, &out.join(&scenario.name), &hidden, options) {
            Ok(summary) => {
                faults += usize::from(summary.is_fault());
                rows.push(summary);
            }
            Err(e) => {
                // One scenario that cannot start does not stop the others.
                bar.suspend(|| eprintln!("error: scenario {}: {e}", scenario.path.display()));
                faults += 1;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!(
        "{:<26} {:<15} {:>6} {:>10} {:>10} {:>10} {:>10} {:>7}",
        "scenario", "status", "iters", "‖e‖", "t_err m", "r_err deg", "max|ω|", "in view"
    );
    let fmt = |x: Option<f64>| x.map(|v| format!("{v:.2e}")).unwrap_or_else(|| "-".into());
    for s in &rows {
        let status = match &s.stop {
            vsphere::sim::Stop::Converged => "converged",
            vsphere::sim::Stop::MaxIterations => "max-iterations",
            vsphere::sim::Stop::TargetLost { .. } => "target-lost",
            vsphere::sim::Stop::Failed { .. } => "failed",
        };
        println!(
            "{:<26} {:<15} {:>6} {:>10} {:>10} {:>10} {:>10.2e} {:>7}",
            s.scenario,
            status,
            s.iterations,
            fmt(s.final_e_norm),
            fmt(s.final_t_err_m),
            fmt(s.final_r_err_deg),
            s.max_abs_w,
            s.board_always_in_view
        );
    }
    println!("logs and figures in {}/<scenario>/", out.display());
    if faults > 0 {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{faults} of {} scenarios stopped on a fault (see their summary.json)",
            scenarios.len()
        )));
    }
    Ok(ExitCode::SUCCESS)
}
