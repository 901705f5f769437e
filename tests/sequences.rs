//! `vsphere process`: velocities from image sequences on disk, driven as a
//! user would, on frames written by `vsphere simulate --save-frames`.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;

use common::{root, vsphere};

/// Frames of 6 iterations of exp1-images-ideal in `dir/run`.
fn record(dir: &Path) -> PathBuf {
    let scenario = root().join("datasets/scenarios/exp1-images-ideal.toml");
    let run = dir.join("run");
    let o = vsphere(
        &[
            "simulate",
            scenario.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
            "--save-frames",
            "--set",
            "sim.max_iterations=6",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    run
}

fn process(dir: &Path, desired: &Path, frames: &str, extra: &[&str]) -> Output {
    let calib = root().join("calib/paper-perspective.toml");
    let board = root().join("datasets/boards/paper-3x3.toml");
    let config = root().join("datasets/scenarios/exp1-images-ideal.toml");
    let mut args = vec![
        "process",
        "--calib",
        calib.to_str().unwrap(),
        "--board",
        board.to_str().unwrap(),
        "--desired",
        desired.to_str().unwrap(),
        "--frames",
        frames,
        "--config",
        config.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    vsphere(&args, dir)
}

fn columns(csv: &str, names: &[&str]) -> Vec<Vec<String>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let idx: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == n).unwrap())
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            idx.iter().map(|&i| f[i].to_string()).collect()
        })
        .collect()
}

const VELOCITY: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];

#[test]
fn processing_saved_frames_reproduces_the_simulated_velocities() {
    let tmp = tempfile::tempdir().unwrap();
    let run = record(tmp.path());
    let frames = run.join("frames/0*.png");
    let o = process(
        tmp.path(),
        &run.join("frames/desired.png"),
        frames.to_str().unwrap(),
        &["--out", "v.csv"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("6 frames: 6 ok, 0 lost"));
    let csv = std::fs::read_to_string(tmp.path().join("v.csv")).unwrap();
    assert!(csv.starts_with("frame,status,tags,e0,e1,e2,e3,e4,e5,vx,vy,vz,wx,wy,wz"));
    let processed = columns(&csv, &VELOCITY);
    let logged = columns(
        &std::fs::read_to_string(run.join("log.csv")).unwrap(),
        &VELOCITY,
    );
    assert_eq!(processed.len(), 6);
    for (k, (a, b)) in processed.iter().zip(&logged).enumerate() {
        for (x, y) in a.iter().zip(b) {
            let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
            assert!((x - y).abs() <= 1e-12, "frame {k}: {x} vs {y}");
        }
    }
}

#[test]
fn bad_frames_become_rows_and_the_run_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let run = record(tmp.path());
    let seq = tmp.path().join("seq");
    std::fs::create_dir(&seq).unwrap();
    let good = run.join("frames/000001.png");
    std::fs::copy(&good, seq.join("f1.png")).unwrap();
    std::fs::write(seq.join("f2.png"), b"this is not a png").unwrap();
    std::fs::write(seq.join("f3.png"), b"").unwrap();
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(seq.join("f4.png"), &bytes[..bytes.len() / 2]).unwrap();
    // Colour and 16-bit versions of a good frame are converted, not rejected.
    let grey = image::open(&good).unwrap().to_luma8();
    image::DynamicImage::ImageLuma8(grey.clone())
        .to_rgb8()
        .save(seq.join("f5.png"))
        .unwrap();
    image::DynamicImage::ImageLuma8(grey.clone())
        .to_luma16()
        .save(seq.join("f6.png"))
        .unwrap();
    // A frame of another size.
    image::imageops::crop_imm(&grey, 0, 0, 640, 480)
        .to_image()
        .save(seq.join("f7.png"))
        .unwrap();
    // f10 sorts after f7 in natural order.
    std::fs::copy(&good, seq.join("f10.png")).unwrap();

    let o = process(
        tmp.path(),
        &run.join("frames/desired.png"),
        seq.to_str().unwrap(),
        &["--out", "v.csv"],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("8 frames: 4 ok, 0 lost, 0 degenerate-pair, 4 unreadable"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(tmp.path().join("v.csv")).unwrap();
    assert!(!csv.contains("NaN") && !csv.contains("inf"));
    let rows = columns(&csv, &["frame", "status", "vx"]);
    let order: Vec<&str> = rows.iter().map(|r| r[0].trim_matches('"')).collect();
    assert_eq!(
        order,
        ["f1.png", "f2.png", "f3.png", "f4.png", "f5.png", "f6.png", "f7.png", "f10.png"]
    );
    let status: Vec<&str> = rows.iter().map(|r| r[1].as_str()).collect();
    assert_eq!(
        status,
        [
            "ok",
            "unreadable",
            "unreadable",
            "unreadable",
            "ok",
            "ok",
            "unreadable",
            "ok"
        ]
    );
    // Converted frames give the grey frame's velocity exactly.
    assert_eq!(rows[4][2], rows[0][2]);
    assert_eq!(rows[5][2], rows[0][2]);
    assert!(
        csv.contains("640×480 px but the calibration is for 1304×1022 px"),
        "{csv}"
    );

    let o = process(
        tmp.path(),
        &run.join("frames/desired.png"),
        seq.to_str().unwrap(),
        &["--out", "v.jsonl", "--jsonl"],
    );
    assert!(o.status.success());
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(tmp.path().join("v.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 8);
    assert_eq!(lines[0]["status"], "ok");
    assert_eq!(lines[0]["velocity"].as_array().unwrap().len(), 6);
    assert!(lines[1]["message"].as_str().unwrap().contains("f2.png"));
}

#[test]
fn unusable_inputs_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let run = record(tmp.path());
    let desired = run.join("frames/desired.png");
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = process(
        tmp.path(),
        &desired,
        empty.to_str().unwrap(),
        &["--out", "v.csv"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no frames found"));
    let o = process(tmp.path(), &desired, "nothing/*.png", &["--out", "v.csv"]);
    assert_eq!(o.status.code(), Some(2));

    // A desired image without tags names how many points were seen.
    let blank = tmp.path().join("blank.png");
    image::GrayImage::from_pixel(1304, 1022, image::Luma([128]))
        .save(&blank)
        .unwrap();
    let frames = run.join("frames/0*.png");
    let o = process(
        tmp.path(),
        &blank,
        frames.to_str().unwrap(),
        &["--out", "v.csv"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("blank.png") && err.contains("0 board points"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}

#[test]
fn committed_sequences_give_back_their_simulated_velocities() {
    for (folder, calib, scenario) in [
        ("exp1-perspective", "paper-perspective", "exp1-images-ideal"),
        (
            "exp2-catadioptric",
            "paper-catadioptric",
            "exp2-images-ideal",
        ),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = root().join("datasets/sequences").join(folder);
        let frames = dir.join("0*.png");
        let o = vsphere(
            &[
                "process",
                "--calib",
                root().join(format!("calib/{calib}.toml")).to_str().unwrap(),
                "--board",
                root()
                    .join("datasets/boards/paper-3x3.toml")
                    .to_str()
                    .unwrap(),
                "--desired",
                dir.join("desired.png").to_str().unwrap(),
                "--frames",
                frames.to_str().unwrap(),
                "--config",
                root()
                    .join(format!("datasets/scenarios/{scenario}.toml"))
                    .to_str()
                    .unwrap(),
                "--out",
                "v.csv",
            ],
            tmp.path(),
        );
        assert!(
            o.status.success(),
            "{folder}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let processed = columns(
            &std::fs::read_to_string(tmp.path().join("v.csv")).unwrap(),
            &VELOCITY,
        );
        let simulated = columns(
            &std::fs::read_to_string(dir.join("simulated.csv")).unwrap(),
            &VELOCITY,
        );
        assert_eq!(processed.len(), 40, "{folder}");
        assert_eq!(simulated.len(), 40, "{folder}");
        for (k, (a, b)) in processed.iter().zip(&simulated).enumerate() {
            for (x, y) in a.iter().zip(b) {
                let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
                assert!((x - y).abs() <= 1e-9, "{folder} frame {k}: {x} vs {y}");
            }
        }
    }
}
