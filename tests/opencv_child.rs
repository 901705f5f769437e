//! `vsphere` runs OpenCV's videoio and ccalib in its helper
//! `vsphere-opencv` (`vsphere::opencv_child`): it does not load them
//! itself, and a helper that is missing, from another build, or failing
//! gives an error that says so, never a hang or a signal.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The shared libraries `program` loads, as `ldd` lists them.
fn loaded(program: &str) -> String {
    let out = Command::new("ldd")
        .arg(program)
        .output()
        .unwrap_or_else(|e| panic!("ldd {program}: {e}"));
    assert!(out.status.success(), "ldd {program}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn vsphere_does_not_load_opencv_videoio_or_ccalib_and_its_helper_does() {
    let helper = loaded(env!("CARGO_BIN_EXE_vsphere-opencv"));
    for module in ["libopencv_videoio", "libopencv_ccalib", "libavcodec"] {
        assert!(
            helper.contains(module),
            "the helper lacks {module}:\n{helper}"
        );
    }
    let ours = loaded(env!("CARGO_BIN_EXE_vsphere"));
    assert!(ours.contains("libopencv_calib3d"), "{ours}");
    for module in [
        "libopencv_videoio",
        "libopencv_ccalib",
        "libopencv_highgui",
        "libopencv_imgcodecs",
        "libavcodec",
        "libgdal",
    ] {
        assert!(!ours.contains(module), "vsphere loads {module}:\n{ours}");
    }
    let (n_ours, n_helper) = (ours.lines().count(), helper.lines().count());
    eprintln!("vsphere loads {n_ours} libraries, its helper {n_helper}");
    assert!(n_ours < 40 && n_helper > 150, "{n_ours}, {n_helper}");
}

/// A shell script standing in for the helper.
fn fake_helper(dir: &Path, script: &str) -> PathBuf {
    let path = dir.join("fake-helper");
    std::fs::write(&path, format!("#!/bin/sh\n{script}\n")).expect("write the script");
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    path
}

/// `vsphere simulate` of a short geometry run that writes a video, with
/// `VSPHERE_OPENCV` = `helper`.
fn simulate_video(dir: &Path, helper: &Path) -> (Option<i32>, String) {
    let scenario = common::root().join("datasets/scenarios/exp1-ideal.toml");
    let output = common::command(dir)
        .env("VSPHERE_OPENCV", helper)
        .args(["simulate", scenario.to_str().unwrap(), "--out", "run"])
        .args(["--set", "sim.max_iterations=5", "--video", "run.mkv"])
        .output()
        .expect("vsphere runs");
    assert_eq!(
        output.status.signal(),
        None,
        "vsphere was killed by a signal"
    );
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn a_missing_helper_is_named_with_how_to_get_it() {
    let dir = tempfile::tempdir().expect("a folder");
    let missing = dir.path().join("no-such-helper");
    let (code, stderr) = simulate_video(dir.path(), &missing);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("vsphere-opencv")
            && stderr.contains("VSPHERE_OPENCV")
            && stderr.contains("no-such-helper")
            && stderr.contains("cargo build --release"),
        "{stderr}"
    );
    // Reading a video needs it too.
    let video = dir.path().join("clip.mp4");
    std::fs::write(&video, b"frames").expect("write");
    let output = common::process_command(
        dir.path(),
        &common::root().join("datasets/sequences/exp1-perspective/desired.png"),
        video.to_str().unwrap(),
        &common::root().join("datasets/scenarios/exp1-images-ideal.toml"),
        &[],
    )
    .env("VSPHERE_OPENCV", &missing)
    .output()
    .expect("vsphere runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(matches!(output.status.code(), Some(1 | 2)), "{stderr}");
    assert!(
        stderr.contains("clip.mp4") && stderr.contains("VSPHERE_OPENCV"),
        "{stderr}"
    );
}

#[test]
fn a_helper_from_another_build_is_refused() {
    let dir = tempfile::tempdir().expect("a folder");
    let helper = fake_helper(
        dir.path(),
        "echo 'vsphere-opencv wire 0 vsphere 0.0.1'; cat >/dev/null",
    );
    let (code, stderr) = simulate_video(dir.path(), &helper);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("another build") && stderr.contains("wire 0"),
        "{stderr}"
    );
}

#[test]
fn a_helper_that_fails_while_encoding_is_reported_not_a_signal() {
    let dir = tempfile::tempdir().expect("a folder");
    let greeting = vsphere::opencv_child::wire::greeting();
    // It takes the first 1000 bytes of the first frame (a frame is 4 MB),
    // then stops with an error, its socket closed under the writer.
    let helper = fake_helper(
        dir.path(),
        &format!("echo '{greeting}'; echo ready; head -c 1000 >/dev/null; echo 'error the disk is full'; exit 1"),
    );
    let (code, stderr) = simulate_video(dir.path(), &helper);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("the disk is full") && stderr.contains("run.mkv"),
        "{stderr}"
    );
    // The run's other files are kept.
    assert!(dir.path().join("run/log.csv").is_file());
}
