//! Image-based laws on every board point seen in both views: classical
//! point IBVS on normalised perspective coordinates (`ibvs-points`,
//! perspective cameras only) and point IBVS on the unit sphere
//! (`ibvs-sphere`, the Ṡ of eq. 10 stacked, any ξ). Both apply
//! τ = −λ L̂⁺ (s − s*), with L̂ at the current depths, the desired depths, or
//! the mean of the two interaction matrices (ViSP's CURRENT, DESIRED, MEAN).

use super::{check_gain, default_lambda, ControlError, ControlLaw, LawOutput};
use crate::board::{Board, PointName};
use crate::camera::CentralCamera;
use crate::decompose::PlanarMotion;
use crate::geometry::Pose;
use crate::lift::SphereView;
use nalgebra::{DMatrix, DVector, Point3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Which depths L̂ is computed with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DepthChoice {
    /// L(s, Z): current features, current depths (estimated from the
    /// homography's decomposition and d*).
    Current,
    /// L(s*, Z*): desired features and depths, constant.
    #[default]
    Desired,
    /// ½ (L(s, Z) + L(s*, Z*)).
    Mean,
}

/// Parameters of [`IbvsLaw`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IbvsConfig {
    /// Gain λ > 0 (1/s).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// The depths of L̂.
    #[serde(default)]
    pub depth: DepthChoice,
}

impl Default for IbvsConfig {
    fn default() -> Self {
        Self {
            lambda: default_lambda(),
            depth: DepthChoice::default(),
        }
    }
}

impl IbvsConfig {
    /// Check λ.
    pub fn validate(&self) -> Result<(), ControlError> {
        check_gain(self.lambda)
    }
}

/// The feature of one point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointFeature {
    /// (x, y) = (X/Z, Y/Z), with the classical interaction matrix
    ///
    /// ```text
    /// L = [ −1/Z   0    x/Z   xy      −(1 + x²)   y ]
    ///     [ 0     −1/Z  y/Z   1 + y²  −xy        −x ]
    /// ```
    Perspective,
    /// S = P/|P| on the unit sphere, eq. (10):
    ///
    /// ```text
    /// L = [ (S Sᵀ − I)/ρ   [S]× ]
    /// ```
    Sphere,
}

/// Below this S_z a point has no usable perspective coordinates.
const MIN_FORWARD: f64 = 1e-3;

impl PointFeature {
    fn rows(self) -> usize {
        match self {
            PointFeature::Perspective => 2,
            PointFeature::Sphere => 3,
        }
    }

    /// The feature of the bearing `s`.
    fn value(self, name: PointName, s: &Vector3<f64>) -> Result<Vec<f64>, ControlError> {
        match self {
            PointFeature::Perspective => {
                if s.z < MIN_FORWARD {
                    return Err(ControlError::BehindImagePlane {
                        name: name.to_string(),
                        z: s.z,
                    });
                }
                Ok(vec![s.x / s.z, s.y / s.z])
            }
            PointFeature::Sphere => Ok(vec![s.x, s.y, s.z]),
        }
    }

    /// Its interaction matrix at the bearing `s` of a point at `p` (camera
    /// frame; only its depth Z or distance ρ is used).
    pub fn interaction(self, s: &Vector3<f64>, p: &Vector3<f64>) -> DMatrix<f64> {
        match self {
            PointFeature::Perspective => {
                let (x, y, z) = (s.x / s.z, s.y / s.z, p.z);
                DMatrix::from_row_slice(
                    2,
                    6,
                    &[
                        -1.0 / z,
                        0.0,
                        x / z,
                        x * y,
                        -(1.0 + x * x),
                        y,
                        0.0,
                        -1.0 / z,
                        y / z,
                        1.0 + y * y,
                        -x * y,
                        -x,
                    ],
                )
            }
            PointFeature::Sphere => {
                let rho = p.norm();
                let mut l = DMatrix::zeros(3, 6);
                let v = (s * s.transpose() - nalgebra::Matrix3::identity()) / rho;
                l.view_mut((0, 0), (3, 3)).copy_from(&v);
                l.view_mut((0, 3), (3, 3))
                    .copy_from(&crate::geometry::so3::hat(s));
                l
            }
        }
    }
}

/// A board point of the desired view: its name, its bearing S* and the
/// point P* (desired camera frame).
type DesiredPoint = (PointName, Vector3<f64>, Vector3<f64>);

/// Image-based servoing on all board points seen in both views.
#[derive(Debug, Clone)]
pub struct IbvsLaw {
    feature: PointFeature,
    config: IbvsConfig,
    /// Desired bearing and point (desired camera frame) of each board point.
    desired: Vec<DesiredPoint>,
    /// d*, for the current depths.
    depth: f64,
}

impl IbvsLaw {
    /// Validate `config` and take s* and the desired depths (from the
    /// board's pose in the desired view) for each point of the desired view.
    pub fn new(
        feature: PointFeature,
        config: &IbvsConfig,
        board: &Board,
        desired: &SphereView,
        camera: &dyn CentralCamera,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        if feature == PointFeature::Perspective && !camera.sees_only_ahead() {
            return Err(ControlError::WideCamera {
                model: camera.model(),
            });
        }
        let pose: Pose = super::baselines::desired_from_board(board, desired)?;
        let normal = pose.rotation * Vector3::z();
        let depth = normal.dot(&pose.translation.vector).abs();
        let mut points = Vec::new();
        for p in board.points() {
            if let Some(s) = desired.get(&p.name) {
                let point = (pose * Point3::from(p.p_board)).coords;
                feature.value(p.name, s)?;
                points.push((p.name, *s, point));
            }
        }
        Ok(Self {
            feature,
            config: *config,
            desired: points,
            depth,
        })
    }
}

impl ControlLaw for IbvsLaw {
    fn compute(
        &self,
        current: &SphereView,
        motion: &PlanarMotion,
    ) -> Result<LawOutput, ControlError> {
        let rows = self.feature.rows();
        let seen: Vec<(&DesiredPoint, Vector3<f64>)> = self
            .desired
            .iter()
            .filter_map(|entry| current.get(&entry.0).map(|bearing| (entry, *bearing)))
            .collect();
        let n = seen.len();
        let mut s = DVector::zeros(rows * n);
        let mut s_desired = DVector::zeros(rows * n);
        let mut l = DMatrix::zeros(rows * n, 6);
        let rotation = motion.current_from_desired_rotation;
        let translation = motion.translation_over_depth * self.depth;
        for (i, ((name, bearing_desired, point_desired), bearing)) in seen.iter().enumerate() {
            s.rows_mut(rows * i, rows)
                .copy_from_slice(&self.feature.value(*name, bearing)?);
            s_desired
                .rows_mut(rows * i, rows)
                .copy_from_slice(&self.feature.value(*name, bearing_desired)?);
            // Current point from the decomposition: P = cRc* P* + ctc*.
            let point_current = rotation * point_desired + translation;
            let block = match self.config.depth {
                DepthChoice::Current => self.feature.interaction(bearing, &point_current),
                DepthChoice::Desired => self.feature.interaction(bearing_desired, point_desired),
                DepthChoice::Mean => {
                    (self.feature.interaction(bearing, &point_current)
                        + self.feature.interaction(bearing_desired, point_desired))
                        * 0.5
                }
            };
            l.view_mut((rows * i, 0), (rows, 6)).copy_from(&block);
        }
        let e = &s - &s_desired;
        let pseudo_inverse =
            l.clone()
                .pseudo_inverse(1e-12)
                .map_err(|_| ControlError::DesiredView {
                    message: "the interaction matrix has no pseudo-inverse".into(),
                })?;
        let tau = -self.config.lambda * pseudo_inverse * &e;
        if tau.len() != 6 || !tau.iter().all(|v| v.is_finite()) {
            return Err(ControlError::DesiredView {
                message: format!("{n} points give no finite screw"),
            });
        }
        Ok(LawOutput {
            features: s,
            desired_features: s_desired,
            error: e,
            velocity: Vector6::from_column_slice(tau.as_slice()),
            interaction: l,
            radius: None,
        })
    }

    fn pair(&self) -> Option<(PointName, PointName)> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::finite_difference;
    use crate::geometry::se3;
    use crate::testing::{camera, paper_board};

    use crate::testing::paper_view as view;

    #[test]
    fn point_interactions_match_finite_differences() {
        let board = paper_board();
        let poses = [
            se3::exp(&Vector6::new(0.2, -0.1, 2.0, 0.2, 0.1, -0.4)),
            se3::exp(&Vector6::new(-0.3, 0.2, 1.5, -0.1, 0.3, 1.2)),
        ];
        for feature in [PointFeature::Perspective, PointFeature::Sphere] {
            for current_from_board in &poses {
                for p in board.points().iter().step_by(4) {
                    let value = |pose: &Pose| {
                        let point = (pose * Point3::from(p.p_board)).coords;
                        DVector::from_vec(feature.value(p.name, &point.normalize()).unwrap())
                    };
                    let point = (current_from_board * Point3::from(p.p_board)).coords;
                    let l = feature.interaction(&point.normalize(), &point);
                    finite_difference::check(
                        &format!("{feature:?} {}", p.name),
                        current_from_board,
                        value,
                        &l,
                        1e-6,
                    );
                }
            }
        }
    }

    #[test]
    fn the_law_is_the_pseudo_inverse_step_and_zero_at_the_goal() {
        let board = paper_board();
        let desired_pose = Pose::translation(0.0, 0.0, 2.0);
        let desired = view(&desired_pose);
        for feature in [PointFeature::Perspective, PointFeature::Sphere] {
            for depth in [
                DepthChoice::Current,
                DepthChoice::Desired,
                DepthChoice::Mean,
            ] {
                let config = IbvsConfig { lambda: 0.3, depth };
                let law =
                    IbvsLaw::new(feature, &config, &board, &desired, &*camera(0.0, 900.0)).unwrap();
                let at_goal = law
                    .compute(
                        &desired,
                        &PlanarMotion::rotation_only(&nalgebra::Rotation3::identity()),
                    )
                    .unwrap();
                assert!(at_goal.velocity.norm() < 1e-15 && at_goal.error.norm() < 1e-15);
                let current_from_desired =
                    se3::exp(&Vector6::new(0.1, 0.05, -0.2, 0.05, -0.1, 0.2));
                let motion = PlanarMotion {
                    current_from_desired_rotation: current_from_desired
                        .rotation
                        .to_rotation_matrix(),
                    translation_over_depth: current_from_desired.translation.vector / 2.0,
                    normal_desired: Vector3::z(),
                };
                let current_pose = current_from_desired * desired_pose;
                let out = law.compute(&view(&current_pose), &motion).unwrap();
                assert_eq!(out.error.len(), feature.rows() * 45);
                // Independently of the law's L̂: the Jacobian of its error by
                // finite differences, at the current pose (the current depths
                // are exact here), at the desired pose, or their mean; then
                // the least-squares step by the normal equations.
                let error_at = |pose: &Pose| law.compute(&view(pose), &motion).unwrap().error;
                let at_current = finite_difference::numeric_jacobian(&current_pose, error_at);
                let at_desired = finite_difference::numeric_jacobian(&desired_pose, error_at);
                let jacobian = match depth {
                    DepthChoice::Current => at_current,
                    DepthChoice::Desired => at_desired,
                    DepthChoice::Mean => 0.5 * (at_current + at_desired),
                };
                let normal = jacobian.transpose() * &jacobian;
                let expected =
                    -0.3 * normal.try_inverse().unwrap() * jacobian.transpose() * &out.error;
                let difference =
                    (out.velocity - Vector6::from_column_slice(expected.as_slice())).norm();
                assert!(
                    difference < 1e-7 * out.velocity.norm(),
                    "{feature:?} {depth:?}: {} against {expected}, {difference:e}",
                    out.velocity
                );
                // A step reduces the error, as a descent direction should.
                assert!(
                    (&out.interaction * DVector::from_column_slice(out.velocity.as_slice()))
                        .dot(&out.error)
                        < 0.0
                );
            }
        }
    }

    #[test]
    fn ibvs_points_refuses_a_catadioptric_camera() {
        let board = paper_board();
        let desired = view(&Pose::translation(0.0, 0.0, 2.0));
        let err = IbvsLaw::new(
            PointFeature::Perspective,
            &IbvsConfig::default(),
            &board,
            &desired,
            &*camera(1.0, 303.0),
        )
        .unwrap_err();
        assert!(err.to_string().contains("ibvs-sphere"), "{err}");
        assert!(IbvsLaw::new(
            PointFeature::Sphere,
            &IbvsConfig::default(),
            &board,
            &desired,
            &*camera(1.0, 303.0),
        )
        .is_ok());
    }
}
