//! `virtual-sphere-2d` (research): the paper's law with its θu, taken from
//! the homography, replaced by rotational features computed from the
//! spherical image alone (no homography, no decomposition).
//! Derivation and measurements: `docs/virtual-sphere-2d.md`.
//!
//! **Many virtual spheres.** The pair (P1, P2) is translated across the
//! board: every board point P_k whose translate P_k ± (P2 − P1) is also a
//! board point (its partner) carries a virtual sphere of its own, with the
//! feature s_k = S_k / r_k of eqs. (5)–(6), computed from the two bearings
//! only. The paper's s1 is the sphere of P1. Since s_k = P_k / R_k (eq. 5),
//! the s_k are the board's points in the camera frame, each scaled by its
//! sphere's radius; all pairs have the same board offset, so the R_k are
//! close to one another and R̂ estimates them all.
//!
//! **Rotational features.** The centred features d_k = s_k − s̄ (over the
//! spheres seen in both views; d*_k likewise at the goal) are aligned by
//! the rotation that best carries the current set onto the desired one
//! (the orthogonal Procrustes problem):
//!
//! ```text
//! R̂ = argmin_R Σ |d*_k − R d_k|² = argmax_R tr(Rᵀ B),   B = Σ d*_k d_kᵀ
//! ```
//!
//! (R̂ = U diag(1, 1, det UVᵀ) Vᵀ from B = U Σ Vᵀ), and s_ω = θu(R̂),
//! s_ω* = 0 ([`crate::conventions::theta_u_sign`]). Under a pure rotation
//! every s_k turns by c*Rc, so R̂ = c*Rc and s_ω is the paper's θu exactly.
//! Under a translation, with the radii held fixed as eqs. (11)–(12) hold
//! R, every s_k moves by −v/R_k: equal radii leave the centred set, and so
//! s_ω, unchanged. That is the decoupling of eq. (15), here without the
//! homography.
//!
//! **Interaction.** Write dR̂/dt = R̂ [φ]×. R̂ stays optimal, so P = R̂ᵀB
//! stays symmetric; differentiating and using [φ]×P + P[φ]× =
//! [(tr P · I − P) φ]×:
//!
//! ```text
//! (tr P · I − P) φ = Σ ḋ_k × a_k,   a_k = R̂ᵀ d*_k
//! ṡ_k = L_k τ,   L_k = [ −I/R_k   [s_k]× ]                              (eq. 12)
//! φ = Φ τ,   Φ = −(tr P · I − P)⁻¹ Σ [a_k]× (L_k − L̄)
//! ṡ_ω = L_ω(s_ω) φ                                                      (eq. 14)
//! ```
//!
//! L = [L_s1 ; L_ω Φ]. With every R_k replaced by R̂, as the law does, the
//! v block of Φ is zero and L̂ is block triangular, as eq. (15); at a pure
//! rotation (a_k = d_k) the ω block of Φ is the identity, as eq. (13).
//! The law is τ = −λ L̂⁻¹ e.

use super::virtual_sphere::{default_min_radius, default_r_hat, sphere};
use super::{default_lambda, ControlError, ControlLaw, LawOutput};
use crate::board::{Board, PointName};
use crate::decompose::PlanarMotion;
use crate::features::{resolve_pair, FeatureError, PairSpec, ThetaU};
use crate::geometry::so3::hat;
use crate::lift::SphereView;
use nalgebra::{Matrix3, Matrix3x6, Matrix6, Rotation3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Parameters of [`VirtualSphere2dLaw`] (defaults: the paper's λ and R̂).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VirtualSphere2dConfig {
    /// Gain λ > 0 (1/s).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// The constant estimate R̂ > 0 of every virtual sphere's radius (m).
    #[serde(default = "default_r_hat")]
    pub r_hat: f64,
    /// The points of the paper's virtual sphere; their board offset
    /// P2 − P1 pairs every other sphere.
    #[serde(default)]
    pub pair: PairSpec,
    /// Below this r (eq. 6) a pair is degenerate.
    #[serde(default = "default_min_radius")]
    pub min_radius: f64,
}

impl Default for VirtualSphere2dConfig {
    fn default() -> Self {
        Self {
            lambda: default_lambda(),
            r_hat: default_r_hat(),
            pair: PairSpec::default(),
            min_radius: default_min_radius(),
        }
    }
}

impl VirtualSphere2dConfig {
    /// Check λ, R̂, min_radius and the pair as the paper's law does.
    pub fn validate(&self) -> Result<(), ControlError> {
        super::VirtualSphereConfig {
            lambda: self.lambda,
            r_hat: self.r_hat,
            pair: self.pair,
            min_radius: self.min_radius,
            ..Default::default()
        }
        .validate()
    }
}

/// Fewer spheres than this cannot fix a rotation.
const MIN_SPHERES: usize = 3;

/// The smallest eigenvalue of tr P · I − P over tr P below which the
/// centred features are too close to one line to fix a rotation.
const MIN_SPREAD: f64 = 1e-9;

/// Two board points closer than this (m) are the same point.
const SAME_POINT: f64 = 1e-9;

/// The Procrustes alignment R̂ of the centred features and what its rate
/// needs.
struct Alignment {
    /// R̂ (desired from current, for a pure rotation c*Rc).
    rotation: Rotation3<f64>,
    /// (tr P · I − P)⁻¹.
    spread_inverse: Matrix3<f64>,
}

impl Alignment {
    /// Align `pairs` = (d*_k, d_k), already centred.
    fn new(pairs: &[(Vector3<f64>, Vector3<f64>)]) -> Result<Self, ControlError> {
        let degenerate = |spread: f64| ControlError::DegenerateAlignment {
            spheres: pairs.len(),
            spread: if spread.is_finite() { spread } else { 0.0 },
        };
        if pairs.len() < MIN_SPHERES {
            return Err(degenerate(0.0));
        }
        let b: Matrix3<f64> = pairs
            .iter()
            .map(|(desired, current)| desired * current.transpose())
            .sum();
        let svd = b.svd(true, true);
        let (u, v_t) = svd.u.zip(svd.v_t).ok_or_else(|| degenerate(0.0))?;
        let flip = (u * v_t).determinant().signum();
        let rotation = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, flip)) * v_t;
        let p = rotation.transpose() * b;
        // tr P · I − P has eigenvalues σ1 + σ2, σ1 + σ3', σ2 + σ3' (σ3' signed).
        let sigma = svd.singular_values;
        let spread = (sigma[1] + flip * sigma[2]) / p.trace();
        if spread.is_nan() || spread <= MIN_SPREAD {
            return Err(degenerate(spread));
        }
        let spread_inverse = (Matrix3::identity() * p.trace() - p)
            .try_inverse()
            .ok_or_else(|| degenerate(spread))?;
        Ok(Self {
            rotation: Rotation3::from_matrix_unchecked(rotation),
            spread_inverse,
        })
    }

    /// Φ with φ = Φ τ (dR̂/dt = R̂[φ]×), from the interactions
    /// `centred_interactions` of the d_k (L_k − L̄).
    fn rate(
        &self,
        pairs: &[(Vector3<f64>, Vector3<f64>)],
        centred_interactions: &[Matrix3x6<f64>],
    ) -> Matrix3x6<f64> {
        let sum: Matrix3x6<f64> = pairs
            .iter()
            .zip(centred_interactions)
            .map(|((desired, _), l)| hat(&(self.rotation.transpose() * desired)) * l)
            .sum();
        -self.spread_inverse * sum
    }
}

/// One virtual sphere: centre, partner, and s_k* at the goal.
#[derive(Debug, Clone, Copy)]
struct Sphere {
    centre: PointName,
    partner: PointName,
    desired: Vector3<f64>,
}

/// The image-only variant of the paper's law.
#[derive(Debug, Clone)]
pub struct VirtualSphere2dLaw {
    config: VirtualSphere2dConfig,
    p1: PointName,
    p2: PointName,
    desired_s1: Vector3<f64>,
    spheres: Vec<Sphere>,
}

impl VirtualSphere2dLaw {
    /// Validate `config`, resolve the pair on the desired view, pair every
    /// board point with its translate by P2 − P1 (or P1 − P2), and fix the
    /// desired features.
    pub fn new(
        config: &VirtualSphere2dConfig,
        board: &Board,
        desired: &SphereView,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        let (p1, p2) = resolve_pair(&config.pair, board, desired)?;
        let position = |name: PointName| board.point(name).map(|p| p.p_board);
        let offset = position(p2).zip(position(p1)).map(|(b, a)| b - a);
        let offset = offset.ok_or(FeatureError::MissingPoint {
            name: p1.to_string(),
            reason: "on the board",
        })?;
        let at = |target: Vector3<f64>| {
            board
                .points()
                .iter()
                .find(|q| (q.p_board - target).norm() < SAME_POINT && desired.contains_key(&q.name))
                .map(|q| q.name)
        };
        let mut spheres = Vec::new();
        for q in board.points() {
            if !desired.contains_key(&q.name) {
                continue;
            }
            let partner = at(q.p_board + offset).or_else(|| at(q.p_board - offset));
            if let Some(partner) = partner {
                let value = sphere(q.name, partner, desired, config.min_radius)?.value();
                spheres.push(Sphere {
                    centre: q.name,
                    partner,
                    desired: value,
                });
            }
        }
        let law = Self {
            config: *config,
            p1,
            p2,
            desired_s1: sphere(p1, p2, desired, config.min_radius)?.value(),
            spheres,
        };
        law.features_and_interaction(desired, |_, _| config.r_hat)?;
        Ok(law)
    }

    /// s = [s1, θu(R̂)], L and r of the paper's sphere for the current
    /// view, with `radius(centre, partner)` as each sphere's R in eq. (12)
    /// (the law: R̂ for all).
    fn features_and_interaction(
        &self,
        current: &SphereView,
        radius: impl Fn(PointName, PointName) -> f64,
    ) -> Result<(Vector6<f64>, Matrix6<f64>, f64), ControlError> {
        let min_radius = self.config.min_radius;
        let paper = sphere(self.p1, self.p2, current, min_radius)?;
        let seen: Vec<&Sphere> = self
            .spheres
            .iter()
            .filter(|k| current.contains_key(&k.centre) && current.contains_key(&k.partner))
            .collect();
        let mut values = Vec::with_capacity(seen.len());
        let mut interactions = Vec::with_capacity(seen.len());
        for k in &seen {
            let own = sphere(k.centre, k.partner, current, min_radius)?;
            values.push(own.value());
            interactions.push(own.interaction(radius(k.centre, k.partner)));
        }
        let n = seen.len().max(1) as f64;
        let mean = |v: &[Vector3<f64>]| v.iter().sum::<Vector3<f64>>() / n;
        let desired: Vec<Vector3<f64>> = seen.iter().map(|k| k.desired).collect();
        let (mean_desired, mean_current) = (mean(&desired), mean(&values));
        let pairs: Vec<_> = desired
            .iter()
            .zip(&values)
            .map(|(d, s)| (d - mean_desired, s - mean_current))
            .collect();
        let mean_interaction = interactions.iter().sum::<Matrix3x6<f64>>() / n;
        let centred: Vec<_> = interactions.iter().map(|l| l - mean_interaction).collect();
        let alignment = Alignment::new(&pairs)?;
        let theta_u = ThetaU::from_rotation(&alignment.rotation);
        let mut l = Matrix6::zeros();
        l.fixed_view_mut::<3, 6>(0, 0)
            .copy_from(&paper.interaction(radius(self.p1, self.p2)));
        l.fixed_view_mut::<3, 6>(3, 0)
            .copy_from(&(theta_u.rotation_interaction() * alignment.rate(&pairs, &centred)));
        let (s, t) = (paper.value(), theta_u.value());
        Ok((Vector6::new(s.x, s.y, s.z, t.x, t.y, t.z), l, paper.r()))
    }
}

impl ControlLaw for VirtualSphere2dLaw {
    fn compute(
        &self,
        current: &SphereView,
        _motion: &PlanarMotion,
    ) -> Result<LawOutput, ControlError> {
        let r_hat = self.config.r_hat;
        let (features, l, radius) = self.features_and_interaction(current, |_, _| r_hat)?;
        let d = self.desired_s1;
        let desired = Vector6::new(d.x, d.y, d.z, 0.0, 0.0, 0.0);
        let e = features - desired;
        let velocity = l
            .try_inverse()
            .map(|inverse| -self.config.lambda * inverse * e)
            .filter(|v| v.iter().all(|x| x.is_finite()))
            .ok_or(ControlError::SingularInteraction {
                law: "virtual-sphere-2d",
            })?;
        Ok(LawOutput::six(features, desired, velocity, l, Some(radius)))
    }

    fn pair(&self) -> Option<(PointName, PointName)> {
        Some((self.p1, self.p2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::finite_difference;
    use crate::geometry::{se3, Pose};
    use crate::testing::{paper_board, paper_view as view};
    use nalgebra::{DMatrix, DVector, Point3};

    fn desired_pose() -> Pose {
        Pose::translation(0.0, 0.0, 2.0)
    }

    fn law() -> VirtualSphere2dLaw {
        VirtualSphere2dLaw::new(
            &VirtualSphere2dConfig::default(),
            &paper_board(),
            &view(&desired_pose()),
        )
        .unwrap()
    }

    /// Current poses (camera from board) off the goal, rotated and not.
    fn poses() -> Vec<Pose> {
        [
            Vector6::zeros(),
            Vector6::new(0.2, -0.1, 0.3, 0.0, 0.0, 0.0),
            Vector6::new(0.2, -0.1, 0.3, 0.2, 0.1, -0.4),
            Vector6::new(-0.3, 0.2, -0.4, -0.1, 0.3, 1.2),
            Vector6::new(0.0, 0.0, 0.5, 0.0, 0.0, 2.5),
        ]
        .iter()
        .map(|twist| se3::exp(twist) * desired_pose())
        .collect()
    }

    /// The true radius R of the sphere on `centre` through `partner`: the
    /// distance from the centre to the partner's ray.
    fn true_radius(pose: &Pose, centre: PointName, partner: PointName) -> f64 {
        let board = paper_board();
        let p = |name: PointName| (pose * Point3::from(board.point(name).unwrap().p_board)).coords;
        p(centre).cross(&p(partner).normalize()).norm()
    }

    #[test]
    fn every_board_point_with_a_translate_carries_a_sphere() {
        // The paper's pair c4 → c5 is one tag to the right; every point of
        // the 3 × 3 board has a neighbour one tag to the right or left.
        let law = law();
        assert_eq!(law.spheres.len(), paper_board().points().len());
        assert!(law
            .spheres
            .iter()
            .any(|k| k.centre == law.p1 && k.partner == law.p2));
        let board = paper_board();
        let offset = |k: &Sphere| {
            board.point(k.partner).unwrap().p_board - board.point(k.centre).unwrap().p_board
        };
        let paper = board.point(law.p2).unwrap().p_board - board.point(law.p1).unwrap().p_board;
        for k in &law.spheres {
            let d = offset(k);
            assert!(
                (d - paper).norm() < 1e-12 || (d + paper).norm() < 1e-12,
                "{k:?}"
            );
        }
    }

    /// The features by their definition, s_k = P_k / R_k from the true 3D
    /// points with every R_k held at `radius(centre, partner)`, with none of
    /// the law's interaction code.
    fn features_with_radii(
        law: &VirtualSphere2dLaw,
        pose: &Pose,
        radius: impl Fn(PointName, PointName) -> f64,
    ) -> DVector<f64> {
        let board = paper_board();
        let scaled = |centre: PointName, partner: PointName| {
            let p = (pose * Point3::from(board.point(centre).unwrap().p_board)).coords;
            p / radius(centre, partner)
        };
        let values: Vec<_> = law
            .spheres
            .iter()
            .map(|k| scaled(k.centre, k.partner))
            .collect();
        let n = values.len() as f64;
        let mean_current = values.iter().sum::<Vector3<f64>>() / n;
        let mean_desired = law.spheres.iter().map(|k| k.desired).sum::<Vector3<f64>>() / n;
        let pairs: Vec<_> = law
            .spheres
            .iter()
            .zip(&values)
            .map(|(k, s)| (k.desired - mean_desired, s - mean_current))
            .collect();
        let s1 = scaled(law.p1, law.p2);
        let t = ThetaU::from_rotation(&Alignment::new(&pairs).unwrap().rotation).value();
        DVector::from_column_slice(&[s1.x, s1.y, s1.z, t.x, t.y, t.z])
    }

    #[test]
    fn interaction_matches_finite_differences_and_is_invertible() {
        let law = law();
        for current_from_board in poses() {
            let current = view(&current_from_board);
            // Each sphere's radius held at its value here, as eqs. (11)–(12)
            // hold R: then L is exact.
            let fixed = |centre, partner| true_radius(&current_from_board, centre, partner);
            let feature = |pose: &Pose| features_with_radii(&law, pose, fixed);
            let (_, l, _) = law.features_and_interaction(&current, fixed).unwrap();
            assert!(l.determinant().abs() > 1e-6, "L is singular: {l}");
            let l = DMatrix::from_column_slice(6, 6, l.as_slice());
            finite_difference::check("virtual-sphere-2d", &current_from_board, feature, &l, 1e-6);
        }
    }

    #[test]
    fn with_one_radius_for_all_spheres_the_rotation_ignores_translation() {
        // The law's L̂ (R̂ for every sphere) is block triangular, eq. (15):
        // the v block of the rotational rows is zero.
        let law = law();
        for current_from_board in poses() {
            let (_, l, _) = law
                .features_and_interaction(&view(&current_from_board), |_, _| 0.2)
                .unwrap();
            let coupling = l.fixed_view::<3, 3>(3, 0).norm();
            assert!(coupling < 1e-12, "{coupling}");
        }
    }

    #[test]
    fn pure_rotation_gives_the_true_theta_u_and_goal_gives_zero() {
        let law = law();
        let none = PlanarMotion::rotation_only(&Rotation3::identity());
        let at_goal = law.compute(&view(&desired_pose()), &none).unwrap();
        assert!(
            at_goal.velocity.norm() < 1e-12 && at_goal.error.norm() < 1e-12,
            "{} {}",
            at_goal.velocity,
            at_goal.error
        );
        for theta_u in [Vector3::new(0.2, -0.3, 1.0), Vector3::new(0.0, 0.0, 3.1)] {
            let desired_from_current = se3::exp(&Vector6::new(
                0.0, 0.0, 0.0, theta_u.x, theta_u.y, theta_u.z,
            ));
            let current_pose = desired_from_current.inverse() * desired_pose();
            let current = view(&current_pose);
            let out = law.compute(&current, &none).unwrap();
            let rotational = Vector3::new(out.features[3], out.features[4], out.features[5]);
            assert!((rotational - theta_u).norm() < 1e-12, "{rotational}");
            // Independently of the law's L̂: ω is −λθu, from the rotation
            // itself, and the screw is a descent direction of ‖e‖² for the
            // true system, whose Jacobian is taken here by finite
            // differences of the features the law measures.
            let omega = Vector3::new(out.velocity[3], out.velocity[4], out.velocity[5]);
            assert!((omega + 0.1 * theta_u).norm() < 1e-12, "{omega}");
            let features_at = |pose: &Pose| {
                let features = law.compute(&view(pose), &none).unwrap().features;
                DVector::from_column_slice(features.as_slice())
            };
            let jacobian = finite_difference::numeric_jacobian(&current_pose, features_at);
            let rate = jacobian * DVector::from_column_slice(out.velocity.as_slice());
            let error = DVector::from_column_slice(out.error.as_slice());
            assert!(
                rate.dot(&error) < -0.5 * 0.1 * error.norm_squared(),
                "ė·e = {}, −λ|e|² = {}",
                rate.dot(&error),
                -0.1 * error.norm_squared()
            );
            // At a pure rotation the ω block of the rotational rows is L_ω.
            let omega = out.interaction.view((3, 3), (3, 3)).into_owned();
            let l_omega = ThetaU::from_rotation(&Rotation3::new(theta_u)).rotation_interaction();
            assert!((omega - DMatrix::from_column_slice(3, 3, l_omega.as_slice())).norm() < 1e-9);
        }
    }

    #[test]
    fn its_own_r_hat_is_validated() {
        // Regression (cargo-mutants): validating with the default R̂ instead
        // of the configured one survived.
        for bad in [-1.0, 0.0, f64::NAN] {
            let config = VirtualSphere2dConfig {
                r_hat: bad,
                ..Default::default()
            };
            let err = config.validate().unwrap_err();
            assert!(
                matches!(err, ControlError::InvalidParameter { field: "r_hat", .. }),
                "{err}"
            );
        }
        assert!(VirtualSphere2dConfig::default().validate().is_ok());
    }

    #[test]
    fn fewer_than_three_spheres_or_one_line_is_degenerate() {
        let s = Vector3::new(0.1, 0.2, 1.0);
        let t = Vector3::new(-0.1, 0.3, 1.0);
        assert!(matches!(
            Alignment::new(&[(s, s), (t, t)]),
            Err(ControlError::DegenerateAlignment { spheres: 2, .. })
        ));
        assert!(matches!(
            Alignment::new(&[(s, s), (-s, -s), (2.0 * s, 2.0 * s)]),
            Err(ControlError::DegenerateAlignment { spheres: 3, .. })
        ));
    }
}
