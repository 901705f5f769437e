//! The rotation group SO(3): `exp`, `log`, `hat`, `vee`.
//!
//! `log` goes through the unit quaternion and `atan2`, so it keeps full
//! precision at θ → 0 and at θ → π (experiment 1 of the paper rotates by
//! 178°); nalgebra's `Rotation3::scaled_axis` takes `acos` of the trace and
//! loses half the digits near both ends.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Below this angle (rad) `exp` and `log` switch to their Taylor series.
const SMALL_ANGLE: f64 = 1e-8;

/// The skew-symmetric matrix \[w\]× such that \[w\]× a = w × a.
pub fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// The vector w of a skew-symmetric matrix \[w\]×; the inverse of [`hat`].
/// The symmetric part of `m`, if any, is ignored.
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    )
}

/// sin(x)/x, exact at 0.
pub fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// Below this angle (rad) the Jacobians switch to their Taylor series.
const JACOBIAN_SMALL_ANGLE: f64 = 1e-4;

/// The left Jacobian of SO(3), V(φ), which is also the translation part of
/// the SE(3) exponential (exp((v, ω)) has translation V(ω) v):
///
/// ```text
/// V = I + (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×²,   θ = |φ|
/// ```
///
/// The right Jacobian is V(−φ).
pub fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let t2 = theta * theta;
    let (a, b) = if theta < JACOBIAN_SMALL_ANGLE {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        (
            (1.0 - theta.cos()) / t2,
            (theta - theta.sin()) / (t2 * theta),
        )
    };
    let w = hat(phi);
    Matrix3::identity() + a * w + b * w * w
}

/// The inverse of [`left_jacobian`]:
///
/// ```text
/// V⁻¹ = I − ½ [φ]× + (1 − (θ/2) cot(θ/2))/θ² [φ]×²
/// ```
pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let c = if theta < JACOBIAN_SMALL_ANGLE {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        let half = 0.5 * theta;
        (1.0 - half / half.tan()) / (theta * theta)
    };
    let w = hat(phi);
    Matrix3::identity() - 0.5 * w + c * w * w
}

/// The rotation exp(\[θu\]×), through the unit quaternion
/// (cos(θ/2), sin(θ/2) u).
pub fn exp(theta_u: &Vector3<f64>) -> Rotation3<f64> {
    let theta = theta_u.norm();
    let half = 0.5 * theta;
    // sin(θ/2) u = (sin(θ/2)/θ) θu = ½ sinc(θ/2) θu.
    let v = 0.5 * sinc(half) * theta_u;
    let q = UnitQuaternion::new_unchecked(Quaternion::new(half.cos(), v.x, v.y, v.z));
    q.to_rotation_matrix()
}

/// The rotation vector θu of `rotation`, with θ ∈ [0, π]; the inverse of
/// [`exp`]. At θ = π exactly, u and −u describe the same rotation; the one
/// returned is the one nalgebra's quaternion conversion gives.
pub fn log(rotation: &Rotation3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(rotation);
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let n = v.norm();
    // θ = 2 atan2(|v|, w) and θu = (θ / |v|) v.
    let scale = if n < SMALL_ANGLE {
        // 2 atan(n/w)/n = 2/w (1 − n²/(3w²) + …), w ≈ 1 here.
        2.0 / w * (1.0 - n * n / (3.0 * w * w))
    } else {
        2.0 * n.atan2(w) / n
    };
    scale * v
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Rotation vectors covering the group, near-π and near-0 cases included.
    /// The near-π angles are derived from π, not typed in.
    fn examples() -> Vec<Vector3<f64>> {
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        let mut out = vec![
            Vector3::zeros(),
            Vector3::new(1e-12, 0.0, 0.0),
            Vector3::new(3e-9, -2e-9, 1e-9),
            Vector3::new(0.1, 0.2, -0.3),
            axis * 1.0,
            axis * (PI / 2.0),
            Vector3::z() * (178.0f64.to_radians()),
        ];
        for eps in [1e-3, 1e-6, 1e-9, 1e-12] {
            out.push(axis * (PI - eps));
        }
        out
    }

    #[test]
    fn examples_are_not_vacuous() {
        // The suite covers the identity, the small-angle branch, a generic
        // angle and the near-π branch, each derived from the examples.
        let angles: Vec<f64> = examples().iter().map(|v| v.norm()).collect();
        assert!(angles.contains(&0.0), "{angles:?}");
        assert!(
            angles.iter().any(|&a| a > 0.0 && a < SMALL_ANGLE),
            "{angles:?}"
        );
        assert!(angles.iter().any(|&a| a > 0.5 && a < 3.0), "{angles:?}");
        assert!(
            angles.iter().any(|&a| PI - a > 0.0 && PI - a <= 1e-9),
            "{angles:?}"
        );
    }

    #[test]
    fn hat_vee_round_trip_and_cross_product() {
        let w = Vector3::new(1.0, -2.0, 3.0);
        let a = Vector3::new(-0.5, 0.25, 2.0);
        assert_eq!(vee(&hat(&w)), w);
        assert!((hat(&w) * a - w.cross(&a)).norm() < 1e-15);
    }

    #[test]
    fn log_inverts_exp_near_zero_and_near_pi() {
        for theta_u in examples() {
            let back = log(&exp(&theta_u));
            let tol = 1e-14 * theta_u.norm().max(1.0);
            assert!(
                (back - theta_u).norm() <= tol,
                "θu = {theta_u:?}: log(exp) = {back:?}, error {:e}",
                (back - theta_u).norm()
            );
        }
    }

    #[test]
    fn log_of_exactly_pi_has_angle_pi() {
        let r = exp(&(Vector3::x() * PI));
        let theta_u = log(&r);
        assert!((theta_u.norm() - PI).abs() < 1e-15);
        assert!((exp(&theta_u).matrix() - r.matrix()).norm() < 1e-15);
    }

    #[test]
    fn exp_matches_nalgebra_rodrigues() {
        for theta_u in examples() {
            let ours = exp(&theta_u);
            let theirs = Rotation3::from_scaled_axis(theta_u);
            assert!((ours.matrix() - theirs.matrix()).norm() < 1e-14);
        }
    }

    #[test]
    fn group_law_exp_of_sum_along_one_axis() {
        // exp(a u) exp(b u) = exp((a + b) u) for a shared axis.
        let u = Vector3::new(-0.2, 0.9, 0.1).normalize();
        for (a, b) in [(0.3, 0.4), (1.5, 1.6), (-2.0, 0.5)] {
            let lhs = exp(&(u * a)) * exp(&(u * b));
            let rhs = exp(&(u * (a + b)));
            assert!((lhs.matrix() - rhs.matrix()).norm() < 1e-14);
        }
    }

    #[test]
    fn jacobian_inverse_is_inverse() {
        for w in [Vector3::new(1e-6, 0.0, 0.0), Vector3::new(0.3, -1.0, 2.0)] {
            let prod = left_jacobian(&w) * left_jacobian_inverse(&w);
            assert!((prod - Matrix3::identity()).norm() < 1e-13);
        }
    }

    #[test]
    fn left_jacobian_maps_small_increments_of_log() {
        // exp(φ + δ) ≈ exp(V(φ) δ) exp(φ): a numeric check of V.
        let phi = Vector3::new(0.4, -0.9, 1.3);
        let delta = Vector3::new(1e-7, -2e-7, 3e-7);
        let lhs = exp(&(phi + delta)) * exp(&phi).transpose();
        let numeric = log(&lhs);
        assert!((numeric - left_jacobian(&phi) * delta).norm() < 1e-13);
    }

    #[test]
    fn log_near_pi_beats_nalgebra_scaled_axis() {
        // Documents why log is not nalgebra's scaled_axis.
        let theta_u = Vector3::new(0.3, -0.5, 0.8).normalize() * (PI - 1e-7);
        let r = exp(&theta_u);
        let ours = (log(&r) - theta_u).norm();
        let nalgebra = (r.scaled_axis() - theta_u).norm();
        assert!(ours < 1e-13, "ours {ours:e}");
        assert!(ours < nalgebra, "ours {ours:e}, nalgebra {nalgebra:e}");
    }
}
