//! Live input to `vsphere process`: raw frames on standard input
//! (`--stdin`) and images written into a followed folder (`--follow`).
//! This test writes frames one at a time and reads each frame's JSON line
//! before it writes the next; the velocities must be the simulator's for
//! the same frames.

mod common;

use std::ffi::OsStr;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn sequence() -> PathBuf {
    common::root().join("datasets/sequences/exp1-perspective")
}

/// `vsphere process` on exp1's camera, board, desired image and stages,
/// with the source arguments `source`, its pipes open.
fn spawn(source: &[&OsStr]) -> std::process::Child {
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
        .args(source)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vsphere starts")
}

fn stdin_process(pixel_format: &str, size: &str) -> std::process::Child {
    spawn(&["--stdin", "--size", size, "--pixel-format", pixel_format].map(OsStr::new))
}

fn follow_process(dir: &Path, extra: &[&str]) -> std::process::Child {
    let mut args = vec![OsStr::new("--follow"), dir.as_os_str()];
    args.extend(extra.iter().map(OsStr::new));
    spawn(&args)
}

/// The simulator's screws (vx..wz) for the sequence (`simulated.csv`).
fn simulated() -> Vec<Vec<f64>> {
    common::read_table(&sequence().join("simulated.csv"))
        .number_rows(&["vx", "vy", "vz", "wx", "wy", "wz"])
}

/// Read one JSON row; check its frame name, its status `ok` and its screw
/// against the simulator's `expected`.
fn expect_row(stdout: &mut impl BufRead, name: &str, expected: &[f64]) -> serde_json::Value {
    let mut line = String::new();
    assert!(
        stdout.read_line(&mut line).expect("a line") > 0,
        "no row for {name}"
    );
    let row: serde_json::Value = serde_json::from_str(&line).expect("JSON");
    assert_eq!(row["frame"], name, "{line}");
    assert_eq!(row["status"], "ok", "{line}");
    let screw: Vec<f64> = row["velocity"]
        .as_array()
        .expect("velocity")
        .iter()
        .map(|v| v.as_f64().expect("a number"))
        .collect();
    vsphere::testing::assert_rows_close(name, &[screw], &[expected.to_vec()], 1e-9);
    row
}

fn frame(k: usize) -> image::GrayImage {
    image::open(sequence().join(format!("{k:06}.png")))
        .expect("a frame")
        .to_luma8()
}

#[test]
fn each_frame_s_row_comes_before_the_next_frame_is_written() {
    const FRAMES: usize = 6;
    let mut child = stdin_process("rgb8", "1304x1022");
    let mut stdin = child.stdin.take().expect("stdin");
    let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
    let simulated = simulated();
    for (k, expected) in simulated.iter().take(FRAMES).enumerate() {
        // RGB, as a colour camera's driver would write it.
        let rgb = image::DynamicImage::ImageLuma8(frame(k)).to_rgb8();
        stdin.write_all(rgb.as_raw()).expect("a frame written");
        stdin.flush().expect("flushed");
        let row = expect_row(&mut stdout, &k.to_string(), expected);
        let t = row["t"].as_f64().expect("t");
        assert!(t >= 0.0 && (k > 0 || t == 0.0), "frame {k}: t = {t}");
    }
    drop(stdin);
    let output = child.wait_with_output().expect("vsphere ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(output.stdout.is_empty(), "nothing after the last row");
    assert!(
        stderr.contains(&format!("{FRAMES} frames: {FRAMES} ok")),
        "{stderr}"
    );
    assert!(
        stderr.contains("latency from a frame's arrival to its row: median"),
        "{stderr}"
    );
}

#[test]
fn empty_short_and_missized_input_are_clear_errors() {
    // Nothing at all.
    let mut child = stdin_process("gray8", "1304x1022");
    drop(child.stdin.take());
    let output = child.wait_with_output().expect("vsphere ends");
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("standard input held no frame"));
    // One whole frame, then half of one.
    let mut child = stdin_process("gray8", "1304x1022");
    let mut stdin = child.stdin.take().expect("stdin");
    let image = frame(0);
    stdin.write_all(image.as_raw()).expect("a frame");
    stdin
        .write_all(&image.as_raw()[..1000])
        .expect("part of one");
    drop(stdin);
    let output = child.wait_with_output().expect("vsphere ends");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr),
    );
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    let rows: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["status"], "ok");
    assert_eq!(rows[1]["status"], "unreadable");
    let message = rows[1]["message"].as_str().expect("a message");
    assert!(
        message.contains("ended 1000 bytes into frame 1, which needs 1332688"),
        "{message}"
    );
    assert!(
        stderr.contains("standard input ended inside frame 1; the rows written are complete"),
        "{stderr}"
    );
    // A size that is not the calibration's.
    let mut child = stdin_process("gray8", "640x480");
    drop(child.stdin.take());
    let output = child.wait_with_output().expect("vsphere ends");
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr)
        .contains("--size 640x480: the calibration is for 1304x1022"));
}

#[test]
fn frames_written_one_at_a_time_each_get_their_row_before_the_next() {
    const FRAMES: usize = 4;
    let dir = tempfile::tempdir().expect("a folder");
    let mut child = follow_process(dir.path(), &["--idle-timeout", "1"]);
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
        expect_row(&mut stdout, &name, expected);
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
    let mut child = follow_process(dir.path(), &[]);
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
    let output = follow_process(&dir.path().join("missing"), &["--idle-timeout", "1"])
        .wait_with_output()
        .expect("vsphere ends");
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("missing"));
}
