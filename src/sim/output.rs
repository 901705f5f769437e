//! The files of one run: `log.csv`, `points.csv`, `summary.json` and the
//! figures. Rows are written and flushed as each iteration completes, whole
//! rows at a time, so a run that stops early leaves valid files behind.

use super::settle::SETTLE_WINDOW;
use super::{IterationRecord, Simulation, StartError, Stop};
use crate::config::Scenario;
use crate::finite::max_or_nan;
use crate::frames::{write_frame, FrameTruth};
use crate::plot;
use crate::rows::{CsvError, CsvFile};
use serde::Serialize;
use std::convert::Infallible;
use std::path::{Path, PathBuf};

/// Why a run's files could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run could not start.
    #[error(transparent)]
    Start(#[from] StartError),
    /// An output file could not be written.
    #[error("cannot write {path}: {source}")]
    Output {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A CSV row could not be written.
    #[error(transparent)]
    Rows(#[from] CsvError),
    /// A value to write is not a finite number.
    #[error("{path}: {source}")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The field and its value.
        source: crate::finite::BadJson,
    },
    /// A frame could not be written.
    #[error("{0}")]
    Frame(String),
    /// The run's video could not be written.
    #[error(transparent)]
    Video(#[from] crate::sink::SinkError),
    /// A figure could not be drawn.
    #[error("cannot draw {path}: {message}")]
    Figure {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Where a settled run rests: over its last `window` iterations
/// ([`super::settle::SETTLE_WINDOW`]), the median ‖e‖ and the mean pose
/// error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Floor {
    /// Iterations it is measured over.
    pub window: usize,
    /// Median ‖e‖.
    pub e_norm_median: f64,
    /// Mean ‖c*tc‖ (m).
    pub t_err_m_mean: f64,
    /// Mean angle of c*Rc (degrees).
    pub r_err_deg_mean: f64,
}

/// What `summary.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Whether ‖e‖ < tol was reached.
    pub converged: bool,
    /// How the run ended.
    #[serde(flatten)]
    pub stop: Stop,
    /// Iterations logged.
    pub iterations: u32,
    /// ‖e‖ at the last logged iteration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_e_norm: Option<f64>,
    /// For a settled run ([`Stop::Settled`]), the floor it settled at.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floor: Option<Floor>,
    /// ‖c*tc‖ (m) at the last logged iteration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_t_err_m: Option<f64>,
    /// Angle of c*Rc (deg) at the last logged iteration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_r_err_deg: Option<f64>,
    /// Largest |ωᵢ| (rad/s) commanded over the run.
    pub max_abs_w: f64,
    /// Largest |vᵢ| (m/s) commanded over the run.
    pub max_abs_v: f64,
    /// Smallest distance (px) of a seen point to the image border.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_border_px: Option<f64>,
    /// Whether every board point was observed at every logged iteration:
    /// projected inside the image (geometry runs) or detected (image
    /// runs). Absent when no iteration was logged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub board_always_seen: Option<bool>,
    /// The virtual-sphere pair (P1, P2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pair: Option<[String; 2]>,
    /// Detections dropped over the run because their id appeared twice in a frame.
    pub dropped_duplicate_ids: usize,
    /// Detections dropped over the run because their id is not on the board.
    pub dropped_unknown_ids: usize,
    /// Tags whose corner refinement failed over the run (raw corners used).
    pub unrefined_tags: usize,
    /// Corners of refined tags kept as detected over the run: a side's edge
    /// strayed from its great circle ([`crate::detect::KeptRaw::PoorEdgeFit`]).
    pub raw_corners_poor_fit: usize,
    /// ... or the refined corner moved beyond its bound
    /// ([`crate::detect::KeptRaw::FarShift`]).
    pub raw_corners_far_shift: usize,
    /// Iterations in which P1 or P2 was not seen and the law used its
    /// bearing predicted through the homography
    /// ([`crate::estimation::EstimationConfig`]).
    pub pair_predicted_iterations: u32,
    /// Figures written, relative to the run folder.
    pub figures: Vec<String>,
}

impl RunSummary {
    /// The summary of a run of `scenario` that logged no iteration.
    pub fn without_iterations(scenario: &Scenario, stop: Stop) -> Self {
        Self {
            scenario: scenario.name.clone(),
            converged: false,
            stop,
            iterations: 0,
            final_e_norm: None,
            floor: None,
            final_t_err_m: None,
            final_r_err_deg: None,
            max_abs_w: 0.0,
            max_abs_v: 0.0,
            min_border_px: None,
            board_always_seen: None,
            pair: None,
            dropped_duplicate_ids: 0,
            dropped_unknown_ids: 0,
            unrefined_tags: 0,
            raw_corners_poor_fit: 0,
            raw_corners_far_shift: 0,
            pair_predicted_iterations: 0,
            figures: Vec::new(),
        }
    }

    /// Whether the run ended in a fault (exit code 1).
    pub fn is_fault(&self) -> bool {
        self.stop.is_fault()
    }
}

/// One row of `log.csv`: one iteration. e0..e5 stay empty for laws with
/// other than six features (‖e‖ is in `e_norm`), `r` for laws without a
/// virtual sphere, `margin_rad` when the decomposition had one candidate.
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
#[allow(missing_docs)] // the columns are documented in the README's table
pub struct LogRow {
    pub iter: u32,
    pub e0: Option<f64>,
    pub e1: Option<f64>,
    pub e2: Option<f64>,
    pub e3: Option<f64>,
    pub e4: Option<f64>,
    pub e5: Option<f64>,
    pub vx: f64,
    pub vy: f64,
    pub vz: f64,
    pub wx: f64,
    pub wy: f64,
    pub wz: f64,
    pub t_err_m: f64,
    pub r_err_deg: f64,
    pub r: Option<f64>,
    pub e_norm: f64,
    pub cond: f64,
    pub margin_rad: Option<f64>,
    pub points_seen: usize,
}

impl LogRow {
    /// The row of `record`.
    pub fn new(record: &IterationRecord) -> Self {
        let law = &record.report.law;
        let e = law.error6().map(|e| e.map(Some)).unwrap_or_default();
        let v = &law.velocity;
        Self {
            iter: record.iteration,
            e0: e[0],
            e1: e[1],
            e2: e[2],
            e3: e[3],
            e4: e[4],
            e5: e[5],
            vx: v[0],
            vy: v[1],
            vz: v[2],
            wx: v[3],
            wy: v[4],
            wz: v[5],
            t_err_m: record.t_err_m,
            r_err_deg: record.r_err_deg,
            r: law.radius,
            e_norm: law.error.norm(),
            cond: law.condition_number(),
            margin_rad: record.report.decomposition.margin_rad,
            points_seen: record.observation.points.len(),
        }
    }
}

/// One row of `points.csv`: a point observed at an iteration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
#[allow(missing_docs)]
pub struct PointRow {
    pub iter: u32,
    pub point: String,
    pub u: f64,
    pub v: f64,
}

/// Open files of a run.
pub struct RunFiles {
    log: CsvFile<LogRow>,
    points: CsvFile<PointRow>,
}

impl RunFiles {
    /// Create `dir` and the CSV files with their headers.
    pub fn create(dir: &Path) -> Result<Self, RunError> {
        std::fs::create_dir_all(dir).map_err(|source| RunError::Output {
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Self {
            log: CsvFile::create(&dir.join("log.csv"))?,
            points: CsvFile::create(&dir.join("points.csv"))?,
        })
    }

    /// Append one iteration: its points and its log row, whole or not at all.
    pub fn append(&mut self, record: &IterationRecord) -> Result<(), RunError> {
        let row = LogRow::new(record);
        let points: Vec<PointRow> = record
            .observation
            .points
            .iter()
            .map(|p| PointRow {
                iter: record.iteration,
                point: p.name.to_string(),
                u: p.pixel.x,
                v: p.pixel.y,
            })
            .collect();
        // Points first, then the log row that completes the iteration; if
        // the row fails, the iteration's points go too, so both files end
        // at the same iteration.
        self.points.append(&points)?;
        if let Err(e) = self.log.append(&[row]) {
            self.points.forget_last();
            return Err(e.into());
        }
        Ok(())
    }
}

/// The summary's running figures, one iteration at a time.
struct Tally {
    iterations: u32,
    last: Option<LastErrors>,
    max_abs_w: f64,
    max_abs_v: f64,
    min_border_px: f64,
    board_always_seen: bool,
    dropped_duplicate_ids: usize,
    dropped_unknown_ids: usize,
    unrefined_tags: usize,
    raw_corners_poor_fit: usize,
    raw_corners_far_shift: usize,
    pair_predicted_iterations: u32,
    /// The pose errors (m, degrees) of the last [`SETTLE_WINDOW`] iterations.
    recent: std::collections::VecDeque<(f64, f64)>,
}

#[derive(Clone, Copy)]
struct LastErrors {
    e_norm: f64,
    t_err_m: f64,
    r_err_deg: f64,
}

impl Default for Tally {
    fn default() -> Self {
        Self {
            iterations: 0,
            last: None,
            max_abs_w: 0.0,
            max_abs_v: 0.0,
            min_border_px: f64::INFINITY,
            board_always_seen: true,
            dropped_duplicate_ids: 0,
            dropped_unknown_ids: 0,
            unrefined_tags: 0,
            raw_corners_poor_fit: 0,
            raw_corners_far_shift: 0,
            pair_predicted_iterations: 0,
            recent: std::collections::VecDeque::with_capacity(SETTLE_WINDOW + 1),
        }
    }
}

impl Tally {
    /// The floor of a settled run: `stop`'s median ‖e‖ and the mean pose
    /// error of the same window.
    fn floor(&self, stop: &Stop) -> Option<Floor> {
        let Stop::Settled { floor_e_norm } = stop else {
            return None;
        };
        let n = self.recent.len() as f64;
        Some(Floor {
            window: self.recent.len(),
            e_norm_median: *floor_e_norm,
            t_err_m_mean: self.recent.iter().map(|r| r.0).sum::<f64>() / n,
            r_err_deg_mean: self.recent.iter().map(|r| r.1).sum::<f64>() / n,
        })
    }

    /// The summary of a run that ended on `stop` after the iterations
    /// pushed.
    fn summary(
        &self,
        scenario: &Scenario,
        stop: Stop,
        pair: Option<[String; 2]>,
        figures: Vec<String>,
    ) -> RunSummary {
        RunSummary {
            scenario: scenario.name.clone(),
            converged: stop == Stop::Converged,
            floor: self.floor(&stop),
            stop,
            iterations: self.iterations,
            final_e_norm: self.last.map(|l| l.e_norm),
            final_t_err_m: self.last.map(|l| l.t_err_m),
            final_r_err_deg: self.last.map(|l| l.r_err_deg),
            max_abs_w: self.max_abs_w,
            max_abs_v: self.max_abs_v,
            min_border_px: Some(self.min_border_px).filter(|d| d.is_finite()),
            board_always_seen: (self.iterations > 0).then_some(self.board_always_seen),
            dropped_duplicate_ids: self.dropped_duplicate_ids,
            dropped_unknown_ids: self.dropped_unknown_ids,
            unrefined_tags: self.unrefined_tags,
            raw_corners_poor_fit: self.raw_corners_poor_fit,
            raw_corners_far_shift: self.raw_corners_far_shift,
            pair_predicted_iterations: self.pair_predicted_iterations,
            pair,
            figures,
        }
    }

    fn push(&mut self, record: &IterationRecord) {
        let velocity = &record.report.law.velocity;
        let max_abs =
            |range: std::ops::Range<usize>| range.map(|i| velocity[i].abs()).fold(0.0, max_or_nan);
        let dropped = &record.observation.dropped;
        self.iterations += 1;
        self.last = Some(LastErrors {
            e_norm: record.report.law.error.norm(),
            t_err_m: record.t_err_m,
            r_err_deg: record.r_err_deg,
        });
        self.max_abs_v = max_or_nan(self.max_abs_v, max_abs(0..3));
        self.max_abs_w = max_or_nan(self.max_abs_w, max_abs(3..6));
        self.min_border_px = self.min_border_px.min(record.min_border_px);
        self.board_always_seen &= record.observation.hidden == 0;
        self.dropped_duplicate_ids += dropped.duplicates;
        self.dropped_unknown_ids += dropped.unknown;
        self.unrefined_tags += dropped.unrefined;
        self.raw_corners_poor_fit += dropped.raw_poor_fit;
        self.raw_corners_far_shift += dropped.raw_far_shift;
        self.pair_predicted_iterations += u32::from(record.report.pair_predicted);
        self.recent.push_back((record.t_err_m, record.r_err_deg));
        if self.recent.len() > SETTLE_WINDOW {
            self.recent.pop_front();
        }
    }
}

/// Write `bytes` to `path` through a temporary file and a rename, so that
/// `path` is either whole or absent.
fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    let partial = path.with_extension("json.partial");
    std::fs::write(&partial, bytes)
        .and_then(|_| std::fs::rename(&partial, path))
        .map_err(|source| {
            let _ = std::fs::remove_file(&partial);
            RunError::Output {
                path: path.to_path_buf(),
                source,
            }
        })
}

/// Options of [`write_run`].
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// Write every rendered frame as `frames/000123.png` with its ground
    /// truth `frames/000123.json` (and `frames/desired.*`).
    pub save_frames: bool,
    /// When set (e.g. by a SIGINT handler), the run stops after the
    /// iteration being written and says `interrupted` in its summary.
    pub interrupt: Option<&'a std::sync::atomic::AtomicBool>,
    /// Also write a video of the run to this file at this frame rate
    /// ([`crate::sink::video`]): each iteration's image (a white frame for
    /// geometry runs) with the points seen, the desired ones and the trails.
    pub video: Option<(&'a Path, f64)>,
}

fn save_frame(
    dir: &Path,
    stem: &str,
    scenario: &Scenario,
    iteration: Option<u32>,
    desired_from_current: &crate::geometry::Pose,
    observation: &crate::observe::Observation,
) -> Result<(), RunError> {
    let Some(frame) = &observation.frame else {
        return Ok(());
    };
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).map_err(|source| RunError::Output {
        path: frames.clone(),
        source,
    })?;
    let current_from_board = desired_from_current.inverse() * scenario.desired_from_board();
    let truth = FrameTruth::new(
        iteration,
        desired_from_current,
        &current_from_board,
        frame,
        Some(&observation.points),
    );
    write_frame(&frames.join(stem), frame, &truth).map_err(|e| RunError::Frame(e.to_string()))
}

/// Run `scenario` and write its files into `dir`. `progress` is advanced
/// once per iteration. A run that stops on a fault still writes its summary
/// and figures and returns `Ok`; see [`RunSummary::is_fault`].
pub fn write_run(
    scenario: &Scenario,
    dir: &Path,
    progress: &indicatif::ProgressBar,
    options: RunOptions<'_>,
) -> Result<RunSummary, RunError> {
    write_run_log(scenario, dir, progress, options).map(|run| run.summary)
}

/// [`write_run`], returning the rows of `log.csv` too.
pub fn write_run_log(
    scenario: &Scenario,
    dir: &Path,
    progress: &indicatif::ProgressBar,
    options: RunOptions<'_>,
) -> Result<RunLog, RunError> {
    let mut files = RunFiles::create(dir)?;
    let mut simulation = match start(scenario) {
        Ok(simulation) => simulation,
        // The files stay (headers only), so a run folder always has its summary.
        Err(unstarted) => {
            write_summary(dir, &unstarted.summary)?;
            return Ok(*unstarted);
        }
    };
    if options.save_frames || options.video.is_some() {
        simulation.keep_whole_frames();
    }
    if options.save_frames {
        let desired = simulation.desired().clone();
        save_frame(
            dir,
            "desired",
            scenario,
            None,
            &crate::geometry::Pose::identity(),
            &desired,
        )?;
    }
    let pair = pair_names(&simulation);
    let mut desired = simulation.desired().clone();
    desired.frame = None;
    let mut video = match options.video {
        Some((path, fps)) => {
            let size = scenario.true_camera.size();
            Some(crate::sink::video::VideoSink::create(
                path,
                fps,
                (size.width, size.height),
                &desired.points,
            )?)
        }
        None => None,
    };
    let mut trace = plot::FigureTrace::default();
    let (log, tally, stop) = run_logged(&mut simulation, options.interrupt, |record| {
        files.append(record)?;
        if let Some(video) = &mut video {
            let caption = format!(
                "{} · iteration {} · |e| = {:.4} · {:.3} m, {:.2} deg to go",
                scenario.name,
                record.iteration,
                record.report.law.error.norm(),
                record.t_err_m,
                record.r_err_deg
            );
            let image = record.observation.frame.as_ref().map(|f| f.image.as_ref());
            video.push(image, &record.observation.points, &caption)?;
        }
        if options.save_frames {
            let stem = format!("{:06}", record.iteration);
            save_frame(
                dir,
                &stem,
                scenario,
                Some(record.iteration),
                &record.desired_from_current,
                &record.observation,
            )?;
        }
        trace.push(record);
        progress.inc(1);
        Ok::<(), RunError>(())
    })?;
    if let Some(video) = &mut video {
        video.finish()?;
    }
    let figures = plot::write_figures(dir, scenario, &desired, &trace)
        .map_err(|(path, message)| RunError::Figure { path, message })?;
    let figures = figures
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    let summary = tally.summary(scenario, stop, pair, figures);
    write_summary(dir, &summary)?;
    Ok(RunLog { log, summary })
}

/// A run kept in memory: its `log.csv` rows and its summary (which lists
/// no figures), with no file written.
#[derive(Debug, Clone)]
pub struct RunLog {
    /// One row per iteration, as `log.csv` has them.
    pub log: Vec<LogRow>,
    /// What `summary.json` would hold.
    pub summary: RunSummary,
}

/// Run `scenario` without writing anything: the rows and summary that
/// [`write_run`] would write, for callers that want the numbers (the
/// Python package). `interrupt` stops the run as in [`RunOptions`].
pub fn run_in_memory(
    scenario: &Scenario,
    interrupt: Option<&std::sync::atomic::AtomicBool>,
) -> RunLog {
    let mut simulation = match start(scenario) {
        Ok(simulation) => simulation,
        Err(unstarted) => return *unstarted,
    };
    let pair = pair_names(&simulation);
    let (log, tally, stop) =
        match run_logged(&mut simulation, interrupt, |_| Ok::<(), Infallible>(())) {
            Ok(run) => run,
            Err(never) => match never {},
        };
    RunLog {
        log,
        summary: tally.summary(scenario, stop, pair, Vec::new()),
    }
}

/// The simulation of `scenario`, or, when its desired view is unusable,
/// the run that never started (no rows, status `desired-unusable`).
fn start(scenario: &Scenario) -> Result<Simulation<'_>, Box<RunLog>> {
    Simulation::new(scenario).map_err(|e| {
        let stop = Stop::DesiredUnusable {
            message: e.to_string(),
        };
        Box::new(RunLog {
            log: Vec::new(),
            summary: RunSummary::without_iterations(scenario, stop),
        })
    })
}

/// Why [`run_logged`] stopped the loop early.
enum Halt<E> {
    /// The interrupt flag was raised after this iteration.
    Interrupted(u32),
    /// `visit` failed.
    Failed(E),
}

/// The loop of every run: `visit` each iteration (the files of a written
/// run), then its `log.csv` row and the summary's tally, and stop after the
/// iteration in which `interrupt` is raised (status `interrupted`).
fn run_logged<E>(
    simulation: &mut Simulation<'_>,
    interrupt: Option<&std::sync::atomic::AtomicBool>,
    mut visit: impl FnMut(&IterationRecord) -> Result<(), E>,
) -> Result<(Vec<LogRow>, Tally, Stop), E> {
    let mut log = Vec::new();
    let mut tally = Tally::default();
    let result = simulation.run(|record| {
        visit(record).map_err(Halt::Failed)?;
        log.push(LogRow::new(record));
        tally.push(record);
        match interrupt {
            Some(flag) if flag.load(std::sync::atomic::Ordering::SeqCst) => {
                Err(Halt::Interrupted(record.iteration))
            }
            _ => Ok(()),
        }
    });
    let stop = match result {
        Ok(stop) => stop,
        Err(Halt::Interrupted(iteration)) => Stop::Interrupted { iteration },
        Err(Halt::Failed(e)) => return Err(e),
    };
    Ok((log, tally, stop))
}

fn pair_names(simulation: &Simulation<'_>) -> Option<[String; 2]> {
    simulation
        .pipeline()
        .pair()
        .map(|(a, b)| [a.to_string(), b.to_string()])
}

/// Write `dir/summary.json`, whole or not at all.
fn write_summary(dir: &Path, summary: &RunSummary) -> Result<(), RunError> {
    let path = dir.join("summary.json");
    let json = crate::finite::json_text(summary, true).map_err(|source| RunError::NonFinite {
        path: path.clone(),
        source,
    })?;
    write_whole(&path, (json + "\n").as_bytes())
}

/// `distance_to_goal_<experiment>.{png,svg}` in `out`: log₁₀ ‖c*tc‖ against
/// the iteration for the run folders `out/<name>` (read back from their
/// `log.csv`), one figure per experiment (the name up to `-ideal`, `-paper`
/// or `-images`), so that several laws on one experiment compare on one
/// figure (a camera retreat climbs).
pub fn write_distance_figure(out: &Path, names: &[String]) -> Result<Vec<PathBuf>, RunError> {
    let experiment = |name: &str| {
        ["-ideal", "-paper", "-images"]
            .iter()
            .filter_map(|m| name.find(m))
            .min()
            .map_or(name.to_string(), |i| name[..i].to_string())
    };
    let mut groups: Vec<(String, Vec<String>)> = Vec::new();
    for name in names {
        let key = experiment(name);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, members)) => members.push(name.clone()),
            None => groups.push((key, vec![name.clone()])),
        }
    }
    let mut written = Vec::new();
    for (key, members) in groups {
        written.extend(distance_figure(out, &key, &members)?);
    }
    Ok(written)
}

fn distance_figure(out: &Path, key: &str, names: &[String]) -> Result<Vec<PathBuf>, RunError> {
    let mut longest = 0;
    let mut series = Vec::new();
    for name in names {
        let rows: Vec<LogRow> = crate::rows::read_csv(&out.join(name).join("log.csv"))?;
        let values: Vec<Option<f64>> = rows
            .iter()
            .map(|row| Some(row.t_err_m).filter(|v| *v > 0.0).map(f64::log10))
            .collect();
        longest = longest.max(values.len());
        series.push((name.clone(), values));
    }
    for (_, values) in series.iter_mut() {
        values.resize(longest, None);
    }
    let x: Vec<f64> = (0..longest).map(|i| i as f64).collect();
    plot::write_binned_figure(
        out,
        &format!("distance_to_goal_{key}"),
        (
            &format!("{key}: distance of the camera to the goal"),
            "iteration",
            "log10 |c*tc| (m)",
        ),
        &x,
        &series,
    )
    .map_err(|(path, message)| RunError::Figure { path, message })
}
