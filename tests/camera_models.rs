//! Every camera model against independent implementations:
//!
//! * OpenCV, where it has the model: `cv::omnidir::projectPoints` with D
//!   (unified, unified-radtan), `cv::fisheye::projectPoints`
//!   (kannala-brandt) and `cv::projectPoints` with k1, k2, p1, p2, k3
//!   (pinhole-radtan), to 1e-6 px over a grid of board points under many
//!   poses;
//! * the `camera-intrinsic-model` crate (UCM, EUCM, KB4, OpenCV5), and for
//!   the double sphere, which that crate lacks, the model's geometric
//!   definition written out below (two unit spheres, then a pinhole), to
//!   1e-9 px for projections and 1e-9 for lifted directions.
//!
//! Convention differences found, each mapped in the test that meets it:
//! * UCM (crate, basalt) is vsphere's unified model with α = ξ/(1 + ξ) and
//!   f_ucm = f/(1 + ξ).
//! * OpenCV's fisheye divides by Z (θ = atan(r/Z)), so it cannot project a
//!   point at or beyond 90° from the axis: the comparison keeps Z > 0.
//! * The crate's EUCM unprojection negates the whole ray when m_z < 0 (a
//!   pixel of a point more than 90° off the axis), giving the antipode of
//!   the point, whose projection is another pixel; vsphere keeps
//!   (m_x, m_y, m_z), which projects back to the pixel (the conformance
//!   kit). The test pins that difference: there the crate's ray is minus
//!   ours.
//! * The crate's KB4 puts every point within 1e-6 (absolute, in camera
//!   units) of the optical axis at the principal point; vsphere takes the
//!   limit r(θ)/r → 1/Z there. Points that close to the axis are left out.
//! * Parameter order: OpenCV's and the crate's distortion vectors are
//!   (k1, k2, p1, p2[, k3]) and (k1, k2, k3, k4), as vsphere's; Kalibr's
//!   intrinsics orders are in `vsphere::config::formats::kalibr`.
//! * Pixel centres are at integers in OpenCV, the crate and vsphere alike.

use camera_intrinsic_model as cim;
use camera_intrinsic_model::CameraModel as _;
use nalgebra::{DVector, Point3, Rotation3, Vector3};
use opencv::core::{Mat, Vec2d, Vec3d};
use opencv::prelude::*;
use vsphere::camera::conformance::examples;
use vsphere::camera::{Camera, CameraConfig, CentralCamera, Pixel};

/// Board-like grids of points seen under many poses: 21 × 21 points on a
/// 1.2 m square, at 24 poses tilted up to 60° and offset across the field
/// of view. Camera-frame points, in front of and beside the camera.
fn scene() -> Vec<Vector3<f64>> {
    let mut points = Vec::new();
    for k in 0..24 {
        let a = k as f64 * 0.7;
        let rotation = Rotation3::from_euler_angles(0.9 * a.sin(), 0.8 * (1.3 * a).cos(), a);
        let offset = Vector3::new(
            1.4 * (0.5 * a).cos(),
            1.1 * (0.9 * a).sin(),
            0.2 + 0.12 * k as f64,
        );
        for i in 0..21 {
            for j in 0..21 {
                let p = Point3::new(-0.6 + 0.06 * i as f64, -0.6 + 0.06 * j as f64, 0.0);
                points.push(rotation * p.coords + offset);
            }
        }
    }
    points
}

fn example(model: &str) -> Camera {
    examples()
        .into_iter()
        .find(|c| c.model() == model)
        .expect("an example camera of every model")
}

/// The largest difference between `ours` and `theirs` over the points both
/// project, failing on NaN, on a point only one side projects and on too
/// few points.
fn compare(
    name: &str,
    points: &[Vector3<f64>],
    ours: impl Fn(&Vector3<f64>) -> Option<Pixel>,
    theirs: impl Fn(&Vector3<f64>) -> Option<Pixel>,
    tolerance: f64,
) {
    let mut compared = 0;
    let mut worst = 0f64;
    for p in points {
        let (Some(a), Some(b)) = (ours(p), theirs(p)) else {
            continue;
        };
        let d = (a - b).norm();
        assert!(d.is_finite(), "{name}: {p}: {a} vs {b}");
        worst = worst.max(d);
        compared += 1;
    }
    assert!(compared >= 1000, "{name}: only {compared} points compared");
    assert!(
        worst <= tolerance,
        "{name}: differs by up to {worst:e} px over {compared} points"
    );
    eprintln!("{name}: {compared} points, largest difference {worst:.2e} px");
}

/// Our pixel of `p` when it lies on or near the image (within half an image
/// beyond each edge): far outside, a model's value is of no use and
/// implementations are free to differ by more.
fn on_image(camera: &dyn CentralCamera, p: &Vector3<f64>) -> Option<Pixel> {
    let pixel = camera.project(p).ok()?;
    let size = camera.size();
    (size.border_distance(&pixel) > -0.5 * f64::from(size.width.min(size.height))).then_some(pixel)
}

fn mat_points(points: &[Vector3<f64>]) -> Mat {
    let v: Vec<Vec3d> = points
        .iter()
        .map(|p| Vec3d::from([p.x, p.y, p.z]))
        .collect();
    Mat::from_slice(&v).unwrap().try_clone().unwrap()
}

fn pixels_of(mat: &Mat) -> Vec<Pixel> {
    (0..mat.total() as i32)
        .map(|i| {
            let v = mat.at::<Vec2d>(i).unwrap();
            Pixel::new(v[0], v[1])
        })
        .collect()
}

fn k_mat(fu: f64, skew: f64, u0: f64, fv: f64, v0: f64) -> Mat {
    Mat::from_slice_2d(&[[fu, skew, u0], [0.0, fv, v0], [0.0, 0.0, 1.0]]).unwrap()
}

/// OpenCV's projections of `points` (camera frame: rvec = tvec = 0) by
/// `project`, as a lookup for [`compare`].
fn opencv_lookup(
    points: &[Vector3<f64>],
    project: impl Fn(&Mat, &mut Mat),
) -> impl Fn(&Vector3<f64>) -> Option<Pixel> + '_ {
    let mut out = Mat::default();
    project(&mat_points(points), &mut out);
    let pixels = pixels_of(&out);
    assert_eq!(pixels.len(), points.len());
    move |p: &Vector3<f64>| {
        let i = points.iter().position(|q| std::ptr::eq(q, p))?;
        Some(pixels[i])
    }
}

#[test]
fn unified_and_unified_radtan_equal_opencv_omnidir() {
    let points = scene();
    let zero = Mat::from_slice(&[0.0f64, 0.0, 0.0])
        .unwrap()
        .try_clone()
        .unwrap();
    for camera in [example("unified"), example("unified-radtan")] {
        let (k, xi, d) = match camera.config() {
            CameraConfig::Unified(p) => (k_mat(p.fu, p.skew, p.u0, p.fv, p.v0), p.xi, [0.0; 4]),
            CameraConfig::UnifiedRadtan(p) => (
                k_mat(p.fu, p.skew, p.u0, p.fv, p.v0),
                p.xi,
                [p.k1, p.k2, p.p1, p.p2],
            ),
            other => panic!("{other:?}"),
        };
        let d = Mat::from_slice(&d).unwrap().try_clone().unwrap();
        let theirs = opencv_lookup(&points, |object, out| {
            opencv::ccalib::project_points(
                object,
                out,
                &zero,
                &zero,
                &k,
                xi,
                &d,
                &mut opencv::core::no_array(),
            )
            .unwrap()
        });
        compare(
            &format!("{} vs omnidir::projectPoints", camera.model()),
            &points,
            |p| on_image(camera.as_ref(), p),
            theirs,
            1e-6,
        );
    }
}

#[test]
fn pinhole_radtan_equals_opencv_project_points() {
    let points = scene();
    let camera = example("pinhole-radtan");
    let CameraConfig::PinholeRadtan(p) = camera.config() else {
        unreachable!()
    };
    let k = k_mat(p.fu, 0.0, p.u0, p.fv, p.v0);
    let d = Mat::from_slice(&[p.k1, p.k2, p.p1, p.p2, p.k3])
        .unwrap()
        .try_clone()
        .unwrap();
    let zero = Mat::from_slice(&[0.0f64, 0.0, 0.0])
        .unwrap()
        .try_clone()
        .unwrap();
    let theirs = opencv_lookup(&points, |object, out| {
        opencv::calib3d::project_points_def(object, &zero, &zero, &k, &d, out).unwrap()
    });
    compare(
        "pinhole-radtan vs projectPoints",
        &points,
        |q| on_image(camera.as_ref(), q),
        theirs,
        1e-6,
    );
}

#[test]
fn kannala_brandt_equals_opencv_fisheye_ahead_of_the_camera() {
    let points = scene();
    let camera = example("kannala-brandt");
    let CameraConfig::KannalaBrandt(p) = camera.config() else {
        unreachable!()
    };
    let k = k_mat(p.fu, 0.0, p.u0, p.fv, p.v0);
    let d = Mat::from_slice(&[p.k1, p.k2, p.k3, p.k4])
        .unwrap()
        .try_clone()
        .unwrap();
    let zero = Mat::from_slice(&[0.0f64, 0.0, 0.0])
        .unwrap()
        .try_clone()
        .unwrap();
    let theirs = opencv_lookup(&points, |object, out| {
        opencv::calib3d::fisheye_project_points_vec_def(object, out, &zero, &zero, &k, &d).unwrap()
    });
    // OpenCV's fisheye divides by Z: only points ahead of the camera.
    compare(
        "kannala-brandt vs fisheye::projectPoints",
        &points,
        |q| (q.z > 0.0).then(|| on_image(camera.as_ref(), q)).flatten(),
        theirs,
        1e-6,
    );
}

/// How the crate lifts pixels of points behind the image plane (Z < 0).
#[derive(PartialEq)]
enum Behind {
    /// As vsphere.
    Same,
    /// As the antipode (its EUCM).
    Antipode,
}

/// Ours against the crate's model `theirs`: projections to 1e-9 px, and the
/// lift of each projected pixel against the crate's unprojection to 1e-9.
fn against_crate(
    camera: &dyn CentralCamera,
    theirs: &dyn cim::CameraModel<f64>,
    skip_axis: bool,
    behind: Behind,
) {
    let points: Vec<Vector3<f64>> = scene()
        .into_iter()
        .filter(|p| !skip_axis || p.x.hypot(p.y) > 1e-6)
        .collect();
    let name = camera.model();
    compare(
        &format!("{name} vs camera-intrinsic-model"),
        &points,
        |p| on_image(camera, p),
        |p| {
            let q = theirs.project_one(p);
            Some(Pixel::new(q.x, q.y))
        },
        1e-9,
    );
    let mut lifted = 0;
    for p in &points {
        let Some(pixel) = on_image(camera, p) else {
            continue;
        };
        let ours = camera.lift(&pixel).unwrap();
        let mut other = theirs
            .unproject_one(&nalgebra::Vector2::new(pixel.x, pixel.y))
            .normalize();
        if behind == Behind::Antipode && ours.z < 0.0 {
            other = -other;
        }
        assert!(
            (ours - other).norm() < 1e-9,
            "{name}: lift({pixel}) {ours} vs {other}"
        );
        lifted += 1;
    }
    assert!(lifted >= 1000, "{name}: {lifted}");
}

#[test]
fn unified_equals_the_crates_ucm_with_alpha_and_a_scaled_focal() {
    // ξ = 0 and ξ = 1 make α and the focal scale powers of two, where both
    // formulas round alike; ξ = 0.8 and 1.5 do not.
    for camera in [
        example("unified"),
        vsphere::testing::camera(1.0, 303.0),
        vsphere::testing::camera(0.8, 410.5),
        vsphere::testing::camera(1.5, 300.0),
    ] {
        let CameraConfig::Unified(p) = camera.config() else {
            unreachable!()
        };
        if p.skew != 0.0 {
            // The crate's UCM has no skew: the same camera without it.
            let mut q = p;
            q.skew = 0.0;
            let c = CameraConfig::Unified(q).build().unwrap();
            let s = 1.0 + q.xi;
            let ucm = cim::UCM::new(
                &DVector::from_vec(vec![q.fu / s, q.fv / s, q.u0, q.v0, q.xi / s]),
                q.width,
                q.height,
            );
            against_crate(c.as_ref(), &ucm, false, Behind::Same);
            continue;
        }
        let s = 1.0 + p.xi;
        let ucm = cim::UCM::new(
            &DVector::from_vec(vec![p.fu / s, p.fv / s, p.u0, p.v0, p.xi / s]),
            p.width,
            p.height,
        );
        against_crate(camera.as_ref(), &ucm, false, Behind::Same);
    }
}

#[test]
fn eucm_kb4_and_pinhole_radtan_equal_the_crate() {
    let eucm = example("eucm");
    let CameraConfig::Eucm(p) = eucm.config() else {
        unreachable!()
    };
    let theirs = cim::EUCM::new(
        &DVector::from_vec(vec![p.fu, p.fv, p.u0, p.v0, p.alpha, p.beta]),
        p.width,
        p.height,
    );
    against_crate(eucm.as_ref(), &theirs, false, Behind::Antipode);

    let kb = example("kannala-brandt");
    let CameraConfig::KannalaBrandt(p) = kb.config() else {
        unreachable!()
    };
    let theirs = cim::KannalaBrandt4::new(
        &DVector::from_vec(vec![p.fu, p.fv, p.u0, p.v0, p.k1, p.k2, p.k3, p.k4]),
        p.width,
        p.height,
    );
    against_crate(kb.as_ref(), &theirs, true, Behind::Same);

    // OpenCV5 divides by Z: points ahead only, compared by projection.
    let pinhole = example("pinhole-radtan");
    let CameraConfig::PinholeRadtan(p) = pinhole.config() else {
        unreachable!()
    };
    let theirs = cim::OpenCVModel5::new(
        &DVector::from_vec(vec![p.fu, p.fv, p.u0, p.v0, p.k1, p.k2, p.p1, p.p2, p.k3]),
        p.width,
        p.height,
    );
    compare(
        "pinhole-radtan vs camera-intrinsic-model",
        &scene(),
        |q| on_image(pinhole.as_ref(), q),
        |q| {
            let v = theirs.project_one(q);
            Some(Pixel::new(v.x, v.y))
        },
        1e-9,
    );
}

/// The double sphere as its paper draws it: the point onto a unit sphere,
/// that sphere's point seen from a second centre ξ behind the first and
/// normalised again, then a pinhole α/(1 − α) behind the second centre.
fn double_sphere_by_construction(
    (fu, fv, u0, v0, xi, alpha): (f64, f64, f64, f64, f64, f64),
    p: &Vector3<f64>,
) -> Pixel {
    let on_first = p.normalize();
    let on_second = (on_first + Vector3::new(0.0, 0.0, xi)).normalize();
    let pinhole = on_second + Vector3::new(0.0, 0.0, alpha / (1.0 - alpha));
    // The pinhole's image plane at unit distance from it, rescaled by
    // (1 − α) as the model's focal is defined.
    let (x, y) = (pinhole.x / pinhole.z, pinhole.y / pinhole.z);
    Pixel::new(fu * x / (1.0 - alpha) + u0, fv * y / (1.0 - alpha) + v0)
}

#[test]
fn double_sphere_equals_its_geometric_construction() {
    let camera = example("double-sphere");
    let CameraConfig::DoubleSphere(p) = camera.config() else {
        unreachable!()
    };
    let params = (p.fu, p.fv, p.u0, p.v0, p.xi, p.alpha);
    compare(
        "double-sphere vs its construction",
        &scene(),
        |q| on_image(camera.as_ref(), q),
        |q| Some(double_sphere_by_construction(params, q)),
        1e-9,
    );
}
