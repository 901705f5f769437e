//! `vsphere corners`: detected corners against ground truth over random poses.

use super::Failure;
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::config::Scenario;

#[derive(Args)]
pub struct CornersArgs {
    /// The scenario whose camera, board, desired depth and detector are used.
    scenario: PathBuf,
    /// Number of random poses.
    #[arg(long, default_value_t = 50)]
    poses: usize,
    /// Seed of the poses and of the image noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Image noise levels σ (grey levels), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0,2")]
    noise: Vec<f64>,
    /// Output folder: corners.csv, corner_accuracy.{png,svg}.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    #[command(flatten)]
    moving_with: super::MovingWith,
    /// Override a scenario value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

pub fn corners(args: CornersArgs) -> Result<ExitCode, Failure> {
    let scenario = Scenario::load(&args.scenario, &args.overrides)?;
    if args.poses == 0 || args.noise.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!("--poses must be ≥ 1 and every --noise σ a finite value ≥ 0"),
        });
    }
    let poses = vsphere::accuracy::random_poses(
        scenario.true_camera.as_ref(),
        &scenario.board,
        scenario.desired_depth,
        args.poses,
        args.seed,
    );
    let moving_with = args.moving_with.screw(nalgebra::Vector6::zeros())?;
    // The scenario's own renderer (its effects included) for an image
    // scenario; each noise level replaces its σ.
    let renderer = match &scenario.observer {
        vsphere::observe::ObserverConfig::Images {
            renderer: vsphere::render::RendererConfig::Raycast(config),
        } => config.clone(),
        _ => vsphere::render::RaycastConfig::default(),
    };
    let runs = vsphere::accuracy::measure(
        &scenario.true_camera,
        &scenario.board,
        &poses,
        &args.noise,
        &scenario.stages.detector,
        &renderer,
        &moving_with,
        args.seed,
    )
    .map_err(|e| match e {
        vsphere::accuracy::MeasureError::Renderer(e) => Failure {
            code: 2,
            error: anyhow::anyhow!("{}: {e}", args.scenario.display()),
        },
        other => Failure::runtime(other),
    })?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))
        .map_err(Failure::runtime)?;
    let rows: Vec<_> = runs.iter().flat_map(|run| run.rows()).collect();
    let csv_path = args.out.join("corners.csv");
    let text = vsphere::rows::csv_text(&csv_path, &rows).map_err(Failure::runtime)?;
    std::fs::write(&csv_path, text)
        .with_context(|| format!("cannot write {}", csv_path.display()))
        .map_err(Failure::runtime)?;
    vsphere::plot::write_corner_figure(&args.out, &scenario.name, &runs).map_err(|(path, m)| {
        Failure::runtime(anyhow::anyhow!("cannot draw {}: {m}", path.display()))
    })?;
    println!(
        "{}: {} random poses ({} camera), corners against ground truth",
        scenario.name,
        poses.len(),
        scenario.true_camera.model()
    );
    println!(
        "{:>6} {:<12} {:>9} {:>9} {:>16} {:>8} {:>10} {:>10}",
        "σ", "refine", "RMS px", "max px", "RMS large tags", "missed", "render ms", "detect ms"
    );
    let fmt = |x: Option<f64>| x.map(|v| format!("{v:.4}")).unwrap_or_else(|| "-".into());
    for run in &runs {
        println!(
            "{:>6} {:<12} {:>9} {:>9.4} {:>16} {:>8} {:>10} {:>10}",
            run.noise_sigma,
            format!("{:?}", run.refinement),
            fmt(run.rms(false)),
            run.max(),
            fmt(run.rms(true)),
            run.missed,
            fmt(vsphere::accuracy::AccuracyRun::median(&run.render_ms)),
            fmt(vsphere::accuracy::AccuracyRun::median(&run.detect_ms)),
        );
    }
    let size = scenario.true_camera.size();
    println!(
        "(times: medians per {}×{} frame, wall clock; detect ms includes the refinement)",
        size.width, size.height
    );
    println!(
        "corners.csv and corner_accuracy.{{png,svg}} in {}",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
