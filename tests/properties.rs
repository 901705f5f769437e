//! Property tests over random inputs (proptest): camera round trips, the
//! SO(3) exponential, homography decomposition, the decoupling of the law,
//! and finiteness of every stage.

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use vsphere::board::Board;
use vsphere::camera::{CentralCamera, Pixel, UnifiedCamera, UnifiedParams};
use vsphere::control::{ControlLaw, VirtualSphereConfig, VirtualSphereLaw};
use vsphere::decompose::{Decomposer, SvdDecomposer};
use vsphere::geometry::{so3, Pose};
use vsphere::homography::{HomographyEstimator, SphereDlt};
use vsphere::lift::SphereView;

fn camera(xi: f64) -> UnifiedCamera {
    UnifiedCamera::new(UnifiedParams {
        fu: 400.0,
        fv: 410.0,
        skew: 0.3,
        u0: 652.0,
        v0: 511.0,
        xi,
        width: 1304,
        height: 1022,
    })
    .unwrap()
}

fn unit(v: [f64; 3]) -> Option<Vector3<f64>> {
    Vector3::from(v).try_normalize(1e-3)
}

fn board() -> Board {
    vsphere::testing::paper_board()
}

/// The law's ω for the camera at c*Mc = (c*tc, exp(θu)), its motion
/// estimated from the two views by [`SphereDlt`] and [`SvdDecomposer`].
fn decoupled_omega(theta_u: &Vector3<f64>, t: &Vector3<f64>) -> Vector3<f64> {
    let view = |current_from_board: &Pose| -> SphereView {
        board()
            .points()
            .iter()
            .map(|p| {
                (
                    p.name,
                    (current_from_board * Point3::from(p.p_board))
                        .coords
                        .normalize(),
                )
            })
            .collect()
    };
    let desired_from_board = Pose::translation(0.0, 0.0, 2.0);
    let desired_from_current = Pose::from_parts(
        nalgebra::Translation3::from(*t),
        UnitQuaternion::from_scaled_axis(*theta_u),
    );
    let current_from_board = desired_from_current.inverse() * desired_from_board;
    let (desired, current) = (view(&desired_from_board), view(&current_from_board));
    let law = VirtualSphereLaw::new(&VirtualSphereConfig::default(), &board(), &desired).unwrap();
    let bearings = |v: &SphereView| -> Vec<Vector3<f64>> { v.values().copied().collect() };
    let (d, c) = (bearings(&desired), bearings(&current));
    let h = SphereDlt.estimate(&d, &c).unwrap();
    let decomposition = SvdDecomposer::new(Vector3::z())
        .decompose(&h, &d, &c)
        .unwrap();
    let out = law.compute(&current, decomposition.motion()).unwrap();
    out.velocity.fixed_rows::<3>(3).into_owned()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn project_inverts_lift(xi in 0.0f64..2.0, u in -0.5f64..1303.5, v in -0.5f64..1021.5) {
        let cam = camera(xi);
        let pixel = Pixel::new(u, v);
        if let Ok(ray) = cam.lift(&pixel) {
            prop_assert!((ray.norm() - 1.0).abs() < 1e-12);
            let back = cam.project(&ray).unwrap();
            prop_assert!((back - pixel).norm() < 1e-8, "{} vs {}", back, pixel);
        } else {
            prop_assert!(xi > 1.0, "only ξ > 1 has unliftable pixels");
        }
    }

    #[test]
    fn lift_inverts_project(xi in 0.0f64..2.0, d in prop::array::uniform3(-1.0f64..1.0), scale in 0.05f64..50.0) {
        let Some(direction) = unit(d) else { return Ok(()) };
        let cam = camera(xi);
        if let Ok(pixel) = cam.project(&(direction * scale)) {
            prop_assert!(pixel.x.is_finite() && pixel.y.is_finite());
            let back = cam.lift(&pixel).unwrap();
            // Absolute: as tight at the principal point as at the corners.
            prop_assert!((back - direction).norm() < 1e-10, "{} vs {}", back, direction);
        }
    }

    #[test]
    fn log_inverts_exp(axis in prop::array::uniform3(-1.0f64..1.0), angle in 0.0f64..(std::f64::consts::PI - 1e-6)) {
        let Some(u) = unit(axis) else { return Ok(()) };
        let theta_u = u * angle;
        let back = so3::log(&so3::exp(&theta_u));
        prop_assert!((back - theta_u).norm() < 1e-12, "{} vs {}", back, theta_u);
    }

    #[test]
    fn decomposition_recovers_a_random_plane_and_pose(
        tilt in prop::array::uniform3(-0.6f64..0.6),
        depth in 0.5f64..3.0,
        rotation in prop::array::uniform3(-1.2f64..1.2),
        translation in prop::array::uniform3(-0.8f64..0.8),
    ) {
        let normal = (Vector3::z() + Vector3::from(tilt)).normalize();
        let e1 = normal.cross(&Vector3::x()).normalize();
        let e2 = normal.cross(&e1);
        let points: Vec<Point3<f64>> = (0..6)
            .flat_map(|i| (0..6).map(move |j| (i, j)))
            .map(|(i, j)| Point3::from(normal * depth + e1 * (i as f64 * 0.16 - 0.4) + e2 * (j as f64 * 0.16 - 0.4)))
            .collect();
        let current_from_desired = Pose::from_parts(
            Vector3::from(translation).into(),
            UnitQuaternion::from_scaled_axis(Vector3::from(rotation)),
        );
        // The current camera must see the plane from the same side, not too close.
        let desired_from_current = current_from_desired.inverse();
        let centre = desired_from_current.translation.vector;
        prop_assume!(depth - normal.dot(&centre) > 0.2);
        let desired: Vec<_> = points.iter().map(|p| p.coords.normalize()).collect();
        let current: Vec<_> = points.iter().map(|p| (current_from_desired * p).coords.normalize()).collect();
        let h = SphereDlt.estimate(&desired, &current).unwrap();
        let dec = SvdDecomposer::new(normal).decompose(&h, &desired, &current).unwrap();
        let m = dec.motion();
        let r_true = current_from_desired.rotation.to_rotation_matrix();
        prop_assert!(so3::log(&(m.current_from_desired_rotation.transpose() * r_true)).norm() < 1e-8);
        prop_assert!((m.normal_desired - normal).norm() < 1e-7);
        prop_assert!((m.translation_over_depth - current_from_desired.translation.vector / depth).norm() < 1e-7);
        prop_assert!(dec.cheiral);
    }

    #[test]
    fn the_rotation_command_depends_on_the_rotation_alone(
        axis in prop::array::uniform3(-1.0f64..1.0),
        angle in 0.0f64..3.0,
        t1 in prop::array::uniform3(-0.5f64..0.5),
        t2 in prop::array::uniform3(-0.5f64..0.5),
    ) {
        // The decoupling of §III through the whole chain: views of one
        // rotation c*Rc from two random translations, the rotation estimated
        // by the sphere homography and its decomposition (not handed to the
        // law), give the same ω, and it is −λ θu of c*Rc (L̂ω⁻¹ = I).
        let Some(u) = unit(axis) else { return Ok(()) };
        let theta_u = u * angle;
        let omega = |t: [f64; 3]| decoupled_omega(&theta_u, &Vector3::from(t));
        let (w1, w2) = (omega(t1), omega(t2));
        let expected = -0.1 * theta_u;
        prop_assert!((w1 - expected).norm() < 1e-8, "ω = {}, −λθu = {}", w1, expected);
        prop_assert!((w1 - w2).norm() < 1e-8, "ω depends on the translation: {} vs {}", w1, w2);
        // Pure translation: no rotation at all is commanded.
        prop_assert!(decoupled_omega(&Vector3::zeros(), &Vector3::from(t1)).norm() < 1e-12);
    }

    #[test]
    fn no_stage_returns_non_finite_values_on_finite_input(
        raw in prop::collection::vec(prop::array::uniform3(-10.0f64..10.0), 8),
        log10_scale in -6.0f64..6.0,
    ) {
        // The exponent is drawn, so small scales are as likely as large ones.
        let scale = 10f64.powf(log10_scale);
        let desired: Vec<Vector3<f64>> = raw[..4].iter().map(|p| Vector3::from(*p) * scale).collect();
        let current: Vec<Vector3<f64>> = raw[4..].iter().map(|p| Vector3::from(*p)).collect();
        if let Ok(h) = SphereDlt.estimate(&desired, &current) {
            prop_assert!(h.iter().all(|x| x.is_finite()));
            if let Ok(dec) = SvdDecomposer::new(Vector3::z()).decompose(&h, &desired, &current) {
                for m in &dec.candidates {
                    prop_assert!(m.current_from_desired_rotation.matrix().iter().all(|x| x.is_finite()));
                    prop_assert!(m.translation_over_depth.iter().all(|x| x.is_finite()));
                    prop_assert!(m.normal_desired.iter().all(|x| x.is_finite()));
                }
                prop_assert!(dec.margin_rad.is_none_or(|m| m.is_finite()));
            }
        }
        let random = Matrix3::from_iterator(raw.iter().flatten().copied().take(9));
        if let Ok(dec) = SvdDecomposer::new(Vector3::z()).decompose(&random, &desired, &current) {
            for m in &dec.candidates {
                prop_assert!(m.translation_over_depth.iter().all(|x| x.is_finite()));
            }
        }
    }
}

/// Every committed seed of the `control_step` fuzz target (its finds
/// included: `classic-2.5d-nan` gave an estimated Ẑ* of 0 and a NaN
/// screw), through every law: no panic, and every step that succeeds is
/// finite.
#[test]
fn the_control_step_fuzz_seeds_give_errors_or_finite_steps() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/control_step");
    let mut seeds = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let bytes = std::fs::read(&path).unwrap();
        if vsphere::testing::control_step_input(&bytes).is_some() {
            seeds += 1;
        }
        if let Err(failure) = vsphere::testing::check_control_step(&bytes) {
            panic!("{}: {failure}", path.display());
        }
    }
    assert!(seeds >= 8, "{seeds} seeds decoded");
}

/// A camera of `model` with parameters drawn from the ranges of real lenses
/// (`unit` values in [0, 1) pick each one), on a 1304 × 1022 image.
fn real_lens(model: usize, unit: [f64; 6]) -> vsphere::camera::Camera {
    use vsphere::camera::*;
    let lerp = |i: usize, lo: f64, hi: f64| lo + (hi - lo) * unit[i];
    let (width, height) = (1304, 1022);
    let (u0, v0) = (lerp(4, 640.0, 664.0), lerp(5, 500.0, 522.0));
    let config = match model {
        0 => CameraConfig::Unified(UnifiedParams {
            fu: lerp(0, 250.0, 1200.0),
            fv: lerp(0, 250.0, 1200.0) * 1.002,
            skew: 0.0,
            u0,
            v0,
            xi: lerp(1, 0.0, 1.8),
            width,
            height,
        }),
        1 => CameraConfig::UnifiedRadtan(UnifiedRadtanParams {
            fu: lerp(0, 300.0, 700.0),
            fv: lerp(0, 300.0, 700.0),
            skew: 0.0,
            u0,
            v0,
            xi: lerp(1, 0.5, 1.2),
            k1: lerp(2, -0.3, 0.1),
            k2: lerp(3, -0.02, 0.08),
            p1: 1e-3 * (unit[2] - 0.5),
            p2: 1e-3 * (unit[3] - 0.5),
            width,
            height,
        }),
        2 => CameraConfig::PinholeRadtan(PinholeRadtanParams {
            fu: lerp(0, 500.0, 1500.0),
            fv: lerp(0, 500.0, 1500.0),
            u0,
            v0,
            k1: lerp(1, -0.35, 0.1),
            k2: lerp(2, -0.05, 0.15),
            p1: 1e-3 * (unit[3] - 0.5),
            p2: 1e-3 * (unit[1] - 0.5),
            k3: lerp(3, -0.03, 0.01),
            width,
            height,
        }),
        3 => CameraConfig::KannalaBrandt(KannalaBrandtParams {
            fu: lerp(0, 250.0, 500.0),
            fv: lerp(0, 250.0, 500.0),
            u0,
            v0,
            k1: lerp(1, -0.05, 0.05),
            k2: lerp(2, -0.01, 0.01),
            k3: lerp(3, -0.002, 0.002),
            k4: 0.0,
            width,
            height,
        }),
        4 => CameraConfig::DoubleSphere(DoubleSphereParams {
            fu: lerp(0, 200.0, 450.0),
            fv: lerp(0, 200.0, 450.0),
            u0,
            v0,
            xi: lerp(1, -0.3, 0.3),
            alpha: lerp(2, 0.45, 0.7),
            width,
            height,
        }),
        _ => CameraConfig::Eucm(EucmParams {
            fu: lerp(0, 250.0, 500.0),
            fv: lerp(0, 250.0, 500.0),
            u0,
            v0,
            alpha: lerp(1, 0.4, 0.7),
            beta: lerp(2, 0.8, 1.3),
            width,
            height,
        }),
    };
    config.build().expect("real-lens parameters are valid")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// The conformance kit (round trips, Jacobians, no NaN) on every model
    /// over the parameter ranges of real lenses.
    #[test]
    fn every_model_passes_the_conformance_kit_over_real_lens_ranges(
        model in 0usize..6,
        unit in prop::array::uniform6(0.0f64..1.0),
    ) {
        let camera = real_lens(model, unit);
        vsphere::camera::conformance::check(camera.as_ref());
    }
}
