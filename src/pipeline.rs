//! The stages chained: observation → lift → homography → decomposition →
//! estimation options ([`crate::estimation`]) → features and law. [`Pipeline::step`] returns one [`StepReport`] with
//! everything it computed; logs, plots and tests read that report.

use crate::board::Board;
use crate::camera::Camera;
use crate::control::{ControlConfig, ControlError, ControlLaw, LawOutput};
use crate::decompose::{DecomposeError, Decomposer, DecomposerConfig, Decomposition};
use crate::detect::DetectorConfig;
use crate::estimation::{average_views, pair_view, EstimationConfig, EstimationError};
use crate::homography::{HomographyConfig, HomographyError, HomographyEstimator, MIN_POINTS};
use crate::lift::{Lifter, LifterConfig, SphereView};
use crate::observe::Observation;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// The stage choices, by name: the `[stages]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StagesConfig {
    /// `[stages.detector]`, used by image observers.
    #[serde(default)]
    pub detector: DetectorConfig,
    /// `[stages.lifter]`.
    #[serde(default)]
    pub lifter: LifterConfig,
    /// `[stages.homography]`.
    #[serde(default)]
    pub homography: HomographyConfig,
    /// `[stages.decomposer]`.
    #[serde(default)]
    pub decomposer: DecomposerConfig,
    /// `[stages.estimation]`: the options for noisy views (all off, the
    /// paper's method, by default).
    #[serde(default)]
    pub estimation: EstimationConfig,
    /// `[stages.control]`.
    #[serde(default)]
    pub control: ControlConfig,
}

/// Why a pipeline could not be built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PipelineError {
    /// Too few board points to estimate a homography.
    #[error("target lost: {seen} board points matched the desired view ({tags} tags), at least {needed} are needed")]
    Lost {
        /// Points matched.
        seen: usize,
        /// Tags with at least one matched point.
        tags: usize,
        /// Points needed.
        needed: usize,
    },
    /// A stage's configuration is invalid.
    #[error("stage `{stage}`: {message}")]
    Config {
        /// The stage.
        stage: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The homography stage failed.
    #[error("homography: {0}")]
    Homography(#[from] HomographyError),
    /// The decomposition stage failed.
    #[error("decomposition: {0}")]
    Decompose(#[from] DecomposeError),
    /// The control stage failed.
    #[error("control: {0}")]
    Control(#[from] ControlError),
    /// An estimation option is invalid.
    #[error(transparent)]
    Estimation(#[from] EstimationError),
}

/// Everything one step computed.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// The current points on the sphere.
    pub current: SphereView,
    /// Pixels that could not be lifted (outside the mirror).
    pub unliftable: usize,
    /// Number of correspondences with the desired view.
    pub correspondences: usize,
    /// The estimated homography, normalised and signed, all its motions and
    /// the chosen one.
    pub decomposition: Decomposition,
    /// Features, error, interaction and velocity.
    pub law: LawOutput,
    /// P1 or P2 was not seen and the law used its bearing predicted
    /// through the homography ([`crate::estimation::pair_view`]).
    pub pair_predicted: bool,
    /// Wall time of each stage of this step.
    pub timings: StepTimings,
}

/// Wall time of each stage of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepTimings {
    /// Lifting and matching the points.
    pub lift: Duration,
    /// Homography estimation.
    pub homography: Duration,
    /// Decomposition and choice.
    pub decompose: Duration,
    /// Features, interaction and law.
    pub control: Duration,
}

/// The built stages and the desired view.
pub struct Pipeline {
    lifter: Box<dyn Lifter>,
    homography: Box<dyn HomographyEstimator>,
    decomposer: Box<dyn Decomposer>,
    estimation: EstimationConfig,
    law: Box<dyn ControlLaw>,
    desired: SphereView,
}

impl Pipeline {
    /// Build the stages of `config` for the controller's `camera` model and
    /// fix the desired view from the frames `desired` (one, or
    /// `[stages.estimation] desired_frames`), averaged on the sphere
    /// ([`average_views`]).
    pub fn new(
        config: &StagesConfig,
        camera: Camera,
        board: &Board,
        desired: &[Observation],
    ) -> Result<Self, PipelineError> {
        config.estimation.validate()?;
        let lifter = config.lifter.build(camera.clone());
        let views: Vec<SphereView> = desired
            .iter()
            .map(|observation| lift_all(lifter.as_ref(), observation).0)
            .collect();
        let desired = average_views(&views);
        if desired.len() < MIN_POINTS {
            return Err(PipelineError::Lost {
                seen: desired.len(),
                tags: tag_count(&desired),
                needed: MIN_POINTS,
            });
        }
        let decomposer = config
            .decomposer
            .build()
            .map_err(|message| PipelineError::Config {
                stage: "decomposer",
                message,
            })?;
        let law = config.control.build(board, &desired, camera.as_ref())?;
        Ok(Self {
            lifter,
            homography: config.homography.build(),
            decomposer,
            estimation: config.estimation,
            law,
            desired,
        })
    }

    /// The desired view on the sphere.
    pub fn desired(&self) -> &SphereView {
        &self.desired
    }

    /// The law's virtual-sphere pair, if any.
    pub fn pair(&self) -> Option<(crate::board::PointName, crate::board::PointName)> {
        self.law.pair()
    }

    /// Run every stage on one observation.
    pub fn step(&self, observation: &Observation) -> Result<StepReport, PipelineError> {
        let clock = Instant::now();
        let (current, unliftable) = lift_all(self.lifter.as_ref(), observation);
        let (desired_points, current_points) = common_points(&self.desired, &current);
        if current_points.len() < MIN_POINTS {
            return Err(PipelineError::Lost {
                seen: current_points.len(),
                tags: tag_count(&current),
                needed: MIN_POINTS,
            });
        }
        let lift = clock.elapsed();
        // Normalised by the decomposer, which has HᵀH's eigenvalues at hand.
        let homography = self
            .homography
            .estimate_up_to_scale(&desired_points, &current_points)?;
        let after_homography = clock.elapsed();
        let decomposition =
            self.decomposer
                .decompose(&homography, &desired_points, &current_points)?;
        let after_decompose = clock.elapsed();
        let (law, pair_predicted) = match self.law.pair() {
            Some(pair) if self.estimation.predicts_pair() => {
                let (view, prediction) = pair_view(
                    &self.estimation,
                    pair,
                    &decomposition.homography,
                    &self.desired,
                    &current,
                );
                let law = self.law.compute(&view, decomposition.motion())?;
                (law, prediction.lost_predicted)
            }
            _ => (self.law.compute(&current, decomposition.motion())?, false),
        };
        let timings = StepTimings {
            lift,
            homography: after_homography - lift,
            decompose: after_decompose - after_homography,
            control: clock.elapsed() - after_decompose,
        };
        Ok(StepReport {
            timings,
            correspondences: current_points.len(),
            current,
            unliftable,
            decomposition,
            law,
            pair_predicted,
        })
    }
}

fn lift_all(lifter: &dyn Lifter, observation: &Observation) -> (SphereView, usize) {
    let mut failed = 0;
    // Collected in one go: points in board order are already in name
    // order, so the view is taken as it comes (a later duplicate wins, as
    // with inserts).
    let view = observation
        .points
        .iter()
        .filter_map(|point| match lifter.lift(&point.pixel) {
            Ok(s) => Some((point.name, s)),
            Err(_) => {
                failed += 1;
                None
            }
        })
        .collect();
    (view, failed)
}

/// The (S*, S) of the points in both views, in name order: one merge of
/// the two sorted views.
fn common_points(
    desired: &SphereView,
    current: &SphereView,
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let capacity = desired.len().min(current.len());
    let (mut d, mut c) = (Vec::with_capacity(capacity), Vec::with_capacity(capacity));
    let (mut desired, mut current) = (desired.iter().peekable(), current.iter().peekable());
    while let (Some((dn, ds)), Some((cn, cs))) = (desired.peek(), current.peek()) {
        match dn.cmp(cn) {
            std::cmp::Ordering::Less => {
                desired.next();
            }
            std::cmp::Ordering::Greater => {
                current.next();
            }
            std::cmp::Ordering::Equal => {
                d.push(**ds);
                c.push(**cs);
                desired.next();
                current.next();
            }
        }
    }
    (d, c)
}

fn tag_count(view: &SphereView) -> usize {
    let mut tags: Vec<u32> = view.keys().map(|n| n.tag()).collect();
    tags.dedup();
    tags.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board::PointName;

    #[test]
    fn the_merge_of_two_views_equals_the_lookups() {
        let point = |i: u32, z: f64| Vector3::new(i as f64, 1.0, z);
        let names = |ids: &[u32], z: f64| -> SphereView {
            ids.iter()
                .flat_map(|&id| {
                    [
                        (PointName::Centre(id), point(id, z)),
                        (PointName::Corner(id, (id % 4) as u8), point(100 + id, z)),
                    ]
                })
                .collect()
        };
        let desired = names(&[0, 1, 2, 4, 7, 8], 0.5);
        for current in [
            names(&[1, 2, 3, 8, 9], -0.5),
            names(&[], -0.5),
            names(&[0, 1, 2, 4, 7, 8], -0.5),
            names(&[5, 6], -0.5),
        ] {
            let plain: (Vec<_>, Vec<_>) = current
                .iter()
                .filter_map(|(name, s)| desired.get(name).map(|d| (*d, *s)))
                .unzip();
            assert_eq!(common_points(&desired, &current), plain);
        }
    }
}
