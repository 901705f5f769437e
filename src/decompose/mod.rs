//! Stage `decompose`: the homography into all its motions (R, t/d*, n*), and
//! the rule that picks one.
//!
//! Frames as in [`crate::conventions::frames`]: R = cRc*, t/d* = ctc*/d*,
//! n* the board normal in the desired frame.

mod svd;

pub use svd::SvdDecomposer;

use crate::geometry::Pose;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One motion consistent with a homography, H = R + (t/d*) n*ᵀ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarMotion {
    /// cRc*.
    pub current_from_desired_rotation: Rotation3<f64>,
    /// ctc* / d*.
    pub translation_over_depth: Vector3<f64>,
    /// n*, unit.
    pub normal_desired: Vector3<f64>,
}

impl PlanarMotion {
    /// A pure rotation, given as c*Rc: t = 0 and n* = z. For laws that use
    /// only the rotation, and their tests.
    pub fn rotation_only(desired_from_current: &Rotation3<f64>) -> Self {
        Self {
            current_from_desired_rotation: desired_from_current.inverse(),
            translation_over_depth: Vector3::zeros(),
            normal_desired: Vector3::z(),
        }
    }

    /// The motion as a pose cMc* with the translation in units of d*.
    pub fn current_from_desired(&self) -> Pose {
        Pose::from_parts(
            Translation3::from(self.translation_over_depth),
            UnitQuaternion::from_rotation_matrix(&self.current_from_desired_rotation),
        )
    }

    /// The homography it induces.
    pub fn homography(&self) -> Matrix3<f64> {
        self.current_from_desired_rotation.into_inner()
            + self.translation_over_depth * self.normal_desired.transpose()
    }

    /// min over the points of n*ᵀS*: positive when every desired point is in
    /// front of the plane as seen from the desired camera (cheirality on the
    /// sphere).
    pub fn cheirality(&self, desired: &[Vector3<f64>]) -> f64 {
        desired
            .iter()
            .map(|s| self.normal_desired.dot(s))
            .fold(f64::INFINITY, f64::min)
    }
}

/// All motions of a homography and the one chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct Decomposition {
    /// The H decomposed, normalised and signed as by
    /// [`crate::homography::normalise`].
    pub homography: Matrix3<f64>,
    /// Every solution: four in general, one for a pure rotation.
    pub candidates: Vec<PlanarMotion>,
    /// Index of the chosen one in `candidates`.
    pub chosen: usize,
    /// Angle (rad) between the runner-up's n* and the prior minus the chosen
    /// one's, among the candidates that pass cheirality; `None` when only one
    /// passes.
    pub margin_rad: Option<f64>,
    /// Whether the chosen motion passes cheirality. When no candidate does
    /// (near the goal, where t/d* is at the noise level and n* is
    /// ill-determined while R is not), the least violating one is chosen.
    pub cheiral: bool,
}

impl Decomposition {
    /// The chosen motion.
    pub fn motion(&self) -> &PlanarMotion {
        &self.candidates[self.chosen]
    }
}

/// Why a homography was not decomposed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecomposeError {
    /// The homography is not finite or has a zero singular value.
    #[error("the homography is singular or not finite (singular values {singular_values:?})")]
    Singular {
        /// Its singular values.
        singular_values: [f64; 3],
    },
}

/// Decomposes a homography.
pub trait Decomposer {
    /// All motions of `h` and the chosen one. `desired` and `current` are
    /// the sphere points H was estimated from; `h` is rescaled and signed
    /// with [`crate::homography::normalise`] first, so any estimator's output
    /// is accepted.
    fn decompose(
        &self,
        h: &Matrix3<f64>,
        desired: &[Vector3<f64>],
        current: &[Vector3<f64>],
    ) -> Result<Decomposition, DecomposeError>;
}

/// The decomposer of a scenario, by name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DecomposerConfig {
    /// Analytic decomposition from the SVD of H ([`SvdDecomposer`]).
    Svd {
        /// Prior direction of n* in the desired frame, used to choose
        /// between the solutions that pass cheirality.
        #[serde(default = "default_prior_normal")]
        prior_normal: [f64; 3],
    },
}

fn default_prior_normal() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl Default for DecomposerConfig {
    fn default() -> Self {
        DecomposerConfig::Svd {
            prior_normal: default_prior_normal(),
        }
    }
}

impl DecomposerConfig {
    /// Build the decomposer; the prior normal must be finite and non-zero.
    pub fn build(&self) -> Result<Box<dyn Decomposer>, String> {
        match self {
            DecomposerConfig::Svd { prior_normal } => {
                let n = Vector3::from(*prior_normal);
                let unit = n
                    .try_normalize(1e-12)
                    .filter(|u| u.iter().all(|x| x.is_finite()))
                    .ok_or_else(|| {
                        format!("prior_normal = {prior_normal:?} must be a finite, non-zero vector")
                    })?;
                Ok(Box::new(SvdDecomposer::new(unit)))
            }
        }
    }
}

/// The choice rule, shared by every decomposer: keep the candidates with
/// n*ᵀS* > 0 for every desired point; among them take the one whose n* is
/// nearest `prior_normal`; report its margin over the runner-up. When none
/// passes, take the one with the largest min n*ᵀS* and mark the result not
/// cheiral. `candidates` (the motions of the normalised `homography`) must
/// not be empty.
pub fn choose(
    homography: Matrix3<f64>,
    candidates: Vec<PlanarMotion>,
    desired: &[Vector3<f64>],
    prior_normal: &Vector3<f64>,
) -> Decomposition {
    let angle = |m: &PlanarMotion| {
        let n = m.normal_desired;
        n.cross(prior_normal).norm().atan2(n.dot(prior_normal))
    };
    // Every candidate's PlanarMotion::cheirality, in one pass over the
    // points (independent minima, not one pass per candidate).
    let mut cheirality = vec![f64::INFINITY; candidates.len()];
    for s in desired {
        for (c, m) in cheirality.iter_mut().zip(&candidates) {
            *c = c.min(m.normal_desired.dot(s));
        }
    }
    let mut passing: Vec<(f64, usize)> = candidates
        .iter()
        .enumerate()
        .filter(|&(i, _)| cheirality[i] > 0.0)
        .map(|(i, m)| (angle(m), i))
        .collect();
    passing.sort_by(|a, b| a.0.total_cmp(&b.0));
    let Some(&(best_angle, chosen)) = passing.first() else {
        let chosen = (0..candidates.len())
            .max_by(|&a, &b| cheirality[a].total_cmp(&cheirality[b]))
            .unwrap_or(0);
        return Decomposition {
            homography,
            candidates,
            chosen,
            margin_rad: None,
            cheiral: false,
        };
    };
    let margin_rad = passing.get(1).map(|&(a, _)| a - best_angle);
    Decomposition {
        homography,
        candidates,
        chosen,
        margin_rad,
        cheiral: true,
    }
}
