//! Stage `simulate`: the closed loop. Observe the board from the current
//! pose, run the pipeline, move the camera by exp(τ dt)
//! ([`crate::conventions::frames`]), repeat until ‖e‖ < tol or the
//! iteration budget is spent.

mod output;

pub use output::{
    write_distance_figure, write_run, LogRow, PointRow, RunError, RunFiles, RunOptions, RunSummary,
};

use crate::camera::CentralCamera;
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
    /// The iteration budget was spent.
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
}

impl Stop {
    /// Whether the run ended in a fault (exit code 1).
    pub fn is_fault(&self) -> bool {
        matches!(
            self,
            Stop::TargetLost { .. } | Stop::Failed { .. } | Stop::Interrupted { .. }
        )
    }
}

/// A run that could not start: the desired view itself is unusable.
#[derive(Debug, Clone, thiserror::Error)]
#[error("scenario `{scenario}`: the desired view is unusable: {source}")]
pub struct StartError {
    /// The scenario.
    pub scenario: String,
    /// Why.
    pub source: PipelineError,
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
        let start_error = |source| StartError {
            scenario: scenario.name.clone(),
            source,
        };
        let mut observer = scenario
            .observer
            .build(
                scenario.true_camera,
                scenario.controller_camera,
                scenario.board.clone(),
                &scenario.stages.detector,
            )
            .map_err(|e| {
                start_error(PipelineError::Config {
                    stage: "observer",
                    message: e.to_string(),
                })
            })?;
        let desired = observer.observe(&scenario.desired_from_board());
        let pipeline = Pipeline::new(
            &scenario.stages,
            scenario.controller_camera,
            &scenario.board,
            &desired,
        )
        .map_err(start_error)?;
        Ok(Self {
            scenario,
            observer,
            pipeline,
            desired,
        })
    }

    /// The desired observation.
    pub fn desired(&self) -> &Observation {
        &self.desired
    }

    /// The pipeline.
    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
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
        for iteration in 0..sim.max_iterations {
            let clock = std::time::Instant::now();
            let current_from_board = desired_from_current.inverse() * desired_from_board;
            let observation = self.observer.observe(&current_from_board);
            let report = match self.pipeline.step(&observation) {
                Ok(report) => report,
                Err(e) => return Ok(fault(iteration, &observation, e)),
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
                t_err_m: desired_from_current.translation.vector.norm(),
                r_err_deg: so3::log(&desired_from_current.rotation.to_rotation_matrix())
                    .norm()
                    .to_degrees(),
                min_border_px,
                report,
            };
            visit(&record)?;
            if record.report.law.error.norm() < sim.tol {
                return Ok(Stop::Converged);
            }
            desired_from_current = next;
        }
        Ok(Stop::MaxIterations)
    }
}

fn fault(iteration: u32, observation: &Observation, error: PipelineError) -> Stop {
    let seen = observation.points.len();
    match error {
        PipelineError::Lost { tags, .. } => Stop::TargetLost {
            iteration,
            message: format!("target lost at iteration {iteration} ({tags} tags, {seen} points seen)"),
        },
        PipelineError::Control(crate::control::ControlError::Feature(
            crate::features::FeatureError::MissingPoint { name, .. },
        )) => Stop::TargetLost {
            iteration,
            message: format!(
                "target lost at iteration {iteration}: virtual-sphere point `{name}` left the view ({seen} points seen)"
            ),
        },
        other => Stop::Failed {
            iteration,
            message: format!("iteration {iteration}: {other}"),
        },
    }
}
