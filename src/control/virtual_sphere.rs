//! The paper's decoupled 2½D law, eqs. (7) and (15)–(16).

use super::{check_gain, default_lambda, ControlError, ControlLaw, LawOutput};
use crate::board::{Board, PointName};
use crate::decompose::PlanarMotion;
use crate::features::{resolve_pair, FeatureError, PairSpec, ThetaU, VirtualSphere};
use crate::lift::SphereView;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// What the law uses for L̂_ω⁻¹ in eq. (16).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LOmegaInverse {
    /// I₃, the paper's default: exact on θu since L_ω θu = θu.
    #[default]
    Identity,
    /// The exact inverse of L_ω at the current θu.
    Full,
}

/// Parameters of the virtual-sphere law (defaults: the paper's §IV).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VirtualSphereConfig {
    /// Gain λ > 0 of eq. (7) (1/s).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// The constant estimate R̂ > 0 of the virtual sphere's radius (m).
    #[serde(default = "default_r_hat")]
    pub r_hat: f64,
    /// The points of the virtual sphere.
    #[serde(default)]
    pub pair: PairSpec,
    /// L̂_ω⁻¹ in eq. (16).
    #[serde(default)]
    pub l_omega_inverse: LOmegaInverse,
    /// Below this r (eq. 6) the pair is degenerate.
    #[serde(default = "default_min_radius")]
    pub min_radius: f64,
}

/// The paper's R̂ (§IV), m.
pub(super) fn default_r_hat() -> f64 {
    0.2
}
/// The default threshold on r (eq. 6) below which a pair is degenerate.
pub(super) fn default_min_radius() -> f64 {
    1e-3
}

impl VirtualSphereConfig {
    /// Check that λ, R̂ and min_radius are finite and positive.
    pub fn validate(&self) -> Result<(), ControlError> {
        let positive = |field, value: f64, expected| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ControlError::InvalidParameter {
                    field,
                    value,
                    expected,
                })
            }
        };
        check_gain(self.lambda)?;
        positive(
            "r_hat",
            self.r_hat,
            "a finite radius estimate R̂ > 0 m (the paper uses 0.2)",
        )?;
        positive("min_radius", self.min_radius, "a finite threshold > 0 on r")?;
        if self.pair.p2 == crate::features::PairRule::Named(self.pair.p1) {
            return Err(ControlError::SamePoint {
                name: self.pair.p1.to_string(),
            });
        }
        Ok(())
    }
}

impl Default for VirtualSphereConfig {
    fn default() -> Self {
        Self {
            lambda: default_lambda(),
            r_hat: default_r_hat(),
            pair: PairSpec::default(),
            l_omega_inverse: LOmegaInverse::default(),
            min_radius: default_min_radius(),
        }
    }
}

/// The law of eq. (16), with s = [S1/r, θu], s* = [S1*/r*, 0]:
///
/// ```text
/// τ = −λ [ L̂v⁻¹   −L̂v⁻¹ L_s1ω L̂ω⁻¹ ] (s − s*),   L̂v⁻¹ = −R̂ I₃,  L_s1ω = [s1]×
///        [ 0₃      L̂ω⁻¹            ]
/// ```
///
/// that is v = λR̂ (e₁ − \[s1\]× L̂ω⁻¹ e₂) and ω = −λ L̂ω⁻¹ e₂. This is exactly
/// −λ L̂⁻¹ e for the block-triangular L̂ of eq. (15) with R̂ in place of R.
/// Under pure translation θu = 0, so ω = 0 exactly: the decoupling of §III.
#[derive(Debug, Clone)]
pub struct VirtualSphereLaw {
    config: VirtualSphereConfig,
    p1: PointName,
    p2: PointName,
    desired_s1: Vector3<f64>,
}

impl VirtualSphereLaw {
    /// Validate `config`, resolve the pair on the desired view and compute s*.
    pub fn new(
        config: &VirtualSphereConfig,
        board: &Board,
        desired: &SphereView,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        let (p1, p2) = resolve_pair(&config.pair, board, desired)?;
        let desired_sphere = sphere(p1, p2, desired, config.min_radius)?;
        Ok(Self {
            config: *config,
            p1,
            p2,
            desired_s1: desired_sphere.value(),
        })
    }
}

/// The virtual sphere of P1 through P2 in `view`, eq. (6); a missing point
/// is [`FeatureError::MissingPoint`].
pub(super) fn sphere(
    p1: PointName,
    p2: PointName,
    view: &SphereView,
    min_radius: f64,
) -> Result<VirtualSphere, FeatureError> {
    let get = |name: PointName| {
        view.get(&name).ok_or(FeatureError::MissingPoint {
            name: name.to_string(),
            reason: "in the view",
        })
    };
    VirtualSphere::from_pair(get(p1)?, get(p2)?, min_radius)
}

impl ControlLaw for VirtualSphereLaw {
    fn compute(
        &self,
        current: &SphereView,
        motion: &PlanarMotion,
    ) -> Result<LawOutput, ControlError> {
        let sphere = sphere(self.p1, self.p2, current, self.config.min_radius)?;
        let theta_u = ThetaU::from_rotation(&motion.current_from_desired_rotation.inverse());
        let s1 = sphere.value();
        let e1 = s1 - self.desired_s1;
        let e2 = theta_u.value();
        let (l_omega_hat, l_omega_hat_inverse) = match self.config.l_omega_inverse {
            LOmegaInverse::Identity => (Matrix3::identity(), Matrix3::identity()),
            LOmegaInverse::Full => (
                theta_u.rotation_interaction(),
                theta_u.rotation_interaction_inverse(),
            ),
        };
        let l_s1_omega = sphere.rotational_interaction();
        let (lambda, r_hat) = (self.config.lambda, self.config.r_hat);
        let omega = -lambda * l_omega_hat_inverse * e2;
        let v = lambda * r_hat * (e1 - l_s1_omega * l_omega_hat_inverse * e2);

        let mut interaction = Matrix6::zeros();
        interaction
            .fixed_view_mut::<3, 6>(0, 0)
            .copy_from(&sphere.interaction(r_hat));
        interaction
            .fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&l_omega_hat);
        let stack = |a: Vector3<f64>, b: Vector3<f64>| Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z);
        Ok(LawOutput::six(
            stack(s1, e2),
            stack(self.desired_s1, Vector3::zeros()),
            stack(v, omega),
            interaction,
            Some(sphere.r()),
        ))
    }

    fn pair(&self) -> Option<(PointName, PointName)> {
        Some((self.p1, self.p2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::geometry::so3;
    use nalgebra::Rotation3;

    use crate::testing::paper_view as view;

    fn desired_pose() -> crate::geometry::Pose {
        crate::geometry::Pose::translation(0.0, 0.0, 2.0)
    }

    #[test]
    fn law_is_minus_lambda_inverse_interaction_times_error() {
        let current = crate::geometry::se3::exp(&Vector6::new(0.2, -0.1, 0.3, 0.2, 0.1, -0.4))
            * desired_pose();
        let rotation = so3::exp(&Vector3::new(0.3, -0.2, 0.5));
        for l_omega_inverse in [LOmegaInverse::Identity, LOmegaInverse::Full] {
            let config = VirtualSphereConfig {
                l_omega_inverse,
                lambda: 0.3,
                r_hat: 0.4,
                ..Default::default()
            };
            let law = VirtualSphereLaw::new(
                &config,
                &crate::testing::paper_board(),
                &view(&desired_pose()),
            )
            .unwrap();
            let out = law
                .compute(&view(&current), &PlanarMotion::rotation_only(&rotation))
                .unwrap();
            let expected = -0.3 * out.interaction.clone().try_inverse().unwrap() * &out.error;
            let expected = Vector6::from_column_slice(expected.as_slice());
            assert!(
                (out.velocity - expected).norm() < 1e-12,
                "{l_omega_inverse:?}"
            );
            assert!(out.condition_number() >= 1.0 && out.condition_number().is_finite());
        }
    }

    #[test]
    fn identity_and_full_inverse_agree_on_rotation() {
        // L_ω θu = θu, so both options give the same ω (end of §III).
        let current = view(&desired_pose());
        let rotation = so3::exp(&Vector3::new(0.0, 0.0, 3.0));
        let w = |l_omega_inverse| {
            let config = VirtualSphereConfig {
                l_omega_inverse,
                ..Default::default()
            };
            let law =
                VirtualSphereLaw::new(&config, &crate::testing::paper_board(), &current).unwrap();
            law.compute(&current, &PlanarMotion::rotation_only(&rotation))
                .unwrap()
                .velocity
        };
        let (a, b) = (w(LOmegaInverse::Identity), w(LOmegaInverse::Full));
        assert!((a - b).norm() < 1e-12);
        let omega: Vector3<f64> = a.fixed_rows::<3>(3).into_owned();
        let expected = Vector3::new(0.0, 0.0, -0.3);
        assert!((omega - expected).norm() < 1e-15);
    }

    #[test]
    fn pure_translation_gives_no_rotation_velocity() {
        let law = VirtualSphereLaw::new(
            &Default::default(),
            &crate::testing::paper_board(),
            &view(&desired_pose()),
        )
        .unwrap();
        let current = crate::geometry::Pose::translation(0.4, -0.3, 0.5) * desired_pose();
        // The motion as the pipeline gets it: estimated from the two views,
        // not handed over as the identity.
        use crate::decompose::{Decomposer, SvdDecomposer};
        use crate::homography::{HomographyEstimator, SphereDlt};
        let (desired, current) = (view(&desired_pose()), view(&current));
        let (d, c): (Vec<_>, Vec<_>) = (
            desired.values().copied().collect(),
            current.values().copied().collect(),
        );
        let h = SphereDlt.estimate(&d, &c).unwrap();
        let decomposition = SvdDecomposer::new(Vector3::z())
            .decompose(&h, &d, &c)
            .unwrap();
        let out = law.compute(&current, decomposition.motion()).unwrap();
        let omega = out.velocity.fixed_rows::<3>(3).norm();
        assert!(omega < 1e-15, "|ω| = {omega:e}");
        // The translation still moves the camera toward the goal: v has the
        // sign of the displacement of s1 (v = λR̂ e₁).
        assert!(
            (out.velocity.fixed_rows::<3>(0) - 0.1 * 0.2 * out.error.fixed_rows::<3>(0)).norm()
                < 1e-15
        );
    }

    #[test]
    fn zero_at_the_goal() {
        let desired = view(&desired_pose());
        let law = VirtualSphereLaw::new(
            &Default::default(),
            &crate::testing::paper_board(),
            &desired,
        )
        .unwrap();
        let out = law
            .compute(
                &desired,
                &PlanarMotion::rotation_only(&Rotation3::identity()),
            )
            .unwrap();
        assert_eq!(out.error6(), Some(Vector6::zeros()));
        assert_eq!(out.velocity, Vector6::zeros());
    }

    #[test]
    fn invalid_gains_are_rejected() {
        let desired = view(&desired_pose());
        for (lambda, r_hat) in [(0.0, 0.2), (-1.0, 0.2), (0.1, 0.0), (f64::NAN, 0.2)] {
            let config = VirtualSphereConfig {
                lambda,
                r_hat,
                ..Default::default()
            };
            let err = VirtualSphereLaw::new(&config, &crate::testing::paper_board(), &desired)
                .unwrap_err();
            assert!(
                matches!(err, ControlError::InvalidParameter { .. }),
                "{err}"
            );
        }
    }
}
