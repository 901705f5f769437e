//! The `vsphere` command line: a thin layer over the library.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use vsphere::config::{ConfigError, Scenario};
use vsphere::sim::{write_run, RunOptions, RunSummary};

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
    Simulate(SimulateArgs),
    /// Render one view of a scenario and write IMG.png with its ground truth IMG.json.
    Render(RenderArgs),
    /// Measure detected corners against ground truth over random poses.
    Corners(CornersArgs),
    /// Time every stage of a scenario's closed loop, iteration by iteration.
    BenchLoop(BenchLoopArgs),
    /// Velocities from an image sequence on disk, one row per frame.
    Process(ProcessArgs),
    /// Calibrate the unified (or pinhole) model from board images.
    Calibrate(cli::calibration::CalibrateArgs),
    /// Render board views with a scenario's camera, calibrate from them, and
    /// servo with the calibrated model: parameter errors and convergence.
    CheckCalibration(cli::calibration::CheckCalibrationArgs),
    /// Run seeded random start poses against laws and cameras: the convergence basin.
    Sweep(cli::sweep::SweepArgs),
    /// Merge the output folders of `sweep --shard` runs into one table.
    SweepMerge(cli::sweep::SweepMergeArgs),
    /// Final pose error under the paper's noise: the estimation options
    /// against the paper's law and the baselines, on paired seeds.
    AccuracyStudy(cli::accuracy_study::AccuracyStudyArgs),
}

#[derive(Args)]
struct ProcessArgs {
    /// The camera's calibration, in any format vsphere reads (vsphere TOML,
    /// Kalibr camchain, OpenCV omnidir YAML, basalt JSON).
    #[arg(long, value_name = "CAL")]
    calib: PathBuf,
    /// The board file (datasets/boards/*.toml).
    #[arg(long, value_name = "BOARD")]
    board: PathBuf,
    /// The image taken at the desired pose.
    #[arg(long, value_name = "DESIRED.png")]
    desired: PathBuf,
    /// A folder of frames, or a glob such as 'seq/*.png'; read in natural order.
    #[arg(long, value_name = "DIR_OR_GLOB")]
    frames: String,
    /// The output file (CSV, or JSON lines with --jsonl).
    #[arg(long, value_name = "OUT.csv")]
    out: PathBuf,
    /// The stages: a file with a [stages] table (a scenario file works) or
    /// with [detector], [control], … at the top; defaults as in `simulate`.
    #[arg(long, value_name = "STAGES.toml")]
    config: Option<PathBuf>,
    /// Write JSON lines instead of CSV.
    #[arg(long)]
    jsonl: bool,
}

#[derive(Args)]
struct BenchLoopArgs {
    /// The scenario file (an image scenario times rendering and detection too).
    scenario: PathBuf,
    /// Iterations to time; the run does not stop at convergence.
    #[arg(long, default_value_t = 200)]
    iterations: u32,
    /// Override a scenario value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

#[derive(Args)]
struct RenderArgs {
    /// The scenario file.
    scenario: PathBuf,
    /// Which pose: `desired` (the default), `start`, or `iter:N` (the pose
    /// of iteration N of the scenario's closed loop).
    #[arg(long, default_value = "desired")]
    pose: String,
    /// The image to write (PNG); the ground truth goes beside it as .json.
    #[arg(long, value_name = "IMG.png")]
    out: PathBuf,
    /// Override a scenario value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

#[derive(Args)]
struct CornersArgs {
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
    /// Override a scenario value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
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
    match run(cli) {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("error: {}", vsphere::errors::chain(failure.error.as_ref()));
            ExitCode::from(failure.code)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode, Failure> {
    match cli.command {
        Command::Simulate(args) => simulate(args),
        Command::Render(args) => render(args),
        Command::Corners(args) => corners(args),
        Command::BenchLoop(args) => bench_loop(args),
        Command::Process(args) => process(args),
        Command::Calibrate(args) => cli::calibration::calibrate(args),
        Command::CheckCalibration(args) => cli::calibration::check_calibration(args),
        Command::Sweep(args) => cli::sweep::sweep(args),
        Command::SweepMerge(args) => cli::sweep::merge(args),
        Command::AccuracyStudy(args) => cli::accuracy_study::accuracy_study(args),
    }
}

/// A flag set by SIGINT (Ctrl-C): long runs stop after the row they are
/// writing, keep their files valid and say `interrupted`.
fn interrupt_flag() -> &'static std::sync::atomic::AtomicBool {
    static FLAG: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    static INSTALL: std::sync::Once = std::sync::Once::new();
    INSTALL.call_once(|| {
        // Without a handler (e.g. one already installed) Ctrl-C just kills
        // the process; the rows written so far are still whole.
        let _ = ctrlc::set_handler(|| FLAG.store(true, std::sync::atomic::Ordering::SeqCst));
    });
    &FLAG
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
                interrupt: Some(interrupt_flag()),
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
            },
        ),
        _ => Err(Failure {
            code: 2,
            error: anyhow::anyhow!("give either a SCENARIO file or --all DIR"),
        }),
    }
}

/// `yes`, `no`, or `-` when there is nothing to say.
fn yes_no(flag: Option<bool>) -> &'static str {
    match flag {
        Some(true) => "yes",
        Some(false) => "no",
        None => "-",
    }
}

fn print_summary(summary: &RunSummary, dir: &Path) {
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

fn simulate_all(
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

fn render(args: RenderArgs) -> Result<ExitCode, Failure> {
    let scenario = Scenario::load(&args.scenario, &args.overrides)?;
    let usage = |message: String| Failure {
        code: 2,
        error: anyhow::anyhow!(message),
    };
    let (iteration, desired_from_current) = vsphere::sim::named_pose(&scenario, &args.pose)
        .map_err(|e| match e {
            vsphere::sim::NamedPoseError::Unknown(_) => usage(format!("--{e}")),
            run => Failure::runtime(run),
        })?;
    let frame = vsphere::frames::render_view(&scenario, &desired_from_current)
        .map_err(|e| usage(format!("{}: {e}", args.scenario.display())))?;
    let current_from_board = desired_from_current.inverse() * scenario.desired_from_board();
    let truth = vsphere::frames::FrameTruth::new(
        iteration,
        &desired_from_current,
        &current_from_board,
        &frame,
        None,
    );
    cli::create_parent(&args.out)?;
    let stem = args.out.with_extension("");
    vsphere::frames::write_frame(&stem, &frame, &truth).map_err(Failure::runtime)?;
    println!(
        "wrote {} and {}",
        stem.with_extension("png").display(),
        stem.with_extension("json").display()
    );
    Ok(ExitCode::SUCCESS)
}

fn corners(args: CornersArgs) -> Result<ExitCode, Failure> {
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
    let runs = vsphere::accuracy::measure(
        &scenario.true_camera,
        &scenario.board,
        &poses,
        &args.noise,
        &scenario.stages.detector,
        args.seed,
    )
    .map_err(Failure::runtime)?;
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

fn bench_loop(args: BenchLoopArgs) -> Result<ExitCode, Failure> {
    if args.iterations == 0 {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!("--iterations must be at least 1"),
        });
    }
    let mut overrides = args.overrides.clone();
    overrides.push(format!("sim.max_iterations={}", args.iterations));
    overrides.push("sim.tol=1e-300".into());
    let scenario = Scenario::load(&args.scenario, &overrides)?;
    let mut simulation = vsphere::sim::Simulation::new(&scenario).map_err(Failure::runtime)?;
    const STAGES: [&str; 8] = [
        "render",
        "detect",
        "refine",
        "lift",
        "homography",
        "decompose",
        "control",
        "update+rest",
    ];
    let mut rows: Vec<[f64; 8]> = Vec::new();
    let mut totals: Vec<f64> = Vec::new();
    let bar = progress_bar(args.iterations as u64, &scenario.name);
    let stop = simulation
        .run(|r| {
            let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
            let o = r.observation.timings.unwrap_or_default();
            let p = r.report.timings;
            let mut row = [
                ms(o.render),
                ms(o.detect),
                ms(o.refine),
                ms(p.lift),
                ms(p.homography),
                ms(p.decompose),
                ms(p.control),
                0.0,
            ];
            let total = ms(r.iteration_time);
            row[7] = (total - row[..7].iter().sum::<f64>()).max(0.0);
            rows.push(row);
            totals.push(total);
            bar.inc(1);
            Ok::<(), ()>(())
        })
        .unwrap_or(vsphere::sim::Stop::MaxIterations);
    bar.finish_and_clear();
    if stop.is_fault() || totals.is_empty() {
        return Err(Failure::runtime(anyhow::anyhow!(
            "the loop stopped after {} iterations: {stop:?}",
            totals.len()
        )));
    }
    let quantile = |mut v: Vec<f64>, q: f64| {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q).round() as usize]
    };
    let sum_total: f64 = totals.iter().sum();
    println!(
        "{}: {} iterations, {} rayon threads",
        scenario.name,
        totals.len(),
        rayon::current_num_threads()
    );
    println!(
        "{:<12} {:>11} {:>11} {:>7}",
        "stage", "median ms", "p95 ms", "share"
    );
    for (i, name) in STAGES.iter().enumerate() {
        let column: Vec<f64> = rows.iter().map(|r| r[i]).collect();
        let share = column.iter().sum::<f64>() / sum_total * 100.0;
        println!(
            "{:<12} {:>11.4} {:>11.4} {:>6.1}%",
            name,
            quantile(column.clone(), 0.5),
            quantile(column, 0.95),
            share
        );
    }
    let median = quantile(totals.clone(), 0.5);
    let p95 = quantile(totals, 0.95);
    println!(
        "loop: median {median:.3} ms, p95 {p95:.3} ms, {:.1} Hz",
        1e3 / median
    );
    Ok(ExitCode::SUCCESS)
}

/// Where `process` writes its rows: CSV, or JSON lines.
enum FrameRows {
    Csv(vsphere::rows::CsvFile<vsphere::sequence::FrameRow>),
    Jsonl(vsphere::rows::RowFile),
}

impl FrameRows {
    fn append(&mut self, result: &vsphere::sequence::FrameResult) -> anyhow::Result<()> {
        match self {
            FrameRows::Csv(file) => Ok(file.append(&[vsphere::sequence::FrameRow::new(result)])?),
            FrameRows::Jsonl(file) => {
                let record = vsphere::sequence::FrameRecord::new(result);
                let line = vsphere::finite::json_text(&record, false).with_context(|| {
                    format!("{}: frame {}", file.path().display(), record.frame)
                })?;
                file.append(format!("{line}\n").as_bytes())
                    .with_context(|| format!("cannot write {}", file.path().display()))
            }
        }
    }
}

fn process(args: ProcessArgs) -> Result<ExitCode, Failure> {
    use vsphere::sequence::{self, FrameStatus};
    let mut frames = sequence::Sequence::open(&sequence::SequenceInputs {
        calibration: args.calib.clone(),
        board: args.board.clone(),
        desired: args.desired.clone(),
        frames: args.frames.clone(),
        stages: args.config.clone(),
    })
    .map_err(|e| Failure {
        code: if e.is_usage() { 2 } else { 1 },
        error: e.into(),
    })?;
    cli::create_parent(&args.out)?;
    let write_error = |e: &dyn std::fmt::Display| {
        Failure::runtime(anyhow::anyhow!(
            "{e}; the rows before it in {} are complete",
            args.out.display()
        ))
    };
    let mut out = if args.jsonl {
        vsphere::rows::RowFile::create(&args.out, "")
            .map(FrameRows::Jsonl)
            .map_err(|e| write_error(&format!("cannot write {}: {e}", args.out.display())))?
    } else {
        vsphere::rows::CsvFile::create(&args.out)
            .map(FrameRows::Csv)
            .map_err(|e| write_error(&e))?
    };
    let total = frames.frames().len();
    let bar = progress_bar(total as u64, "frames");
    let mut counts = std::collections::BTreeMap::<&str, usize>::new();
    let interrupt = interrupt_flag();
    let mut processed = 0;
    let mut dropped = (0, 0);
    while !interrupt.load(std::sync::atomic::Ordering::SeqCst) {
        let Some(result) = frames.next() else { break };
        processed += 1;
        // A whole row at a time, so an interrupted or failed run leaves valid rows.
        out.append(&result).map_err(|e| write_error(&e))?;
        *counts.entry(result.status.as_str()).or_default() += 1;
        dropped.0 += result.dropped.duplicates;
        dropped.1 += result.dropped.unknown;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let summary: Vec<String> = [
        FrameStatus::Ok,
        FrameStatus::Lost,
        FrameStatus::DegeneratePair,
        FrameStatus::Unreadable,
        FrameStatus::Failed,
    ]
    .iter()
    .map(|s| {
        format!(
            "{} {}",
            counts.get(s.as_str()).copied().unwrap_or(0),
            s.as_str()
        )
    })
    .collect();
    println!(
        "{} frames: {}; rows in {}",
        processed,
        summary.join(", "),
        args.out.display()
    );
    println!("detector: {}", frames.detector_settings());
    if dropped.0 + dropped.1 > 0 {
        eprintln!(
            "warning: {} detections were dropped for duplicated ids and {} for ids not on the board (columns dropped_duplicates, dropped_unknown)",
            dropped.0, dropped.1
        );
    }
    if processed < total {
        return Err(Failure::runtime(anyhow::anyhow!(
            "interrupted after {processed} of {total} frames; the rows written are complete"
        )));
    }
    Ok(ExitCode::SUCCESS)
}
