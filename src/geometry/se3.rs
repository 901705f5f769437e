//! The rigid-motion group SE(3): `exp` and `log` of a twist (v, ω),
//! translation first as in [`crate::conventions::frames`].

use super::{so3, Pose};
use nalgebra::{Translation3, UnitQuaternion, Vector6};

/// The pose exp(ξ^) of the twist ξ = (v, ω): the motion of a frame that moves
/// with constant velocity (v, ω), expressed in its own initial frame, for unit
/// time. A camera with screw τ held for `dt` moves by
/// `previous_from_next = exp(τ dt)`.
pub fn exp(twist: &Vector6<f64>) -> Pose {
    let v = twist.fixed_rows::<3>(0).into_owned();
    let omega = twist.fixed_rows::<3>(3).into_owned();
    let rotation = UnitQuaternion::from_rotation_matrix(&so3::exp(&omega));
    Pose::from_parts(Translation3::from(so3::left_jacobian(&omega) * v), rotation)
}

/// The twist (v, ω) of `pose`, with |ω| ∈ [0, π]; the inverse of [`exp`].
pub fn log(pose: &Pose) -> Vector6<f64> {
    let omega = so3::log(&pose.rotation.to_rotation_matrix());
    let v = so3::left_jacobian_inverse(&omega) * pose.translation.vector;
    Vector6::new(v.x, v.y, v.z, omega.x, omega.y, omega.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use std::f64::consts::PI;

    fn examples() -> Vec<Vector6<f64>> {
        let axis = Vector3::new(0.6, 0.0, -0.8);
        let near_pi = axis * (PI - 1e-9);
        vec![
            Vector6::zeros(),
            Vector6::new(1.0, -2.0, 0.5, 0.0, 0.0, 0.0),
            Vector6::new(0.1, 0.2, 0.3, 1e-9, -1e-9, 2e-9),
            Vector6::new(-0.4, 0.3, 1.0, 0.5, -0.2, 0.9),
            Vector6::new(1.0, 0.7, 0.7, near_pi.x, near_pi.y, near_pi.z),
        ]
    }

    #[test]
    fn examples_are_not_vacuous() {
        // The identity, a pure translation, a tiny rotation, a generic
        // screw and a near-π rotation, each derived from the examples.
        let parts: Vec<(f64, f64)> = examples()
            .iter()
            .map(|t| (t.fixed_rows::<3>(0).norm(), t.fixed_rows::<3>(3).norm()))
            .collect();
        assert!(parts.contains(&(0.0, 0.0)), "{parts:?}");
        assert!(parts.iter().any(|&(v, w)| v > 0.0 && w == 0.0), "{parts:?}");
        assert!(parts.iter().any(|&(_, w)| w > 0.0 && w < 1e-6), "{parts:?}");
        assert!(
            parts.iter().any(|&(v, w)| v > 0.0 && w > 0.5 && w < 3.0),
            "{parts:?}"
        );
        assert!(
            parts.iter().any(|&(_, w)| PI - w > 0.0 && PI - w <= 1e-8),
            "{parts:?}"
        );
    }

    #[test]
    fn log_inverts_exp() {
        for twist in examples() {
            let back = log(&exp(&twist));
            assert!(
                (back - twist).norm() < 1e-12 * twist.norm().max(1.0),
                "{twist:?} -> {back:?}"
            );
        }
    }

    #[test]
    fn exp_integrates_constant_velocity() {
        // Compose many small steps exp(τ dt/n): the product must equal exp(τ dt).
        let twist = Vector6::new(0.2, -0.1, 0.4, 0.3, 0.5, -0.7);
        let n = 10_000;
        let mut pose = Pose::identity();
        let step = exp(&(twist / n as f64));
        for _ in 0..n {
            pose *= step;
        }
        let direct = exp(&twist);
        assert!((pose.to_homogeneous() - direct.to_homogeneous()).norm() < 1e-9);
    }

    #[test]
    fn exp_moves_static_points_by_minus_screw() {
        // A static point seen from a frame moving with (v, ω): Ṗ = −v − ω × P.
        let twist = Vector6::new(0.2, -0.1, 0.4, 0.3, 0.5, -0.7);
        let p = nalgebra::Point3::new(0.5, -0.2, 2.0);
        let h = 1e-6;
        let ahead = exp(&(twist * h)).inverse() * p;
        let behind = exp(&(-twist * h)).inverse() * p;
        let numeric = (ahead - behind) / (2.0 * h);
        let v = Vector3::new(0.2, -0.1, 0.4);
        let w = Vector3::new(0.3, 0.5, -0.7);
        let analytic = -v - w.cross(&p.coords);
        assert!((numeric - analytic).norm() < 1e-8);
    }
}
