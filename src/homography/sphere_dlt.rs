//! Normalised direct linear transform on the unit sphere.

use super::{normalise, HomographyError, HomographyEstimator, MIN_POINTS};
use crate::geometry::so3;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

/// σ₈/σ₁ of the normalised DLT system below which the points are degenerate.
const DEGENERACY_RATIO: f64 = 1e-10;

/// Direct linear transform from bearing vectors.
///
/// Each pair gives S × (H S*) = 0, three rows of rank two, stacked into
/// A h = 0 for h = vec(H) (row-major); h is the right singular vector of A's
/// smallest singular value. No pinhole (x, y) = (X/Z, Y/Z) shortcut is taken,
/// so points with Z ≤ 0 (seen through a catadioptric camera) count like the
/// others.
///
/// Normalisation (Hartley's, carried to the sphere): each set is rotated so
/// that its mean direction is +z, then scaled per axis to unit RMS, and each
/// vector renormalised. The cross-product constraint is projective, so for
/// these invertible T, H = T_c⁻¹ H' T_d exactly; the scaling only balances A.
#[derive(Debug, Clone, Copy, Default)]
pub struct SphereDlt;

/// The normalising transform of one set of bearings.
fn normalising_transform(points: &[Vector3<f64>]) -> Matrix3<f64> {
    let mean: Vector3<f64> = points.iter().sum();
    let rotation = match mean.try_normalize(1e-12) {
        // The rotation taking the mean direction to +z.
        Some(m) => Rotation3::rotation_between(&m, &Vector3::z())
            .unwrap_or_else(|| so3::exp(&(Vector3::x() * std::f64::consts::PI))),
        None => Rotation3::identity(),
    };
    let mut second_moment = Vector3::zeros();
    for p in points {
        let q = rotation * p;
        second_moment += q.component_mul(&q);
    }
    let rms = (second_moment / points.len() as f64).map(f64::sqrt);
    let scale = rms.map(|s| if s > 1e-12 { 1.0 / s } else { 1.0 });
    Matrix3::from_diagonal(&scale) * rotation.matrix()
}

/// The rows of A h = 0, three per pair: [s]× (H b) with s = T_c S and
/// b = T_d S* renormalised, h = vec(H) row-major. Row 0 is
/// s_y (H b)_z − s_z (H b)_y, and cyclically.
fn dlt_rows(
    desired: &[Vector3<f64>],
    current: &[Vector3<f64>],
    t_desired: &Matrix3<f64>,
    t_current: &Matrix3<f64>,
) -> Vec<[f64; 9]> {
    let mut rows = Vec::with_capacity(3 * desired.len());
    for (d, c) in desired.iter().zip(current) {
        let b = (t_desired * d).normalize();
        let s = (t_current * c).normalize();
        for (p, q) in [(1usize, 2usize), (2, 0), (0, 1)] {
            let mut row = [0.0; 9];
            for j in 0..3 {
                // + s_p b_j at H[q][j], − s_q b_j at H[p][j]
                row[3 * q + j] += s[p] * b[j];
                row[3 * p + j] -= s[q] * b[j];
            }
            rows.push(row);
        }
    }
    rows
}

/// h minimising |A h| with |h| = 1, from the eigenvector of AᵀA (9 × 9) with
/// the smallest eigenvalue, and σ₈/σ₁ of A. Squaring the condition number
/// costs digits only where A is ill-conditioned; the normalisation keeps it
/// small, and `normal_equations_agree_with_the_svd_of_a` bounds the
/// difference with the SVD of A itself.
fn null_vector_normal_equations(rows: &[[f64; 9]]) -> (Matrix3<f64>, f64) {
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for row in rows {
        let r = SVector::<f64, 9>::from_column_slice(row);
        ata.syger(1.0, &r, &r, 1.0);
    }
    ata.fill_upper_triangle_with_lower_triangle();
    let eigen = ata.symmetric_eigen();
    let mut order: [usize; 9] = std::array::from_fn(|i| i);
    order.sort_by(|&i, &j| eigen.eigenvalues[j].total_cmp(&eigen.eigenvalues[i]));
    let ratio = (eigen.eigenvalues[order[7]].max(0.0) / eigen.eigenvalues[order[0]]).sqrt();
    let h = eigen.eigenvectors.column(order[8]);
    (Matrix3::from_row_slice(h.as_slice()), ratio)
}

impl HomographyEstimator for SphereDlt {
    fn estimate(
        &self,
        desired: &[Vector3<f64>],
        current: &[Vector3<f64>],
    ) -> Result<Matrix3<f64>, HomographyError> {
        if desired.len() != current.len() {
            return Err(HomographyError::Mismatch {
                desired: desired.len(),
                current: current.len(),
            });
        }
        let n = desired.len();
        if n < MIN_POINTS {
            return Err(HomographyError::TooFewPoints {
                got: n,
                needed: MIN_POINTS,
            });
        }
        let degenerate = |ratio: f64| HomographyError::Degenerate {
            ratio: if ratio.is_finite() { ratio } else { 0.0 },
            threshold: DEGENERACY_RATIO,
        };
        if desired
            .iter()
            .chain(current)
            .any(|p| !p.iter().all(|x| x.is_finite()))
        {
            return Err(degenerate(0.0));
        }
        let t_desired = normalising_transform(desired);
        let t_current = normalising_transform(current);
        let rows = dlt_rows(desired, current, &t_desired, &t_current);
        let (h_normalised, ratio) = null_vector_normal_equations(&rows);
        if !(ratio > DEGENERACY_RATIO && h_normalised.iter().all(|x| x.is_finite())) {
            return Err(degenerate(ratio));
        }
        let t_current_inverse = t_current.try_inverse().ok_or_else(|| degenerate(0.0))?;
        let h = t_current_inverse * h_normalised * t_desired;
        Ok(normalise(&h, desired, current))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{se3, Pose};
    use crate::homography::test_scenes::{plane_points, views};
    use nalgebra::Vector6;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn expected(current_from_desired: &Pose, depth: f64) -> Matrix3<f64> {
        let r = current_from_desired
            .rotation
            .to_rotation_matrix()
            .into_inner();
        r + current_from_desired.translation.vector * Vector3::z().transpose() / depth
    }

    #[test]
    fn recovers_exact_homography_perspective() {
        let pose = se3::exp(&Vector6::new(0.3, -0.2, 0.5, 0.1, -0.2, 0.3));
        let points = plane_points(2.0, 0.31, 5);
        let (d, c) = views(&pose, &points);
        let h = SphereDlt.estimate(&d, &c).unwrap();
        assert!((h - expected(&pose, 2.0)).norm() < 1e-12, "{h}");
    }

    #[test]
    fn recovers_homography_with_points_behind_the_camera_plane() {
        // Catadioptric: the current camera is beside the board, turned so that
        // part of the board has negative Z.
        let pose = se3::exp(&Vector6::new(0.6, 0.0, 0.4, 0.0, 1.4, 0.0));
        let points = plane_points(0.8, 0.5, 6);
        let (d, c) = views(&pose, &points);
        assert!(c.iter().any(|s| s.z < -0.1), "test needs points with Z < 0");
        let h = SphereDlt.estimate(&d, &c).unwrap();
        assert!((h - expected(&pose, 0.8)).norm() < 1e-11, "{h}");
    }

    #[test]
    fn noisy_bearings_give_a_close_homography() {
        let pose = se3::exp(&Vector6::new(0.3, -0.2, 0.5, 0.1, -0.2, 0.3));
        let points = plane_points(2.0, 0.31, 7);
        let (d, c) = views(&pose, &points);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // ~1 px at f = 900.
        let sigma = 1.0 / 900.0;
        let mut jitter = |v: &Vector3<f64>| {
            (v + Vector3::new(
                rng.random_range(-sigma..sigma),
                rng.random_range(-sigma..sigma),
                rng.random_range(-sigma..sigma),
            ))
            .normalize()
        };
        let d: Vec<_> = d.iter().map(&mut jitter).collect();
        let c: Vec<_> = c.iter().map(&mut jitter).collect();
        let h = SphereDlt.estimate(&d, &c).unwrap();
        let err = (h - expected(&pose, 2.0)).norm();
        assert!(err < 0.02, "error {err}");
        assert!(
            err > 1e-6,
            "noise had no effect: the test is not testing noise"
        );
    }

    /// The plain solution: the right singular vector of A.
    fn null_vector_svd(rows: &[[f64; 9]]) -> Matrix3<f64> {
        let a = nalgebra::DMatrix::from_fn(rows.len(), 9, |i, j| rows[i][j]);
        let svd = a.svd(false, true);
        let v_t = svd.v_t.unwrap();
        let i = svd.singular_values.imin();
        Matrix3::from_row_slice(v_t.row(i).clone_owned().as_slice())
    }

    #[test]
    fn normal_equations_agree_with_the_svd_of_a() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for case in 0..200 {
            let twist = Vector6::from_fn(|_, _| rng.random_range(-0.5..0.5));
            let pose = se3::exp(&twist);
            let depth = rng.random_range(0.5..3.0);
            let points = plane_points(depth, 0.31, 5);
            let (d, mut c) = views(&pose, &points);
            if case % 2 == 1 {
                for s in c.iter_mut() {
                    *s = (*s + Vector3::from_fn(|_, _| rng.random_range(-1e-3..1e-3))).normalize();
                }
            }
            let rows = dlt_rows(
                &d,
                &c,
                &normalising_transform(&d),
                &normalising_transform(&c),
            );
            let (fast, _) = null_vector_normal_equations(&rows);
            let plain = null_vector_svd(&rows);
            // Same vector up to sign.
            let diff = (fast - plain).norm().min((fast + plain).norm());
            assert!(diff < 1e-10, "case {case}: {diff:e}");
        }
    }

    #[test]
    fn too_few_or_degenerate_points_are_errors() {
        let points = plane_points(2.0, 0.3, 2); // 4 points
        let (d, c) = views(&Pose::identity(), &points);
        assert!(SphereDlt.estimate(&d[..3], &c[..3]).is_err());
        assert!(SphereDlt.estimate(&d, &c).is_ok());
        // All four on one line.
        let line: Vec<_> = (0..5)
            .map(|i| Vector3::new(i as f64 * 0.1, 0.0, 1.0).normalize())
            .collect();
        match SphereDlt.estimate(&line, &line) {
            Err(HomographyError::Degenerate { .. }) => {}
            other => panic!("expected degenerate, got {other:?}"),
        }
        let mut nan = d.clone();
        nan[0].x = f64::NAN;
        assert!(SphereDlt.estimate(&nan, &c).is_err());
    }
}
