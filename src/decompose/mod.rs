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
pub trait Decomposer: Send + Sync {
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
    // One pass over the candidates, no allocation: each one's
    // PlanarMotion::cheirality, the two smallest prior angles
    // among those that pass (the first of equal ones first), and the
    // largest cheirality (the last of equal ones) should none pass.
    let mut best: Option<(f64, usize)> = None;
    let mut second_angle: Option<f64> = None;
    let mut most_cheiral: Option<(f64, usize)> = None;
    for (i, m) in candidates.iter().enumerate() {
        let cheirality = m.cheirality(desired);
        if most_cheiral.is_none_or(|(c, _)| cheirality.total_cmp(&c).is_ge()) {
            most_cheiral = Some((cheirality, i));
        }
        if cheirality > 0.0 {
            let a = angle(m);
            match best {
                Some((best_angle, _)) if a >= best_angle => {
                    if second_angle.is_none_or(|second| a < second) {
                        second_angle = Some(a);
                    }
                }
                _ => {
                    second_angle = best.map(|(b, _)| b);
                    best = Some((a, i));
                }
            }
        }
    }
    let Some((best_angle, chosen)) = best else {
        return Decomposition {
            homography,
            candidates,
            chosen: most_cheiral.map_or(0, |(_, i)| i),
            margin_rad: None,
            cheiral: false,
        };
    };
    let margin_rad = second_angle.map(|a| a - best_angle);
    Decomposition {
        homography,
        candidates,
        chosen,
        margin_rad,
        cheiral: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// `choose` by its definition: sort the cheiral candidates by prior
    /// angle (stable), else take the most cheiral (the last of equal ones).
    fn plain_choice(
        candidates: &[PlanarMotion],
        desired: &[Vector3<f64>],
        prior: &Vector3<f64>,
    ) -> (usize, Option<f64>, bool) {
        let angle = |m: &PlanarMotion| {
            let n = m.normal_desired;
            n.cross(prior).norm().atan2(n.dot(prior))
        };
        let cheirality: Vec<f64> = candidates.iter().map(|m| m.cheirality(desired)).collect();
        let mut passing: Vec<(f64, usize)> = (0..candidates.len())
            .filter(|&i| cheirality[i] > 0.0)
            .map(|i| (angle(&candidates[i]), i))
            .collect();
        passing.sort_by(|a, b| a.0.total_cmp(&b.0));
        match passing.first() {
            Some(&(best, i)) => (i, passing.get(1).map(|&(a, _)| a - best), true),
            None => {
                let i = (0..candidates.len())
                    .max_by(|&a, &b| cheirality[a].total_cmp(&cheirality[b]))
                    .unwrap_or(0);
                (i, None, false)
            }
        }
    }

    #[test]
    fn a_candidate_with_a_desired_point_on_its_plane_is_not_cheiral() {
        // Regression (cargo-mutants): `cheirality > 0.0` → `>= 0.0`
        // survived. Candidate 0 is nearest the prior but has a desired
        // bearing exactly on its plane (n*ᵀS* = 0): candidate 1 is chosen.
        let motion = |n: Vector3<f64>| PlanarMotion {
            current_from_desired_rotation: nalgebra::Rotation3::identity(),
            translation_over_depth: Vector3::zeros(),
            normal_desired: n,
        };
        let desired = [Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.6, 0.0, 0.8)];
        let tilted = Vector3::new(0.6, 0.0, 0.8);
        let candidates = vec![motion(Vector3::z()), motion(tilted)];
        assert_eq!(candidates[0].cheirality(&desired), 0.0);
        let d = choose(Matrix3::identity(), candidates, &desired, &Vector3::z());
        assert_eq!(d.chosen, 1);
        assert!(d.cheiral);
    }

    #[test]
    fn choose_equals_its_definition() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let unit = |rng: &mut rand_chacha::ChaCha8Rng| {
            Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize()
        };
        let (mut cheiral, mut not_cheiral, mut tied) = (0, 0, 0);
        for trial in 0..3000 {
            let count = 1 + trial % 4;
            let mut candidates: Vec<PlanarMotion> = (0..count)
                .map(|_| PlanarMotion {
                    current_from_desired_rotation: Rotation3::identity(),
                    translation_over_depth: Vector3::zeros(),
                    normal_desired: unit(&mut rng),
                })
                .collect();
            if trial % 10 == 0 && count > 1 {
                // Equal candidates: ties in angle and cheirality.
                candidates[1] = candidates[0];
                tied += 1;
            }
            // Points in a cone around a random axis: some candidates see
            // all of them in front, some not.
            let axis = unit(&mut rng);
            let desired: Vec<Vector3<f64>> = (0..10)
                .map(|_| (axis * 2.0 + unit(&mut rng)).normalize())
                .collect();
            let prior = unit(&mut rng);
            let d = choose(Matrix3::identity(), candidates.clone(), &desired, &prior);
            let (chosen, margin, is_cheiral) = plain_choice(&candidates, &desired, &prior);
            assert_eq!(
                (d.chosen, d.margin_rad, d.cheiral),
                (chosen, margin, is_cheiral),
                "trial {trial}"
            );
            if is_cheiral {
                cheiral += 1;
            } else {
                not_cheiral += 1;
            }
        }
        assert!(
            cheiral > 500 && not_cheiral > 100 && tied > 100,
            "{cheiral} / {not_cheiral} / {tied}"
        );
    }
}
