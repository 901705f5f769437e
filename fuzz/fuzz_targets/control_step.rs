//! Lift, sphere homography, decomposition and each control law on
//! arbitrary point sets: the bytes give ξ, f and, for each board point of
//! the desired and the current view, whether it is seen and its pixel.
//! Oracle: no panic, and every step that succeeds is finite throughout.

#![no_main]

use libfuzzer_sys::fuzz_target;
use vsphere::camera::{UnifiedCamera, UnifiedParams};
use vsphere::control::ControlConfig;
use vsphere::observe::{ImagePoint, Observation};
use vsphere::pipeline::{Pipeline, StagesConfig};

fn take(data: &mut &[u8]) -> Option<f64> {
    let (head, tail) = data.split_first_chunk::<8>()?;
    *data = tail;
    Some(f64::from_le_bytes(*head))
}

fn observation(data: &mut &[u8], board: &vsphere::board::Board) -> Observation {
    let mut points = Vec::new();
    for p in board.points() {
        let Some((&flag, rest)) = data.split_first() else {
            break;
        };
        *data = rest;
        let (Some(u), Some(v)) = (take(data), take(data)) else {
            break;
        };
        if flag & 1 == 1 {
            points.push(ImagePoint {
                name: p.name,
                pixel: nalgebra::Point2::new(u, v),
            });
        }
    }
    Observation {
        points,
        ..Observation::default()
    }
}

fuzz_target!(|data: &[u8]| {
    let mut data = data;
    let (Some(xi), Some(f)) = (take(&mut data), take(&mut data)) else {
        return;
    };
    let Ok(camera) = UnifiedCamera::new(UnifiedParams {
        fu: f,
        fv: f,
        skew: 0.0,
        u0: 652.0,
        v0: 511.0,
        xi,
        width: 1304,
        height: 1022,
    }) else {
        return;
    };
    let board = vsphere::testing::paper_board();
    let desired = observation(&mut data, &board);
    let current = observation(&mut data, &board);
    for control in [
        ControlConfig::default(),
        ControlConfig::Pbvs(Default::default()),
        ControlConfig::Classic25d(Default::default()),
        ControlConfig::IbvsPoints(Default::default()),
        ControlConfig::IbvsSphere(Default::default()),
        ControlConfig::VirtualSphere2d(Default::default()),
    ] {
        let stages = StagesConfig {
            control,
            ..StagesConfig::default()
        };
        let Ok(pipeline) = Pipeline::new(&stages, camera, &board, &desired) else {
            continue;
        };
        if let Ok(report) = pipeline.step(&current) {
            let law = &report.law;
            assert!(
                report.homography.iter().all(|v| v.is_finite()),
                "{report:?}"
            );
            for v in law.features.iter().chain(&law.error).chain(&law.velocity) {
                assert!(v.is_finite(), "non-finite law output: {law:?}");
            }
            assert!(law.radius.is_none_or(f64::is_finite), "{law:?}");
        }
    }
});
