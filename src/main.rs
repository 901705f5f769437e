//! The `vsphere` command line: a thin layer over the library.

use clap::{Parser, Subcommand};
use cli::Failure;
use std::process::ExitCode;

mod cli;

/// Visual servoing from the spherical projection of a set of points.
#[derive(Parser)]
// A flag given twice takes its last value, so a script can append to a
// documented command line (`... --poses 50 --poses 2`).
#[command(name = "vsphere", version, about, args_override_self = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run closed-loop simulations and write logs and figures.
    Simulate(cli::simulate::SimulateArgs),
    /// Render one view of a scenario and write IMG.png with its ground truth IMG.json.
    Render(cli::render::RenderArgs),
    /// Measure detected corners against ground truth over random poses.
    Corners(cli::corners::CornersArgs),
    /// Every AprilTag in images, no board needed: JSON lines or CSV.
    Detect(cli::detect::DetectArgs),
    /// Time every stage of a scenario's closed loop, iteration by iteration.
    BenchLoop(cli::bench_loop::BenchLoopArgs),
    /// Velocities from an image sequence on disk, one row per frame.
    Process(cli::process::ProcessArgs),
    /// Calibrate the unified (or pinhole) model from board images.
    Calibrate(cli::calibrate::CalibrateArgs),
    /// Render board views with a scenario's camera, calibrate from them, and
    /// servo with the calibrated model: parameter errors and convergence.
    CheckCalibration(cli::check_calibration::CheckCalibrationArgs),
    /// Run seeded random start poses against laws and cameras: the convergence basin.
    Sweep(cli::sweep::SweepArgs),
    /// Merge the output folders of `sweep --shard` runs into one table.
    SweepMerge(cli::sweep_merge::SweepMergeArgs),
    /// Final pose error under the paper's noise: the estimation options
    /// against the paper's law and the baselines, on paired seeds.
    AccuracyStudy(cli::accuracy_study::AccuracyStudyArgs),
    /// Each renderer effect alone and all together: corners, the closed
    /// loop, and where motion blur, shot noise and the mirror's body break it.
    RealismStudy(cli::realism_study::RealismStudyArgs),
}

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so a print to a closed pipe (`vsphere … | head`)
    // panics; with the default action the process ends quietly, as Unix
    // tools do, after writing its files.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to SIG_DFL before any thread
    // is started has no memory effects.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    match on_the_thread_pool(cli) {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("error: {}", vsphere::errors::chain(failure.error.as_ref()));
            ExitCode::from(failure.code)
        }
    }
}

/// The stack of the pool thread the command runs on: the main thread's.
const COMMAND_STACK_BYTES: usize = 8 << 20;

/// Runs the command on a thread of the pool the stages' parallel loops use
/// (`RAYON_NUM_THREADS` threads, one per core by default), so that a loop
/// starts where the command runs. From the main thread, every loop would
/// wake a pool thread and sleep until it is done: with one thread, a tenth
/// of exp1-images-fast's iteration went to that hand-over.
fn on_the_thread_pool(cli: Cli) -> Result<ExitCode, Failure> {
    let pool = rayon::ThreadPoolBuilder::new()
        .stack_size(COMMAND_STACK_BYTES)
        .build()
        .map_err(|e| Failure {
            code: 1,
            error: anyhow::anyhow!("cannot start the thread pool: {e}"),
        })?;
    pool.install(|| run(cli))
}

fn run(cli: Cli) -> Result<ExitCode, Failure> {
    match cli.command {
        Command::Simulate(args) => cli::simulate::simulate(args),
        Command::Render(args) => cli::render::render(args),
        Command::Corners(args) => cli::corners::corners(args),
        Command::Detect(args) => cli::detect::detect(args),
        Command::BenchLoop(args) => cli::bench_loop::bench_loop(args),
        Command::Process(args) => cli::process::process(args),
        Command::Calibrate(args) => cli::calibrate::calibrate(args),
        Command::CheckCalibration(args) => cli::check_calibration::check_calibration(args),
        Command::Sweep(args) => cli::sweep::sweep(args),
        Command::SweepMerge(args) => cli::sweep_merge::merge(args),
        Command::AccuracyStudy(args) => cli::accuracy_study::accuracy_study(args),
        Command::RealismStudy(args) => cli::realism_study::realism_study(args),
    }
}
