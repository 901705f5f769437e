//! `vsphere process`: velocities from an image sequence on disk, one row per frame.

use super::{interrupt_flag, progress_bar, Failure};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ProcessArgs {
    /// The camera's calibration, in any format vsphere reads (vsphere TOML,
    /// Kalibr camchain, OpenCV omnidir YAML, basalt JSON).
    #[arg(long, value_name = "CAL")]
    calib: PathBuf,
    /// The board file (datasets/boards/*.toml).
    #[arg(long, value_name = "BOARD")]
    board: PathBuf,
    /// The image taken at the desired pose.
    #[arg(long, value_name = "DESIRED.png")]
    desired: PathBuf,
    /// A folder of frames or a glob such as 'seq/*.png' (read in natural
    /// order), a video file (.mp4, .mkv, .avi, .mov, .webm), or a ROS 2
    /// recording (an .mcap file, or a rosbag2 folder with its
    /// metadata.yaml).
    #[arg(
        long,
        value_name = "DIR_OR_GLOB_OR_VIDEO",
        required_unless_present_any = ["stdin", "follow"],
        conflicts_with_all = ["stdin", "follow"]
    )]
    frames: Option<String>,
    /// With a recording: the image topic to read (sensor_msgs/msg/Image or
    /// CompressedImage); needed only when it has several.
    #[arg(long, value_name = "NAME", requires = "frames")]
    topic: Option<String>,
    /// Follow a folder instead: each new image as it is written (whole:
    /// renamed into the folder, or its size unchanged for 10 ms), until
    /// Ctrl-C or --idle-timeout.
    #[arg(long, value_name = "DIR", conflicts_with = "stdin")]
    follow: Option<PathBuf>,
    /// With --follow: stop after this many seconds without a new frame.
    #[arg(long, value_name = "S", requires = "follow")]
    idle_timeout: Option<f64>,
    /// Read raw frames from standard input instead (as `ffmpeg -f rawvideo`
    /// writes them), of --size pixels in --pixel-format; one JSON line a
    /// frame on standard output, each as soon as its frame is processed.
    #[arg(long, requires = "size")]
    stdin: bool,
    /// With --stdin: the frames' size, WIDTHxHEIGHT (the calibration's).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    size: Option<(u32, u32)>,
    /// With --stdin: the pixels' layout.
    #[arg(long, value_enum, default_value = "gray8")]
    pixel_format: PixelFormatArg,
    /// The output file: CSV, JSON lines with --jsonl, or a ROS 2 recording
    /// when it ends in .mcap (TwistStamped on /vsphere/cmd_vel, each frame's
    /// record as JSON on /vsphere/status); without it, JSON lines on
    /// standard output, flushed a frame at a time.
    #[arg(long, value_name = "OUT.csv|OUT.mcap")]
    out: Option<PathBuf>,
    /// The stages: a file with a [stages] table (a scenario file works) or
    /// with [detector], [control], … at the top; defaults as in `simulate`.
    #[arg(long, value_name = "STAGES.toml")]
    config: Option<PathBuf>,
    /// Write JSON lines instead of CSV.
    #[arg(long)]
    jsonl: bool,
    /// Also write a video of the run (.mp4, .avi or .mkv): every frame with
    /// the points seen, their desired positions and their trails drawn.
    #[arg(long, value_name = "RUN.mp4")]
    video: Option<PathBuf>,
    /// The video's frame rate.
    #[arg(long, value_name = "FPS", default_value_t = 10.0, requires = "video")]
    fps: f64,
}

/// `--pixel-format`.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PixelFormatArg {
    /// One byte of grey a pixel.
    Gray8,
    /// Three bytes, red, green, blue, a pixel (read as their luma).
    Rgb8,
}

fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("`{text}`: expected WIDTHxHEIGHT in pixels, e.g. 1304x1022");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

pub fn process(args: ProcessArgs) -> Result<ExitCode, Failure> {
    use vsphere::sequence::{self, FrameStatus};
    if let Some(s) = args.idle_timeout.filter(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!("--idle-timeout {s}: expected a finite number of seconds > 0"),
        });
    }
    let frames = match (&args.frames, &args.follow) {
        (Some(path), _) => {
            vsphere::source::Frames::from_arg(path, args.topic.clone()).map_err(|e| Failure {
                code: 2,
                error: e.into(),
            })?
        }
        (None, Some(dir)) => vsphere::source::Frames::Follow {
            dir: dir.clone(),
            idle_timeout: args.idle_timeout,
        },
        (None, None) => vsphere::source::Frames::Stdin {
            format: match args.pixel_format {
                PixelFormatArg::Gray8 => vsphere::source::stdin::PixelFormat::Gray8,
                PixelFormatArg::Rgb8 => vsphere::source::stdin::PixelFormat::Rgb8,
            },
            size: args.size.unwrap_or((0, 0)),
        },
    };
    let mut frames = sequence::Sequence::open(&sequence::SequenceInputs {
        calibration: args.calib.clone(),
        board: args.board.clone(),
        desired: args.desired.clone(),
        frames,
        stages: args.config.clone(),
        stop: Some(interrupt_flag()),
    })
    .map_err(|e| Failure {
        code: if e.is_usage() { 2 } else { 1 },
        error: e.into(),
    })?;
    if let Some(path) = &args.out {
        super::create_parent(path)?;
    }
    let mut out = vsphere::sink::open(args.out.as_deref(), args.jsonl)
        .map_err(|e| Failure::runtime(anyhow::Error::from(e)))?;
    let mut video = match &args.video {
        Some(path) => {
            super::create_parent(path)?;
            let sink = vsphere::sink::video::VideoSink::create(
                path,
                args.fps,
                frames.frame_size(),
                frames.desired_points(),
            );
            Some(sink.map_err(|e| Failure {
                code: 2,
                error: e.into(),
            })?)
        }
        None => None,
    };
    let target = out.target();
    let write_error = |e: &dyn std::fmt::Display| {
        Failure::runtime(anyhow::anyhow!(
            "{e}; the rows before it in {target} are complete"
        ))
    };
    // With the rows on standard output, the report goes to standard error.
    let report = |line: String| match args.out {
        Some(_) => println!("{line}"),
        None => eprintln!("{line}"),
    };
    let mut latencies_ms = Vec::new();
    let bar = match frames.len_hint() {
        Some(total) => progress_bar(total as u64, "frames"),
        None => indicatif::ProgressBar::hidden(),
    };
    let mut counts = std::collections::BTreeMap::<&str, usize>::new();
    let interrupt = interrupt_flag();
    let mut processed = 0;
    let mut dropped = (0, 0);
    let mut interrupted = false;
    loop {
        if interrupt.load(std::sync::atomic::Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let Some((result, image)) = frames.next_with_image() else {
            break;
        };
        processed += 1;
        // A whole row at a time, so an interrupted or failed run leaves valid rows.
        out.write(&result).map_err(|e| write_error(&e))?;
        latencies_ms.push(result.arrived.elapsed().as_secs_f64() * 1e3);
        if let Some(video) = &mut video {
            let e_norm = result.report.as_ref().map(|r| r.law.error.norm());
            let caption = match e_norm {
                Some(e) => format!(
                    "frame {} · {} · |e| = {e:.4}",
                    result.frame,
                    result.status.as_str()
                ),
                None => format!("frame {} · {}", result.frame, result.status.as_str()),
            };
            video
                .push(image.as_ref(), &result.seen, &caption)
                .map_err(|e| write_error(&e))?;
        }
        *counts.entry(result.status.as_str()).or_default() += 1;
        dropped.0 += result.dropped.duplicates;
        dropped.1 += result.dropped.unknown;
        bar.inc(1);
    }
    bar.finish_and_clear();
    out.finish().map_err(|e| write_error(&e))?;
    if let (Some(video), Some(path)) = (&mut video, &args.video) {
        video.finish().map_err(|e| write_error(&e))?;
        report(format!(
            "video: {} frames in {}",
            video.frames(),
            path.display()
        ));
    }
    let summary: Vec<String> = [
        FrameStatus::Ok,
        FrameStatus::Lost,
        FrameStatus::DegeneratePair,
        FrameStatus::Unreadable,
        FrameStatus::Failed,
    ]
    .iter()
    .map(|s| {
        format!(
            "{} {}",
            counts.get(s.as_str()).copied().unwrap_or(0),
            s.as_str()
        )
    })
    .collect();
    report(format!(
        "{} frames: {}; rows in {target}",
        processed,
        summary.join(", "),
    ));
    report(format!("detector: {}", frames.detector_settings()));
    let median = vsphere::finite::median(&latencies_ms);
    if let (Some(median), Some(p95)) = (median, vsphere::finite::p95(&latencies_ms)) {
        report(format!(
            "latency from a frame's arrival to its row: median {median:.2} ms, p95 {p95:.2} ms"
        ));
    }
    if dropped.0 + dropped.1 > 0 {
        eprintln!(
            "warning: {} detections were dropped for duplicated ids and {} for ids not on the board (columns dropped_duplicates, dropped_unknown)",
            dropped.0, dropped.1
        );
    }
    // Following a folder, Ctrl-C is how a run ends.
    if interrupted && args.follow.is_none() {
        return Err(Failure::runtime(anyhow::anyhow!(
            "interrupted after {processed} frames; the rows written are complete"
        )));
    }
    // A video, a stream or a recording cut mid-write.
    if let Some(why) = frames.cut_short() {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{why}; the rows written are complete"
        )));
    }
    if processed == 0 {
        return Err(Failure::runtime(match &args.frames {
            Some(frames) => anyhow::anyhow!("{frames}: no frame could be decoded"),
            None if args.follow.is_some() => {
                anyhow::anyhow!("no frame was written into the followed folder")
            }
            None => anyhow::anyhow!("standard input held no frame"),
        }));
    }
    Ok(ExitCode::SUCCESS)
}
