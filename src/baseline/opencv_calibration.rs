//! OpenCV's calibrations on the same correspondences as
//! [`crate::calibrate::calibrate`]: `cv::omnidir::calibrate` (contrib
//! ccalib, Mei's model) for the unified model and `cv::calibrateCamera` for
//! the pinhole one. Both are held to vsphere's model: zero skew and no
//! distortion (D = 0 fixed), so the comparison is like for like.
//!
//! OpenCV's `rvec` is θu of camera_from_board and its `tvec` the
//! translation, the same convention as ours
//! ([`crate::conventions::frames`]); its pixel centres are at integers
//! ([`crate::conventions::pixel_centre`]).

use super::opencv::{cv, matrix3, vector3, OpenCvError};
use crate::calibrate::{CameraModel, View};
use crate::camera::{ImageSize, UnifiedCamera, UnifiedParams};
use crate::geometry::Pose;
use nalgebra::{Translation3, UnitQuaternion};
use opencv::core::{
    Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vec2d, Vec3d, Vector,
};
use opencv::prelude::*;

/// What OpenCV found.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenCvCalibration {
    /// The intrinsics.
    pub params: UnifiedParams,
    /// Indices (into the input) of the views OpenCV used.
    pub used: Vec<usize>,
    /// RMS reprojection distance (px) over the used views, recomputed with
    /// vsphere's projection from OpenCV's poses, so that it compares with
    /// [`crate::calibrate::Calibration::rms_px`].
    pub rms_px: f64,
    /// Detected minus reprojected pixel (px) of every point of the used views.
    pub residuals: Vec<(f64, f64)>,
}

fn criteria() -> Result<TermCriteria, OpenCvError> {
    cv(
        "TermCriteria",
        TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            300,
            1e-10,
        ),
    )
}

/// Calibrate with OpenCV: `omnidir::calibrate` for [`CameraModel::Unified`],
/// `calibrateCamera` for [`CameraModel::Pinhole`].
pub fn calibrate(
    views: &[View],
    model: CameraModel,
    size: ImageSize,
) -> Result<OpenCvCalibration, OpenCvError> {
    let cv_size = Size::new(size.width as i32, size.height as i32);
    let mut k = Mat::default();
    let mut rvecs = Vector::<Mat>::new();
    let mut tvecs = Vector::<Mat>::new();
    let (call, xi, used) = match model {
        CameraModel::Unified => {
            let call = "omnidir::calibrate";
            let mut object = Vector::<Mat>::new();
            let mut image = Vector::<Mat>::new();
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
                object.push(cv(call, Mat::from_slice(&o))?.try_clone().map_err(|e| {
                    OpenCvError {
                        call,
                        message: e.message,
                    }
                })?);
                image.push(cv(call, Mat::from_slice(&i))?.try_clone().map_err(|e| {
                    OpenCvError {
                        call,
                        message: e.message,
                    }
                })?);
            }
            let mut xi = Mat::default();
            let mut d = Mat::default();
            let mut idx = Mat::default();
            let flags = opencv::ccalib::CALIB_FIX_SKEW
                | opencv::ccalib::CALIB_FIX_K1
                | opencv::ccalib::CALIB_FIX_K2
                | opencv::ccalib::CALIB_FIX_P1
                | opencv::ccalib::CALIB_FIX_P2;
            cv(
                call,
                opencv::ccalib::calibrate(
                    &object,
                    &image,
                    cv_size,
                    &mut k,
                    &mut xi,
                    &mut d,
                    &mut rvecs,
                    &mut tvecs,
                    flags,
                    criteria()?,
                    &mut idx,
                ),
            )?;
            let xi = *cv(call, xi.at::<f64>(0))?;
            let mut used = Vec::new();
            for i in 0..idx.total() {
                used.push(*cv(call, idx.at::<i32>(i as i32))? as usize);
            }
            (call, xi, used)
        }
        CameraModel::Pinhole => {
            let call = "calibrateCamera";
            let object: Vector<Vector<Point3f>> = views
                .iter()
                .map(|v| {
                    v.points
                        .iter()
                        .map(|c| Point3f::new(c.board.x as f32, c.board.y as f32, 0.0))
                        .collect()
                })
                .collect();
            let image: Vector<Vector<Point2f>> = views
                .iter()
                .map(|v| {
                    v.points
                        .iter()
                        .map(|c| Point2f::new(c.pixel.x as f32, c.pixel.y as f32))
                        .collect()
                })
                .collect();
            let mut d = Mat::default();
            let flags = opencv::calib3d::CALIB_ZERO_TANGENT_DIST
                | opencv::calib3d::CALIB_FIX_K1
                | opencv::calib3d::CALIB_FIX_K2
                | opencv::calib3d::CALIB_FIX_K3;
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
            (call, 0.0, (0..views.len()).collect())
        }
    };
    let k = matrix3(call, &k)?;
    let params = UnifiedParams {
        fu: k[(0, 0)],
        fv: k[(1, 1)],
        skew: k[(0, 1)],
        u0: k[(0, 2)],
        v0: k[(1, 2)],
        xi,
        width: size.width,
        height: size.height,
    };
    let camera = UnifiedCamera::new(params).map_err(|e| OpenCvError {
        call,
        message: format!("returned an invalid camera: {e}"),
    })?;
    let mut sum = (0.0, 0usize);
    let mut residuals = Vec::new();
    for (n, &i) in used.iter().enumerate() {
        let rvec = vector3(call, &cv(call, rvecs.get(n))?)?;
        let tvec = vector3(call, &cv(call, tvecs.get(n))?)?;
        let pose = Pose::from_parts(
            Translation3::from(tvec),
            UnitQuaternion::from_scaled_axis(rvec),
        );
        for r in views[i].residuals(&camera, &pose).flatten() {
            sum.0 += r.norm_squared();
            sum.1 += 1;
            residuals.push((r.x, r.y));
        }
    }
    Ok(OpenCvCalibration {
        params,
        used,
        rms_px: (sum.0 / sum.1.max(1) as f64).sqrt(),
        residuals,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::{calibrate as ours, CalibrationOptions};
    use crate::camera::CentralCamera;
    use crate::testing::camera;

    /// Exact views: both OpenCV calibrations recover the camera, and agree
    /// with ours.
    #[test]
    fn opencv_and_vsphere_agree_on_exact_views() {
        for (xi, f, model) in [
            (0.0, 900.0, CameraModel::Pinhole),
            (1.0, 303.0, CameraModel::Unified),
        ] {
            let truth = camera(xi, f);
            let views = crate::calibrate::synthetic::paper_views(&truth, 15, 3);
            let theirs = calibrate(&views, model, truth.size()).unwrap();
            let mine = ours(
                &views,
                &CalibrationOptions {
                    model,
                    size: truth.size(),
                },
            )
            .unwrap();
            let (t, m, q) = (theirs.params, mine.camera.params(), truth.params());
            assert!(theirs.used.len() >= 10, "OpenCV used {:?}", theirs.used);
            assert!((t.fu - q.fu).abs() / q.fu < 1e-3, "OpenCV {t:?}");
            assert!((t.xi - q.xi).abs() < 1e-2, "OpenCV {t:?}");
            assert!((m.fu - q.fu).abs() / q.fu < 1e-7, "ours {m:?}");
            assert!(theirs.rms_px < 0.05, "OpenCV rms {}", theirs.rms_px);
        }
    }
}
