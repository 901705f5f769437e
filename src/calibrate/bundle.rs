//! Levenberg–Marquardt on the reprojection error of every view: intrinsics
//! and poses together.
//!
//! Parameters, in order: fu, fv, u0, v0, then ξ for the unified model, then
//! for each view θu (3) and t (3) of camera_from_board. Residuals: for each
//! view and point, (u, v) predicted minus detected, in px. The analytic
//! Jacobian, for P = R X + t, ρ = |P|, D = Z + ξρ, m = (X/D, Y/D):
//!
//! ```text
//! ∂P/∂t = I,   ∂P/∂θu = −[R X]× J_l(θu)          (R(θu + δ) ≈ exp(J_l δ) R)
//! ∂D/∂P = ξ P/ρ + e_z,   ∂m/∂P = (I₂ₓ₃ − m ∂D/∂P) / D,   ∂m/∂ξ = −m ρ / D
//! u = fu m_x + u0,   v = fv m_y + v0
//! ```
//!
//! checked against finite differences by the tests below.

use super::{std_devs, CalibrationError, CalibrationOptions, CameraModel, ParameterStdDev, View};
use crate::camera::{UnifiedCamera, UnifiedParams};
use crate::geometry::{so3, Pose};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn, Matrix2x3, RowVector3, Vector3};

/// D is held above this share of ρ, so that a trial step that swings a point
/// behind the mirror costs a large residual instead of a division by zero.
const MIN_DENOMINATOR: f64 = 1e-3;

/// The solver's answer.
pub(super) struct Solution {
    pub params: UnifiedParams,
    pub poses: Vec<Pose>,
    pub std_dev: ParameterStdDev,
    pub termination: String,
    pub evaluations: usize,
}

/// The least-squares problem.
pub(super) struct Bundle<'a> {
    views: &'a [&'a View],
    model: CameraModel,
    template: UnifiedParams,
    x: DVector<f64>,
}

impl<'a> Bundle<'a> {
    pub(super) fn new(
        views: &'a [&'a View],
        model: CameraModel,
        start: &UnifiedParams,
        poses: &[Pose],
    ) -> Self {
        let k = Self::intrinsic_count(model);
        let mut x = DVector::zeros(k + 6 * views.len());
        x[0] = start.fu;
        x[1] = start.fv;
        x[2] = start.u0;
        x[3] = start.v0;
        if model == CameraModel::Unified {
            x[4] = start.xi;
        }
        for (i, pose) in poses.iter().enumerate() {
            let theta_u = so3::log(&pose.rotation.to_rotation_matrix());
            x.fixed_rows_mut::<3>(k + 6 * i).copy_from(&theta_u);
            x.fixed_rows_mut::<3>(k + 6 * i + 3)
                .copy_from(&pose.translation.vector);
        }
        Self {
            views,
            model,
            template: *start,
            x,
        }
    }

    fn intrinsic_count(model: CameraModel) -> usize {
        match model {
            CameraModel::Unified => 5,
            CameraModel::Pinhole => 4,
        }
    }

    fn xi(&self) -> f64 {
        match self.model {
            CameraModel::Unified => self.x[4],
            CameraModel::Pinhole => 0.0,
        }
    }

    pub(super) fn intrinsics(&self) -> UnifiedParams {
        UnifiedParams {
            fu: self.x[0],
            fv: self.x[1],
            u0: self.x[2],
            v0: self.x[3],
            xi: self.xi(),
            skew: 0.0,
            ..self.template
        }
    }

    pub(super) fn poses(&self) -> Vec<Pose> {
        let k = Self::intrinsic_count(self.model);
        (0..self.views.len())
            .map(|i| {
                super::pose_from_parts(
                    &self.x.fixed_rows::<3>(k + 6 * i).into_owned(),
                    &self.x.fixed_rows::<3>(k + 6 * i + 3).into_owned(),
                )
            })
            .collect()
    }

    fn residual_count(&self) -> usize {
        2 * self.views.iter().map(|v| v.points.len()).sum::<usize>()
    }

    /// Residuals and, when asked, the Jacobian.
    fn evaluate(&self, mut jacobian: Option<&mut DMatrix<f64>>) -> DVector<f64> {
        let k = Self::intrinsic_count(self.model);
        let (fu, fv, u0, v0, xi) = (self.x[0], self.x[1], self.x[2], self.x[3], self.xi());
        let mut r = DVector::zeros(self.residual_count());
        let mut row = 0;
        for (i, view) in self.views.iter().enumerate() {
            let theta_u: Vector3<f64> = self.x.fixed_rows::<3>(k + 6 * i).into_owned();
            let t: Vector3<f64> = self.x.fixed_rows::<3>(k + 6 * i + 3).into_owned();
            let rotation = so3::exp(&theta_u);
            let d_rotation = so3::left_jacobian(&theta_u);
            for c in &view.points {
                let rx = rotation * Vector3::new(c.board.x, c.board.y, 0.0);
                let p = rx + t;
                let rho = p.norm();
                let denominator = (p.z + xi * rho).max(MIN_DENOMINATOR * rho);
                let m = (p.x / denominator, p.y / denominator);
                r[row] = fu * m.0 + u0 - c.pixel.x;
                r[row + 1] = fv * m.1 + v0 - c.pixel.y;
                if let Some(j) = jacobian.as_deref_mut() {
                    let dd_dp: RowVector3<f64> = (p * (xi / rho) + Vector3::z()).transpose();
                    let dm_dp: Matrix2x3<f64> = (Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
                        - nalgebra::Vector2::new(m.0, m.1) * dd_dp)
                        / denominator;
                    let duv_dp = Matrix2x3::from_rows(&[dm_dp.row(0) * fu, dm_dp.row(1) * fv]);
                    let dp_dtheta = -so3::hat(&rx) * d_rotation;
                    let duv_dtheta = duv_dp * dp_dtheta;
                    j[(row, 0)] = m.0;
                    j[(row, 2)] = 1.0;
                    j[(row + 1, 1)] = m.1;
                    j[(row + 1, 3)] = 1.0;
                    if self.model == CameraModel::Unified {
                        j[(row, 4)] = -fu * m.0 * rho / denominator;
                        j[(row + 1, 4)] = -fv * m.1 * rho / denominator;
                    }
                    for a in 0..2 {
                        for b in 0..3 {
                            j[(row + a, k + 6 * i + b)] = duv_dtheta[(a, b)];
                            j[(row + a, k + 6 * i + 3 + b)] = duv_dp[(a, b)];
                        }
                    }
                }
                row += 2;
            }
        }
        r
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Bundle<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let r = self.evaluate(None);
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let mut j = DMatrix::zeros(self.residual_count(), self.x.len());
        self.evaluate(Some(&mut j));
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Minimise from `start` and `poses`.
pub(super) fn solve(
    views: &[&View],
    options: &CalibrationOptions,
    start: &UnifiedParams,
    poses: &[Pose],
) -> Result<Solution, CalibrationError> {
    let problem = Bundle::new(views, options.model, start, poses);
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    if !report.termination.was_successful() {
        return Err(CalibrationError::Solver {
            reason: format!("{:?}", report.termination),
        });
    }
    let residuals = problem.evaluate(None);
    let jacobian = problem.jacobian().ok_or(CalibrationError::Solver {
        reason: "non-finite Jacobian at the solution".into(),
    })?;
    let sd = std_devs(&jacobian, &residuals)?;
    let std_dev = ParameterStdDev {
        fu: sd[0],
        fv: sd[1],
        u0: sd[2],
        v0: sd[3],
        xi: if options.model == CameraModel::Unified {
            sd[4]
        } else {
            0.0
        },
    };
    Ok(Solution {
        params: problem.intrinsics(),
        poses: problem.poses(),
        std_dev,
        termination: format!("{:?}", report.termination),
        evaluations: report.number_of_evaluations,
    })
}

/// RMS reprojection distance (px) over all points, and per view. Points
/// that do not project count as missing from the mean.
pub(super) fn reprojection_rms(
    views: &[&View],
    camera: &UnifiedCamera,
    poses: &[Pose],
) -> (f64, Vec<f64>) {
    let mut total = (0.0, 0usize);
    let per_view = views
        .iter()
        .zip(poses)
        .map(|(view, pose)| {
            let mut sum = (0.0, 0usize);
            for r in view.residuals(camera, pose).flatten() {
                sum.0 += r.norm_squared();
                sum.1 += 1;
            }
            total.0 += sum.0;
            total.1 += sum.1;
            (sum.0 / sum.1.max(1) as f64).sqrt()
        })
        .collect();
    ((total.0 / total.1.max(1) as f64).sqrt(), per_view)
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::paper_views_with_poses;
    use super::*;
    use crate::testing::camera;
    use levenberg_marquardt::differentiate_numerically;

    #[test]
    fn the_jacobian_matches_finite_differences() {
        for (xi, f, model) in [
            (0.0, 900.0, CameraModel::Pinhole),
            (1.0, 303.0, CameraModel::Unified),
            (0.7, 500.0, CameraModel::Unified),
        ] {
            let truth = camera(xi, f);
            let (views, poses) = paper_views_with_poses(&truth, 3, 5);
            let refs: Vec<&View> = views.iter().collect();
            // Away from the solution, so that no residual is at its minimum.
            let mut start = *truth.params();
            start.fu *= 1.05;
            start.v0 += 7.0;
            start.xi = if model == CameraModel::Unified {
                xi + 0.1
            } else {
                0.0
            };
            let mut problem = Bundle::new(&refs, model, &start, &poses);
            let analytic = problem.jacobian().unwrap();
            let numeric = differentiate_numerically(&mut problem).unwrap();
            for col in 0..analytic.ncols() {
                let a = analytic.column(col);
                let n = numeric.column(col);
                let error = (a - n).norm() / n.norm().max(1e-9);
                assert!(error < 1e-6, "{model:?} ξ={xi}, column {col}: {error:e}");
            }
        }
    }

    #[test]
    fn residuals_vanish_at_the_truth() {
        let truth = camera(1.0, 303.0);
        let (views, poses) = paper_views_with_poses(&truth, 4, 5);
        let refs: Vec<&View> = views.iter().collect();
        let problem = Bundle::new(&refs, CameraModel::Unified, truth.params(), &poses);
        assert!(problem.evaluate(None).amax() < 1e-9);
        assert_eq!(problem.intrinsics(), *truth.params());
    }
}
