//! Every file parser on arbitrary text: scenario, board, stages and
//! calibration (vsphere TOML, Kalibr YAML, OpenCV FileStorage YAML, basalt
//! JSON, ROS camera_info YAML, found by content). Oracle: no panic, and
//! whatever loads is valid (every camera parameter finite and in its
//! model's range).

#![no_main]

use libfuzzer_sys::fuzz_target;
use std::io::Write;
use vsphere::camera::CentralCamera;

fuzz_target!(|data: &[u8]| {
    // The loaders read files: give them one in a private folder.
    thread_local! {
        static DIR: std::path::PathBuf = {
            let dir = std::env::temp_dir().join(format!("vsphere-fuzz-{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("temp folder");
            dir
        };
    }
    DIR.with(|dir| {
        let path = dir.join("input.toml");
        let mut file = std::fs::File::create(&path).expect("temp file");
        file.write_all(data).expect("temp file");
        drop(file);
        if let Ok(camera) = vsphere::config::load_calibration(&path) {
            for (p, v) in camera.parameters().iter().zip(camera.values()) {
                assert!(p.accepts(v), "{} = {v} in {camera:?}", p.name);
            }
            let _ = camera.size();
        }
        let _ = vsphere::config::load_board(&path);
        let _ = vsphere::config::load_stages(&path);
        if let Ok(scenario) = vsphere::config::Scenario::load(&path, &[]) {
            assert!(scenario.desired_depth.is_finite() && scenario.desired_depth > 0.0);
        }
    });
});
