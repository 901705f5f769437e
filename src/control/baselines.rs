//! Baseline laws on the same stages, for comparison with the paper's:
//! position-based servoing (PBVS) and the classical 2½D law of Malis,
//! Chaumette and Boudet (1999). Both take their rotation from the same
//! homography decomposition as [`super::VirtualSphereLaw`] and differ only
//! in the translational features.

use super::{check_gain, default_lambda, ControlError, ControlLaw, LawOutput};
use crate::board::{Board, PointName};
use crate::decompose::PlanarMotion;
use crate::features::{FeatureError, ThetaU};
use crate::geometry::Pose;
use crate::homography::plane_pose;
use crate::lift::SphereView;
use nalgebra::{Matrix3, Matrix6, Point2, Vector3, Vector6};
use serde::{Deserialize, Serialize};

fn check_depth(field: &'static str, depth: Option<f64>) -> Result<(), ControlError> {
    match depth {
        Some(d) if !(d.is_finite() && d > 0.0) => Err(ControlError::InvalidParameter {
            field,
            value: d,
            expected: "a finite depth > 0 m, or no value to estimate it from the desired view",
        }),
        _ => Ok(()),
    }
}

/// desired_from_board, from the board points of the desired view
/// ([`crate::homography::plane_pose`]).
pub(super) fn desired_from_board(
    board: &Board,
    desired: &SphereView,
) -> Result<Pose, ControlError> {
    let (plane, sphere): (Vec<Point2<f64>>, Vec<Vector3<f64>>) = board
        .points()
        .iter()
        .filter_map(|p| {
            desired
                .get(&p.name)
                .map(|s| (Point2::new(p.p_board.x, p.p_board.y), *s))
        })
        .unzip();
    plane_pose(&plane, &sphere).map_err(|e| ControlError::DesiredView {
        message: format!("cannot estimate the board's pose in the desired view: {e}"),
    })
}

fn stack(a: Vector3<f64>, b: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Parameters of [`PbvsLaw`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PbvsConfig {
    /// Gain λ > 0 (1/s).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// d*, the distance (m) from the desired camera to the board plane;
    /// estimated from the desired view and the board's size when absent.
    #[serde(default)]
    pub desired_depth: Option<f64>,
}

impl Default for PbvsConfig {
    fn default() -> Self {
        Self {
            lambda: default_lambda(),
            desired_depth: None,
        }
    }
}

impl PbvsConfig {
    /// Check λ and d*.
    pub fn validate(&self) -> Result<(), ControlError> {
        check_gain(self.lambda)?;
        check_depth("desired_depth", self.desired_depth)
    }
}

/// Position-based servoing (Chaumette and Hutchinson 2006, §V-A) on
/// s = (c*tc, θu) with s* = 0, where c*Mc comes from the homography:
///
/// ```text
/// c*Rc = (cRc*)ᵀ,   c*tc = −c*Rc (ctc*/d*) d*
/// L = [ c*Rc   0  ]      τ = −λ L⁻¹ e:   v = −λ c*Rcᵀ c*tc,   ω = −λ θu
///     [ 0      Lω ]
/// ```
///
/// (Lω⁻¹ θu = θu). The camera centre goes to the goal on a straight line.
#[derive(Debug, Clone)]
pub struct PbvsLaw {
    lambda: f64,
    depth: f64,
}

impl PbvsLaw {
    /// Validate `config` and fix d* (from the desired view when not given).
    pub fn new(
        config: &PbvsConfig,
        board: &Board,
        desired: &SphereView,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        let depth = match config.desired_depth {
            Some(d) => d,
            None => {
                let pose = desired_from_board(board, desired)?;
                let normal = pose.rotation * Vector3::z();
                normal.dot(&pose.translation.vector).abs()
            }
        };
        Ok(Self {
            lambda: config.lambda,
            depth,
        })
    }

    /// The interaction matrix of s = (c*tc, θu) at c*Rc.
    fn interaction(desired_from_current: &Matrix3<f64>, theta_u: &ThetaU) -> Matrix6<f64> {
        let mut l = Matrix6::zeros();
        l.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(desired_from_current);
        l.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&theta_u.rotation_interaction());
        l
    }
}

impl ControlLaw for PbvsLaw {
    fn compute(
        &self,
        _current: &SphereView,
        motion: &PlanarMotion,
    ) -> Result<LawOutput, ControlError> {
        let rotation = motion.current_from_desired_rotation.inverse();
        let r = *rotation.matrix();
        let translation = -(r * motion.translation_over_depth) * self.depth;
        let theta_u = ThetaU::from_rotation(&rotation);
        let e = stack(translation, theta_u.value());
        let velocity = stack(
            -self.lambda * r.transpose() * translation,
            -self.lambda * theta_u.value(),
        );
        Ok(LawOutput::six(
            e,
            Vector6::zeros(),
            velocity,
            Self::interaction(&r, &theta_u),
            None,
        ))
    }

    fn pair(&self) -> Option<(PointName, PointName)> {
        None
    }
}

fn default_point() -> PointName {
    PointName::Centre(4)
}

/// Parameters of [`Classic25dLaw`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Classic25dConfig {
    /// Gain λ > 0 (1/s).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// The reference point whose (x, y, log Z/Z*) are the translational
    /// features (default `c4`, the centre of the paper's board).
    #[serde(default = "default_point")]
    pub point: PointName,
    /// Ẑ*, the estimated depth (m) of the reference point at the goal;
    /// estimated from the desired view and the board's size when absent.
    #[serde(default)]
    pub z_hat: Option<f64>,
}

impl Default for Classic25dConfig {
    fn default() -> Self {
        Self {
            lambda: default_lambda(),
            point: default_point(),
            z_hat: None,
        }
    }
}

impl Classic25dConfig {
    /// Check λ and Ẑ*.
    pub fn validate(&self) -> Result<(), ControlError> {
        check_gain(self.lambda)?;
        check_depth("z_hat", self.z_hat)
    }
}

/// Malis, Chaumette and Boudet's 2½D law (1999) on
/// s = (x, y, log ρ, θu), s* = (x*, y*, 0, 0) for one reference point with
/// normalised perspective coordinates m = (x, y, 1) = S / S_z and
/// ρ = Z/Z*, which the homography gives: P = H_e P* with
/// H_e = cRc* + (ctc*/d*) n*ᵀ, so ρ = (H_e m*)_z. With Z = ρ Ẑ*:
///
/// ```text
/// L = [ Lv  Lvω ]   Lv = −1/Z [ 1 0 −x ]   Lvω = [  xy      −(1 + x²)   y ]
///     [ 0   Lω  ]             [ 0 1 −y ]         [ 1 + y²   −xy        −x ]
///                             [ 0 0  1 ]         [ −y        x          0 ]
/// ω = −λ θu,   v = Lv⁻¹ (−λ e_v − Lvω ω)
/// ```
///
/// which is τ = −λ L⁻¹ e. Valid for any ξ as long as the reference point
/// is in front of the camera (S_z > 0).
#[derive(Debug, Clone)]
pub struct Classic25dLaw {
    lambda: f64,
    point: PointName,
    desired_m: Vector3<f64>,
    z_hat: f64,
}

/// Below this S_z the perspective coordinates of the reference point are
/// not usable.
const MIN_FORWARD: f64 = 1e-3;

impl Classic25dLaw {
    /// Validate `config`, take m* from the desired view and fix Ẑ*.
    pub fn new(
        config: &Classic25dConfig,
        board: &Board,
        desired: &SphereView,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        if board.point(config.point).is_none() {
            return Err(FeatureError::MissingPoint {
                name: config.point.to_string(),
                reason: "on the board",
            }
            .into());
        }
        let desired_m = Self::normalised(config.point, desired)?;
        let z_hat = match config.z_hat {
            Some(z) => z,
            None => {
                let pose = desired_from_board(board, desired)?;
                let p = board
                    .point(config.point)
                    .map(|p| p.p_board)
                    .unwrap_or_default();
                (pose * nalgebra::Point3::from(p)).z
            }
        };
        if !(z_hat.is_finite() && z_hat > 0.0) {
            // Found by the control_step fuzzer: a desired view whose board
            // pose puts the point on or behind the camera plane.
            return Err(ControlError::DesiredView {
                message: format!(
                    "the depth Ẑ* of `{}` estimated from the board's pose is {z_hat:.3e}; it must be > 0 (set stages.control.z_hat, or check the desired view)",
                    config.point
                ),
            });
        }
        Ok(Self {
            lambda: config.lambda,
            point: config.point,
            desired_m,
            z_hat,
        })
    }

    /// (x, y, 1) of `point` in `view`.
    fn normalised(point: PointName, view: &SphereView) -> Result<Vector3<f64>, ControlError> {
        let s = view.get(&point).ok_or(FeatureError::MissingPoint {
            name: point.to_string(),
            reason: "in the view",
        })?;
        if s.z < MIN_FORWARD {
            return Err(ControlError::BehindImagePlane {
                name: point.to_string(),
                z: s.z,
            });
        }
        Ok(s / s.z)
    }

    /// The interaction matrix at m = (x, y, 1) and depth z.
    pub fn interaction(m: &Vector3<f64>, z: f64, theta_u: &ThetaU) -> Matrix6<f64> {
        let (x, y) = (m.x, m.y);
        let lv = Matrix3::new(-1.0, 0.0, x, 0.0, -1.0, y, 0.0, 0.0, -1.0) / z;
        let lvw = Matrix3::new(
            x * y,
            -(1.0 + x * x),
            y,
            1.0 + y * y,
            -x * y,
            -x,
            -y,
            x,
            0.0,
        );
        let mut l = Matrix6::zeros();
        l.fixed_view_mut::<3, 3>(0, 0).copy_from(&lv);
        l.fixed_view_mut::<3, 3>(0, 3).copy_from(&lvw);
        l.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&theta_u.rotation_interaction());
        l
    }
}

impl ControlLaw for Classic25dLaw {
    fn compute(
        &self,
        current: &SphereView,
        motion: &PlanarMotion,
    ) -> Result<LawOutput, ControlError> {
        let m = Self::normalised(self.point, current)?;
        let euclidean = motion.current_from_desired_rotation.matrix()
            + motion.translation_over_depth * motion.normal_desired.transpose();
        let rho = (euclidean * self.desired_m).z;
        if !(rho.is_finite() && rho > 0.0) {
            return Err(ControlError::BehindImagePlane {
                name: self.point.to_string(),
                z: rho,
            });
        }
        let theta_u = ThetaU::from_rotation(&motion.current_from_desired_rotation.inverse());
        let l = Self::interaction(&m, rho * self.z_hat, &theta_u);
        let features = stack(Vector3::new(m.x, m.y, rho.ln()), theta_u.value());
        let desired_features = stack(
            Vector3::new(self.desired_m.x, self.desired_m.y, 0.0),
            Vector3::zeros(),
        );
        let e = features - desired_features;
        let omega = -self.lambda * theta_u.value();
        let lv = l.fixed_view::<3, 3>(0, 0).into_owned();
        let lvw = l.fixed_view::<3, 3>(0, 3).into_owned();
        let e_v: Vector3<f64> = e.fixed_rows::<3>(0).into_owned();
        // Lv is upper triangular with −1/Z on its diagonal: always invertible.
        let v = lv
            .try_inverse()
            .map(|inv| inv * (-self.lambda * e_v - lvw * omega))
            .filter(|v| v.iter().all(|x| x.is_finite()))
            .ok_or(ControlError::BehindImagePlane {
                name: self.point.to_string(),
                z: rho * self.z_hat,
            })?;
        Ok(LawOutput::six(
            features,
            desired_features,
            stack(v, omega),
            l,
            None,
        ))
    }

    fn pair(&self) -> Option<(PointName, PointName)> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::finite_difference;
    use crate::geometry::{se3, so3};
    use crate::testing::paper_board;
    use nalgebra::{DMatrix, DVector, Point3, Translation3, UnitQuaternion};

    fn desired_from_board() -> Pose {
        Pose::translation(0.0, 0.0, 2.0)
    }

    use crate::testing::paper_view as view;

    /// The exact planar motion of current_from_desired for the board plane.
    fn motion(current_from_desired: &Pose) -> PlanarMotion {
        PlanarMotion {
            current_from_desired_rotation: current_from_desired.rotation.to_rotation_matrix(),
            translation_over_depth: current_from_desired.translation.vector / 2.0,
            normal_desired: Vector3::z(),
        }
    }

    fn poses() -> Vec<Pose> {
        [
            Vector6::new(0.2, -0.1, 0.3, 0.2, 0.1, -0.4),
            Vector6::new(-0.3, 0.2, -0.4, -0.1, 0.3, 1.2),
            Vector6::new(0.0, 0.0, 0.5, 0.0, 0.0, 0.0),
        ]
        .iter()
        .map(se3::exp)
        .collect()
    }

    #[test]
    fn pbvs_interaction_matches_finite_differences() {
        for current_from_desired in poses() {
            let feature = |current_from_desired: &Pose| {
                let desired_from_current = current_from_desired.inverse();
                let t = desired_from_current.translation.vector;
                let r = so3::log(&desired_from_current.rotation.to_rotation_matrix());
                DVector::from_column_slice(&[t.x, t.y, t.z, r.x, r.y, r.z])
            };
            let r = current_from_desired.inverse().rotation.to_rotation_matrix();
            let l = PbvsLaw::interaction(r.matrix(), &ThetaU::from_rotation(&r));
            let l = DMatrix::from_column_slice(6, 6, l.as_slice());
            finite_difference::check("pbvs", &current_from_desired, feature, &l, 1e-6);
        }
    }

    #[test]
    fn classic_interaction_matches_finite_differences() {
        let board = paper_board();
        let point = board.point(PointName::Corner(4, 2)).unwrap().p_board;
        let z_desired = (desired_from_board() * Point3::from(point)).z;
        for current_from_desired in poses() {
            let feature = |current_from_desired: &Pose| {
                let p = current_from_desired * desired_from_board() * Point3::from(point);
                let r = so3::log(&current_from_desired.inverse().rotation.to_rotation_matrix());
                DVector::from_column_slice(&[
                    p.x / p.z,
                    p.y / p.z,
                    (p.z / z_desired).ln(),
                    r.x,
                    r.y,
                    r.z,
                ])
            };
            let p = current_from_desired * desired_from_board() * Point3::from(point);
            let r = current_from_desired.inverse().rotation.to_rotation_matrix();
            let l = Classic25dLaw::interaction(&(p.coords / p.z), p.z, &ThetaU::from_rotation(&r));
            let l = DMatrix::from_column_slice(6, 6, l.as_slice());
            finite_difference::check("classic-2.5d", &current_from_desired, feature, &l, 1e-6);
        }
    }

    #[test]
    fn both_laws_are_minus_lambda_inverse_interaction_times_error() {
        let board = paper_board();
        let desired = view(&desired_from_board());
        let pbvs = PbvsLaw::new(
            &PbvsConfig {
                lambda: 0.3,
                ..Default::default()
            },
            &board,
            &desired,
        )
        .unwrap();
        let classic = Classic25dLaw::new(
            &Classic25dConfig {
                lambda: 0.3,
                ..Default::default()
            },
            &board,
            &desired,
        )
        .unwrap();
        for current_from_desired in poses() {
            let current = view(&(current_from_desired * desired_from_board()));
            for law in [&pbvs as &dyn ControlLaw, &classic] {
                let out = law
                    .compute(&current, &motion(&current_from_desired))
                    .unwrap();
                let expected = -0.3 * out.interaction.clone().try_inverse().unwrap() * &out.error;
                let expected = Vector6::from_column_slice(expected.as_slice());
                assert!((out.velocity - expected).norm() < 1e-12, "{out:?}");
                assert!(out.velocity.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn depths_from_the_desired_view_are_the_true_ones() {
        let board = paper_board();
        let tilted = Pose::from_parts(
            Translation3::new(0.1, -0.2, 1.7),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 0.1)),
        );
        let desired = view(&tilted);
        let pbvs = PbvsLaw::new(&PbvsConfig::default(), &board, &desired).unwrap();
        let normal = tilted.rotation * Vector3::z();
        assert!((pbvs.depth - normal.dot(&tilted.translation.vector).abs()).abs() < 1e-9);
        let classic = Classic25dLaw::new(&Classic25dConfig::default(), &board, &desired).unwrap();
        assert!((classic.z_hat - (tilted * Point3::origin()).z).abs() < 1e-9);
    }

    #[test]
    fn classic_refuses_a_reference_point_at_depth_ratio_zero() {
        // Regression (cargo-mutants): `rho > 0.0` → `>= 0.0` survived; at
        // ρ = Z/Z* = 0 the feature log ρ is −inf. The motion puts the
        // reference point c4, m* = (0, 0, 1), on the camera plane:
        // (I + (t/d*) n*ᵀ) m* = 0 with t/d* = (0, 0, −1), n* = z.
        let board = paper_board();
        let desired = view(&desired_from_board());
        let law = Classic25dLaw::new(&Classic25dConfig::default(), &board, &desired).unwrap();
        let onto_the_camera_plane = PlanarMotion {
            current_from_desired_rotation: nalgebra::Rotation3::identity(),
            translation_over_depth: Vector3::new(0.0, 0.0, -1.0),
            normal_desired: Vector3::z(),
        };
        let err = law.compute(&desired, &onto_the_camera_plane).unwrap_err();
        assert!(
            matches!(err, ControlError::BehindImagePlane { z, .. } if z == 0.0),
            "{err}"
        );
    }

    #[test]
    fn pbvs_under_pure_translation_heads_straight_for_the_goal() {
        let board = paper_board();
        let desired = view(&desired_from_board());
        let law = PbvsLaw::new(&PbvsConfig::default(), &board, &desired).unwrap();
        let current_from_desired = Pose::translation(0.3, -0.2, 0.4);
        let out = law
            .compute(
                &view(&(current_from_desired * desired_from_board())),
                &motion(&current_from_desired),
            )
            .unwrap();
        // v = −λ c*Rcᵀ c*tc = λ ctc*: along the line to the goal, ω = 0 exactly.
        let v: Vector3<f64> = out.velocity.fixed_rows::<3>(0).into_owned();
        assert!((v - Vector3::new(0.3, -0.2, 0.4) * 0.1).norm() < 1e-12);
        assert_eq!(
            out.velocity.fixed_rows::<3>(3).into_owned(),
            Vector3::zeros()
        );
    }

    #[test]
    fn bad_parameters_and_points_are_errors() {
        let board = paper_board();
        let desired = view(&desired_from_board());
        let err = PbvsLaw::new(
            &PbvsConfig {
                lambda: 0.0,
                ..Default::default()
            },
            &board,
            &desired,
        )
        .unwrap_err();
        assert!(matches!(
            err,
            ControlError::InvalidParameter {
                field: "lambda",
                ..
            }
        ));
        let err = PbvsLaw::new(
            &PbvsConfig {
                desired_depth: Some(-1.0),
                ..Default::default()
            },
            &board,
            &desired,
        )
        .unwrap_err();
        assert!(matches!(
            err,
            ControlError::InvalidParameter {
                field: "desired_depth",
                ..
            }
        ));
        let err = Classic25dLaw::new(
            &Classic25dConfig {
                point: PointName::Centre(42),
                ..Default::default()
            },
            &board,
            &desired,
        )
        .unwrap_err();
        assert!(err.to_string().contains("c42"), "{err}");
        // The reference point behind the camera's image plane.
        let behind = Pose::from_parts(
            Translation3::new(0.0, 0.0, -2.0),
            UnitQuaternion::identity(),
        );
        let law = Classic25dLaw::new(&Classic25dConfig::default(), &board, &desired).unwrap();
        let err = law
            .compute(&view(&behind), &motion(&Pose::identity()))
            .unwrap_err();
        assert!(
            matches!(err, ControlError::BehindImagePlane { .. }),
            "{err}"
        );
    }
}
