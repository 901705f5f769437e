//! `vsphere bench-loop`: the time of every stage of a scenario's closed loop, iteration by iteration.

use super::{progress_bar, Failure};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::config::Scenario;

#[derive(Args)]
pub struct BenchLoopArgs {
    /// The scenario file (an image scenario times rendering and detection too).
    scenario: PathBuf,
    /// Iterations to time; the run does not stop at convergence.
    #[arg(long, default_value_t = 200)]
    iterations: u32,
    /// Override a scenario value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

pub fn bench_loop(args: BenchLoopArgs) -> Result<ExitCode, Failure> {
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
    let mut bare = BareDetection::new(&scenario).map_err(Failure::runtime)?;
    // The bare passes are spread over the run, between its iterations (out
    // of their times): the machine's speed drifts over a long run, and the
    // ratio compares the two at the same moments.
    let bare_stride = (args.iterations as usize / BARE_RUNS).max(1);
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
    let mut corner_errors: Vec<f64> = Vec::new();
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
            corner_errors.extend(corner_errors_px(&r.observation));
            let total = ms(r.iteration_time);
            row[7] = (total - row[..7].iter().sum::<f64>()).max(0.0);
            rows.push(row);
            totals.push(total);
            if let Some(bare) = bare.as_mut() {
                if r.iteration as usize % bare_stride == 0 {
                    bare.time_one();
                }
            }
            bar.inc(1);
            Ok::<(), ()>(())
        })
        .unwrap_or(vsphere::sim::Stop::MaxIterations);
    bar.finish_and_clear();
    drop(simulation);
    if stop.is_fault() || totals.is_empty() {
        return Err(Failure::runtime(anyhow::anyhow!(
            "the loop stopped after {} iterations: {stop:?}",
            totals.len()
        )));
    }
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
    if !corner_errors.is_empty() {
        let rms =
            (corner_errors.iter().map(|e| e * e).sum::<f64>() / corner_errors.len() as f64).sqrt();
        println!(
            "board points in the loop: RMS {rms:.4} px from their true projections ({} points)",
            corner_errors.len()
        );
    }
    if let Some(bare) = bare.map(BareDetection::median_ms) {
        println!(
            "bare whole-image detection of the start frame at the scenario's settings: median {bare:.3} ms over {BARE_RUNS} runs; loop / bare = {:.3}",
            median / bare
        );
    }
    // Last: scripts/figures.py reads this line.
    println!(
        "loop: median {median:.3} ms, p95 {p95:.3} ms, {:.1} Hz",
        1e3 / median
    );
    Ok(ExitCode::SUCCESS)
}

/// Detections timed for the bare-detection baseline.
const BARE_RUNS: usize = 21;

/// The bare-detection baseline: one AprilTag pass over the whole start
/// frame of an image scenario, at its detector's settings without tracking
/// or a second search: the cost a loop without any of vsphere's savings
/// pays per image.
struct BareDetection {
    image: vsphere::render::GrayImage,
    detector: Box<dyn vsphere::detect::TagDetector>,
    times_ms: Vec<f64>,
}

impl BareDetection {
    /// The start frame (from a renderer of its own, dropped once it is
    /// made) and the bare detector; None for a geometry scenario.
    fn new(scenario: &Scenario) -> anyhow::Result<Option<Self>> {
        let vsphere::observe::ObserverConfig::Images { renderer } = &scenario.observer else {
            return Ok(None);
        };
        let mut renderer = renderer.build(scenario.true_camera.clone(), &scenario.board)?;
        let start_from_board =
            scenario.desired_from_start.inverse() * scenario.desired_from_board();
        let image = renderer.render(&start_from_board);
        Ok(Some(Self {
            image,
            detector: scenario.stages.detector.bare().build()?,
            times_ms: Vec::with_capacity(BARE_RUNS),
        }))
    }

    /// Time one pass, up to [`BARE_RUNS`] of them.
    fn time_one(&mut self) {
        if self.times_ms.len() < BARE_RUNS {
            let clock = std::time::Instant::now();
            std::hint::black_box(self.detector.detect(&self.image));
            self.times_ms.push(clock.elapsed().as_secs_f64() * 1e3);
        }
    }

    /// The median of [`BARE_RUNS`] passes, those the loop left to make
    /// (when it ran fewer iterations) made now.
    fn median_ms(mut self) -> f64 {
        while self.times_ms.len() < BARE_RUNS {
            self.time_one();
        }
        quantile(self.times_ms, 0.5)
    }
}

/// The `q` quantile of `v` (non-empty): its element nearest rank
/// q (n − 1), NaN sorted last.
fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The distance (px) of each detected point of `observation` to its true
/// projection, for an image observation.
fn corner_errors_px(observation: &vsphere::observe::Observation) -> Vec<f64> {
    let Some(frame) = &observation.frame else {
        return Vec::new();
    };
    observation
        .points
        .iter()
        .filter_map(|p| {
            let truth = frame.truth.iter().find(|t| t.name == p.name)?;
            Some((p.pixel - truth.pixel).norm())
        })
        .collect()
}
