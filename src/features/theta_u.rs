//! The rotation feature θu, eqs. (13)–(14), with the sign of
//! [`crate::conventions::theta_u_sign`].

use crate::geometry::so3::{self, hat, sinc};
use nalgebra::{Matrix3, Matrix3x6, Rotation3, Vector3};

/// Below this angle (rad) L_ω and its inverse use their Taylor series.
const SMALL_ANGLE: f64 = 1e-4;

/// θu of c*Rc, the rotation from the current to the desired camera frame
/// ([`crate::conventions::theta_u_sign`]). Its desired value is 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThetaU {
    theta_u: Vector3<f64>,
}

impl ThetaU {
    /// θu = log(c*Rc), from the rotation `desired_from_current`.
    pub fn from_rotation(desired_from_current: &Rotation3<f64>) -> Self {
        Self {
            theta_u: so3::log(desired_from_current),
        }
    }

    /// The rotation vector θu, θ ∈ [0, π].
    pub fn value(&self) -> Vector3<f64> {
        self.theta_u
    }

    /// L_ω of eq. (14), with the sign proved by
    /// `theta_u_interaction_matches_finite_difference`:
    ///
    /// ```text
    /// L_ω = I + (θ/2) [u]× + (1 − sinc θ / sinc²(θ/2)) [u]×²
    /// ```
    ///
    /// The paper prints −θ/2 (see [`crate::conventions::theta_u_sign`]).
    /// Singular only at θ = 2π, outside the range of θ.
    pub fn rotation_interaction(&self) -> Matrix3<f64> {
        let theta = self.theta_u.norm();
        let w = hat(&self.theta_u);
        // (1 − sinc θ / sinc²(θ/2)) [u]×² = c [θu]×² with c = (…)/θ².
        let c = if theta < SMALL_ANGLE {
            1.0 / 12.0 + theta * theta / 720.0
        } else {
            let half = sinc(0.5 * theta);
            (1.0 - sinc(theta) / (half * half)) / (theta * theta)
        };
        Matrix3::identity() + 0.5 * w + c * w * w
    }

    /// The exact inverse of [`ThetaU::rotation_interaction`]: L_ω is the
    /// inverse right Jacobian of SO(3), so L_ω⁻¹ = J_r(θu) = V(−θu)
    /// ([`so3::left_jacobian`]):
    ///
    /// ```text
    /// L_ω⁻¹ = I − (1 − cos θ)/θ² [θu]× + (θ − sin θ)/θ³ [θu]×²
    /// ```
    pub fn rotation_interaction_inverse(&self) -> Matrix3<f64> {
        so3::left_jacobian(&(-self.theta_u))
    }

    /// The interaction of eq. (13), d(θu)/dt = [0₃ L_ω] τ.
    pub fn interaction(&self) -> Matrix3x6<f64> {
        let mut l = Matrix3x6::zeros();
        l.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&self.rotation_interaction());
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::finite_difference;
    use crate::geometry::{se3, Pose};
    use nalgebra::{DMatrix, DVector, Vector6};
    use std::f64::consts::PI;

    #[test]
    fn the_small_angle_series_of_l_omega_is_the_taylor_series() {
        // Regression (cargo-mutants): `θ²/720` → `θ²·720` survived. Below
        // SMALL_ANGLE, c of L_ω = I + ½[θu]× + c[θu]×² is 1/12 + θ²/720 + O(θ⁴);
        // for θu = θ e₁, (L_ω)₁₁ = 1 − cθ² gives c back to ~2e-7.
        for theta in [0.5 * SMALL_ANGLE, 0.99 * SMALL_ANGLE] {
            let l = ThetaU::from_rotation(&nalgebra::Rotation3::new(Vector3::new(theta, 0.0, 0.0)))
                .rotation_interaction();
            let c = (1.0 - l[(1, 1)]) / (theta * theta);
            let taylor = 1.0 / 12.0 + theta * theta / 720.0;
            assert!(
                ((c - taylor) / taylor).abs() < 1e-6,
                "θ = {theta:e}: c = {c}, Taylor {taylor}"
            );
        }
        // Just above, the closed form agrees with the series to its rounding.
        let theta = 1.01 * SMALL_ANGLE;
        let l = ThetaU::from_rotation(&nalgebra::Rotation3::new(Vector3::new(theta, 0.0, 0.0)))
            .rotation_interaction();
        let c = (1.0 - l[(1, 1)]) / (theta * theta);
        assert!((c * 12.0 - 1.0).abs() < 1e-6, "{c}");
    }

    /// desired_from_current rotations, small to near π.
    fn rotations() -> Vec<Vector3<f64>> {
        let axis = Vector3::new(0.2, -0.6, 0.77).normalize();
        vec![
            Vector3::new(1e-7, 0.0, 0.0),
            axis * 0.3,
            axis * 2.0,
            Vector3::z() * 178f64.to_radians(),
            axis * (PI - 1e-3),
        ]
    }

    #[test]
    fn theta_u_interaction_matches_finite_difference() {
        for theta_u in rotations() {
            // World = desired frame; the pose checked is current_from_desired.
            let desired_from_current = Pose::from_parts(
                Default::default(),
                nalgebra::UnitQuaternion::from_scaled_axis(theta_u),
            ) * se3::exp(&Vector6::new(0.1, 0.2, 0.3, 0.0, 0.0, 0.0));
            let feature =
                ThetaU::from_rotation(&desired_from_current.rotation.to_rotation_matrix());
            let l = feature.interaction();
            finite_difference::check(
                "d(θu)/dt (eqs. 13–14)",
                &desired_from_current.inverse(),
                |current_from_desired| {
                    let r = current_from_desired.inverse().rotation.to_rotation_matrix();
                    DVector::from_column_slice(so3::log(&r).as_slice())
                },
                &DMatrix::from_column_slice(3, 6, l.as_slice()),
                1e-6,
            );
        }
    }

    #[test]
    fn paper_sign_of_eq14_fails_the_finite_difference_here() {
        // With θu from c*Rc and ω in the current frame, −θ/2 is wrong; this
        // pins the departure from the printed equation.
        let theta_u = Vector3::new(0.0, 0.0, 1.0);
        let f = ThetaU::from_rotation(&so3::exp(&theta_u));
        let printed = f.rotation_interaction() - hat(&theta_u); // I − θ/2[u]× + …
        let omega = Vector3::new(1.0, 0.0, 0.0);
        let h = 1e-6;
        let numeric = (so3::log(&(so3::exp(&theta_u) * so3::exp(&(omega * h))))
            - so3::log(&(so3::exp(&theta_u) * so3::exp(&(-omega * h)))))
            / (2.0 * h);
        assert!((f.rotation_interaction() * omega - numeric).norm() < 1e-8);
        assert!((printed * omega - numeric).norm() > 0.5);
    }

    #[test]
    fn inverse_is_inverse_and_theta_u_is_fixed() {
        for theta_u in rotations() {
            let f = ThetaU { theta_u };
            let prod = f.rotation_interaction() * f.rotation_interaction_inverse();
            assert!((prod - Matrix3::identity()).norm() < 1e-12, "{theta_u}");
            // Eq. (14) is the inverse right Jacobian of SO(3), V⁻¹(−θu).
            let jacobian = so3::left_jacobian_inverse(&(-theta_u));
            assert!(
                (f.rotation_interaction() - jacobian).norm() < 1e-12,
                "{theta_u}"
            );
            // L_ω θu = θu, which lets the law set L̂_ω⁻¹ = I (end of §III).
            assert!((f.rotation_interaction() * theta_u - theta_u).norm() < 1e-14);
        }
    }
}
