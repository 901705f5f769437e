//! OpenCV's calibrations on the same correspondences as
//! [`crate::calibrate::calibrate`], each held to the model vsphere fits
//! (zero skew; the same distortion terms free), so that the comparison is
//! like for like:
//!
//! | vsphere model | OpenCV | free |
//! |---|---|---|
//! | `pinhole` (unified, ξ = 0) | `cv::calibrateCamera` | K |
//! | `pinhole-radtan` | `cv::calibrateCamera` | K, k1, k2, p1, p2, k3 |
//! | `unified` | `cv::omnidir::calibrate` (contrib ccalib, Mei's model; run by the helper, [`crate::opencv_child::omnidir`]) | K, ξ |
//! | `unified-radtan` | `cv::omnidir::calibrate` | K, ξ, k1, k2, p1, p2 |
//! | `kannala-brandt` | `cv::fisheye::calibrate` | K, k1..k4 |
//!
//! OpenCV has neither the double sphere nor EUCM: for them the cross-check
//! is an error that says so. OpenCV's `rvec` is θu of camera_from_board and
//! its `tvec` the translation, the same convention as ours
//! ([`crate::conventions::frames`]); its pixel centres are at integers
//! ([`crate::conventions::pixel_centre`]).

use super::opencv::{cv, matrix3, vector3, OpenCvError};
use crate::calibrate::{CameraModel, View};
use crate::camera::{
    Camera, CameraConfig, CentralCamera, ImageSize, KannalaBrandtParams, PinholeRadtanParams,
    UnifiedParams, UnifiedRadtanParams,
};
use crate::geometry::Pose;
use crate::opencv_child::omnidir;
use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Size, TermCriteria, TermCriteria_Type, Vec2d, Vec3d, Vector};
use opencv::prelude::*;

/// OpenCV's fisheye model divides by Z: views with a point this far (°) or
/// more off the optical axis are not given to `cv::fisheye::calibrate`
/// (whose initialisation then fails, `InitExtrinsics: fabs(norm_u1) > 0`).
pub const FISHEYE_MAX_ANGLE_DEG: f64 = 85.0;

/// What OpenCV found.
#[derive(Debug, Clone)]
pub struct OpenCvCalibration {
    /// The camera.
    pub camera: Camera,
    /// Indices (into the input) of the views OpenCV was given.
    pub offered: Vec<usize>,
    /// Indices (into the input) of the views OpenCV used.
    pub used: Vec<usize>,
    /// Why views were held back from OpenCV, when some were.
    pub held_back: Option<String>,
    /// RMS reprojection distance (px) over the used views, recomputed with
    /// vsphere's projection from OpenCV's poses, so that it compares with
    /// [`crate::calibrate::Calibration::rms_px`].
    pub rms_px: f64,
    /// Detected minus reprojected pixel (px) of every point of the used views.
    pub residuals: Vec<(f64, f64)>,
}

/// Every OpenCV calibration stops after this many iterations…
const MAX_ITERATIONS: u32 = 300;
/// …or when a step changes the parameters by less than this.
const EPSILON: f64 = 1e-10;

fn criteria() -> Result<TermCriteria, OpenCvError> {
    cv(
        "TermCriteria",
        TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            MAX_ITERATIONS as i32,
            EPSILON,
        ),
    )
}

/// Each view's board points (z = 0) and pixels, as OpenCV's 1 × N
/// double-precision arrays, one per view.
fn point_arrays(
    call: &'static str,
    views: &[View],
) -> Result<(Vector<Mat>, Vector<Mat>), OpenCvError> {
    let mut object = Vector::<Mat>::new();
    let mut image = Vector::<Mat>::new();
    let owned = |m: opencv::Result<Mat>| -> Result<Mat, OpenCvError> {
        m.and_then(|m| m.try_clone()).map_err(|e| OpenCvError {
            call,
            message: e.message,
        })
    };
    for v in views {
        let o: Vec<Vec3d> = v
            .points
            .iter()
            .map(|c| Vec3d::from([c.board.x, c.board.y, 0.0]))
            .collect();
        let i: Vec<Vec2d> = v
            .points
            .iter()
            .map(|c| Vec2d::from([c.pixel.x, c.pixel.y]))
            .collect();
        object.push(owned(Mat::from_slice(&o).map(|m| m.clone_pointee()))?);
        image.push(owned(Mat::from_slice(&i).map(|m| m.clone_pointee()))?);
    }
    Ok((object, image))
}

/// The coefficients of a 1 × N (or N × 1) double matrix.
fn coefficients(call: &'static str, d: &Mat) -> Result<Vec<f64>, OpenCvError> {
    (0..d.total() as i32)
        .map(|i| cv(call, d.at::<f64>(i)).copied())
        .collect()
}

/// Calibrate with OpenCV the model vsphere fits as `model` (see the
/// module's table). `reference` (vsphere's calibration) judges which views
/// OpenCV's fisheye model can hold ([`FISHEYE_MAX_ANGLE_DEG`]); without it
/// every view is given.
pub fn calibrate(
    all_views: &[View],
    model: CameraModel,
    size: ImageSize,
    reference: Option<&dyn CentralCamera>,
) -> Result<OpenCvCalibration, OpenCvError> {
    let label = model.label();
    let max_cos = FISHEYE_MAX_ANGLE_DEG.to_radians().cos();
    let holds = |view: &View| {
        label != "kannala-brandt"
            || reference.is_none_or(|camera| {
                view.points
                    .iter()
                    .all(|c| camera.lift(&c.pixel).is_ok_and(|ray| ray.z > max_cos))
            })
    };
    let offered: Vec<usize> = (0..all_views.len())
        .filter(|&i| holds(&all_views[i]))
        .collect();
    let held_back = (offered.len() < all_views.len()).then(|| {
        format!(
            "{} of {} views have points {FISHEYE_MAX_ANGLE_DEG}° or more off the axis, which OpenCV's fisheye model (it divides by Z) cannot hold",
            all_views.len() - offered.len(),
            all_views.len()
        )
    });
    if offered.len() < crate::calibrate::MIN_VIEWS {
        return Err(OpenCvError {
            call: "fisheye::calibrate",
            message: format!(
                "not run: {}; {} views left",
                held_back.unwrap_or_default(),
                offered.len()
            ),
        });
    }
    let views: Vec<View> = offered.iter().map(|&i| all_views[i].clone()).collect();
    let views = views.as_slice();
    let cv_size = Size::new(size.width as i32, size.height as i32);
    let (width, height) = (size.width, size.height);
    let mut k = Mat::default();
    let mut d = Mat::default();
    let mut rvecs = Vector::<Mat>::new();
    let mut tvecs = Vector::<Mat>::new();
    // (θu, t) of camera_from_board per used view, when not in rvecs, tvecs.
    let mut poses: Option<Vec<(Vector3<f64>, Vector3<f64>)>> = None;
    let (call, config, used) = match label {
        "unified" | "unified-radtan" => {
            let call = "omnidir::calibrate";
            let pick =
                |f: fn(&crate::calibrate::Correspondence) -> [f64; 2]| -> Vec<Vec<[f64; 2]>> {
                    views
                        .iter()
                        .map(|v| v.points.iter().map(f).collect())
                        .collect()
                };
            let request = omnidir::Request {
                width,
                height,
                fix_distortion: label == "unified",
                board: pick(|c| [c.board.x, c.board.y]),
                pixels: pick(|c| [c.pixel.x, c.pixel.y]),
                max_iterations: MAX_ITERATIONS,
                epsilon: EPSILON,
            };
            let solution = omnidir::calibrate(&request).map_err(|e| OpenCvError {
                call,
                message: e.to_string(),
            })?;
            let km = Matrix3::from_fn(|i, j| solution.k[i][j]);
            let c = solution.d.clone();
            let xi = solution.xi;
            let used = solution.used.clone();
            poses = Some(
                solution
                    .rvecs
                    .iter()
                    .zip(&solution.tvecs)
                    .map(|(r, t)| (Vector3::from(*r), Vector3::from(*t)))
                    .collect(),
            );
            let (fu, fv, skew, u0, v0) =
                (km[(0, 0)], km[(1, 1)], km[(0, 1)], km[(0, 2)], km[(1, 2)]);
            let config = if label == "unified" {
                CameraConfig::Unified(UnifiedParams {
                    fu,
                    fv,
                    skew,
                    u0,
                    v0,
                    xi,
                    width,
                    height,
                })
            } else {
                let at = |i: usize| c.get(i).copied().unwrap_or(0.0);
                CameraConfig::UnifiedRadtan(UnifiedRadtanParams {
                    fu,
                    fv,
                    skew,
                    u0,
                    v0,
                    xi,
                    k1: at(0),
                    k2: at(1),
                    p1: at(2),
                    p2: at(3),
                    width,
                    height,
                })
            };
            (call, config, used)
        }
        "pinhole" | "pinhole-radtan" => {
            let call = "calibrateCamera";
            let (object, image) = point_arrays(call, views)?;
            // calibrateCamera takes float32 points.
            let as_f32 =
                |arrays: &Vector<Mat>, channels: i32| -> Result<Vector<Mat>, OpenCvError> {
                    let mut out = Vector::<Mat>::new();
                    for m in arrays {
                        let mut f = Mat::default();
                        cv(
                            call,
                            m.convert_to(
                                &mut f,
                                opencv::core::CV_MAKETYPE(opencv::core::CV_32F, channels),
                                1.0,
                                0.0,
                            ),
                        )?;
                        out.push(f);
                    }
                    Ok(out)
                };
            let (object, image) = (as_f32(&object, 3)?, as_f32(&image, 2)?);
            let flags = if label == "pinhole" {
                opencv::calib3d::CALIB_ZERO_TANGENT_DIST
                    | opencv::calib3d::CALIB_FIX_K1
                    | opencv::calib3d::CALIB_FIX_K2
                    | opencv::calib3d::CALIB_FIX_K3
            } else {
                0
            };
            cv(
                call,
                opencv::calib3d::calibrate_camera(
                    &object,
                    &image,
                    cv_size,
                    &mut k,
                    &mut d,
                    &mut rvecs,
                    &mut tvecs,
                    flags,
                    criteria()?,
                ),
            )?;
            let km = matrix3(call, &k)?;
            let c = coefficients(call, &d)?;
            let at = |i: usize| c.get(i).copied().unwrap_or(0.0);
            let (fu, fv, u0, v0) = (km[(0, 0)], km[(1, 1)], km[(0, 2)], km[(1, 2)]);
            let config = if label == "pinhole" {
                CameraConfig::Unified(UnifiedParams {
                    fu,
                    fv,
                    skew: km[(0, 1)],
                    u0,
                    v0,
                    xi: 0.0,
                    width,
                    height,
                })
            } else {
                CameraConfig::PinholeRadtan(PinholeRadtanParams {
                    fu,
                    fv,
                    u0,
                    v0,
                    k1: at(0),
                    k2: at(1),
                    p1: at(2),
                    p2: at(3),
                    k3: at(4),
                    width,
                    height,
                })
            };
            (call, config, (0..views.len()).collect())
        }
        "kannala-brandt" => {
            let call = "fisheye::calibrate";
            let (object, image) = point_arrays(call, views)?;
            let flags = opencv::calib3d::Fisheye_CALIB_RECOMPUTE_EXTRINSIC
                | opencv::calib3d::Fisheye_CALIB_FIX_SKEW;
            cv(
                call,
                opencv::calib3d::calibrate(
                    &object,
                    &image,
                    cv_size,
                    &mut k,
                    &mut d,
                    &mut rvecs,
                    &mut tvecs,
                    flags,
                    criteria()?,
                ),
            )?;
            let km = matrix3(call, &k)?;
            let c = coefficients(call, &d)?;
            let at = |i: usize| c.get(i).copied().unwrap_or(0.0);
            let config = CameraConfig::KannalaBrandt(KannalaBrandtParams {
                fu: km[(0, 0)],
                fv: km[(1, 1)],
                u0: km[(0, 2)],
                v0: km[(1, 2)],
                k1: at(0),
                k2: at(1),
                k3: at(2),
                k4: at(3),
                width,
                height,
            });
            (call, config, (0..views.len()).collect())
        }
        other => {
            return Err(OpenCvError {
                call: "calibrate",
                message: format!("OpenCV has no {other} model to cross-check with"),
            })
        }
    };
    let camera = config.build().map_err(|e| OpenCvError {
        call,
        message: format!("returned an invalid camera: {e}"),
    })?;
    let poses = match poses {
        Some(poses) => poses,
        None => (0..used.len())
            .map(|n| {
                let rvec = vector3(call, &cv(call, rvecs.get(n))?)?;
                Ok((rvec, vector3(call, &cv(call, tvecs.get(n))?)?))
            })
            .collect::<Result<Vec<_>, OpenCvError>>()?,
    };
    let mut sum = (0.0, 0usize);
    let mut residuals = Vec::new();
    for (&i, &(rvec, tvec)) in used.iter().zip(&poses) {
        let pose = Pose::from_parts(
            Translation3::from(tvec),
            UnitQuaternion::from_scaled_axis(rvec),
        );
        for r in views[i].residuals(camera.as_ref(), &pose).flatten() {
            sum.0 += r.norm_squared();
            sum.1 += 1;
            residuals.push((r.x, r.y));
        }
    }
    Ok(OpenCvCalibration {
        camera,
        used: used.iter().map(|&i| offered[i]).collect(),
        offered,
        held_back,
        rms_px: (sum.0 / sum.1.max(1) as f64).sqrt(),
        residuals,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::{calibrate as ours, CalibrationOptions};
    use crate::testing::camera;

    /// Exact views: every OpenCV calibration recovers the camera, and
    /// agrees with ours.
    #[test]
    fn opencv_and_vsphere_agree_on_exact_views() {
        let mut cases: Vec<Camera> = vec![camera(0.0, 900.0), camera(1.0, 303.0)];
        for c in crate::camera::conformance::examples() {
            if ["unified-radtan", "pinhole-radtan"].contains(&c.model()) {
                cases.push(c);
            }
        }
        // OpenCV's fisheye model divides by Z (θ = atan(r/Z)): it cannot
        // hold points 90° or more off the axis, which the 190° example
        // sees. The same lens with a longer focal, every view within 75°.
        let kb = CameraConfig::KannalaBrandt(KannalaBrandtParams {
            fu: 500.0,
            fv: 501.0,
            u0: 651.0,
            v0: 510.0,
            k1: 0.02,
            k2: -0.006,
            k3: 0.001,
            k4: -1e-4,
            width: 1304,
            height: 1022,
        });
        cases.push(kb.build().unwrap());
        for truth in cases {
            let model = CameraModel::of(truth.as_ref());
            let views = crate::calibrate::synthetic::paper_views(truth.as_ref(), 15, 3);
            let theirs = calibrate(&views, model, truth.size(), None)
                .unwrap_or_else(|e| panic!("{}: {e}", model.label()));
            let mine = ours(
                &views,
                &CalibrationOptions {
                    model,
                    size: truth.size(),
                },
            )
            .unwrap();
            let (t, m, q) = (theirs.camera.values(), mine.camera.values(), truth.values());
            assert_eq!(theirs.camera.model(), truth.model());
            assert!(theirs.used.len() >= 10, "OpenCV used {:?}", theirs.used);
            assert!(
                (t[0] - q[0]).abs() / q[0] < 1e-3,
                "{}: OpenCV {t:?}",
                model.label()
            );
            assert!(
                (m[0] - q[0]).abs() / q[0] < 1e-6,
                "{}: ours {m:?}",
                model.label()
            );
            assert!(
                theirs.rms_px < 0.05,
                "{}: OpenCV rms {}",
                model.label(),
                theirs.rms_px
            );
        }
    }

    #[test]
    fn models_opencv_lacks_are_named() {
        let views = crate::calibrate::synthetic::paper_views(camera(0.0, 900.0).as_ref(), 5, 3);
        let size = camera(0.0, 900.0).size();
        for name in ["double-sphere", "eucm"] {
            let model = CameraModel::from_name(name).unwrap();
            let err = calibrate(&views, model, size, None)
                .unwrap_err()
                .to_string();
            assert!(err.contains(name) && err.contains("OpenCV has no"), "{err}");
        }
    }

    /// Regression: `omnidir::calibrate` asserted `objPoints.type() ==
    /// CV_64FC3` on views with different numbers of points.
    #[test]
    fn omnidir_takes_views_with_different_numbers_of_points() {
        let truth = camera(1.0, 303.0);
        let mut views = crate::calibrate::synthetic::paper_views(truth.as_ref(), 12, 3);
        for (i, v) in views.iter_mut().enumerate() {
            v.points.truncate(v.points.len() - 3 * (i % 4));
        }
        let theirs = calibrate(&views, CameraModel::UNIFIED, truth.size(), None).unwrap();
        assert!((theirs.camera.values()[0] - 303.0).abs() / 303.0 < 1e-3);
    }

    /// A 197° fisheye: views reaching 85° or more off the axis are held
    /// back from OpenCV, and the result says so; without a reference camera
    /// OpenCV's own initialisation fails on them.
    #[test]
    fn fisheye_views_beyond_85_degrees_are_held_back_and_named() {
        let truth = crate::camera::conformance::examples()
            .into_iter()
            .find(|c| c.model() == "kannala-brandt")
            .unwrap();
        let views = crate::calibrate::synthetic::paper_views(truth.as_ref(), 20, 3);
        let model = CameraModel::of(truth.as_ref());
        let theirs = calibrate(&views, model, truth.size(), Some(truth.as_ref())).unwrap();
        let note = theirs.held_back.as_deref().unwrap();
        assert!(
            note.contains("85°") && note.contains("of 20 views"),
            "{note}"
        );
        assert!(theirs.offered.len() >= 3 && theirs.offered.len() < 20);
        assert!(theirs.used.iter().all(|i| theirs.offered.contains(i)));
        assert!((theirs.camera.values()[0] - truth.values()[0]).abs() / truth.values()[0] < 1e-3);
    }
}
