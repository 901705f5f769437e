//! `vsphere process --stdin`: raw frames written to its standard input by
//! this test, one at a time; each frame's JSON line must come out before
//! the next frame is written, with the velocities of the same frames read
//! from the PNG folder.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn sequence() -> PathBuf {
    common::root().join("datasets/sequences/exp1-perspective")
}

fn spawn(pixel_format: &str, size: &str) -> std::process::Child {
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
        .args(["--stdin", "--size", size, "--pixel-format", pixel_format])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vsphere starts")
}

fn frame(k: usize) -> image::GrayImage {
    image::open(sequence().join(format!("{k:06}.png")))
        .expect("a frame")
        .to_luma8()
}

#[test]
fn each_frame_s_row_comes_before_the_next_frame_is_written() {
    const FRAMES: usize = 6;
    let mut child = spawn("rgb8", "1304x1022");
    let mut stdin = child.stdin.take().expect("stdin");
    let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
    let simulated: Vec<Vec<f64>> = std::fs::read_to_string(sequence().join("simulated.csv"))
        .expect("simulated.csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().expect("a number")).collect())
        .collect();
    for (k, expected) in simulated.iter().take(FRAMES).enumerate() {
        // RGB, as a colour camera's driver would write it.
        let rgb = image::DynamicImage::ImageLuma8(frame(k)).to_rgb8();
        stdin.write_all(rgb.as_raw()).expect("a frame written");
        stdin.flush().expect("flushed");
        let mut line = String::new();
        assert!(
            stdout.read_line(&mut line).expect("a line") > 0,
            "no row for frame {k}"
        );
        let row: serde_json::Value = serde_json::from_str(&line).expect("JSON");
        assert_eq!(row["frame"], k.to_string());
        assert_eq!(row["status"], "ok", "{line}");
        let t = row["t"].as_f64().expect("t");
        assert!(t >= 0.0 && (k > 0 || t == 0.0), "frame {k}: t = {t}");
        // The simulator's velocities (columns vx..wz after iter, e0..e5).
        let screw: Vec<f64> = row["velocity"]
            .as_array()
            .expect("velocity")
            .iter()
            .map(|v| v.as_f64().expect("a number"))
            .collect();
        vsphere::testing::assert_rows_close(
            &format!("frame {k}"),
            &[screw],
            &[expected[7..13].to_vec()],
            1e-9,
        );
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
    let mut child = spawn("gray8", "1304x1022");
    drop(child.stdin.take());
    let output = child.wait_with_output().expect("vsphere ends");
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("standard input held no frame"));
    // One whole frame, then half of one.
    let mut child = spawn("gray8", "1304x1022");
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
        stderr.contains("standard input ended inside a frame"),
        "{stderr}"
    );
    // A size that is not the calibration's.
    let mut child = spawn("gray8", "640x480");
    drop(child.stdin.take());
    let output = child.wait_with_output().expect("vsphere ends");
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr)
        .contains("--size 640x480: the calibration is for 1304x1022"));
}
