//! Lift, sphere homography, decomposition and each control law on
//! arbitrary point sets: the bytes give ξ, f and, for each board point of
//! the desired and the current view, whether it is seen and its pixel
//! (`vsphere::testing::control_step_input`).
//! Oracle: no panic, and every step that succeeds is finite throughout.

#![no_main]

use libfuzzer_sys::fuzz_target;
use vsphere::control::ControlConfig;
use vsphere::pipeline::{Pipeline, StagesConfig};

fuzz_target!(|data: &[u8]| {
    let Some((camera, desired, current)) = vsphere::testing::control_step_input(data) else {
        return;
    };
    let board = vsphere::testing::paper_board();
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
