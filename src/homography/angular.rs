//! The sphere homography refined on the angular error: Gauss–Newton steps
//! after the DLT ([`SphereDlt`]), which minimises an algebraic error.
//!
//! For each correspondence (S*_i, S_i), with Ŝ_i = H S*_i / ‖H S*_i‖ and
//! B_i an orthonormal basis of the plane tangent to the sphere at S_i,
//!
//! ```text
//! r_i = B_iᵀ Ŝ_i  ∈ ℝ²,   ‖r_i‖ = sin ∠(Ŝ_i, S_i) for Ŝ_i·S_i > 0
//! ∂r_i/∂H_ab = [B_iᵀ (I − Ŝ_i Ŝ_iᵀ) / ‖H S*_i‖]_{·a} S*_ib
//! ```
//!
//! and H minimises Σ ‖r_i‖². The cost does not change with the scale of H,
//! so JᵀJ has vec(H) in its null space; each step solves
//! (JᵀJ + v vᵀ) δ = −Jᵀ r with v = vec(H)/‖H‖, which leaves the other
//! directions as Gauss–Newton takes them and gives δ ⊥ vec(H). A step is
//! kept only if it lowers the cost.

use super::{HomographyError, HomographyEstimator, SphereDlt};
use nalgebra::{Matrix2x3, Matrix3, SMatrix, SVector, Vector2, Vector3};

/// [`SphereDlt`] followed by up to `steps` Gauss–Newton steps on the
/// angular error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AngularRefinement {
    /// The most steps taken (each kept only if it lowers the cost).
    pub steps: u32,
}

/// An orthonormal basis (as rows) of the plane tangent to the unit sphere
/// at `s`.
fn tangent_basis(s: &Vector3<f64>) -> Matrix2x3<f64> {
    // The axis least aligned with s, crossed with s.
    let axis = if s.x.abs() <= s.y.abs() && s.x.abs() <= s.z.abs() {
        Vector3::x()
    } else if s.y.abs() <= s.z.abs() {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let e1 = s.cross(&axis).normalize();
    let e2 = s.cross(&e1);
    Matrix2x3::from_rows(&[e1.transpose(), e2.transpose()])
}

/// r_i for every correspondence, stacked, and the cost Σ ‖r_i‖²; `None`
/// if some H S*_i vanishes.
fn residuals(
    h: &Matrix3<f64>,
    desired: &[Vector3<f64>],
    bases: &[Matrix2x3<f64>],
) -> Option<(Vec<Vector2<f64>>, f64)> {
    let mut cost = 0.0;
    let mut out = Vec::with_capacity(desired.len());
    for (d, basis) in desired.iter().zip(bases) {
        let image = h * d;
        let norm = image.norm();
        if !(norm > 0.0 && norm.is_finite()) {
            return None;
        }
        let r = basis * (image / norm);
        cost += r.norm_squared();
        out.push(r);
    }
    Some((out, cost))
}

/// ∂r_i/∂vec(H) (2 × 9, vec row-major: index 3a + b is H_ab).
fn residual_jacobian(
    h: &Matrix3<f64>,
    desired: &Vector3<f64>,
    basis: &Matrix2x3<f64>,
) -> SMatrix<f64, 2, 9> {
    let image = h * desired;
    let norm = image.norm();
    let unit = image / norm;
    let m = basis * (Matrix3::identity() - unit * unit.transpose()) / norm;
    let mut jacobian = SMatrix::<f64, 2, 9>::zeros();
    for a in 0..3 {
        for b in 0..3 {
            jacobian
                .column_mut(3 * a + b)
                .copy_from(&(m.column(a) * desired[b]));
        }
    }
    jacobian
}

/// `h` after up to `steps` Gauss–Newton steps on the angular error of the
/// correspondences, each kept only if it lowers the cost; returned with
/// the scale of `h`.
pub fn refine(
    h: &Matrix3<f64>,
    desired: &[Vector3<f64>],
    current: &[Vector3<f64>],
    steps: u32,
) -> Matrix3<f64> {
    let bases: Vec<Matrix2x3<f64>> = current.iter().map(tangent_basis).collect();
    let scale = h.norm();
    let mut h = h / scale;
    let Some((mut r, mut cost)) = residuals(&h, desired, &bases) else {
        return h * scale;
    };
    for _ in 0..steps {
        let mut normal = SMatrix::<f64, 9, 9>::zeros();
        let mut gradient = SVector::<f64, 9>::zeros();
        for ((d, basis), ri) in desired.iter().zip(&bases).zip(&r) {
            let j = residual_jacobian(&h, d, basis);
            normal += j.transpose() * j;
            gradient += j.transpose() * ri;
        }
        let v = SVector::<f64, 9>::from_row_slice(h.transpose().as_slice());
        normal += v * v.transpose();
        let Some(cholesky) = normal.cholesky() else {
            break;
        };
        let delta = cholesky.solve(&(-gradient));
        // vec row-major back to a matrix.
        let step = Matrix3::from_row_slice(delta.as_slice());
        let trial = h + step;
        let trial = trial / trial.norm();
        match residuals(&trial, desired, &bases) {
            Some((r_trial, cost_trial)) if cost_trial < cost => {
                (h, r, cost) = (trial, r_trial, cost_trial);
            }
            _ => break,
        }
    }
    h * scale
}

impl HomographyEstimator for AngularRefinement {
    fn estimate_up_to_scale(
        &self,
        desired: &[Vector3<f64>],
        current: &[Vector3<f64>],
    ) -> Result<Matrix3<f64>, HomographyError> {
        let h = SphereDlt.estimate_up_to_scale(desired, current)?;
        Ok(refine(&h, desired, current, self.steps))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{se3, Pose};
    use crate::homography::normalise;
    use crate::homography::test_scenes::{plane_points, views};
    use nalgebra::Vector6;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn pose() -> Pose {
        se3::exp(&Vector6::new(0.3, -0.2, 0.4, 0.3, -0.2, 0.9))
    }

    /// H = cRc* + (ctc*/d*) n*ᵀ of the plane Z* = `depth` (n* = z).
    fn truth(current_from_desired: &Pose, depth: f64) -> Matrix3<f64> {
        current_from_desired
            .rotation
            .to_rotation_matrix()
            .into_inner()
            + current_from_desired.translation.vector * Vector3::z().transpose() / depth
    }

    #[test]
    fn the_tangent_basis_is_orthonormal_and_orthogonal_to_the_point() {
        for s in [
            Vector3::x(),
            Vector3::new(0.3, -0.9, 0.2).normalize(),
            Vector3::new(-0.1, 0.1, -1.0).normalize(),
        ] {
            let b = tangent_basis(&s);
            assert!((b * b.transpose() - nalgebra::Matrix2::identity()).norm() < 1e-15);
            assert!((b * s).norm() < 1e-15);
        }
    }

    #[test]
    fn the_residual_jacobian_equals_central_differences() {
        let h =
            truth(&pose(), 2.0) + Matrix3::new(0.01, -0.02, 0.0, 0.03, 0.0, 0.01, 0.0, 0.02, -0.01);
        let d = Vector3::new(0.2, -0.3, 1.0).normalize();
        let basis = tangent_basis(&Vector3::new(0.1, -0.25, 1.0).normalize());
        let analytic = residual_jacobian(&h, &d, &basis);
        let step = 1e-6;
        for k in 0..9 {
            let mut e = Matrix3::zeros();
            e[(k / 3, k % 3)] = step;
            let r = |m: &Matrix3<f64>| residuals(m, &[d], &[basis]).unwrap().0[0];
            let numeric = (r(&(h + e)) - r(&(h - e))) / (2.0 * step);
            let error = (analytic.column(k) - numeric).norm();
            assert!(error < 1e-8, "column {k}: {error:e}");
        }
    }

    #[test]
    fn exact_correspondences_stay_exact() {
        let points = plane_points(2.0, 0.5, 4);
        let (d, c) = views(&pose(), &points);
        let dlt = normalise(&SphereDlt.estimate_up_to_scale(&d, &c).unwrap(), &d, &c);
        let refined = normalise(
            &AngularRefinement { steps: 5 }
                .estimate_up_to_scale(&d, &c)
                .unwrap(),
            &d,
            &c,
        );
        let expected = normalise(&truth(&pose(), 2.0), &d, &c);
        assert!((dlt - expected).norm() < 1e-10);
        assert!(
            (refined - expected).norm() < 1e-10,
            "{:e}",
            (refined - expected).norm()
        );
    }

    #[test]
    fn with_noise_the_refined_homography_has_less_angular_error_and_is_closer_to_the_truth() {
        // 200 trials of 16 points with 2e-3 rad of noise on the current
        // bearings: the refinement lowers the angular cost in every trial
        // (it is what it minimises) and the error of H to the truth on
        // average.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let points = plane_points(2.0, 0.5, 4);
        let (d, c_exact) = views(&pose(), &points);
        let expected = normalise(&truth(&pose(), 2.0), &d, &c_exact);
        let (mut dlt_error, mut refined_error) = (0.0, 0.0);
        for _ in 0..200 {
            let c: Vec<Vector3<f64>> = c_exact
                .iter()
                .map(|s| {
                    let noise = Vector3::new(rng.random(), rng.random(), rng.random())
                        - Vector3::repeat(0.5);
                    (s + noise * 7e-3).normalize()
                })
                .collect();
            let dlt = SphereDlt.estimate_up_to_scale(&d, &c).unwrap();
            let refined = refine(&dlt, &d, &c, 5);
            let bases: Vec<_> = c.iter().map(tangent_basis).collect();
            let cost = |h: &Matrix3<f64>| residuals(h, &d, &bases).unwrap().1;
            assert!(cost(&refined) <= cost(&dlt));
            dlt_error += (normalise(&dlt, &d, &c) - expected).norm();
            refined_error += (normalise(&refined, &d, &c) - expected).norm();
        }
        assert!(
            refined_error < dlt_error,
            "refined {refined_error}, DLT {dlt_error}"
        );
    }

    #[test]
    fn no_steps_is_the_dlt() {
        let points = plane_points(2.0, 0.5, 3);
        let (d, c) = views(&pose(), &points);
        let c: Vec<_> = c
            .iter()
            .map(|s| (s + Vector3::new(1e-3, 0.0, 0.0)).normalize())
            .collect();
        let dlt = SphereDlt.estimate_up_to_scale(&d, &c).unwrap();
        assert_eq!(
            AngularRefinement { steps: 0 }
                .estimate_up_to_scale(&d, &c)
                .unwrap(),
            refine(&dlt, &d, &c, 0)
        );
        assert!((refine(&dlt, &d, &c, 0) - dlt).norm() < 1e-15 * dlt.norm());
    }
}
