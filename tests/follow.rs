//! `vsphere process --follow DIR`: this test writes frames into a folder
//! one at a time (renamed into place, or written in place) and reads each
//! frame's row before it writes the next; the run ends on --idle-timeout,
//! or on Ctrl-C.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn sequence() -> PathBuf {
    common::root().join("datasets/sequences/exp1-perspective")
}

fn spawn(dir: &Path, extra: &[&str]) -> std::process::Child {
    let root = common::root();
    Command::new(env!("CARGO_BIN_EXE_vsphere"))
        .arg("process")
        .arg("--calib")
        .arg(root.join("calib/paper-perspective.toml"))
        .arg("--board")
        .arg(root.join("datasets/boards/paper-3x3.toml"))
        .arg("--desired")
        .arg(sequence().join("desired.png"))
        .arg("--config")
        .arg(root.join("datasets/scenarios/exp1-images-ideal.toml"))
        .arg("--follow")
        .arg(dir)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vsphere starts")
}

fn simulated() -> Vec<Vec<f64>> {
    std::fs::read_to_string(sequence().join("simulated.csv"))
        .expect("simulated.csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().expect("a number")).collect())
        .collect()
}

#[test]
fn frames_written_one_at_a_time_each_get_their_row_before_the_next() {
    const FRAMES: usize = 4;
    let dir = tempfile::tempdir().expect("a folder");
    let mut child = spawn(dir.path(), &["--idle-timeout", "1"]);
    let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
    for (k, expected) in simulated().iter().take(FRAMES).enumerate() {
        let name = format!("{k:06}.png");
        let bytes = std::fs::read(sequence().join(&name)).expect("a frame");
        if k % 2 == 0 {
            // Written aside, then renamed into place.
            let part = dir.path().join(format!("{name}.part"));
            std::fs::write(&part, &bytes).expect("write");
            std::fs::rename(&part, dir.path().join(&name)).expect("rename");
        } else {
            std::fs::write(dir.path().join(&name), &bytes).expect("write");
        }
        let mut line = String::new();
        assert!(
            stdout.read_line(&mut line).expect("a line") > 0,
            "no row for {name}"
        );
        let row: serde_json::Value = serde_json::from_str(&line).expect("JSON");
        assert_eq!(
            (row["frame"].as_str(), row["status"].as_str()),
            (Some(name.as_str()), Some("ok")),
            "{line}"
        );
        let screw: Vec<f64> = row["velocity"]
            .as_array()
            .expect("velocity")
            .iter()
            .map(|v| v.as_f64().expect("a number"))
            .collect();
        vsphere::testing::assert_rows_close(&name, &[screw], &[expected[7..13].to_vec()], 1e-9);
    }
    let clock = std::time::Instant::now();
    let output = child.wait_with_output().expect("vsphere ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(
        clock.elapsed().as_secs_f64() < 5.0,
        "the idle timeout ended the run"
    );
    assert!(
        stderr.contains(&format!("{FRAMES} frames: {FRAMES} ok")),
        "{stderr}"
    );
}

#[cfg(unix)]
#[test]
fn ctrl_c_ends_a_follow_with_its_rows_and_a_missing_folder_is_refused() {
    let dir = tempfile::tempdir().expect("a folder");
    std::fs::copy(sequence().join("000000.png"), dir.path().join("000000.png")).expect("copy");
    let mut child = spawn(dir.path(), &[]);
    let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    assert!(stdout.read_line(&mut line).expect("a line") > 0);
    // SAFETY: a signal to the child this test started.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let output = child.wait_with_output().expect("vsphere ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(stderr.contains("1 frames: 1 ok"), "{stderr}");
    let output = spawn(&dir.path().join("missing"), &["--idle-timeout", "1"])
        .wait_with_output()
        .expect("vsphere ends");
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("missing"));
}
