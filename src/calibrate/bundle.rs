//! Levenberg–Marquardt on the reprojection error of every view: intrinsics
//! and poses together, for any camera model.
//!
//! Parameters, in order: the camera's free intrinsics (its parameters but
//! the held ones, in its order), then for each view θu (3) and t (3) of
//! camera_from_board. Residuals: for each view and point, (u, v) predicted
//! minus detected, in px. The analytic Jacobian, for P = R X + t, is the
//! camera's ([`crate::camera::CentralCamera::project_with_jacobians`])
//! chained with
//!
//! ```text
//! ∂P/∂t = I,   ∂P/∂θu = −[R X]× J_l(θu)          (R(θu + δ) ≈ exp(J_l δ) R)
//! ```
//!
//! checked against finite differences by the tests below. Every update is
//! clamped into the parameters' ranges ([`crate::camera::Parameter`]) in
//! [`Bundle::set_params`], the one place that keeps the camera valid.

use super::{std_devs, CalibrationError, CalibrationOptions, ParameterStdDev, View};
use crate::camera::{Camera, CentralCamera, Start};
use crate::geometry::{so3, Pose};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn, Vector3};

/// The residual (px, each axis) of a point that does not project at a
/// trial step: large, so that the step is refused, and with no gradient.
const MISS_RESIDUAL: f64 = 1e3;

/// The solver's answer.
pub(super) struct Solution {
    pub camera: Camera,
    pub poses: Vec<Pose>,
    pub std_dev: ParameterStdDev,
    pub termination: String,
    pub evaluations: usize,
}

/// The least-squares problem.
pub(super) struct Bundle<'a> {
    views: &'a [&'a View],
    /// The camera whose free values `x` replaces.
    template: Camera,
    /// Indices of the free parameters in the camera's order.
    free: Vec<usize>,
    x: DVector<f64>,
}

/// Which parameters a stage of the solve frees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Stage {
    /// All but the held ones.
    All,
    /// Also holding those that start at a fixed value
    /// ([`Start::Value`]: the distortion coefficients, the double
    /// sphere's ξ, EUCM's β): the distortion-free fit that the full one
    /// starts from.
    Shape,
}

impl<'a> Bundle<'a> {
    pub(super) fn new(
        views: &'a [&'a View],
        options: &CalibrationOptions,
        start: &Camera,
        poses: &[Pose],
        stage: Stage,
    ) -> Self {
        let free: Vec<usize> = start
            .parameters()
            .iter()
            .enumerate()
            .filter(|(_, p)| {
                let held = matches!(p.start, Start::Held(_))
                    || options.model.held.contains(&p.name)
                    || (stage == Stage::Shape && matches!(p.start, Start::Value(_)));
                !held
            })
            .map(|(i, _)| i)
            .collect();
        let k = free.len();
        let values = start.values();
        let mut x = DVector::zeros(k + 6 * views.len());
        for (j, &i) in free.iter().enumerate() {
            x[j] = values[i];
        }
        for (i, pose) in poses.iter().enumerate() {
            let theta_u = so3::log(&pose.rotation.to_rotation_matrix());
            x.fixed_rows_mut::<3>(k + 6 * i).copy_from(&theta_u);
            x.fixed_rows_mut::<3>(k + 6 * i + 3)
                .copy_from(&pose.translation.vector);
        }
        Self {
            views,
            template: start.clone(),
            free,
            x,
        }
    }

    /// The camera at the current parameters (valid: [`Bundle::set_params`]
    /// clamps them).
    pub(super) fn camera(&self) -> Option<Camera> {
        let mut values = self.template.values();
        for (j, &i) in self.free.iter().enumerate() {
            values[i] = self.x[j];
        }
        self.template.with_values(&values).ok()
    }

    pub(super) fn poses(&self) -> Vec<Pose> {
        let k = self.free.len();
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

    /// Residuals and, when asked, the Jacobian; `None` when the parameters
    /// are not a camera.
    fn evaluate(&self, mut jacobian: Option<&mut DMatrix<f64>>) -> Option<DVector<f64>> {
        let camera = self.camera()?;
        let k = self.free.len();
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
                match camera.project_with_jacobians(&p) {
                    Ok(projection) => {
                        r[row] = projection.pixel.x - c.pixel.x;
                        r[row + 1] = projection.pixel.y - c.pixel.y;
                        if let Some(j) = jacobian.as_deref_mut() {
                            for (col, &i) in self.free.iter().enumerate() {
                                j[(row, col)] = projection.d_parameters[(0, i)];
                                j[(row + 1, col)] = projection.d_parameters[(1, i)];
                            }
                            let duv_dp = projection.d_point;
                            let duv_dtheta = duv_dp * (-so3::hat(&rx) * d_rotation);
                            for a in 0..2 {
                                for b in 0..3 {
                                    j[(row + a, k + 6 * i + b)] = duv_dtheta[(a, b)];
                                    j[(row + a, k + 6 * i + 3 + b)] = duv_dp[(a, b)];
                                }
                            }
                        }
                    }
                    Err(_) => {
                        r[row] = MISS_RESIDUAL;
                        r[row + 1] = MISS_RESIDUAL;
                    }
                }
                row += 2;
            }
        }
        Some(r)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Bundle<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    /// The one place that keeps the camera valid: every free intrinsic is
    /// clamped into its range.
    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
        let parameters = self.template.parameters();
        for (j, &i) in self.free.iter().enumerate() {
            let p = &parameters[i];
            self.x[j] = self.x[j].clamp(p.min, p.max);
        }
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.evaluate(None)
            .filter(|r| r.iter().all(|v| v.is_finite()))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let mut j = DMatrix::zeros(self.residual_count(), self.x.len());
        self.evaluate(Some(&mut j))?;
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Minimise from `start` and `poses`: first with the parameters that start
/// at a fixed value held there ([`Stage::Shape`]), when the model has any,
/// then with all free. A distortion-free start far from a strongly
/// distorted truth otherwise lets trial steps push points out of the
/// distortion's valid region, where they stop counting.
pub(super) fn solve(
    views: &[&View],
    options: &CalibrationOptions,
    start: &Camera,
    poses: &[Pose],
) -> Result<Solution, CalibrationError> {
    let staged = Bundle::new(views, options, start, poses, Stage::Shape);
    let full = Bundle::new(views, options, start, poses, Stage::All);
    if staged.free.len() == full.free.len() {
        return solve_stage(full);
    }
    let first = solve_stage(staged)?;
    let second = solve_stage(Bundle::new(
        views,
        options,
        &first.camera,
        &first.poses,
        Stage::All,
    ))?;
    Ok(Solution {
        evaluations: first.evaluations + second.evaluations,
        ..second
    })
}

/// Minimise one stage.
fn solve_stage(problem: Bundle<'_>) -> Result<Solution, CalibrationError> {
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    if !report.termination.was_successful() {
        return Err(CalibrationError::Solver {
            reason: format!("{:?}", report.termination),
        });
    }
    let solver = |reason: &str| CalibrationError::Solver {
        reason: reason.into(),
    };
    let camera = problem
        .camera()
        .ok_or_else(|| solver("the solution is not a valid camera"))?;
    let residuals = problem
        .evaluate(None)
        .ok_or_else(|| solver("the solution is not a valid camera"))?;
    let jacobian = problem
        .jacobian()
        .ok_or_else(|| solver("non-finite Jacobian at the solution"))?;
    let sd = std_devs(&jacobian, &residuals)?;
    let std_dev = ParameterStdDev(
        camera
            .parameters()
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let sigma = problem
                    .free
                    .iter()
                    .position(|&f| f == i)
                    .map_or(0.0, |j| sd[j]);
                (p.name, sigma)
            })
            .collect(),
    );
    Ok(Solution {
        camera,
        poses: problem.poses(),
        std_dev,
        termination: format!("{:?}", report.termination),
        evaluations: report.number_of_evaluations,
    })
}

/// The objective at `camera` and `poses`: the sum of squared residuals
/// (px²), a point that does not project at [`MISS_RESIDUAL`] on each axis.
pub(super) fn cost(views: &[&View], camera: &dyn CentralCamera, poses: &[Pose]) -> f64 {
    views
        .iter()
        .zip(poses)
        .flat_map(|(view, pose)| view.residuals(camera, pose))
        .map(|r| r.map_or(2.0 * MISS_RESIDUAL * MISS_RESIDUAL, |r| r.norm_squared()))
        .sum()
}

/// RMS reprojection distance (px) over all points, and per view. Points
/// that do not project count as missing from the mean.
pub(super) fn reprojection_rms(
    views: &[&View],
    camera: &dyn CentralCamera,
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
    use super::super::CameraModel;
    use super::*;
    use crate::camera::conformance::examples;
    use crate::testing::camera;
    use levenberg_marquardt::differentiate_numerically;

    /// Every model: the bundle's Jacobian (the camera's, chained with the
    /// pose's) against the crate's finite differences, away from the
    /// solution.
    #[test]
    fn the_jacobian_matches_finite_differences_for_every_model() {
        let mut cameras = examples();
        cameras.push(camera(0.7, 500.0));
        for truth in cameras {
            let (views, poses) = paper_views_with_poses(truth.as_ref(), 3, 5);
            let refs: Vec<&View> = views.iter().collect();
            let values: Vec<f64> = truth
                .parameters()
                .iter()
                .zip(truth.values())
                .map(|(p, v)| match p.name {
                    "fu" => v * 1.05,
                    "v0" => v + 7.0,
                    "xi" | "alpha" | "k1" => v * 0.97,
                    _ => v,
                })
                .collect();
            let start = truth.with_values(&values).unwrap();
            for model in [CameraModel::of(truth.as_ref()), CameraModel::PINHOLE] {
                if model.name != truth.model() {
                    continue;
                }
                let options = CalibrationOptions {
                    model,
                    size: truth.size(),
                };
                let mut problem = Bundle::new(&refs, &options, &start, &poses, Stage::All);
                let analytic = problem.jacobian().unwrap();
                let numeric = differentiate_numerically(&mut problem).unwrap();
                assert_eq!(analytic.shape(), numeric.shape());
                for col in 0..analytic.ncols() {
                    let a = analytic.column(col);
                    let n = numeric.column(col);
                    let error = (a - n).norm() / n.norm().max(1e-9);
                    assert!(
                        error < 1e-6,
                        "{} {}, column {col}: {error:e}",
                        truth.model(),
                        model.label()
                    );
                }
            }
        }
    }

    #[test]
    fn residuals_vanish_at_the_truth() {
        for truth in examples() {
            let (views, poses) = paper_views_with_poses(truth.as_ref(), 4, 5);
            let refs: Vec<&View> = views.iter().collect();
            let options = CalibrationOptions {
                model: CameraModel::of(truth.as_ref()),
                size: truth.size(),
            };
            let problem = Bundle::new(&refs, &options, &truth, &poses, Stage::All);
            assert!(
                problem.evaluate(None).unwrap().amax() < 1e-9,
                "{}",
                truth.model()
            );
            assert_eq!(problem.camera().unwrap().values(), truth.values());
        }
    }

    #[test]
    fn updates_are_clamped_into_the_parameter_ranges() {
        let truth = examples().remove(6); // the double sphere
        let (views, poses) = paper_views_with_poses(truth.as_ref(), 3, 5);
        let refs: Vec<&View> = views.iter().collect();
        let options = CalibrationOptions {
            model: CameraModel::of(truth.as_ref()),
            size: truth.size(),
        };
        let mut problem = Bundle::new(&refs, &options, &truth, &poses, Stage::All);
        let mut x = problem.params();
        // ξ and α far outside (−1, 1) and [0, 1], fu negative.
        x[0] = -5.0;
        x[4] = 3.0;
        x[5] = -2.0;
        problem.set_params(&x);
        let camera = problem.camera().expect("clamped into a valid camera");
        let v = camera.values();
        assert_eq!(
            (v[0], v[4], v[5]),
            (crate::camera::MIN_FOCAL, 1.0 - 1e-9, 0.0)
        );
    }
}
