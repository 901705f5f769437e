//! `virtual-sphere-2d` (research): the paper's translational block s1 = S1/r
//! with rotational features taken from the same two spherical image points
//! instead of the homography, so the loop uses image measurements only (no
//! homography, no decomposition). Derivation: `docs/virtual-sphere-2d.md`.
//!
//! Two image points cannot carry six independent features: s1 already holds
//! the bearing of P1, so a frame built on it would repeat two of its
//! numbers (L has rank 5; the first version of this law, built on P1 and
//! P2 only, had a singular L̂ at the goal). The rotational features come from
//! the bearings S_a = S2 and S_b = S3 of P2 and a third point P3 instead:
//! the orthonormal frame F = [u v w], u = S_a, w = (S_a × S_b)/|S_a × S_b|,
//! v = w × u. Under
//! a pure camera rotation c*Rc every bearing turns by c*Rcᵀ, so F = c*Rcᵀ F*
//! and R̂ = F* Fᵀ is c*Rc exactly; the rotational features are
//! s_ω = θu(R̂) (s_ω* = 0, [`crate::conventions::theta_u_sign`]). Under a
//! translation the bearings move apart and R̂ drifts: the price of not using
//! the homography, and what the interaction matrix accounts for:
//!
//! ```text
//! Ṡ_i = L_i τ,   L_i = [ (S_i S_iᵀ − I)/ρ_i   [S_i]× ]                    (eq. 10)
//! ψ = u × u̇ + (u · (w × ẇ)) u          (angular velocity of F: Ḟ = [ψ]× F)
//! ẇ = (I − w wᵀ)(Ṡ_a × S_b + S_a × Ṡ_b) / |S_a × S_b|
//! ṡ_ω = Lω(s_ω) (−ψ)                   (R̂ = F* Fᵀ turns by −ψ in its own frame)
//! ```
//!
//! so L = [ L_s1 ; −Lω Ψ ] with Ψ the 3 × 6 matrix of ψ in τ. The depths
//! ρ_a = ρ_b are estimated from the image as ρ̂ = |s1| R̂ (s1 = P1/R, eq. 5),
//! and the law is τ = −λ L̂⁻¹ e with the full 6 × 6 inverse: unlike eq. (15),
//! L̂ is not block triangular, because s_ω moves with v.

use super::virtual_sphere::{default_min_radius, default_r_hat};
use super::{default_lambda, ControlError, ControlLaw, LawOutput};
use crate::board::{Board, PointName};
use crate::decompose::PlanarMotion;
use crate::features::{resolve_pair, FeatureError, PairSpec, ThetaU, VirtualSphere};
use crate::geometry::so3;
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
    /// The constant estimate R̂ > 0 of the virtual sphere's radius (m).
    #[serde(default = "default_r_hat")]
    pub r_hat: f64,
    /// The points of the virtual sphere; P2 also carries the rotation.
    #[serde(default)]
    pub pair: PairSpec,
    /// P3, the second point of the rotational frame (with P2); default
    /// `c0`, a corner tag of the paper's board.
    #[serde(default = "default_third")]
    pub third: PointName,
    /// Below this r (eq. 6) the pair is degenerate.
    #[serde(default = "default_min_radius")]
    pub min_radius: f64,
}

fn default_third() -> PointName {
    PointName::Centre(0)
}

impl Default for VirtualSphere2dConfig {
    fn default() -> Self {
        Self {
            lambda: default_lambda(),
            r_hat: default_r_hat(),
            pair: PairSpec::default(),
            third: default_third(),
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

/// The frame F = [u v w] of two bearings, and what its angular velocity
/// needs.
struct PairFrame {
    u: Vector3<f64>,
    w: Vector3<f64>,
    frame: Matrix3<f64>,
    cross_norm: f64,
}

impl PairFrame {
    fn new(a: &Vector3<f64>, b: &Vector3<f64>) -> Option<Self> {
        let u = a.normalize();
        let n = u.cross(&b.normalize());
        let cross_norm = n.norm();
        if !(cross_norm.is_finite() && cross_norm > 1e-12) {
            return None;
        }
        let w = n / cross_norm;
        let v = w.cross(&u);
        Some(Self {
            u,
            w,
            frame: Matrix3::from_columns(&[u, v, w]),
            cross_norm,
        })
    }

    /// Ψ with ψ = Ψ τ, from Ṡ_a = L_a τ and Ṡ_b = L_b τ (b normalised).
    fn angular_velocity(
        &self,
        b: &Vector3<f64>,
        l_a: &Matrix3x6<f64>,
        l_b: &Matrix3x6<f64>,
    ) -> Matrix3x6<f64> {
        let b = b.normalize();
        let n_dot = -so3::hat(&b) * l_a + so3::hat(&self.u) * l_b;
        let w_dot = (Matrix3::identity() - self.w * self.w.transpose()) * n_dot / self.cross_norm;
        let along_u = (self.u.transpose() * so3::hat(&self.w)) * w_dot; // 1 × 6
        so3::hat(&self.u) * l_a + self.u * along_u
    }
}

/// Eq. (10) for one bearing at distance ρ.
fn sphere_interaction(s: &Vector3<f64>, rho: f64) -> Matrix3x6<f64> {
    let mut l = Matrix3x6::zeros();
    l.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&((s * s.transpose() - Matrix3::identity()) / rho));
    l.fixed_view_mut::<3, 3>(0, 3).copy_from(&so3::hat(s));
    l
}

/// The image-only variant of the paper's law.
#[derive(Debug, Clone)]
pub struct VirtualSphere2dLaw {
    config: VirtualSphere2dConfig,
    p1: PointName,
    p2: PointName,
    p3: PointName,
    desired_s1: Vector3<f64>,
    desired_frame: Matrix3<f64>,
}

impl VirtualSphere2dLaw {
    /// Validate `config`, resolve the pair on the desired view and fix s* and F*.
    pub fn new(
        config: &VirtualSphere2dConfig,
        board: &Board,
        desired: &SphereView,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        let (p1, p2) = resolve_pair(&config.pair, board, desired)?;
        let p3 = config.third;
        if board.point(p3).is_none() {
            return Err(FeatureError::MissingPoint {
                name: p3.to_string(),
                reason: "on the board",
            }
            .into());
        }
        if p3 == p1 || p3 == p2 {
            return Err(ControlError::SamePoint {
                name: p3.to_string(),
            });
        }
        let [s1, s2, s3] = Self::bearings([p1, p2, p3], desired)?;
        let sphere = VirtualSphere::from_pair(&s1, &s2, config.min_radius)?;
        let frame = PairFrame::new(&s2, &s3).ok_or(FeatureError::DegeneratePair {
            r: 0.0,
            min_radius: config.min_radius,
        })?;
        Ok(Self {
            config: *config,
            p1,
            p2,
            p3,
            desired_s1: sphere.value(),
            desired_frame: frame.frame,
        })
    }

    fn bearings(
        names: [PointName; 3],
        view: &SphereView,
    ) -> Result<[Vector3<f64>; 3], FeatureError> {
        let get = |name: PointName| {
            view.get(&name).copied().ok_or(FeatureError::MissingPoint {
                name: name.to_string(),
                reason: "in the view",
            })
        };
        Ok([get(names[0])?, get(names[1])?, get(names[2])?])
    }

    /// s = [s1, θu(F* Fᵀ)] and L for the bearings of P1, P2, P3, with the
    /// distances of P2 and P3 in eq. (10) (ρ̂ = |s1| R̂ for both when None)
    /// and R̂ in eq. (12).
    fn features_and_interaction(
        &self,
        [s1_sphere, a, b]: [&Vector3<f64>; 3],
        depths: Option<(f64, f64)>,
    ) -> Result<(Vector6<f64>, Matrix6<f64>), ControlError> {
        let min_radius = self.config.min_radius;
        let sphere = VirtualSphere::from_pair(s1_sphere, a, min_radius)?;
        let frame = PairFrame::new(a, b).ok_or(FeatureError::DegeneratePair {
            r: sphere.r(),
            min_radius,
        })?;
        let r_hat = self.config.r_hat;
        let rotation =
            Rotation3::from_matrix_unchecked(self.desired_frame * frame.frame.transpose());
        let theta_u = ThetaU::from_rotation(&rotation);
        let rho_hat = sphere.value().norm() * r_hat;
        let (rho_a, rho_b) = depths.unwrap_or((rho_hat, rho_hat));
        let l_a = sphere_interaction(&a.normalize(), rho_a);
        let l_b = sphere_interaction(&b.normalize(), rho_b);
        let psi = frame.angular_velocity(b, &l_a, &l_b);
        let mut l = Matrix6::zeros();
        l.fixed_view_mut::<3, 6>(0, 0)
            .copy_from(&sphere.interaction(r_hat));
        l.fixed_view_mut::<3, 6>(3, 0)
            .copy_from(&(-theta_u.rotation_interaction() * psi));
        let s1 = sphere.value();
        let t = theta_u.value();
        Ok((Vector6::new(s1.x, s1.y, s1.z, t.x, t.y, t.z), l))
    }
}

impl ControlLaw for VirtualSphere2dLaw {
    fn compute(
        &self,
        current: &SphereView,
        _motion: &PlanarMotion,
    ) -> Result<LawOutput, ControlError> {
        let [s1, s2, s3] = Self::bearings([self.p1, self.p2, self.p3], current)?;
        let (features, l) = self.features_and_interaction([&s1, &s2, &s3], None)?;
        let d = self.desired_s1;
        let desired = Vector6::new(d.x, d.y, d.z, 0.0, 0.0, 0.0);
        let e = features - desired;
        let velocity = l
            .try_inverse()
            .map(|inverse| -self.config.lambda * inverse * e)
            .filter(|v| v.iter().all(|x| x.is_finite()))
            .ok_or(FeatureError::DegeneratePair {
                r: 0.0,
                min_radius: self.config.min_radius,
            })?;
        let radius = VirtualSphere::from_pair(&s1, &s2, self.config.min_radius)?.r();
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
    use crate::testing::paper_board;
    use nalgebra::{DMatrix, DVector, Point3};

    use crate::testing::paper_view as view;

    fn law() -> VirtualSphere2dLaw {
        VirtualSphere2dLaw::new(
            &VirtualSphere2dConfig::default(),
            &paper_board(),
            &view(&Pose::translation(0.0, 0.0, 2.0)),
        )
        .unwrap()
    }

    /// P1, P2, P3 of the default configuration: c4, c5, c0.
    fn law_points() -> [Vector3<f64>; 3] {
        let board = paper_board();
        [4, 5, 0].map(|id| board.point(PointName::Centre(id)).unwrap().p_board)
    }

    #[test]
    fn interaction_matches_finite_differences_and_is_invertible() {
        let law = law();
        let [p1_board, p2_board, p3_board] = law_points();
        let at = |p: Vector3<f64>, pose: &Pose| (pose * Point3::from(p)).coords;
        for twist in [
            Vector6::zeros(),
            Vector6::new(0.2, -0.1, 0.3, 0.2, 0.1, -0.4),
            Vector6::new(-0.3, 0.2, -0.4, -0.1, 0.3, 1.2),
            Vector6::new(0.0, 0.0, 0.5, 0.0, 0.0, 2.5),
        ] {
            let current_from_board = se3::exp(&twist) * Pose::translation(0.0, 0.0, 2.0);
            let p1 = at(p1_board, &current_from_board);
            let p2 = at(p2_board, &current_from_board);
            let p3 = at(p3_board, &current_from_board);
            // R̂ = R, the radius here, so that the s1 rows (eq. 12) are exact.
            let radius = p1.cross(&p2.normalize()).norm();
            let exact = VirtualSphere2dLaw {
                config: VirtualSphere2dConfig {
                    r_hat: radius,
                    ..law.config
                },
                ..law.clone()
            };
            let feature = |pose: &Pose| {
                let [s1, s2, s3] = [p1_board, p2_board, p3_board].map(|p| at(p, pose).normalize());
                let (s, _) = exact
                    .features_and_interaction([&s1, &s2, &s3], Some((1.0, 1.0)))
                    .unwrap();
                // s1 = P1/R with R held at its value here, as eqs. (11)–(12) do.
                let s1 = at(p1_board, pose) / radius;
                DVector::from_column_slice(&[s1.x, s1.y, s1.z, s[3], s[4], s[5]])
            };
            let (_, l) = exact
                .features_and_interaction(
                    [&p1.normalize(), &p2.normalize(), &p3.normalize()],
                    Some((p2.norm(), p3.norm())),
                )
                .unwrap();
            assert!(l.determinant().abs() > 1e-6, "L is singular: {l}");
            let l = DMatrix::from_column_slice(6, 6, l.as_slice());
            finite_difference::check("virtual-sphere-2d", &current_from_board, feature, &l, 1e-6);
        }
    }

    #[test]
    fn pure_rotation_gives_the_true_theta_u_and_goal_gives_zero() {
        let law = law();
        let desired = view(&Pose::translation(0.0, 0.0, 2.0));
        let none = PlanarMotion::rotation_only(&Rotation3::identity());
        let at_goal = law.compute(&desired, &none).unwrap();
        assert!(at_goal.velocity.norm() < 1e-15 && at_goal.error.norm() < 1e-15);
        let theta_u = Vector3::new(0.2, -0.3, 1.0);
        let desired_from_current = se3::exp(&Vector6::new(
            0.0, 0.0, 0.0, theta_u.x, theta_u.y, theta_u.z,
        ));
        let current = view(&(desired_from_current.inverse() * Pose::translation(0.0, 0.0, 2.0)));
        let out = law.compute(&current, &none).unwrap();
        let rotational = Vector3::new(out.features[3], out.features[4], out.features[5]);
        assert!((rotational - theta_u).norm() < 1e-12, "{rotational}");
        let expected = -0.1 * out.interaction.clone().try_inverse().unwrap() * &out.error;
        assert!((out.velocity - Vector6::from_column_slice(expected.as_slice())).norm() < 1e-12);
    }

    #[test]
    fn a_third_point_on_the_pair_or_off_the_board_is_an_error() {
        let desired = view(&Pose::translation(0.0, 0.0, 2.0));
        for third in [
            PointName::Centre(4),
            PointName::Centre(5),
            PointName::Centre(42),
        ] {
            let config = VirtualSphere2dConfig {
                third,
                ..Default::default()
            };
            assert!(
                VirtualSphere2dLaw::new(&config, &paper_board(), &desired).is_err(),
                "{third}"
            );
        }
    }
}
