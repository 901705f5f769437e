//! `vsphere render`: one view of a scenario as an image with its ground truth.

use super::Failure;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::config::Scenario;

#[derive(Args)]
pub struct RenderArgs {
    /// The scenario file.
    scenario: PathBuf,
    /// Which pose: `desired` (the default), `start`, or `iter:N` (the pose
    /// of iteration N of the scenario's closed loop).
    #[arg(long, default_value = "desired")]
    pose: String,
    /// The image to write (PNG); the ground truth goes beside it as .json.
    #[arg(long, value_name = "IMG.png")]
    out: PathBuf,
    #[command(flatten)]
    moving_with: super::MovingWith,
    /// Override a scenario value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

pub fn render(args: RenderArgs) -> Result<ExitCode, Failure> {
    let scenario = Scenario::load(&args.scenario, &args.overrides)?;
    let usage = |message: String| Failure {
        code: 2,
        error: anyhow::anyhow!(message),
    };
    let named = vsphere::sim::named_pose(&scenario, &args.pose).map_err(|e| match e {
        vsphere::sim::NamedPoseError::Unknown(_) => usage(format!("--{e}")),
        run => Failure::runtime(run),
    })?;
    let (iteration, desired_from_current) = (named.iteration, named.desired_from_current);
    let moving_with = args.moving_with.screw(named.moving_with)?;
    let frame = vsphere::frames::render_view(&scenario, &desired_from_current, &moving_with)
        .map_err(|e| usage(format!("{}: {e}", args.scenario.display())))?;
    let current_from_board = desired_from_current.inverse() * scenario.desired_from_board();
    let truth = vsphere::frames::FrameTruth::new(
        iteration,
        &desired_from_current,
        &current_from_board,
        &frame,
        None,
    );
    super::create_parent(&args.out)?;
    let stem = args.out.with_extension("");
    vsphere::frames::write_frame(&stem, &frame, &truth).map_err(Failure::runtime)?;
    println!(
        "wrote {} and {}",
        stem.with_extension("png").display(),
        stem.with_extension("json").display()
    );
    Ok(ExitCode::SUCCESS)
}
