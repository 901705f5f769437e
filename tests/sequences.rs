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
    let config = root().join("datasets/scenarios/exp1-images-ideal.toml");
    common::process(dir, desired, frames, &config, extra)
}

/// The columns `names` of every row of a CSV text.
fn columns(csv: &str, names: &[&str]) -> Vec<Vec<String>> {
    let table = common::parse_table(csv);
    let idx: Vec<usize> = names.iter().map(|n| table.index(n)).collect();
    table
        .rows
        .iter()
        .map(|r| idx.iter().map(|&i| r[i].clone()).collect())
        .collect()
}

const VELOCITY: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];

#[test]
fn processing_saved_frames_reproduces_the_simulated_velocities() {
    let tmp = tempfile::tempdir().unwrap();
    let run = record(tmp.path());
    let frames = run.join("frames/0*.png");
    // The loop tracks its tags by default; processing a sequence does
    // only when asked, as here, to search the frames the same way.
    let config = tmp.path().join("tracked.toml");
    let text = std::fs::read_to_string(root().join("datasets/scenarios/exp1-images-ideal.toml"))
        .unwrap()
        .replace("[stages.detector]\n", "[stages.detector]\ntrack = true\n")
        .replace(
            "board = \"../",
            &format!("board = \"{}/datasets/", root().display()),
        )
        .replace(
            "calib = \"../../",
            &format!("calib = \"{}/", root().display()),
        );
    assert!(text.contains("track = true"));
    std::fs::write(&config, text).unwrap();
    let o = common::process(
        tmp.path(),
        &run.join("frames/desired.png"),
        frames.to_str().unwrap(),
        &config,
        &["--out", "v.csv"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("6 frames: 6 ok, 0 lost"));
    let csv = std::fs::read_to_string(tmp.path().join("v.csv")).unwrap();
    assert!(csv.starts_with("frame,t,status,tags,e0,e1,e2,e3,e4,e5,vx,vy,vz,wx,wy,wz"));
    let processed = common::parse_table(&csv).number_rows(&VELOCITY);
    let logged = common::read_table(&run.join("log.csv")).number_rows(&VELOCITY);
    assert_eq!(processed.len(), 6);
    // Same number of rows, every value finite and within 1e-12.
    vsphere::testing::assert_rows_close("processed against logged", &processed, &logged, 1e-12);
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
    let order: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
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
        let processed = common::read_table(&tmp.path().join("v.csv")).number_rows(&VELOCITY);
        let simulated = common::read_table(&dir.join("simulated.csv")).number_rows(&VELOCITY);
        assert_eq!(processed.len(), 40, "{folder}");
        vsphere::testing::assert_rows_close(folder, &processed, &simulated, 1e-9);
    }
}

/// A copy of `frame` with the region around tag `id` pasted again where the
/// board is not, so that the tag is seen twice.
fn with_tag_twice(frame: &Path, id: u32, out: &Path) {
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(frame.with_extension("json")).unwrap())
            .unwrap();
    let pixels: Vec<(f64, f64)> = truth["truth"]
        .as_object()
        .unwrap()
        .values()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect();
    let corners: Vec<(f64, f64)> = (0..4)
        .map(|k| {
            let p = &truth["truth"][format!("t{id}k{k}")];
            (p[0].as_f64().unwrap(), p[1].as_f64().unwrap())
        })
        .collect();
    let bbox = |ps: &[(f64, f64)], margin: f64| {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for &(x, y) in ps {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        (x0 - margin, y0 - margin, x1 + margin, y1 + margin)
    };
    let (tx0, ty0, tx1, ty1) = bbox(&corners, 12.0);
    let (bx0, by0, bx1, by1) = bbox(&pixels, 20.0);
    let mut image = image::open(frame).unwrap().to_luma8();
    let (w, h) = ((tx1 - tx0) as u32, (ty1 - ty0) as u32);
    let tag = image::imageops::crop_imm(&image, tx0 as u32, ty0 as u32, w, h).to_image();
    // The first image corner whose w × h box misses the board.
    let (iw, ih) = (image.width(), image.height());
    let spot = [
        (5, 5),
        (iw - w - 5, 5),
        (5, ih - h - 5),
        (iw - w - 5, ih - h - 5),
    ]
    .into_iter()
    .find(|&(x, y)| {
        let (x, y) = (x as f64, y as f64);
        x + w as f64 <= bx0 || x >= bx1 || y + h as f64 <= by0 || y >= by1
    })
    .expect("a free corner");
    image::imageops::replace(&mut image, &tag, spot.0 as i64, spot.1 as i64);
    image.save(out).unwrap();
}

#[test]
fn duplicated_and_unknown_ids_are_dropped_counted_and_warned() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = root().join("datasets/sequences/exp1-perspective");
    let frames = tmp.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    with_tag_twice(&seq.join("000001.png"), 7, &frames.join("f1.png"));
    // RGBA is converted like the other colour types.
    image::open(seq.join("000002.png"))
        .unwrap()
        .to_rgba8()
        .save(frames.join("f2.png"))
        .unwrap();
    let o = process(
        tmp.path(),
        &seq.join("desired.png"),
        frames.to_str().unwrap(),
        &["--out", "v.csv"],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains(
            "2 detections were dropped for duplicated ids and 0 for ids not on the board"
        ),
        "{stderr}"
    );
    let csv = std::fs::read_to_string(tmp.path().join("v.csv")).unwrap();
    let rows = columns(
        &csv,
        &["status", "tags", "dropped_duplicates", "dropped_unknown"],
    );
    // Both copies of tag 7 go; the other 8 tags still give velocities.
    assert_eq!(rows[0], ["ok", "8", "2", "0"]);
    assert_eq!(rows[1], ["ok", "9", "0", "0"]);

    // A board whose ids start at 1: tag 0 of the images is not on it.
    let board = std::fs::read_to_string(root().join("datasets/boards/paper-3x3.toml"))
        .unwrap()
        .replace("first_id = 0", "first_id = 1");
    assert!(board.contains("first_id = 1"), "{board}");
    let board_path = tmp.path().join("board.toml");
    std::fs::write(&board_path, board).unwrap();
    let calib = root().join("calib/paper-perspective.toml");
    let o = vsphere(
        &[
            "process",
            "--calib",
            calib.to_str().unwrap(),
            "--board",
            board_path.to_str().unwrap(),
            "--desired",
            seq.join("desired.png").to_str().unwrap(),
            "--frames",
            seq.join("00000[12].png").to_str().unwrap(),
            "--out",
            "u.csv",
        ],
        tmp.path(),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains(
            "0 detections were dropped for duplicated ids and 2 for ids not on the board"
        ),
        "{stderr}"
    );
    let csv = std::fs::read_to_string(tmp.path().join("u.csv")).unwrap();
    assert!(!csv.contains("NaN") && !csv.contains("inf"), "{csv}");
    for row in columns(&csv, &["tags", "dropped_unknown"]) {
        assert_eq!(row, ["8", "1"]);
    }
}

/// Regression: without `--config`, `process` lost 8 of exp2's 40 frames
/// (its 12 px tags vanish at the default decimate 2) and counted
/// `desired.png`, which sits in the same folder, as a frame. Now the
/// detector searches again at full resolution where tags are missing, says
/// so, and the desired image is not a frame.
#[test]
fn process_without_a_config_finds_the_small_tags_and_reports_its_settings() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = root().join("datasets/sequences/exp2-catadioptric");
    let o = vsphere(
        &[
            "process",
            "--calib",
            root()
                .join("calib/paper-catadioptric.toml")
                .to_str()
                .unwrap(),
            "--board",
            root()
                .join("datasets/boards/paper-3x3.toml")
                .to_str()
                .unwrap(),
            "--desired",
            dir.join("desired.png").to_str().unwrap(),
            "--frames",
            dir.to_str().unwrap(),
            "--out",
            "v.csv",
        ],
        tmp.path(),
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("40 frames: 40 ok, 0 lost"), "{stdout}");
    assert!(
        stdout.contains("detector: AprilTag decimate 2")
            && stdout.contains("searched again at decimate 1"),
        "{stdout}"
    );
}
