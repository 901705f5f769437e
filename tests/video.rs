//! `vsphere process --frames VIDEO`: videos written here by OpenCV's
//! VideoWriter (an encoder independent of vsphere's reader) from the
//! committed PNG sequence, read back through videoio.

mod common;

use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::videoio::VideoWriter;
use std::path::{Path, PathBuf};

const FPS: f64 = 10.0;

fn sequence() -> PathBuf {
    common::root().join("datasets/sequences/exp1-perspective")
}

/// The sequence's frames 000000.png … in order.
fn frames() -> Vec<PathBuf> {
    let mut frames: Vec<PathBuf> = std::fs::read_dir(sequence())
        .expect("the sequence")
        .map(|e| e.expect("an entry").path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "png")
                && p.file_stem().is_some_and(|s| s != "desired")
        })
        .collect();
    frames.sort();
    assert_eq!(frames.len(), 40);
    frames
}

/// The grey PNG at `path` as a BGR Mat, as a camera driver hands frames
/// to VideoWriter.
fn bgr(path: &Path) -> Mat {
    let grey = image::open(path).expect("a frame").to_luma8();
    let (w, h) = grey.dimensions();
    let grey = Mat::new_rows_cols_with_data(h as i32, w as i32, grey.as_raw()).expect("a Mat");
    let mut bgr = Mat::default();
    opencv::imgproc::cvt_color_def(&grey, &mut bgr, opencv::imgproc::COLOR_GRAY2BGR)
        .expect("grey to BGR");
    bgr
}

/// Write the frames as a video with `codec` (a FOURCC) at `FPS`.
fn write_video(path: &Path, codec: [char; 4]) {
    let frames = frames();
    let first = bgr(&frames[0]);
    let size = Size::new(first.cols(), first.rows());
    let fourcc = VideoWriter::fourcc(codec[0], codec[1], codec[2], codec[3]).expect("fourcc");
    let mut writer = VideoWriter::new(path.as_os_str(), fourcc, FPS, size, true).expect("a writer");
    assert!(
        writer.is_opened().expect("is_opened"),
        "{codec:?} is not available"
    );
    for frame in &frames {
        writer.write(&bgr(frame)).expect("a frame");
    }
    writer.release().expect("release");
}

fn process(frames: &str, out: &Path, cwd: &Path) -> std::process::Output {
    let config = common::root().join("datasets/scenarios/exp1-images-ideal.toml");
    common::process(
        cwd,
        &sequence().join("desired.png"),
        frames,
        &config,
        &["--out", out.to_str().unwrap()],
    )
}

fn rows(path: &Path) -> Vec<vsphere::sequence::FrameRow> {
    vsphere::rows::read_csv(path).expect("the rows read back")
}

fn screw(row: &vsphere::sequence::FrameRow) -> [f64; 6] {
    [row.vx, row.vy, row.vz, row.wx, row.wy, row.wz].map(|v| v.expect("a velocity"))
}

#[test]
fn a_lossless_video_gives_the_folders_velocities_and_the_containers_times() {
    let dir = tempfile::tempdir().expect("a folder");
    let video = dir.path().join("exp1.mkv");
    write_video(&video, ['F', 'F', 'V', '1']);
    let (from_video, from_folder) = (dir.path().join("video.csv"), dir.path().join("folder.csv"));
    let output = process(video.to_str().unwrap(), &from_video, dir.path());
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let output = process(sequence().to_str().unwrap(), &from_folder, dir.path());
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let (video_rows, folder_rows) = (rows(&from_video), rows(&from_folder));
    assert_eq!(video_rows.len(), 40);
    assert_eq!(folder_rows.len(), 40);
    for (k, (v, f)) in video_rows.iter().zip(&folder_rows).enumerate() {
        assert_eq!(v.frame, k.to_string());
        assert_eq!((v.status.as_str(), f.status.as_str()), ("ok", "ok"));
        let t = v.t.expect("a time stamp");
        assert!((t - k as f64 / FPS).abs() < 1e-6, "frame {k}: t = {t}");
        assert!(
            f.t.is_some_and(|t| t > 1.0e9),
            "a folder's t is a file time"
        );
        vsphere::testing::assert_rows_close(&format!("frame {k}"), &[screw(v)], &[screw(f)], 1e-9);
    }
}

#[test]
fn a_lossy_video_gives_the_folders_velocities_to_its_compression() {
    let dir = tempfile::tempdir().expect("a folder");
    let video = dir.path().join("exp1.avi");
    write_video(&video, ['M', 'J', 'P', 'G']);
    let (from_video, from_folder) = (dir.path().join("video.csv"), dir.path().join("folder.csv"));
    assert!(process(video.to_str().unwrap(), &from_video, dir.path())
        .status
        .success());
    assert!(
        process(sequence().to_str().unwrap(), &from_folder, dir.path())
            .status
            .success()
    );
    let (video_rows, folder_rows) = (rows(&from_video), rows(&from_folder));
    assert_eq!(video_rows.len(), 40);
    let mut worst = 0.0_f64;
    for (v, f) in video_rows.iter().zip(&folder_rows) {
        assert_eq!(v.status, "ok");
        for (a, b) in screw(v).iter().zip(screw(f)) {
            worst = worst.max((a - b).abs());
        }
    }
    eprintln!("MJPEG: the largest velocity difference is {worst:.2e}");
    assert!(
        worst.is_finite() && worst < TOLERANCE,
        "MJPEG: off by {worst:.2e}"
    );
}

/// The largest velocity difference MJPEG's compression may make (m/s or
/// rad/s; the screws here reach 0.3): measured 2.7e-4 with Debian's
/// OpenCV 4.6 and FFmpeg 5.1 at their default quality.
const TOLERANCE: f64 = 2e-3;

#[test]
fn a_truncated_video_keeps_its_rows_and_fails_and_a_non_video_is_refused() {
    let dir = tempfile::tempdir().expect("a folder");
    let video = dir.path().join("exp1.avi");
    write_video(&video, ['M', 'J', 'P', 'G']);
    let bytes = std::fs::read(&video).expect("the video");
    let cut = dir.path().join("cut.avi");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let out = dir.path().join("cut.csv");
    let output = process(cut.to_str().unwrap(), &out, dir.path());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("the frames end after") && stderr.contains("of the 40 announced"),
        "{stderr}"
    );
    let kept = rows(&out);
    eprintln!("the cut video gave {} rows", kept.len());
    assert!(!kept.is_empty() && kept.len() < 40, "{} rows", kept.len());
    assert!(kept.iter().all(|r| r.status == "ok"));
    // An MP4 cut in half has lost its index (the moov box, written last):
    // nothing can be decoded, and the error names the file.
    let mp4 = dir.path().join("exp1.mp4");
    write_video(&mp4, ['m', 'p', '4', 'v']);
    let bytes = std::fs::read(&mp4).expect("the video");
    let cut = dir.path().join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let output = process(
        cut.to_str().unwrap(),
        &dir.path().join("cut-mp4.csv"),
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    eprintln!("cut MP4: exit {:?}: {stderr}", output.status.code());
    assert!(matches!(output.status.code(), Some(1 | 2)), "{stderr}");
    assert!(stderr.contains("cut.mp4"), "{stderr}");
    let fake = dir.path().join("fake.mp4");
    std::fs::write(&fake, b"not a video at all").expect("write");
    let output = process(
        fake.to_str().unwrap(),
        &dir.path().join("fake.csv"),
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("fake.mp4") && stderr.contains("cannot open"),
        "{stderr}"
    );
}

/// Every frame of the video at `path`, as OpenCV decodes it (BGR).
fn decoded_frames(path: &Path) -> Vec<Mat> {
    let mut capture =
        opencv::videoio::VideoCapture::from_file(path.as_os_str(), opencv::videoio::CAP_ANY)
            .expect("a capture");
    assert!(
        capture.is_opened().expect("is_opened"),
        "{}",
        path.display()
    );
    let mut frames = Vec::new();
    loop {
        let mut frame = Mat::default();
        if !capture.read(&mut frame).expect("read") || frame.empty() {
            return frames;
        }
        frames.push(frame);
    }
}

/// Whether some pixel within 2 px of (u, v) is strongly `colour` ("red",
/// "green" or "white").
fn near(frame: &Mat, u: f64, v: f64, colour: &str) -> bool {
    let (u, v) = (u.round() as i32, v.round() as i32);
    (-2..=2).any(|dv| {
        (-2..=2).any(|du| {
            let Ok(p) = frame.at_2d::<opencv::core::Vec3b>(v + dv, u + du) else {
                return false;
            };
            let (b, g, r) = (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]));
            match colour {
                "red" => r > 150 && r > g + 80 && r > b + 80,
                "green" => g > 100 && g > r + 50 && g > b + 30,
                _ => r > 230 && g > 230 && b > 230,
            }
        })
    })
}

/// `simulate --video` of a geometry run, decoded by OpenCV: one frame per
/// iteration, the points of `points.csv` drawn in red where they were at
/// that iteration, the desired ones in green, on white.
#[test]
fn a_geometry_runs_video_draws_each_iterations_points_where_they_were() {
    let dir = tempfile::tempdir().expect("a folder");
    let scenario = common::root().join("datasets/scenarios/exp1-ideal.toml");
    let video = dir.path().join("run.mkv");
    let output = common::vsphere(
        &[
            "simulate",
            scenario.to_str().unwrap(),
            "--out",
            "run",
            "--set",
            "sim.max_iterations=30",
            "--video",
            video.to_str().unwrap(),
            "--fps",
            "12",
        ],
        dir.path(),
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let frames = decoded_frames(&video);
    assert_eq!(frames.len(), 30);
    let size = (frames[0].cols(), frames[0].rows());
    assert_eq!(size, (1304, 1022));
    let points = std::fs::read_to_string(dir.path().join("run/points.csv")).expect("points.csv");
    let mut checked = 0;
    for line in points.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (iteration, u, v): (usize, f64, f64) = (
            f[0].parse().unwrap(),
            f[2].parse().unwrap(),
            f[3].parse().unwrap(),
        );
        if iteration == 0 || iteration == 29 {
            assert!(
                near(&frames[iteration], u, v, "red"),
                "iteration {iteration}: ({u}, {v}) is not drawn"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 2 * 45);
    // Nothing drawn in the bottom-left corner: the blank frame.
    assert!(near(&frames[0], 4.0, 1017.0, "white"));
    // The desired points' rings: around the last iteration's points, which
    // are still off the goal by a few pixels, some green shows.
    let green = (0..1304)
        .step_by(2)
        .flat_map(|u| (0..1022).step_by(2).map(move |v| (u, v)))
        .filter(|(u, v)| near(&frames[29], f64::from(*u), f64::from(*v), "green"))
        .count();
    assert!(green > 100, "{green} green pixels");
}

/// `process` of the committed sequence with `--video VIDEO` and `extra`.
fn process_with_video(
    dir: &Path,
    out: &Path,
    video: &Path,
    extra: &[&str],
) -> std::process::Output {
    let video_args = [
        "--out",
        out.to_str().unwrap(),
        "--video",
        video.to_str().unwrap(),
    ];
    common::process(
        dir,
        &sequence().join("desired.png"),
        sequence().to_str().unwrap(),
        &common::root().join("datasets/scenarios/exp1-images-ideal.toml"),
        &[&video_args[..], extra].concat(),
    )
}

/// `process --video`: one frame per processed frame, the sequence's own
/// image behind the marks.
#[test]
fn a_processed_sequences_video_has_a_frame_per_row_over_its_images() {
    let dir = tempfile::tempdir().expect("a folder");
    let (out, video) = (dir.path().join("rows.csv"), dir.path().join("run.avi"));
    let output = process_with_video(dir.path(), &out, &video, &[]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("video: 40 frames in"), "{stdout}");
    let decoded = decoded_frames(&video);
    assert_eq!(decoded.len(), rows(&out).len());
    // The first frame's bottom-right corner is the image's own grey, not
    // white: the sequence's image is behind the marks.
    let first = image::open(&frames()[0]).expect("a frame").to_luma8();
    let p = decoded[0]
        .at_2d::<opencv::core::Vec3b>(1000, 1290)
        .expect("a pixel");
    let grey = i32::from(first.get_pixel(1290, 1000)[0]);
    assert!((i32::from(p[1]) - grey).abs() < 12, "{p:?} against {grey}");
    // A bad ending or rate is a usage error.
    for (name, fps, message) in [
        ("run.gif", "10", "a video ends in one of"),
        ("run.mp4", "0", "--fps 0"),
    ] {
        let output = process_with_video(dir.path(), &out, &dir.path().join(name), &["--fps", fps]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(message), "{stderr}");
    }
}
