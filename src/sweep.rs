//! Convergence-basin sweeps: seeded random start poses, each run against
//! every law, camera, noise level and model error of a
//! [`crate::config::Sweep`], in parallel: on projected points, or, for a
//! base that observes through images, with rendering and detection in the
//! loop (its renderer's noise seeded per run as the point noise is).
//!
//! Runs are numbered in the order start, law, camera, noise, model error
//! (start outermost). Start `i` draws its pose from its own generator
//! (seeded with the sweep seed and `i`), so a run's inputs do not depend on
//! which shard or thread runs it: `--shard i/N` takes the runs whose number
//! is i modulo N, and merging the shards' `runs.csv` gives the table of a
//! single run, byte for byte. The observation noise of a run is seeded by
//! its start, camera, noise level and model error, not by its law: every
//! law sees the same noise (a paired comparison), and a law's rows do not
//! change when other laws are added to the sweep.

use crate::camera::{Camera, CentralCamera};
use crate::config::Sweep;
use crate::geometry::{so3, Pose};
use crate::observe::ObserverConfig;
use crate::sim::{Simulation, Stop};
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Iterations over which the early rotation speed is measured.
const EARLY_ITERATIONS: usize = 10;
/// A run that ends outside the bounds with ‖e‖ below this share of its
/// start value is at a local minimum of the law, not diverging.
const LOCAL_MINIMUM_SHARE: f64 = 0.1;
/// Attempts at drawing a start pose that shows the whole board.
const MAX_ATTEMPTS: usize = 100_000;

/// Why a sweep could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// The shard is not of the form i/N with i < N.
    #[error("shard `{0}`: expected i/N with 0 ≤ i < N, e.g. 0/4")]
    BadShard(String),
    /// No start pose in the range shows the whole board.
    #[error("start {start}: no pose in the range shows the whole board to every camera after {attempts} draws; narrow rotation_deg or translation_m")]
    NoStartPose {
        /// The start index.
        start: usize,
        /// Draws made.
        attempts: usize,
    },
}

/// A slice of the runs: those whose number is `index` modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// i.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = SweepError;
    fn from_str(s: &str) -> Result<Self, SweepError> {
        let bad = || SweepError::BadShard(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// How a run ended.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// ‖e‖ < tol, or (with noise) ended within the sweep's bounds.
    #[default]
    Converged,
    /// Board points or a pair point left the view.
    TargetLost,
    /// The features became degenerate or a stage failed.
    Degenerate,
    /// Ended outside the bounds, but with ‖e‖ below a tenth of its start
    /// (or the commanded screw died out): a stationary point of the law away
    /// from the goal pose.
    LocalMinimum,
    /// Ended outside the bounds with ‖e‖ still above a tenth of its start.
    Diverged,
}

impl Outcome {
    /// The name written in the tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Converged => "converged",
            Outcome::TargetLost => "target-lost",
            Outcome::Degenerate => "degenerate",
            Outcome::LocalMinimum => "local-minimum",
            Outcome::Diverged => "diverged",
        }
    }

    const ALL: [Outcome; 5] = [
        Outcome::Converged,
        Outcome::TargetLost,
        Outcome::Degenerate,
        Outcome::LocalMinimum,
        Outcome::Diverged,
    ];
}

/// One run's result: a row of `runs.csv`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunRow {
    /// Run number.
    pub run: usize,
    /// Start pose index.
    pub start: usize,
    /// The law's stage name ([`crate::control::ControlConfig::label`]).
    pub law: String,
    /// The camera's name.
    pub camera: String,
    /// How the run observed the board: `images` (rendered and detected)
    /// or `projection` (projected points).
    pub observer: String,
    /// Noise variance (px²) of the projected points (0 for images, whose
    /// noise is the renderer's).
    #[serde(rename = "noise_px2")]
    pub noise: f64,
    /// Model error factor.
    pub model_error: f64,
    /// Start rotation angle (deg).
    pub rotation_deg: f64,
    /// Start distance to the goal (m).
    pub translation_m: f64,
    /// How it ended.
    pub outcome: Outcome,
    /// Iterations to the first pose within the sweep's convergence bounds
    /// (all iterations run when it never gets there).
    pub iterations: usize,
    /// Length of the camera centre's path (m), up to the first pose within
    /// the sweep's convergence bounds (or to the end).
    pub path_m: f64,
    /// That length over the straight distance between its ends; None when
    /// the distance is below 1 µm.
    pub straightness: Option<f64>,
    /// Largest ‖ω‖ (rad/s) during the first 10 iterations.
    pub max_w_early: f64,
    /// Smallest distance (px) of a seen point to the image border.
    pub min_border_px: Option<f64>,
    /// Final distance to the goal (m).
    pub final_t_m: f64,
    /// Final rotation error (deg).
    pub final_r_deg: f64,
}

/// desired_from_start of start `index`: rotation angle and translation
/// length uniform in their ranges about uniform directions, redrawn until
/// every camera sees the whole board.
pub fn start_pose(sweep: &Sweep, index: usize) -> Result<Pose, SweepError> {
    let mut rng =
        ChaCha8Rng::seed_from_u64(sweep.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index as u64);
    let unit = |rng: &mut ChaCha8Rng| -> Vector3<f64> {
        loop {
            let v = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let n = v.norm();
            if n > 1e-3 && n <= 1.0 {
                return v / n;
            }
        }
    };
    let draw = |rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]| {
        if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        }
    };
    for _ in 0..MAX_ATTEMPTS {
        let angle = draw(&mut rng, sweep.rotation_deg).to_radians();
        let axis = unit(&mut rng);
        let length = draw(&mut rng, sweep.translation_m);
        let direction = unit(&mut rng);
        let pose = Pose::from_parts(
            Translation3::from(direction * length),
            UnitQuaternion::from_rotation_matrix(&so3::exp(&(axis * angle))),
        );
        let visible = sweep.bases.iter().all(|b| {
            let s = &b.scenario;
            let start_from_board = pose.inverse() * s.desired_from_board();
            let size = s.true_camera.size();
            s.board.points().iter().all(|p| {
                s.true_camera
                    .project(&(start_from_board * Point3::from(p.p_board)).coords)
                    .is_ok_and(|px| size.contains(&px))
            })
        });
        if visible {
            return Ok(pose);
        }
    }
    Err(SweepError::NoStartPose {
        start: index,
        attempts: MAX_ATTEMPTS,
    })
}

/// `camera` with every intrinsic parameter but the skew times `factor`
/// (for the unified model fu, fv, u0, v0 and ξ: the paper's "all
/// parameters +10%"); `None` when that leaves the model's valid range.
fn scaled(camera: &dyn CentralCamera, factor: f64) -> Option<Camera> {
    let values: Vec<f64> = camera
        .parameters()
        .iter()
        .zip(camera.values())
        .map(|(p, v)| if p.name == "skew" { v } else { v * factor })
        .collect();
    camera.with_values(&values).ok()
}

/// Whole-image searches a sweep remembers per thread
/// ([`crate::memo::StartMemo`]): the laws of one start and base see the
/// same desired and start images (their noise is seeded per start and base),
/// so those images are rendered and searched once. A start's runs are next
/// to each other in run order, so a few starts' worth per thread is enough.
const MEMO_SEARCHES_PER_THREAD: usize = 16;

/// Whole frames a sweep remembers per thread: a start's two first frames
/// per base, for two starts.
const MEMO_FRAMES_PER_THREAD: usize = 8;

/// Run number `run` of `sweep` from its start pose, its whole frames and
/// whole-image searches through `memo`.
fn run_one(
    sweep: &Sweep,
    run: usize,
    desired_from_start: &Pose,
    memo: &crate::memo::StartMemo,
) -> RunRow {
    let per_start = sweep.total_runs() / sweep.starts;
    let (start, rest) = (run / per_start, run % per_start);
    let n_error = sweep.model_error.len();
    let n_noise = sweep.noise_variance_px2.len();
    let n_base = sweep.bases.len();
    let error = sweep.model_error[rest % n_error];
    let noise = sweep.noise_variance_px2[(rest / n_error) % n_noise];
    let base = &sweep.bases[(rest / (n_error * n_noise)) % n_base];
    let conditions = n_error * n_noise * n_base;
    let law = &sweep.laws[rest / conditions];
    let condition = start * conditions + rest % conditions;

    let mut scenario = base.scenario.clone();
    scenario.name = format!("{}-run{run}", sweep.name);
    scenario.desired_from_start = *desired_from_start;
    scenario.controller_camera =
        scaled(scenario.true_camera.as_ref(), error).unwrap_or(scenario.true_camera.clone());
    let seed = sweep.seed.wrapping_add(condition as u64);
    let observer = match &mut scenario.observer {
        ObserverConfig::Images {
            renderer: crate::render::RendererConfig::Raycast(config),
        } => {
            config.seed = seed;
            "images"
        }
        _ => {
            scenario.observer = ObserverConfig::Projection {
                noise_variance_px2: noise,
                seed,
            };
            "projection"
        }
    };
    scenario.stages.control = law.clone();

    let start_t = desired_from_start.translation.vector;
    let mut row = RunRow {
        run,
        start,
        law: law.label(),
        camera: base.camera.clone(),
        observer: observer.into(),
        noise,
        model_error: error,
        rotation_deg: so3::log(&desired_from_start.rotation.to_rotation_matrix())
            .norm()
            .to_degrees(),
        translation_m: start_t.norm(),
        outcome: Outcome::Diverged,
        iterations: 0,
        path_m: 0.0,
        straightness: None,
        max_w_early: 0.0,
        min_border_px: None,
        final_t_m: start_t.norm(),
        final_r_deg: 0.0,
    };
    let mut simulation = match Simulation::remembering(&scenario, Some(memo)) {
        Ok(s) => s,
        Err(_) => {
            row.outcome = Outcome::TargetLost;
            return row;
        }
    };
    let mut previous = start_t;
    let mut last_position = start_t;
    let mut arrived = false;
    let mut max_speed = 0.0f64;
    let mut last_speed = 0.0;
    let mut first_error = None;
    let mut last_error = 0.0;
    let mut iterations_within_bounds = 0;
    let stop = simulation.run(|record| -> Result<(), ()> {
        let within_bounds = sweep.within_bounds(record.t_err_m, record.r_err_deg);
        // The path is measured up to the first pose within the convergence
        // bounds, so that noise-driven jitter at the goal does not count.
        let position = record.desired_from_current.translation.vector;
        if !arrived {
            row.path_m += (position - previous).norm();
            previous = position;
            last_position = position;
            arrived = within_bounds;
            row.iterations = record.iteration as usize + 1;
        }
        let velocity = record.report.law.velocity;
        let w = velocity.fixed_rows::<3>(3).norm();
        if (record.iteration as usize) < EARLY_ITERATIONS {
            row.max_w_early = row.max_w_early.max(w);
        }
        let speed = velocity.norm();
        max_speed = max_speed.max(speed);
        last_speed = speed;
        let e = record.report.law.error.norm();
        first_error.get_or_insert(e);
        last_error = e;
        if record.min_border_px.is_finite() {
            row.min_border_px = Some(
                row.min_border_px
                    .map_or(record.min_border_px, |m| m.min(record.min_border_px)),
            );
        }
        row.final_t_m = record.t_err_m;
        row.final_r_deg = record.r_err_deg;
        iterations_within_bounds = if within_bounds {
            iterations_within_bounds + 1
        } else {
            0
        };
        match sweep.stop_within_bounds_for {
            Some(n) if iterations_within_bounds >= n => Err(()),
            _ => Ok(()),
        }
    });
    let straight = (last_position - start_t).norm();
    row.straightness = (straight > 1e-6).then(|| row.path_m / straight);
    let near = sweep.within_bounds(row.final_t_m, row.final_r_deg);
    row.outcome = match stop {
        Ok(Stop::Converged) => Outcome::Converged,
        // Stopped by stop_within_bounds_for: within the bounds.
        Err(()) => Outcome::Converged,
        Ok(Stop::MaxIterations | Stop::Settled { .. }) if near => Outcome::Converged,
        Ok(Stop::TargetLost { .. }) => Outcome::TargetLost,
        Ok(Stop::Failed { .. }) => Outcome::Degenerate,
        // ‖e‖ fell to a tenth of its start, or the screw died out, with the
        // pose still away from the goal: a stationary point of the law.
        _ if first_error.is_some_and(|f| last_error < LOCAL_MINIMUM_SHARE * f)
            || last_speed < 1e-3 * max_speed =>
        {
            Outcome::LocalMinimum
        }
        _ => Outcome::Diverged,
    };
    row
}

/// Run the sweep's runs in `shard` (all when None), in parallel; `progress`
/// is called once per run. Rows come back in run order.
pub fn run(
    sweep: &Sweep,
    shard: Option<Shard>,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<RunRow>, SweepError> {
    let shard = shard.unwrap_or(Shard { index: 0, count: 1 });
    let runs: Vec<usize> = (shard.index..sweep.total_runs())
        .step_by(shard.count)
        .collect();
    let per_start = sweep.total_runs() / sweep.starts;
    let mut starts: Vec<usize> = runs.iter().map(|r| r / per_start).collect();
    starts.dedup();
    let poses: BTreeMap<usize, Pose> = starts
        .par_iter()
        .map(|&s| start_pose(sweep, s).map(|p| (s, p)))
        .collect::<Result<_, _>>()?;
    let threads = rayon::current_num_threads();
    let memo = crate::memo::StartMemo::new(
        MEMO_FRAMES_PER_THREAD * threads,
        MEMO_SEARCHES_PER_THREAD * threads,
    );
    let mut rows: Vec<RunRow> = runs
        .par_iter()
        .map(|&r| {
            let row = run_one(sweep, r, &poses[&(r / per_start)], &memo);
            progress();
            row
        })
        .collect();
    rows.sort_by_key(|r| r.run);
    Ok(rows)
}

/// Rows of a `runs.csv` file ([`crate::rows::read_csv`]).
pub fn read_runs(path: &std::path::Path) -> Result<Vec<RunRow>, crate::rows::CsvError> {
    crate::rows::read_csv(path)
}

/// One row of `table.csv`: a law on a camera (over all noise levels and
/// model errors of the sweep).
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// The law's stage name.
    pub law: String,
    /// The camera.
    pub camera: String,
    /// Runs.
    pub runs: usize,
    /// Runs per outcome, in [`Outcome`] order.
    pub outcomes: [usize; 5],
    /// Median iterations to the goal's bounds, over the converged runs.
    pub median_iterations: Option<f64>,
    /// Median straightness of the converged runs.
    pub median_straightness: Option<f64>,
    /// Median of the early ‖ω‖ peak (rad/s), all runs.
    pub median_max_w_early: Option<f64>,
    /// Smallest border distance (px) over all runs.
    pub min_border_px: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => None,
        n if n % 2 == 1 => Some(v[n / 2]),
        n => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

/// The table of `rows`, one row per (law, camera) in order of first appearance.
pub fn table(rows: &[RunRow]) -> Vec<TableRow> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows {
        let k = (r.law.clone(), r.camera.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(law, camera)| {
            let mine: Vec<&RunRow> = rows
                .iter()
                .filter(|r| r.law == law && r.camera == camera)
                .collect();
            let converged: Vec<&&RunRow> = mine
                .iter()
                .filter(|r| r.outcome == Outcome::Converged)
                .collect();
            let mut outcomes = [0; 5];
            for r in &mine {
                outcomes[Outcome::ALL
                    .iter()
                    .position(|o| *o == r.outcome)
                    .unwrap_or(4)] += 1;
            }
            TableRow {
                runs: mine.len(),
                outcomes,
                median_iterations: median(converged.iter().map(|r| r.iterations as f64).collect()),
                median_straightness: median(
                    converged.iter().filter_map(|r| r.straightness).collect(),
                ),
                median_max_w_early: median(mine.iter().map(|r| r.max_w_early).collect()),
                min_border_px: mine.iter().filter_map(|r| r.min_border_px).reduce(f64::min),
                law,
                camera,
            }
        })
        .collect()
}

/// One row of `table.csv`, as written: [`TableRow`] with its outcome
/// counts spelled out and the success rate.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[allow(missing_docs)] // the columns of TableRow
pub struct TableCsvRow {
    pub law: String,
    pub camera: String,
    pub runs: usize,
    pub converged: usize,
    pub target_lost: usize,
    pub degenerate: usize,
    pub local_minimum: usize,
    pub diverged: usize,
    pub success_rate: f64,
    pub median_iterations: Option<f64>,
    pub median_straightness: Option<f64>,
    pub median_max_w_early: Option<f64>,
    pub min_border_px: Option<f64>,
}

impl From<&TableRow> for TableCsvRow {
    fn from(t: &TableRow) -> Self {
        let [converged, target_lost, degenerate, local_minimum, diverged] = t.outcomes;
        Self {
            law: t.law.clone(),
            camera: t.camera.clone(),
            runs: t.runs,
            converged,
            target_lost,
            degenerate,
            local_minimum,
            diverged,
            success_rate: converged as f64 / t.runs.max(1) as f64,
            median_iterations: t.median_iterations,
            median_straightness: t.median_straightness,
            median_max_w_early: t.median_max_w_early,
            min_border_px: t.min_border_px,
        }
    }
}

/// The same table in Markdown.
pub fn table_markdown(table: &[TableRow]) -> String {
    let opt =
        |v: Option<f64>, p: usize| v.map(|v| format!("{v:.p$}")).unwrap_or_else(|| "—".into());
    let mut s = String::from("| law | camera | runs | converged | target lost | degenerate | local minimum | diverged | median iterations to the bounds | median straightness | median early max ‖ω‖ (rad/s) | min border (px) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for t in table {
        let o = t.outcomes;
        s.push_str(&format!(
            "| {} | {} | {} | {} ({:.1}%) | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            t.law,
            t.camera,
            t.runs,
            o[0],
            100.0 * o[0] as f64 / t.runs.max(1) as f64,
            o[1],
            o[2],
            o[3],
            o[4],
            opt(t.median_iterations, 0),
            opt(t.median_straightness, 3),
            opt(t.median_max_w_early, 3),
            opt(t.min_border_px, 1)
        ));
    }
    s
}

/// Bins of start rotation: 12 of 15° from 0° to 180°.
const ROTATION_BIN_DEG: f64 = 15.0;
const ROTATION_BINS: usize = 12;

/// For each (law, camera), `statistic` of its runs in each start-rotation
/// bin (None where it gives none), with the bin centres.
fn by_rotation(rows: &[RunRow], statistic: impl Fn(&[&RunRow]) -> Option<f64>) -> BinnedSeries {
    let centres = (0..ROTATION_BINS)
        .map(|i| (i as f64 + 0.5) * ROTATION_BIN_DEG)
        .collect();
    let series = table(rows)
        .iter()
        .map(|t| {
            let values = (0..ROTATION_BINS)
                .map(|b| {
                    let lo = b as f64 * ROTATION_BIN_DEG;
                    let in_bin: Vec<&RunRow> = rows
                        .iter()
                        .filter(|r| {
                            r.law == t.law
                                && r.camera == t.camera
                                && r.rotation_deg >= lo
                                && r.rotation_deg < lo + ROTATION_BIN_DEG
                        })
                        .collect();
                    statistic(&in_bin)
                })
                .collect();
            (format!("{} / {}", t.law, t.camera), values)
        })
        .collect();
    (centres, series)
}

/// Bin centres, and for each (law, camera) its label and one value per bin
/// (None where the bin gives none).
pub type BinnedSeries = (Vec<f64>, Vec<(String, Vec<Option<f64>>)>);

/// Success rate against the start rotation angle, in 15° bins: for each
/// (law, camera) its rates per bin (None where a bin is empty).
pub fn success_by_rotation(rows: &[RunRow]) -> BinnedSeries {
    by_rotation(rows, |in_bin| {
        (!in_bin.is_empty()).then(|| {
            in_bin
                .iter()
                .filter(|r| r.outcome == Outcome::Converged)
                .count() as f64
                / in_bin.len() as f64
        })
    })
}

/// Median straightness of the converged runs per 15° bin of start
/// rotation, for each (law, camera).
pub fn straightness_by_rotation(rows: &[RunRow]) -> BinnedSeries {
    by_rotation(rows, |in_bin| {
        median(
            in_bin
                .iter()
                .filter(|r| r.outcome == Outcome::Converged)
                .filter_map(|r| r.straightness)
                .collect(),
        )
    })
}

/// Write `runs.csv`, `table.csv`, `table.md` and the two figures of `rows`
/// into `dir`; returns the files written.
pub fn write_outputs(
    dir: &std::path::Path,
    name: &str,
    rows: &[RunRow],
) -> std::io::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let t = table(rows);
    let csv = |file: &str, text: Result<String, crate::rows::CsvError>| {
        text.map_err(|e| std::io::Error::other(format!("{}: {e}", dir.join(file).display())))
    };
    let table_rows: Vec<TableCsvRow> = t.iter().map(TableCsvRow::from).collect();
    let mut written = Vec::new();
    for (file, text) in [
        (
            "runs.csv",
            csv(
                "runs.csv",
                crate::rows::csv_text(&dir.join("runs.csv"), rows),
            )?,
        ),
        (
            "table.csv",
            csv(
                "table.csv",
                crate::rows::csv_text(&dir.join("table.csv"), &table_rows),
            )?,
        ),
        ("table.md", table_markdown(&t)),
    ] {
        let path = dir.join(file);
        std::fs::write(&path, text)?;
        written.push(path);
    }
    let figure_error = |(path, message): (std::path::PathBuf, String)| {
        std::io::Error::other(format!("{}: {message}", path.display()))
    };
    let (x, series) = success_by_rotation(rows);
    written.extend(
        crate::plot::write_binned_figure(
            dir,
            "success_by_rotation",
            (
                &format!("{name}: success rate against the start rotation"),
                "start rotation (deg)",
                "success rate",
            ),
            &x,
            &series,
        )
        .map_err(figure_error)?,
    );
    let (x, series) = straightness_by_rotation(rows);
    written.extend(
        crate::plot::write_binned_figure(
            dir,
            "straightness",
            (
                &format!("{name}: camera path length / straight distance (converged runs, median)"),
                "start rotation (deg)",
                "straightness",
            ),
            &x,
            &series,
        )
        .map_err(figure_error)?,
    );
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_laws_runs_do_not_depend_on_the_other_laws() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/sweeps/smoke.toml");
        let mut sweep = Sweep::load(&path, &[]).unwrap();
        sweep.starts = 2;
        let all = run(&sweep, None, &|| ()).unwrap();
        let first = sweep.laws[0].label();
        sweep.laws.truncate(1);
        let alone = run(&sweep, None, &|| ()).unwrap();
        let strip = |rows: &[RunRow]| -> Vec<RunRow> {
            rows.iter()
                .filter(|r| r.law == first)
                .map(|r| RunRow {
                    run: 0,
                    ..r.clone()
                })
                .collect()
        };
        assert_eq!(strip(&alone).len(), 4);
        // Same starts, same noise: the same rows, to the last digit.
        assert_eq!(strip(&all), strip(&alone));
    }

    #[test]
    fn shards_parse_and_reject_nonsense() {
        assert_eq!(
            "1/4".parse::<Shard>().unwrap(),
            Shard { index: 1, count: 4 }
        );
        for bad in ["4/4", "1", "a/b", "0/0", "-1/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn rows_round_trip_through_csv() {
        let row = RunRow {
            run: 7,
            start: 2,
            law: "classic-2.5d".into(),
            camera: "paper, \"perspective\"".into(),
            observer: "images".into(),
            noise: 2.0,
            model_error: 1.1,
            rotation_deg: 33.123456789012345,
            translation_m: 0.1 + 0.2,
            outcome: Outcome::LocalMinimum,
            iterations: 300,
            path_m: 1.0 / 3.0,
            straightness: None,
            max_w_early: 0.25,
            min_border_px: Some(12.5),
            final_t_m: 1e-17,
            final_r_deg: 3.0,
        };
        let path = std::path::Path::new("runs.csv");
        let text = crate::rows::csv_text(path, std::slice::from_ref(&row)).unwrap();
        assert!(text.starts_with("run,start,law,camera,observer,noise_px2,model_error,rotation_deg,translation_m,outcome,iterations,path_m,straightness,max_w_early,min_border_px,final_t_m,final_r_deg\n"));
        assert!(text.contains(",local-minimum,"), "{text}");
        assert_eq!(
            crate::rows::parse_csv::<RunRow>(path, &text).unwrap(),
            vec![row]
        );
        assert!(crate::rows::parse_csv::<RunRow>(path, "nope\n").is_err());
        for (i, o) in Outcome::ALL.iter().enumerate() {
            let named = serde_json::to_value(o).unwrap();
            assert_eq!(named.as_str(), Some(o.as_str()), "outcome {i}");
        }
    }

    #[test]
    fn medians_and_tables_count_outcomes() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(vec![]), None);
        let row = |run, law: &str, outcome, iterations, straightness, border| RunRow {
            run,
            law: law.into(),
            camera: "cam".into(),
            outcome,
            iterations,
            straightness,
            max_w_early: run as f64,
            min_border_px: border,
            ..RunRow::default()
        };
        let rows = vec![
            row(0, "a", Outcome::Converged, 10, Some(1.5), Some(30.0)),
            row(1, "a", Outcome::Converged, 20, Some(1.1), None),
            row(2, "a", Outcome::TargetLost, 5, None, Some(2.0)),
            row(3, "b", Outcome::Diverged, 300, Some(9.0), Some(7.0)),
            row(4, "a", Outcome::LocalMinimum, 300, Some(4.0), Some(12.0)),
            row(5, "b", Outcome::Degenerate, 1, None, None),
        ];
        let t = table(&rows);
        assert_eq!(t.len(), 2);
        let (a, b) = (&t[0], &t[1]);
        assert_eq!(
            (a.law.as_str(), a.runs, a.outcomes),
            ("a", 4, [2, 1, 0, 1, 0])
        );
        assert_eq!(
            (b.law.as_str(), b.runs, b.outcomes),
            ("b", 2, [0, 0, 1, 0, 1])
        );
        // Iterations and straightness over the converged runs only; the
        // early ω peak over all; the border minimum over the runs that have one.
        assert_eq!(a.median_iterations, Some(15.0));
        assert_eq!(a.median_straightness, Some(1.3));
        assert_eq!(a.median_max_w_early, Some(1.5));
        assert_eq!(a.min_border_px, Some(2.0));
        assert_eq!((b.median_iterations, b.median_straightness), (None, None));
        assert_eq!(b.min_border_px, Some(7.0));
        let csv = TableCsvRow::from(a);
        assert_eq!(
            (csv.converged, csv.target_lost, csv.local_minimum),
            (2, 1, 1)
        );
        assert_eq!(csv.success_rate, 0.5);
    }
}
