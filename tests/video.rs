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
