//! Analytic decomposition of H = R + t nᵀ from its singular value
//! decomposition, computed as the eigen-decomposition of HᵀH (Faugeras and
//! Lustman 1988; the closed form of Ma, Soatto, Košecká and Sastry, "An
//! Invitation to 3-D Vision", §5.3.3).

use super::{choose, DecomposeError, Decomposer, Decomposition, PlanarMotion};
use crate::homography::scale_and_sign;
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector3};

/// Below this spread λ₁ − λ₃ of the eigenvalues of HᵀH, H is treated as a
/// pure rotation (t = 0). For H = R + t nᵀ with |n| = 1 the spread is about
/// 2|t|, so translations down to ~1e-12 d* are still decomposed; ViSP's
/// `computeDisplacement` uses 1e-4 on singular values and stalls ~2e-4 m
/// short of the goal.
pub const PURE_ROTATION_SPREAD: f64 = 1e-12;

/// Decomposes H into its four motions and chooses with
/// [`super::choose`] against a prior normal.
#[derive(Debug, Clone, Copy)]
pub struct SvdDecomposer {
    prior_normal: Vector3<f64>,
}

impl SvdDecomposer {
    /// A decomposer choosing by `prior_normal` (unit, desired frame).
    pub fn new(prior_normal: Vector3<f64>) -> Self {
        Self { prior_normal }
    }
}

/// The rotation nearest `m` in the Frobenius norm (polar decomposition).
fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.unwrap_or_default(), svd.v_t.unwrap_or_default());
    let mut correction = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        correction[(2, 2)] = -1.0;
    }
    Rotation3::from_matrix_unchecked(u * correction * v_t)
}

/// The eigen-decomposition of HᵀH, eigenvalues λ₁ ≥ λ₂ ≥ λ₃ (λ_i = σ_i²
/// of H) with unit eigenvectors v_i: everything the decomposition needs of
/// H's SVD, from one symmetric 3 × 3 eigensolver.
struct Gram {
    lambda: [f64; 3],
    v: [Vector3<f64>; 3],
}

impl Gram {
    fn new(h: &Matrix3<f64>) -> Self {
        let eigen = SymmetricEigen::new(h.transpose() * h);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&i, &j| eigen.eigenvalues[j].total_cmp(&eigen.eigenvalues[i]));
        Self {
            lambda: order.map(|i| eigen.eigenvalues[i]),
            v: order.map(|i| eigen.eigenvectors.column(i).into_owned()),
        }
    }
}

/// Below this λ₃/λ₁ (σ₃/σ₁ < 10⁻⁷) H is singular: the plane passes through
/// the camera centre, and HᵀH has lost λ₃ to rounding.
const SINGULAR_RATIO: f64 = 1e-14;

/// The rotation with columns (a, b, a × b) made orthonormal by Gram–Schmidt,
/// for a, b orthonormal up to rounding. In [`motions`] this equals the
/// polar decomposition [`nearest_rotation`] of [a b a×b] to rounding
/// (`the_orthonormalised_rotation_equals_the_nearest_rotation`) at a
/// fraction of its cost (no SVD).
fn orthonormal_frame(a: &Vector3<f64>, b: &Vector3<f64>) -> Matrix3<f64> {
    let e1 = a.normalize();
    let e2 = (b - e1 * e1.dot(b)).normalize();
    Matrix3::from_columns(&[e1, e2, e1.cross(&e2)])
}

/// The four motions of a normalised, signed H (σ₂ = 1) with the
/// eigen-decomposition `gram` of its HᵀH, or one for a pure rotation.
fn motions(h: &Matrix3<f64>, gram: &Gram, prior_normal: &Vector3<f64>) -> Vec<PlanarMotion> {
    let (lambda, v) = (gram.lambda, gram.v);
    if lambda[0] - lambda[2] < PURE_ROTATION_SPREAD {
        return vec![PlanarMotion {
            current_from_desired_rotation: nearest_rotation(h),
            translation_over_depth: Vector3::zeros(),
            normal_desired: *prior_normal,
        }];
    }
    // With σ₂ = 1: u = (√(1 − σ₃²) v₁ ± √(σ₁² − 1) v₃) / √(σ₁² − σ₃²),
    // written with λ₂ in place of 1 so rounding in the scale cancels.
    let a = (lambda[1] - lambda[2]).max(0.0).sqrt();
    let b = (lambda[0] - lambda[1]).max(0.0).sqrt();
    let c = (lambda[0] - lambda[2]).sqrt();
    let mut out = Vec::with_capacity(4);
    for sign in [1.0, -1.0] {
        let u = (a * v[0] + sign * b * v[2]) / c;
        let normal = v[1].cross(&u);
        let basis = Matrix3::from_columns(&[v[1], u, normal]);
        // H keeps the lengths of v₂ and u and their orthogonality
        // ((Hv₂)ᵀ(Hu) = λ₂ v₂ᵀu = 0), so R = [Hv₂ Hu Hv₂×Hu] [v₂ u n]ᵀ.
        let image = orthonormal_frame(&(h * v[1]), &(h * u));
        let rotation = Rotation3::from_matrix_unchecked(image * basis.transpose());
        let translation = (h - rotation.matrix()) * normal;
        for flip in [1.0, -1.0] {
            out.push(PlanarMotion {
                current_from_desired_rotation: rotation,
                translation_over_depth: flip * translation,
                normal_desired: flip * normal,
            });
        }
    }
    out
}

impl Decomposer for SvdDecomposer {
    fn decompose(
        &self,
        h: &Matrix3<f64>,
        desired: &[Vector3<f64>],
        current: &[Vector3<f64>],
    ) -> Result<Decomposition, DecomposeError> {
        let mut gram = Gram::new(h);
        let lambda = gram.lambda;
        if !(lambda.iter().all(|l| l.is_finite()) && lambda[2] > SINGULAR_RATIO * lambda[0]) {
            return Err(DecomposeError::Singular {
                singular_values: lambda.map(|l| {
                    if l.is_finite() {
                        l.max(0.0).sqrt()
                    } else {
                        0.0
                    }
                }),
            });
        }
        // The normalisation of `homography::normalise`, with σ₂ from the
        // eigenvalues already at hand.
        let h = scale_and_sign(h, lambda[1].sqrt(), desired, current);
        gram.lambda = lambda.map(|l| l / lambda[1]);
        Ok(choose(
            h,
            motions(&h, &gram, &self.prior_normal),
            desired,
            &self.prior_normal,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{se3, so3, Pose};
    use crate::homography::test_scenes::{plane_points, views};
    use crate::homography::{HomographyEstimator, SphereDlt};
    use nalgebra::Vector6;

    fn decompose(pose: &Pose, depth: f64, half_width: f64) -> (Decomposition, Vec<Vector3<f64>>) {
        let points = plane_points(depth, half_width, 5);
        let (d, c) = views(pose, &points);
        let h = SphereDlt.estimate(&d, &c).unwrap();
        (
            SvdDecomposer::new(Vector3::z())
                .decompose(&h, &d, &c)
                .unwrap(),
            d,
        )
    }

    fn rotation_error(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
        so3::log(&(a.transpose() * b)).norm()
    }

    #[test]
    fn any_scale_and_sign_of_h_decompose_alike_and_report_the_normalised_h() {
        let pose = se3::exp(&Vector6::new(0.3, -0.2, 0.5, 0.1, -0.2, 0.3));
        let (d, c) = views(&pose, &plane_points(2.0, 0.3, 5));
        let projective = SphereDlt.estimate_up_to_scale(&d, &c).unwrap();
        let normalised = SphereDlt.estimate(&d, &c).unwrap();
        // H = R + t nᵀ/d* (σ₂ = 1 for it).
        let r = pose.rotation.to_rotation_matrix().into_inner();
        let truth = r + pose.translation.vector * Vector3::z().transpose() / 2.0;
        assert!((normalised - truth).norm() < 1e-12, "{normalised}");
        let decomposer = SvdDecomposer::new(Vector3::z());
        let reference = decomposer.decompose(&normalised, &d, &c).unwrap();
        for scale in [1.0, -1.0, 0.01, -250.0] {
            let out = decomposer.decompose(&(projective * scale), &d, &c).unwrap();
            assert!((out.homography - truth).norm() < 1e-12, "scale {scale}");
            let (a, b) = (out.motion(), reference.motion());
            assert!(
                rotation_error(
                    &a.current_from_desired_rotation,
                    &b.current_from_desired_rotation
                ) < 1e-12
            );
            assert!((a.translation_over_depth - b.translation_over_depth).norm() < 1e-12);
        }
    }

    #[test]
    fn recovers_pose_and_normal_on_exact_data() {
        for twist in [
            Vector6::new(0.3, -0.2, 0.5, 0.1, -0.2, 0.3),
            Vector6::new(1.0, 0.7, 0.7, 0.0, 0.0, 178f64.to_radians()),
            Vector6::new(-0.5, 0.2, -0.3, 0.4, 0.1, -1.0),
        ] {
            let pose = se3::exp(&twist);
            let (dec, _) = decompose(&pose, 2.0, 0.31);
            let m = dec.motion();
            let r_true = pose.rotation.to_rotation_matrix();
            assert!(rotation_error(&m.current_from_desired_rotation, &r_true) < 1e-9);
            assert!((m.translation_over_depth - pose.translation.vector / 2.0).norm() < 1e-9);
            assert!((m.normal_desired - Vector3::z()).norm() < 1e-9);
            assert_eq!(dec.candidates.len(), 4);
            assert!(dec.margin_rad.unwrap() > 0.0);
        }
    }

    #[test]
    fn recovers_rotation_with_points_behind_the_camera_plane() {
        let pose = se3::exp(&Vector6::new(0.6, 0.0, 0.4, 0.0, 1.4, 0.0));
        let (dec, _) = decompose(&pose, 0.8, 0.5);
        let r_true = pose.rotation.to_rotation_matrix();
        assert!(rotation_error(&dec.motion().current_from_desired_rotation, &r_true) < 1e-9);
    }

    #[test]
    fn noisy_bearings_give_a_close_rotation() {
        use rand::{Rng, SeedableRng};
        let pose = se3::exp(&Vector6::new(0.3, -0.2, 0.5, 0.1, -0.2, 0.3));
        let points = plane_points(2.0, 0.31, 7);
        let (d, c) = views(&pose, &points);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let sigma = 1.0 / 900.0; // about 1 px at f = 900
        let mut jitter = |v: &Vector3<f64>| {
            (v + Vector3::from_fn(|_, _| rng.random_range(-sigma..sigma))).normalize()
        };
        let d: Vec<_> = d.iter().map(&mut jitter).collect();
        let c: Vec<_> = c.iter().map(&mut jitter).collect();
        let h = SphereDlt.estimate(&d, &c).unwrap();
        let dec = SvdDecomposer::new(Vector3::z())
            .decompose(&h, &d, &c)
            .unwrap();
        let r_true = pose.rotation.to_rotation_matrix();
        let err = rotation_error(&dec.motion().current_from_desired_rotation, &r_true);
        // Measured: 1.8e-2 rad RMS over 50 seeds (OpenCV's findHomography,
        // which refines the reprojection error, gets 1.5e-2): a narrow field
        // of view confuses rotations with translations.
        assert!(err < 0.06 && err > 1e-7, "rotation error {err} rad");
        assert!((dec.motion().normal_desired - Vector3::z()).norm() < 0.1);
    }

    #[test]
    fn tiny_translations_are_still_recovered() {
        // 1e-6 d*: recovered to 1e-8 d* absolute. Near t = 0 the two physical
        // solutions merge, so compare t with the nearer cheiral candidate.
        let depth = 2.0;
        for direction in [
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.3, -0.5, 0.8),
            Vector3::z(),
        ] {
            let t = direction.normalize() * 1e-6 * depth;
            let pose = Pose::from_parts(
                t.into(),
                nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(0.01, -0.02, 0.03)),
            );
            let (dec, d) = decompose(&pose, depth, 0.31);
            let r_true = pose.rotation.to_rotation_matrix();
            let best = dec
                .candidates
                .iter()
                .filter(|m| m.cheirality(&d) > 0.0)
                .map(|m| (m.translation_over_depth * depth - t).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(best < 1e-8 * depth, "translation error {best:e} m");
            assert!(rotation_error(&dec.motion().current_from_desired_rotation, &r_true) < 1e-9);
        }
    }

    #[test]
    fn pure_rotation_gives_one_candidate() {
        let pose = se3::exp(&Vector6::new(0.0, 0.0, 0.0, 0.1, 0.2, -0.3));
        let (dec, _) = decompose(&pose, 2.0, 0.31);
        assert_eq!(dec.candidates.len(), 1);
        assert_eq!(dec.motion().translation_over_depth, Vector3::zeros());
        assert!(dec.margin_rad.is_none());
    }

    #[test]
    fn decomposition_accepts_any_scale_and_sign() {
        let pose = se3::exp(&Vector6::new(0.3, -0.2, 0.5, 0.1, -0.2, 0.3));
        let points = plane_points(2.0, 0.31, 5);
        let (d, c) = views(&pose, &points);
        let h = SphereDlt.estimate(&d, &c).unwrap();
        let dec = SvdDecomposer::new(Vector3::z())
            .decompose(&(-3.7 * h), &d, &c)
            .unwrap();
        let r_true = pose.rotation.to_rotation_matrix();
        assert!(rotation_error(&dec.motion().current_from_desired_rotation, &r_true) < 1e-9);
    }

    #[test]
    fn near_the_goal_with_noise_the_least_violating_rotation_is_kept() {
        // t/d* at the noise level: n* is arbitrary, so no candidate may pass
        // cheirality, but every candidate's R is within O(t) of the truth.
        let r = so3::exp(&Vector3::new(0.01, 0.02, -0.01));
        let h =
            r.into_inner() + Vector3::new(1e-4, 0.0, 0.0) * Vector3::new(1.0, 0.0, 0.0).transpose();
        let points = plane_points(0.8, 0.5, 5);
        let d: Vec<_> = points.iter().map(|p| p.coords.normalize()).collect();
        let c: Vec<_> = d.iter().map(|s| (h * s).normalize()).collect();
        let dec = SvdDecomposer::new(Vector3::z())
            .decompose(&h, &d, &c)
            .unwrap();
        assert!(!dec.cheiral);
        assert!(dec.margin_rad.is_none());
        assert!(rotation_error(&dec.motion().current_from_desired_rotation, &r) < 1e-3);
    }

    #[test]
    fn the_orthonormalised_rotation_equals_the_nearest_rotation() {
        // The fast path (Gram–Schmidt) against the plain one (polar
        // decomposition by SVD) on every candidate of noisy homographies.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200 {
            let twist = Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let pose = se3::exp(&twist);
            let n = Vector3::from_fn(|_, _| rng.random_range(-0.3..0.3)) + Vector3::z();
            let noise = Matrix3::from_fn(|_, _| rng.random_range(-1e-3..1e-3));
            let h = pose.rotation.to_rotation_matrix().into_inner()
                + pose.translation.vector * n.normalize().transpose() / 2.0
                + noise;
            let scale = h.singular_values();
            let mut sorted = scale;
            sorted.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
            let h = h / sorted[1];
            let gram = Gram::new(&h);
            for m in motions(&h, &gram, &Vector3::z()) {
                let fast = m.current_from_desired_rotation.into_inner();
                let plain = {
                    let u = m.normal_desired.cross(&gram.v[1]);
                    let basis = Matrix3::from_columns(&[gram.v[1], u, m.normal_desired]);
                    let (hv, hu) = (h * basis.column(0), h * basis.column(1));
                    let image = Matrix3::from_columns(&[hv, hu, hv.cross(&hu)]);
                    nearest_rotation(&(image * basis.transpose())).into_inner()
                };
                assert!((fast - plain).norm() < 1e-12, "{fast} {plain}");
                assert!((fast.transpose() * fast - Matrix3::identity()).norm() < 1e-14);
            }
        }
    }

    #[test]
    fn singular_homography_is_an_error() {
        let d = vec![Vector3::z(); 4];
        let err = SvdDecomposer::new(Vector3::z()).decompose(&Matrix3::zeros(), &d, &d);
        assert!(matches!(err, Err(DecomposeError::Singular { .. })));
    }
}
