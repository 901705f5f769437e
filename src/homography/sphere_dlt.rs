//! Normalised direct linear transform on the unit sphere.

use super::{HomographyError, HomographyEstimator, MIN_POINTS};
use crate::geometry::so3;
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

/// σ₈/σ₁ of the normalised DLT system below which the points are degenerate.
/// The estimate of [`null_vector`] bottoms out near √ε_machine ≈ 1e-8 on
/// exactly degenerate sets (5 collinear points give 2e-9), so the threshold
/// sits a factor 50 above; board views give 1e-2 to 1e-1.
const DEGENERACY_RATIO: f64 = 1e-7;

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

/// The products (v_p v_q) of a vector's coordinates, the entries of v vᵀ on
/// and above the diagonal in the order (0,0) (0,1) (0,2) (1,1) (1,2) (2,2).
fn symmetric_products(v: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(
        v.x * v.x,
        v.x * v.y,
        v.x * v.z,
        v.y * v.y,
        v.y * v.z,
        v.z * v.z,
    )
}

/// The symmetric 3 × 3 whose entries on and above the diagonal are `p`, in
/// the order of [`symmetric_products`].
fn symmetric_from_products(p: &Vector6<f64>) -> Matrix3<f64> {
    Matrix3::new(p[0], p[1], p[2], p[1], p[3], p[4], p[2], p[4], p[5])
}

/// The normalising transform of one set of bearings, from one pass over
/// them: the sum gives the mean direction, and the second-moment matrix
/// M = Σ p pᵀ gives the per-axis RMS after the rotation R as diag(R M Rᵀ).
/// `None` when a coordinate is not finite: a NaN or an infinity makes the
/// sums non-finite (and finite bearings cannot overflow them), so this pass
/// is also the input check.
fn normalising_transform(points: &[Vector3<f64>]) -> Option<Matrix3<f64>> {
    let mut mean = Vector3::zeros();
    let mut products = Vector6::zeros();
    for p in points {
        mean += p;
        products += symmetric_products(p);
    }
    if !(mean.iter().chain(products.iter()).all(|x| x.is_finite())) {
        return None;
    }
    let moment = symmetric_from_products(&products);
    let rotation = match mean.try_normalize(1e-12) {
        Some(m) => rotation_to_z(&m),
        None => Matrix3::identity(),
    };
    let rotated = rotation * moment * rotation.transpose();
    let rms = (rotated.diagonal() / points.len() as f64).map(|m| m.max(0.0).sqrt());
    let scale = rms.map(|s| if s > 1e-12 { 1.0 / s } else { 1.0 });
    Some(Matrix3::from_diagonal(&scale) * rotation)
}

/// The rotation of least angle taking the unit vector `m` to +z, without
/// trigonometry: with v = m × z and c = m · z, R = I + [v]× + [v]×² / (1 + c)
/// (Rodrigues' formula, sin θ = |v|, cos θ = c); for c < −1 + 10⁻⁶, where
/// 1/(1 + c) amplifies rounding, a half turn about x, which takes m to
/// within 0.0015 of +z: near enough for a normalisation, which only needs
/// an orthonormal T.
fn rotation_to_z(m: &Vector3<f64>) -> Matrix3<f64> {
    let c = m.z;
    if c < -1.0 + 1e-6 {
        return so3::exp(&(Vector3::x() * std::f64::consts::PI)).into_inner();
    }
    let v = m.cross(&Vector3::z());
    let v_hat = so3::hat(&v);
    Matrix3::identity() + v_hat + v_hat * v_hat / (1.0 + c)
}

/// The rows of A h = 0 (for the tests: the estimator uses their normal
/// matrix, [`normal_matrix`]), three per pair: [s]× (H b) with s = T_c S and
/// b = T_d S* renormalised, h = vec(H) row-major. Row 0 is
/// s_y (H b)_z − s_z (H b)_y, and cyclically.
#[cfg(test)]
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

/// AᵀA of the DLT system, accumulated without forming A: each pair's three
/// rows are [s]× ⊗ bᵀ (row-major h), so its share of AᵀA is
///
/// ```text
/// ([s]×ᵀ[s]×) ⊗ (b bᵀ) = (I − s sᵀ) ⊗ (b bᵀ)      (|s| = 1)
/// ```
///
/// whose 3 × 3 block (p, q) is (δ_pq − s_p s_q) b bᵀ. With σ = (s_p s_q) and
/// β = (b_i b_j) over the six index pairs of a symmetric 3 × 3, the sums
/// needed are Σ β and the 6 × 6 matrix Σ σ βᵀ: 42 multiply-adds per pair
/// instead of the 243 of the rank-one updates of the rows;
/// `kronecker_normal_equations_equal_the_rows` checks the two.
fn normal_matrix(
    desired: &[Vector3<f64>],
    current: &[Vector3<f64>],
    t_desired: &Matrix3<f64>,
    t_current: &Matrix3<f64>,
) -> SMatrix<f64, 9, 9> {
    /// The index in σ, β of entry (p, q) of a symmetric 3 × 3, for the
    /// order (0,0) (0,1) (0,2) (1,1) (1,2) (2,2).
    const INDEX: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];
    let mut outer_sum = Vector6::<f64>::zeros();
    let mut weighted = Matrix6::<f64>::zeros();
    for (d, c) in desired.iter().zip(current) {
        // (v/|v|)_p (v/|v|)_q = v_p v_q / |v|²: the renormalised bearings'
        // products without the square root.
        // One division each, not six (a vector divided by a scalar divides
        // every entry).
        let (b, s) = (t_desired * d, t_current * c);
        let beta = symmetric_products(&b) * (1.0 / b.norm_squared());
        let sigma = symmetric_products(&s) * (1.0 / s.norm_squared());
        outer_sum += beta;
        weighted += sigma * beta.transpose();
    }
    SMatrix::<f64, 9, 9>::from_fn(|row, col| {
        let (p, i, q, j) = (row / 3, row % 3, col / 3, col % 3);
        let l = INDEX[i][j];
        let block = -weighted[(INDEX[p][q], l)];
        if p == q {
            block + outer_sum[l]
        } else {
            block
        }
    })
}

/// A degeneracy estimate still above this after two inverse iterations
/// stops there. Were λ₈ below the threshold (λ₈ < 10⁻¹⁴ tr), every solve
/// would damp each eigenvector that holds the Rayleigh quotient above this
/// (λⱼ > 10⁻⁸ tr) by λ₈/λⱼ < 10⁻⁶ relative to λ₈'s, and two solves would
/// have brought the quotient down to that scale; so the points are not
/// degenerate. Well-spread boards, whose λ₈ lies close to λ₇, otherwise
/// run all [`INVERSE_ITERATIONS`] without converging to 1%.
const CLEARLY_NOT_DEGENERATE: f64 = 1e3 * DEGENERACY_RATIO;

/// At most this many inverse iterations for the null vector, and as many
/// for the degeneracy estimate.
const INVERSE_ITERATIONS: usize = 8;

/// The null vector has converged when an iteration moves it by less.
const NULL_VECTOR_STEP: f64 = 1e-14;

/// The degeneracy estimate has converged when an iteration changes ρ₈ by
/// less than this share: it only has to be within a factor 3.
const RAYLEIGH_STEP: f64 = 1e-2;

/// Solves with the Cholesky factor L of a 9 × 9 matrix: L y = b, then
/// Lᵀ x = y, by substitution over fixed-size arrays. nalgebra's
/// `Cholesky::solve` gives the same x (`the_substitution_equals_nalgebras_cholesky_solve`)
/// but its generic triangular solves took 130 ns each here, a tenth of the
/// control step.
struct CholeskySolver {
    /// L by rows.
    l: [[f64; 9]; 9],
    inverse_diagonal: [f64; 9],
}

impl CholeskySolver {
    fn new(l: SMatrix<f64, 9, 9>) -> Self {
        Self {
            l: std::array::from_fn(|i| std::array::from_fn(|j| l[(i, j)])),
            inverse_diagonal: std::array::from_fn(|i| 1.0 / l[(i, i)]),
        }
    }

    fn solve(&self, b: &SVector<f64, 9>) -> SVector<f64, 9> {
        let (l, d) = (&self.l, &self.inverse_diagonal);
        let mut y = [0.0; 9];
        for i in 0..9 {
            let sum: f64 = (0..i).map(|j| l[i][j] * y[j]).sum();
            y[i] = (b[i] - sum) * d[i];
        }
        let mut x = [0.0; 9];
        for i in (0..9).rev() {
            let sum: f64 = (i + 1..9).map(|j| l[j][i] * x[j]).sum();
            x[i] = (y[i] - sum) * d[i];
        }
        SVector::from(x)
    }
}

/// h minimising |A h| with |h| = 1: the eigenvector of AᵀA (9 × 9) with the
/// smallest eigenvalue λ₉, by inverse iteration on AᵀA + εI (ε = 10⁻¹³
/// tr AᵀA, one Cholesky factorisation). It converges as ((λ₉ + ε)/(λ₈ + ε))ᵏ,
/// to machine precision in two or three steps unless the points are nearly
/// degenerate (the loop stops when h moves, or would next move, by less
/// than 10⁻¹⁴). Also returns an estimate of σ₈/σ₁ of A: √(ρ₈ / tr AᵀA),
/// with ρ₈ the Rayleigh quotient of the same iteration kept orthogonal to
/// h. As ρ₈ ≥ λ₈ and tr ≥ λ₁ ≥ tr/9, the estimate is within √9 = 3 of the
/// exact ratio from above or below once ρ₈ is within 9 of λ₈, and falls to
/// λ₈'s scale in a few steps when λ₈ is small; it stops early, above the
/// exact ratio, when it is 1000 times the threshold
/// ([`CLEARLY_NOT_DEGENERATE`]): enough to tell degenerate point sets. Squaring the
/// condition number costs digits only where A is ill-conditioned; the
/// normalisation keeps it small, and `normal_equations_agree_with_the_svd_of_a`
/// bounds the difference with the SVD of A itself.
fn null_vector(ata: SMatrix<f64, 9, 9>) -> (Matrix3<f64>, f64) {
    let trace = ata.trace();
    if !(trace.is_finite() && trace > 0.0) {
        return (Matrix3::zeros(), 0.0);
    }
    let shifted = ata + SMatrix::<f64, 9, 9>::identity() * (1e-13 * trace);
    let Some(cholesky) = shifted.cholesky().map(|c| CholeskySolver::new(c.l())) else {
        return (Matrix3::zeros(), 0.0);
    };
    // Any start with a component along the null vector converges; the
    // first solve amplifies that component by (λ₈ + ε)/(λ₉ + ε).
    let mut h = SVector::<f64, 9>::from_element(1.0 / 3.0);
    let mut previous_step = None;
    for _ in 0..INVERSE_ITERATIONS {
        // A positive definite solve keeps the sign of h's null component.
        let next = cholesky.solve(&h);
        let norm = next.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return (Matrix3::zeros(), 0.0);
        }
        let next = next * (1.0 / norm);
        let step = (next - h).norm();
        h = next;
        // The steps shrink geometrically, by step / previous a solve: the
        // next one would move h by about step² / previous.
        let next_step = previous_step.map_or(step, |previous: f64| step * step / previous);
        if step < NULL_VECTOR_STEP || next_step < NULL_VECTOR_STEP {
            break;
        }
        previous_step = Some(step);
    }
    // The next eigenvalue, in the complement of h.
    let mut x = SVector::<f64, 9>::from_fn(|i, _| if i % 2 == 0 { 1.0 } else { -0.5 });
    let mut rayleigh = trace;
    for solves in 0..INVERSE_ITERATIONS {
        x -= h * h.dot(&x);
        let norm = x.norm();
        if !(norm.is_finite() && norm > 0.0) {
            break;
        }
        x /= norm;
        let previous = rayleigh;
        rayleigh = x.dot(&(ata * x));
        let converged = (previous - rayleigh).abs() < RAYLEIGH_STEP * rayleigh;
        if converged || (solves >= 2 && rayleigh > CLEARLY_NOT_DEGENERATE.powi(2) * trace) {
            break;
        }
        x = cholesky.solve(&x);
    }
    let ratio = (rayleigh.max(0.0) / trace).sqrt();
    (Matrix3::from_row_slice(h.as_slice()), ratio)
}

impl HomographyEstimator for SphereDlt {
    fn estimate_up_to_scale(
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
        let (Some(t_desired), Some(t_current)) = (
            normalising_transform(desired),
            normalising_transform(current),
        ) else {
            // A non-finite coordinate.
            return Err(degenerate(0.0));
        };
        let (h_normalised, ratio) =
            null_vector(normal_matrix(desired, current, &t_desired, &t_current));
        if !(ratio > DEGENERACY_RATIO && h_normalised.iter().all(|x| x.is_finite())) {
            return Err(degenerate(ratio));
        }
        let t_current_inverse = t_current.try_inverse().ok_or_else(|| degenerate(0.0))?;
        Ok(t_current_inverse * h_normalised * t_desired)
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
            let (td, tc) = (
                normalising_transform(&d).unwrap(),
                normalising_transform(&c).unwrap(),
            );
            let rows = dlt_rows(&d, &c, &td, &tc);
            let (fast, _) = null_vector(normal_matrix(&d, &c, &td, &tc));
            let plain = null_vector_svd(&rows);
            // Same vector up to sign.
            let diff = (fast - plain).norm().min((fast + plain).norm());
            assert!(diff < 1e-10, "case {case}: {diff:e}");
        }
    }

    /// σ₈/σ₁ of the normalised A from its SVD, and null_vector's estimate.
    fn degeneracy_ratios(d: &[Vector3<f64>], c: &[Vector3<f64>]) -> (f64, f64) {
        let (td, tc) = (
            normalising_transform(d).unwrap(),
            normalising_transform(c).unwrap(),
        );
        let rows = dlt_rows(d, c, &td, &tc);
        let a = nalgebra::DMatrix::from_fn(rows.len(), 9, |i, j| rows[i][j]);
        let mut sv: Vec<f64> = a.singular_values().iter().copied().collect();
        sv.sort_by(|x, y| y.total_cmp(x));
        let (_, estimate) = null_vector(normal_matrix(d, c, &td, &tc));
        (sv[7] / sv[0], estimate)
    }

    #[test]
    fn the_degeneracy_estimate_is_within_three_of_the_svd() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for case in 0..100 {
            let twist = Vector6::from_fn(|_, _| rng.random_range(-0.5..0.5));
            let points = plane_points(rng.random_range(0.5..3.0), 0.31, 3 + case % 5);
            let (d, mut c) = views(&se3::exp(&twist), &points);
            for s in c.iter_mut() {
                *s = (*s + Vector3::from_fn(|_, _| rng.random_range(-1e-3..1e-3))).normalize();
            }
            let (exact, estimate) = degeneracy_ratios(&d, &c);
            assert!(
                estimate > exact / 3.0 && estimate < exact * 3.0,
                "case {case}: estimate {estimate:e}, SVD {exact:e}"
            );
        }
    }

    #[test]
    fn nearly_collinear_points_are_told_apart_from_good_ones() {
        // Six points on a line on the plane, one lifted off it by δ: σ₈/σ₁
        // falls with δ through the threshold; the estimate (early stop
        // included) must be within 3 of the SVD's or, above
        // CLEARLY_NOT_DEGENERATE, no smaller than it.
        let pose = se3::exp(&Vector6::new(0.2, -0.1, 0.3, 0.2, -0.1, 0.3));
        for delta in [0.0, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2, 1e-1] {
            let board: Vec<nalgebra::Point3<f64>> = (0..6)
                .map(|i| {
                    let off = if i == 3 { delta } else { 0.0 };
                    nalgebra::Point3::new(0.1 * i as f64 - 0.25, 0.05 * i as f64 + off, 2.0)
                })
                .collect();
            let (d, c) = views(&pose, &board);
            let (exact, estimate) = degeneracy_ratios(&d, &c);
            let close = estimate > exact / 3.0 && estimate < exact * 3.0;
            let clearly_good = estimate >= CLEARLY_NOT_DEGENERATE && estimate >= exact / 3.0;
            assert!(
                close || clearly_good || (exact < 1e-9 && estimate < DEGENERACY_RATIO),
                "δ = {delta:e}: estimate {estimate:e}, SVD {exact:e}"
            );
            assert_eq!(
                SphereDlt.estimate(&d, &c).is_err(),
                estimate <= DEGENERACY_RATIO,
                "δ = {delta:e}"
            );
        }
    }

    #[test]
    fn the_rotation_to_z_equals_nalgebras_rotation_between() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut directions: Vec<Vector3<f64>> = (0..200)
            .map(|_| Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize())
            .collect();
        directions.extend([
            Vector3::z(),
            -Vector3::z(),
            Vector3::new(1e-7, 0.0, -1.0).normalize(),
            Vector3::new(0.0, 1.5e-3, -1.0).normalize(),
            Vector3::new(-1e-3, 0.0, -1.0).normalize(),
        ]);
        for m in directions {
            let ours = rotation_to_z(&m);
            assert!(
                (ours.transpose() * ours - Matrix3::identity()).norm() < 1e-9,
                "{m}"
            );
            assert!((ours.determinant() - 1.0).abs() < 1e-9, "{m}");
            if m.z > -1.0 + 1e-6 {
                assert!((ours * m - Vector3::z()).norm() < 1e-9, "{m}");
                let theirs = nalgebra::Rotation3::rotation_between(&m, &Vector3::z()).unwrap();
                assert!((ours - theirs.matrix()).norm() < 1e-9, "{m}");
            } else {
                assert!((ours * m - Vector3::z()).norm() < 2e-3, "{m}");
            }
        }
    }

    #[test]
    fn the_substitution_equals_nalgebras_cholesky_solve() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..100 {
            let m = SMatrix::<f64, 9, 9>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let spd = m * m.transpose() + SMatrix::<f64, 9, 9>::identity() * 1e-3;
            let b = SVector::<f64, 9>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let cholesky = spd.cholesky().unwrap();
            let theirs = cholesky.solve(&b);
            let ours = CholeskySolver::new(cholesky.l()).solve(&b);
            assert!(
                (ours - theirs).norm() < 1e-9 * theirs.norm(),
                "{ours} {theirs}"
            );
            assert!((spd * ours - b).norm() < 1e-8 * theirs.norm());
        }
    }

    #[test]
    fn kronecker_normal_equations_equal_the_rows() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let n = rng.random_range(4..60);
            let unit = |rng: &mut ChaCha8Rng| {
                Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize()
            };
            let d: Vec<_> = (0..n).map(|_| unit(&mut rng)).collect();
            let c: Vec<_> = (0..n).map(|_| unit(&mut rng)).collect();
            let (td, tc) = (
                normalising_transform(&d).unwrap(),
                normalising_transform(&c).unwrap(),
            );
            let mut from_rows = SMatrix::<f64, 9, 9>::zeros();
            for row in dlt_rows(&d, &c, &td, &tc) {
                let r = SVector::<f64, 9>::from_column_slice(&row);
                from_rows += r * r.transpose();
            }
            let ours = normal_matrix(&d, &c, &td, &tc);
            assert!(
                (ours - from_rows).norm() < 1e-12 * from_rows.norm(),
                "{ours}\n{from_rows}"
            );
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
        let mut infinite = c.clone();
        infinite[2].z = f64::INFINITY;
        assert!(SphereDlt.estimate(&d, &infinite).is_err());
        infinite[1].y = f64::NEG_INFINITY;
        assert!(SphereDlt.estimate(&d, &infinite).is_err());
    }
}
