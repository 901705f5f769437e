//! OpenCV's planar-homography tools (calib3d): `findHomography` and
//! `decomposeHomographyMat`, on normalised perspective coordinates.

use crate::decompose::PlanarMotion;
use nalgebra::{Matrix3, Point2, Rotation3, Vector3};
use opencv::core::{Mat, Point2d, Vector};
use opencv::prelude::*;

/// An error reported by OpenCV.
#[derive(Debug, Clone, thiserror::Error)]
#[error("OpenCV {call}: {message}")]
pub struct OpenCvError {
    /// The OpenCV function.
    pub call: &'static str,
    /// OpenCV's message.
    pub message: String,
}

pub(super) fn cv<T>(call: &'static str, r: opencv::Result<T>) -> Result<T, OpenCvError> {
    r.map_err(|e| OpenCvError {
        call,
        message: e.message,
    })
}

pub(super) fn matrix3(call: &'static str, m: &Mat) -> Result<Matrix3<f64>, OpenCvError> {
    let mut out = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            out[(i, j)] = *cv(call, m.at_2d::<f64>(i as i32, j as i32))?;
        }
    }
    Ok(out)
}

pub(super) fn vector3(call: &'static str, m: &Mat) -> Result<Vector3<f64>, OpenCvError> {
    let mut out = Vector3::zeros();
    for i in 0..3 {
        out[i] = *cv(call, m.at::<f64>(i as i32))?;
    }
    Ok(out)
}

/// `cv::findHomography(desired, current, method = 0)`: the least-squares
/// homography mapping `desired` to `current` (normalised coordinates
/// x = X/Z), scaled by OpenCV so that H₃₃ = 1.
pub fn find_homography(
    desired: &[Point2<f64>],
    current: &[Point2<f64>],
) -> Result<Matrix3<f64>, OpenCvError> {
    let to_cv = |p: &[Point2<f64>]| {
        p.iter()
            .map(|p| Point2d::new(p.x, p.y))
            .collect::<Vector<Point2d>>()
    };
    let mut mask = Mat::default();
    let h = cv(
        "findHomography",
        opencv::calib3d::find_homography(&to_cv(desired), &to_cv(current), &mut mask, 0, 3.0),
    )?;
    if h.empty() {
        return Err(OpenCvError {
            call: "findHomography",
            message: "no homography found".into(),
        });
    }
    matrix3("findHomography", &h)
}

/// `cv::decomposeHomographyMat(h, K = I)`: every motion (R, t/d, n) of `h`.
pub fn decompose_homography(h: &Matrix3<f64>) -> Result<Vec<PlanarMotion>, OpenCvError> {
    let rows: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| h[(i, j)]));
    let h_cv = cv("decomposeHomographyMat", Mat::from_slice_2d(&rows))?;
    let k = cv(
        "decomposeHomographyMat",
        Mat::eye(3, 3, opencv::core::CV_64F),
    )?;
    let k = cv("decomposeHomographyMat", k.to_mat())?;
    let mut rotations = Vector::<Mat>::new();
    let mut translations = Vector::<Mat>::new();
    let mut normals = Vector::<Mat>::new();
    let n = cv(
        "decomposeHomographyMat",
        opencv::calib3d::decompose_homography_mat(
            &h_cv,
            &k,
            &mut rotations,
            &mut translations,
            &mut normals,
        ),
    )?;
    let call = "decomposeHomographyMat";
    (0..n as usize)
        .map(|i| {
            Ok(PlanarMotion {
                current_from_desired_rotation: Rotation3::from_matrix_unchecked(matrix3(
                    call,
                    &cv(call, rotations.get(i))?,
                )?),
                translation_over_depth: vector3(call, &cv(call, translations.get(i))?)?,
                normal_desired: vector3(call, &cv(call, normals.get(i))?)?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decompose::{Decomposer, SvdDecomposer};
    use crate::geometry::{se3, so3};
    use crate::homography::{normalise, HomographyEstimator, SphereDlt};
    use nalgebra::{Point3, Vector6};

    fn scene() -> (crate::geometry::Pose, Vec<Point3<f64>>) {
        let pose = se3::exp(&Vector6::new(0.3, -0.2, 0.5, 0.1, -0.2, 0.3));
        let mut points = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                points.push(Point3::new(
                    -0.3 + 0.15 * i as f64,
                    -0.3 + 0.15 * j as f64,
                    2.0,
                ));
            }
        }
        (pose, points)
    }

    #[test]
    fn sphere_dlt_agrees_with_opencv_find_homography_on_perspective_data() {
        let (pose, points) = scene();
        let desired: Vec<_> = points.iter().map(|p| p.coords.normalize()).collect();
        let current: Vec<_> = points
            .iter()
            .map(|p| (pose * p).coords.normalize())
            .collect();
        let ours = SphereDlt.estimate(&desired, &current).unwrap();
        let pinhole = |v: &Vec<Vector3<f64>>| {
            v.iter()
                .map(|s| Point2::new(s.x / s.z, s.y / s.z))
                .collect::<Vec<_>>()
        };
        let theirs = find_homography(&pinhole(&desired), &pinhole(&current)).unwrap();
        let theirs = normalise(&theirs, &desired, &current);
        // Same convention (desired to current) and scale: OpenCV's
        // Levenberg–Marquardt refinement stops near 1e-8, ours is exact.
        let exact = pose.rotation.to_rotation_matrix().into_inner()
            + pose.translation.vector * Vector3::z().transpose() / 2.0;
        assert!((theirs - exact).norm() < 1e-6, "theirs {theirs}");
        assert!((ours - exact).norm() < 1e-12, "ours {ours}");
    }

    #[test]
    fn svd_decomposer_finds_the_motions_opencv_finds() {
        let (pose, points) = scene();
        let desired: Vec<_> = points.iter().map(|p| p.coords.normalize()).collect();
        let current: Vec<_> = points
            .iter()
            .map(|p| (pose * p).coords.normalize())
            .collect();
        let h = SphereDlt.estimate(&desired, &current).unwrap();
        let ours = SvdDecomposer::new(Vector3::z())
            .decompose(&h, &desired, &current)
            .unwrap();
        let theirs = decompose_homography(&h).unwrap();
        assert_eq!(theirs.len(), 4);
        // Every OpenCV motion is one of ours.
        for m in &theirs {
            let found = ours.candidates.iter().any(|o| {
                so3::log(
                    &(o.current_from_desired_rotation.transpose()
                        * m.current_from_desired_rotation),
                )
                .norm()
                    < 1e-9
                    && (o.normal_desired - m.normal_desired).norm() < 1e-9
                    && (o.translation_over_depth - m.translation_over_depth).norm() < 1e-9
            });
            assert!(found, "OpenCV motion {m:?} not among ours");
        }
    }
}
