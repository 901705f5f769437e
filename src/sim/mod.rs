//! Stage `simulate`: the closed loop. Observe the board from the current
//! pose, run the pipeline, move the camera by exp(τ dt)
//! ([`crate::conventions::frames`]), repeat until ‖e‖ < tol or the
//! iteration budget is spent; a run whose budget is spent with its error
//! at a floor ends `settled` ([`settle`]).

mod output;
pub mod settle;

pub use output::{
    run_in_memory, write_distance_figure, write_run, write_run_log, Floor, LogRow, PointRow,
    RunError, RunFiles, RunLog, RunOptions, RunSummary,
};

use crate::config::Scenario;
use crate::geometry::{se3, so3, Pose};
use crate::observe::{Observation, Observer};
use crate::pipeline::{Pipeline, PipelineError, StepReport};
use serde::Serialize;

/// One iteration of the loop.
#[derive(Debug, Clone)]
pub struct IterationRecord {
    /// Iteration index, 0 at the start pose.
    pub iteration: u32,
    /// What the camera saw.
    pub observation: Observation,
    /// What the pipeline computed.
    pub report: StepReport,
    /// True c*Mc at this iteration.
    pub desired_from_current: Pose,
    /// The screw τ the camera moved with while it took this iteration's
    /// view: the previous iteration's command (zero at iteration 0).
    pub moving_with: nalgebra::Vector6<f64>,
    /// ‖c*tc‖ (m).
    pub t_err_m: f64,
    /// Angle of c*Rc (degrees).
    pub r_err_deg: f64,
    /// Smallest distance (px) from a seen point to the image border.
    pub min_border_px: f64,
    /// Wall time of this iteration: observation, pipeline and pose update
    /// (the writing of its files comes after and is not included).
    pub iteration_time: std::time::Duration,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "status")]
pub enum Stop {
    /// ‖e‖ < tol.
    Converged,
    /// The iteration budget was spent with ‖e‖ at a floor: its running
    /// median had stopped falling ([`settle::settled_floor`]).
    Settled {
        /// The median ‖e‖ of the last [`settle::SETTLE_WINDOW`] iterations
        /// (in `summary.json` under `floor`, with the pose error there).
        #[serde(skip_serializing)]
        floor_e_norm: f64,
    },
    /// The iteration budget was spent while ‖e‖ was still falling.
    MaxIterations,
    /// Too few board points, or a pair point, left the view.
    TargetLost {
        /// The iteration at which it happened.
        iteration: u32,
        /// Why.
        message: String,
    },
    /// The user interrupted the run (SIGINT).
    Interrupted {
        /// The last iteration written.
        iteration: u32,
    },
    /// Another stage failed (e.g. the pair became degenerate).
    Failed {
        /// The iteration at which it happened.
        iteration: u32,
        /// Why.
        message: String,
    },
    /// The desired view is unusable, so the loop never started (no
    /// iteration is logged).
    DesiredUnusable {
        /// Why, with the scenario fields to change.
        message: String,
    },
}

impl Stop {
    /// Whether the run ended in a fault (exit code 1).
    pub fn is_fault(&self) -> bool {
        !matches!(
            self,
            Stop::Converged | Stop::Settled { .. } | Stop::MaxIterations
        )
    }

    /// Whether this is the fault `expect` declares (`[sim] expect`).
    pub fn is_expected(&self, expect: Option<crate::config::ExpectedFault>) -> bool {
        use crate::config::ExpectedFault;
        matches!(
            (expect, self),
            (Some(ExpectedFault::TargetLost), Stop::TargetLost { .. })
                | (Some(ExpectedFault::Failed), Stop::Failed { .. })
                | (
                    Some(ExpectedFault::DesiredUnusable),
                    Stop::DesiredUnusable { .. }
                )
        )
    }

    /// The status as `summary.json` writes it.
    pub fn name(&self) -> &'static str {
        match self {
            Stop::Converged => "converged",
            Stop::Settled { .. } => "settled",
            Stop::MaxIterations => "max-iterations",
            Stop::TargetLost { .. } => "target-lost",
            Stop::Interrupted { .. } => "interrupted",
            Stop::Failed { .. } => "failed",
            Stop::DesiredUnusable { .. } => "desired-unusable",
        }
    }

    /// What happened, in a sentence.
    pub fn message(&self) -> String {
        match self {
            Stop::Converged => "converged".into(),
            Stop::Settled { floor_e_norm } => format!(
                "settled: over the last {} iterations the median ‖e‖ ({floor_e_norm:.3e}) fell by less than {:.0}%",
                settle::SETTLE_WINDOW,
                100.0 * settle::SETTLE_DROP
            ),
            Stop::MaxIterations => {
                "the iteration budget was spent while ‖e‖ was still falling".into()
            }
            Stop::TargetLost { message, .. }
            | Stop::Failed { message, .. }
            | Stop::DesiredUnusable { message } => message.clone(),
            Stop::Interrupted { iteration } => format!("interrupted after iteration {iteration}"),
        }
    }
}

/// A run that could not start: the desired view itself is unusable.
#[derive(Debug, Clone, thiserror::Error)]
#[error("scenario `{scenario}`: the desired view is unusable: {source}; {hint}")]
pub struct StartError {
    /// The scenario.
    pub scenario: String,
    /// Why.
    pub source: PipelineError,
    /// What the desired view showed, and the scenario fields to change.
    pub hint: String,
}

/// The smallest side (px) of any tag in `truth` whose four corners are
/// all in it, or `None` when no tag is whole.
fn smallest_tag_px(truth: &[crate::observe::ImagePoint]) -> Option<f64> {
    use crate::board::PointName;
    let mut smallest: Option<f64> = None;
    for p in truth {
        let PointName::Corner(id, 0) = p.name else {
            continue;
        };
        let corner = |k| {
            truth
                .iter()
                .find(|q| q.name == PointName::Corner(id, k))
                .map(|q| q.pixel)
        };
        if let (Some(a), Some(b), Some(c), Some(d)) = (corner(0), corner(1), corner(2), corner(3)) {
            let side = [
                (a - b).norm(),
                (b - c).norm(),
                (c - d).norm(),
                (d - a).norm(),
            ]
            .into_iter()
            .fold(f64::INFINITY, f64::min);
            smallest = Some(smallest.map_or(side, |s| s.min(side)));
        }
    }
    smallest
}

/// What `observation` showed of the board, and why points are missing: for
/// an image observation, the board points in the image but not detected
/// and the shortest tag side in pixels.
fn seen_and_why(observation: &Observation, total: usize) -> String {
    let seen = observation.points.len();
    match &observation.frame {
        Some(frame) => {
            let in_image = frame.truth.len();
            let mut s = format!("{seen} of {total} board points detected, {in_image} in the image");
            if in_image > seen {
                match smallest_tag_px(&frame.truth) {
                    Some(px) => s.push_str(&format!(
                        "; the shortest tag side in the image spans {px:.1} px (AprilTag needs about 10 px at stages.detector.decimate = 1, 20 px at 2)"
                    )),
                    None => s.push_str("; no tag is whole in the image"),
                }
            }
            s
        }
        None => format!("{seen} of {total} board points in the image"),
    }
}

/// The closed loop of one scenario.
pub struct Simulation<'a> {
    scenario: &'a Scenario,
    observer: Box<dyn Observer>,
    pipeline: Pipeline,
    desired: Observation,
}

impl<'a> Simulation<'a> {
    /// Observe the desired view and build the pipeline on it.
    pub fn new(scenario: &'a Scenario) -> Result<Self, StartError> {
        Self::remembering(scenario, None)
    }

    /// [`Simulation::new`], the image observer's whole frames and
    /// whole-image searches remembered in `memo` when given: for runs that
    /// see the same first images (a sweep's laws from one start), which
    /// then render and search them once ([`crate::memo::StartMemo`]).
    pub fn remembering(
        scenario: &'a Scenario,
        memo: Option<&crate::memo::StartMemo>,
    ) -> Result<Self, StartError> {
        let start_error = |source| StartError {
            scenario: scenario.name.clone(),
            source,
            hint: "the observer could not be built".into(),
        };
        let mut observer = scenario
            .observer
            .build_remembering(
                scenario.true_camera.clone(),
                scenario.controller_camera.clone(),
                scenario.board.clone(),
                &scenario.stages.detector,
                memo,
            )
            .map_err(|e| {
                start_error(PipelineError::Config {
                    stage: "observer",
                    message: e.to_string(),
                })
            })?;
        let desired_frames: Vec<Observation> = (0..scenario.stages.estimation.desired_frames)
            .map(|_| observer.observe(&scenario.desired_from_board()))
            .collect();
        let desired = desired_frames[0].clone();
        let pipeline = Pipeline::new(
            &scenario.stages,
            scenario.controller_camera.clone(),
            &scenario.board,
            &desired_frames,
        )
        .map_err(|source| {
            let total = scenario.board.points().len();
            let mut hint = format!(
                "the desired view (board centred at poses.desired_depth = {} m) shows {}",
                scenario.desired_depth,
                seen_and_why(&desired, total)
            );
            if desired
                .frame
                .as_ref()
                .is_some_and(|f| f.truth.len() < total)
                || (desired.frame.is_none() && desired.points.len() < total)
            {
                hint.push_str("; the board does not fit the image: increase poses.desired_depth");
            }
            if let crate::control::ControlConfig::VirtualSphere(c) = &scenario.stages.control {
                hint.push_str(&format!(
                    "; the virtual-sphere pair ([stages.control] pair) is ({}, {})",
                    c.pair.p1, c.pair.p2
                ));
            }
            StartError {
                scenario: scenario.name.clone(),
                source,
                hint,
            }
        })?;
        Ok(Self {
            scenario,
            observer,
            pipeline,
            desired,
        })
    }

    /// Render every later frame whole, for a caller that writes or shows
    /// them ([`Observer::keep_whole_frames`]).
    pub fn keep_whole_frames(&mut self) {
        self.observer.keep_whole_frames();
    }

    /// The desired observation.
    pub fn desired(&self) -> &Observation {
        &self.desired
    }

    /// The pipeline.
    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// The pipeline built on the desired view, and that view, for a caller
    /// that closes the loop itself.
    pub fn into_pipeline(self) -> (Pipeline, Observation) {
        (self.pipeline, self.desired)
    }

    /// Run the loop, handing each iteration to `visit` as soon as it is
    /// computed (so a fault later keeps what came before). `visit` may stop
    /// the run by returning an error, which is passed through.
    pub fn run<E>(
        &mut self,
        mut visit: impl FnMut(&IterationRecord) -> Result<(), E>,
    ) -> Result<Stop, E> {
        let sim = self.scenario.sim;
        let desired_from_board = self.scenario.desired_from_board();
        let mut desired_from_current = self.scenario.desired_from_start;
        let mut e_norms = Vec::with_capacity(sim.max_iterations as usize);
        // The screw the camera moved with up to this iteration's view (at
        // rest before the first).
        let mut moving_with = nalgebra::Vector6::zeros();
        for iteration in 0..sim.max_iterations {
            let clock = std::time::Instant::now();
            let current_from_board = desired_from_current.inverse() * desired_from_board;
            let observation = self
                .observer
                .observe_moving(&current_from_board, &moving_with);
            let report = match self.pipeline.step(&observation) {
                Ok(report) => report,
                Err(e) => {
                    let total = self.scenario.board.points().len();
                    return Ok(fault(iteration, &observation, total, e));
                }
            };
            let size = self.scenario.true_camera.size();
            let min_border_px = observation
                .points
                .iter()
                .map(|p| size.border_distance(&p.pixel))
                .fold(f64::INFINITY, f64::min);
            let screw = report.law.velocity;
            let next = desired_from_current * se3::exp(&(screw * sim.dt));
            let record = IterationRecord {
                iteration_time: clock.elapsed(),
                iteration,
                observation,
                desired_from_current,
                moving_with,
                t_err_m: desired_from_current.translation.vector.norm(),
                r_err_deg: so3::log(&desired_from_current.rotation.to_rotation_matrix())
                    .norm()
                    .to_degrees(),
                min_border_px,
                report,
            };
            visit(&record)?;
            let e_norm = record.report.law.error.norm();
            if e_norm < sim.tol {
                return Ok(Stop::Converged);
            }
            e_norms.push(e_norm);
            desired_from_current = next;
            moving_with = screw;
        }
        Ok(match settle::settled_floor(&e_norms) {
            Some(floor_e_norm) => Stop::Settled { floor_e_norm },
            None => Stop::MaxIterations,
        })
    }
}

/// Why [`pose_at_iteration`] has no pose.
#[derive(Debug, Clone, thiserror::Error)]
pub enum PoseAtError {
    /// The loop could not start.
    #[error(transparent)]
    Start(#[from] StartError),
    /// The loop ended before the iteration.
    #[error("the run of `{scenario}` ended before iteration {iteration} ({status}): {message}")]
    Ended {
        /// The scenario.
        scenario: String,
        /// The iteration asked for.
        iteration: u32,
        /// How the run ended ([`Stop::name`]).
        status: &'static str,
        /// Why ([`Stop::message`]).
        message: String,
    },
}

/// Why [`named_pose`] has no pose.
#[derive(Debug, Clone, thiserror::Error)]
pub enum NamedPoseError {
    /// The name is none of `desired`, `start`, `iter:N`.
    #[error("pose `{0}`: expected start, desired or iter:N")]
    Unknown(String),
    /// The run did not reach the iteration.
    #[error(transparent)]
    Run(#[from] PoseAtError),
}

/// A camera pose of a scenario by name ([`named_pose`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NamedPose {
    /// The loop's iteration at it (none for `desired`).
    pub iteration: Option<u32>,
    /// c*Mc.
    pub desired_from_current: Pose,
    /// The screw τ the camera moved with as it took the view there (zero
    /// at `desired` and `start`, the camera at rest).
    pub moving_with: nalgebra::Vector6<f64>,
}

/// A pose of `scenario` by name, as `vsphere render --pose` takes it:
/// `desired` (the identity), `start`, or `iter:N` (iteration N of the closed
/// loop).
pub fn named_pose(scenario: &Scenario, name: &str) -> Result<NamedPose, NamedPoseError> {
    let at_rest = |iteration, desired_from_current| NamedPose {
        iteration,
        desired_from_current,
        moving_with: nalgebra::Vector6::zeros(),
    };
    match name {
        "desired" => Ok(at_rest(None, Pose::identity())),
        "start" => Ok(at_rest(Some(0), scenario.desired_from_start)),
        other => {
            let n: u32 = other
                .strip_prefix("iter:")
                .and_then(|n| n.parse().ok())
                .ok_or_else(|| NamedPoseError::Unknown(other.to_string()))?;
            Ok(pose_at_iteration(scenario, n)?)
        }
    }
}

/// The camera pose c*Mc at iteration `iteration` of `scenario`'s closed
/// loop (0 is the start pose).
pub fn pose_at_iteration(scenario: &Scenario, iteration: u32) -> Result<NamedPose, PoseAtError> {
    let mut simulation = Simulation::new(scenario)?;
    // The visit stops the run with the pose it was asked for.
    let stop = simulation.run(|record| match record.iteration == iteration {
        true => Err(NamedPose {
            iteration: Some(iteration),
            desired_from_current: record.desired_from_current,
            moving_with: record.moving_with,
        }),
        false => Ok(()),
    });
    match stop {
        Err(pose) => Ok(pose),
        Ok(stop) => Err(PoseAtError::Ended {
            scenario: scenario.name.clone(),
            iteration,
            status: stop.name(),
            message: stop.message(),
        }),
    }
}

fn fault(iteration: u32, observation: &Observation, total: usize, error: PipelineError) -> Stop {
    let seen = seen_and_why(observation, total);
    match error {
        PipelineError::Lost { tags, .. } => Stop::TargetLost {
            iteration,
            message: format!("target lost at iteration {iteration} ({tags} tags; {seen})"),
        },
        PipelineError::Control(crate::control::ControlError::Feature(
            crate::features::FeatureError::MissingPoint { name, .. },
        )) => {
            // In the image but not detected, or out of it.
            let in_image = observation
                .frame
                .as_ref()
                .is_some_and(|f| f.truth.iter().any(|p| p.name.to_string() == name));
            let what = if in_image {
                "is in the image but was not detected"
            } else {
                "left the view"
            };
            Stop::TargetLost {
                iteration,
                message: format!(
                    "target lost at iteration {iteration}: virtual-sphere point `{name}` {what} ({seen})"
                ),
            }
        }
        other => Stop::Failed {
            iteration,
            message: format!("iteration {iteration}: {other}"),
        },
    }
}
