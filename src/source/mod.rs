//! Stage `source`: where the frames of `vsphere process` come from, one
//! file per kind. A source hands out frames in order, each with its name
//! (the `frame` column), its time stamp in seconds (the `t` column) and its
//! image, or why it could not be read; the stages never see which kind it
//! is.
//!
//! | kind | `--frames` | `frame` | `t` |
//! |---|---|---|---|
//! | [`folder`] | a folder of images, or a glob | the file name | the file's modification time (s since the Unix epoch) |
//! | [`video`] | a video file (`.mp4`, `.mkv`, `.avi`, `.mov`, `.webm`) | the frame index | the container's presentation time (s from the start) |
//! | [`mcap`] | a ROS 2 recording: an `.mcap` file or a rosbag2 folder (`--topic`) | the message's index on the topic | its `header.stamp` (s since the Unix epoch, to the ns) |
//! | [`stdin`] | raw frames on standard input (`--stdin`) | the frame index | its arrival (s after the first frame's) |
//! | [`follow`] | a folder's new images as they are written (`--follow`) | the file name | the file's modification time |

pub mod folder;
pub mod follow;
pub mod mcap;
pub mod stdin;
pub mod video;

use crate::render::GrayImage;
use crate::sequence::SequenceError;
use std::path::Path;

/// One frame of a source.
#[derive(Debug)]
pub struct SourceFrame {
    /// Its name in the output: a file name, or a frame index.
    pub name: String,
    /// Its time stamp, when the source has one.
    pub stamp: Option<Stamp>,
    /// The camera's frame, when the source names it (a ROS header's
    /// `frame_id`).
    pub frame_id: Option<String>,
    /// When it was read, for the latency from arrival to output.
    pub arrived: std::time::Instant,
    /// The image, 8-bit grey, or why it could not be read.
    pub image: Result<GrayImage, SequenceError>,
}

/// A time stamp: whole seconds and nanoseconds, kept exact (a ROS
/// `header.stamp` survives a run unchanged); [`Stamp::seconds`] is the `t`
/// column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Stamp {
    /// Seconds (since the Unix epoch, or since the source's start).
    pub sec: i64,
    /// Nanoseconds, in [0, 10⁹).
    pub nanosec: u32,
}

impl Stamp {
    /// The stamp of a duration since the source's origin.
    pub fn from_duration(d: std::time::Duration) -> Self {
        Self {
            sec: i64::try_from(d.as_secs()).unwrap_or(i64::MAX),
            nanosec: d.subsec_nanos(),
        }
    }

    /// The stamp of `seconds`, to the nearest nanosecond; `None` when not
    /// finite or beyond ±2⁶³ ns.
    pub fn from_seconds(seconds: f64) -> Option<Self> {
        let ns = (seconds * 1e9).round();
        if !ns.is_finite() || ns.abs() >= 9.2e18 {
            return None;
        }
        let ns = ns as i64;
        Some(Self {
            sec: ns.div_euclid(1_000_000_000),
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        })
    }

    /// Seconds as a float (`sec + nanosec / 10⁹`, as
    /// [`std::time::Duration::as_secs_f64`] computes it).
    pub fn seconds(self) -> f64 {
        self.sec as f64 + f64::from(self.nanosec) / 1e9
    }
}

/// Frames, in order.
pub trait FrameSource: Send {
    /// The next frame, or `None` at the end.
    fn next_frame(&mut self) -> Option<SourceFrame>;

    /// How many frames there are, when the source knows (for progress;
    /// a video's count is its container's estimate).
    fn len_hint(&self) -> Option<usize>;

    /// Why the frames ended before the source's own end (a stream or a
    /// file cut mid-frame), once they have; `None` while they have not, or
    /// when they ended whole.
    fn cut_short(&self) -> Option<String> {
        None
    }
}

/// File endings read as videos.
pub const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mkv", "avi", "mov", "webm"];

/// Whether `frames` names a video file (by its ending).
pub fn is_video(frames: &str) -> bool {
    let path = Path::new(frames);
    path.is_file() && crate::sequence::has_extension(path, VIDEO_EXTENSIONS)
}

/// Where frames come from, as `vsphere process` is told.
#[derive(Debug, Clone, PartialEq)]
pub enum Frames {
    /// `--frames`: a video file, or a folder or glob of images.
    Path(String),
    /// `--frames` naming a ROS 2 recording ([`mcap::is_recording`]), and
    /// its image topic (`None`: its only one).
    Recording {
        /// The `.mcap` file or rosbag2 folder.
        path: std::path::PathBuf,
        /// The topic.
        topic: Option<String>,
    },
    /// `--follow`: a folder's images as they are written, until
    /// `idle_timeout` (s) passes without one, or Ctrl-C.
    Follow {
        /// The folder.
        dir: std::path::PathBuf,
        /// Seconds without a new frame after which to stop; none: never.
        idle_timeout: Option<f64>,
    },
    /// `--stdin`: raw frames on standard input, of `size` (width, height)
    /// pixels in `format`.
    Stdin {
        /// The pixels' layout.
        format: stdin::PixelFormat,
        /// The frames' size, (width, height).
        size: (u32, u32),
    },
}

impl Frames {
    /// What `--frames PATH [--topic NAME]` names: a recording, or a
    /// video, folder or glob; an error when a topic is given for anything
    /// but a recording.
    pub fn from_arg(frames: &str, topic: Option<String>) -> Result<Self, SequenceError> {
        if mcap::is_recording(frames) {
            return Ok(Frames::Recording {
                path: frames.into(),
                topic,
            });
        }
        match topic {
            Some(_) if !Path::new(frames).exists() => Err(SequenceError::Recording {
                path: frames.into(),
                message: "no such file or folder".into(),
            }),
            Some(topic) => Err(SequenceError::Topic {
                path: frames.into(),
                message: format!(
                    "--topic {topic}: a topic names a stream of a ROS 2 recording (an .mcap file, or a folder with a rosbag2 metadata.yaml), and this is not one"
                ),
            }),
            None => Ok(Frames::Path(frames.to_string())),
        }
    }
}

/// The source of `frames` (a folder or glob without the file `except`,
/// the desired image, which may sit among the frames). Frames must be
/// `width` × `height`; others are unreadable. Sources that wait for frames
/// end when `stop` is raised.
pub fn open(
    frames: &Frames,
    except: &Path,
    width: u32,
    height: u32,
    stop: Option<&'static std::sync::atomic::AtomicBool>,
) -> Result<Box<dyn FrameSource>, SequenceError> {
    match frames {
        Frames::Follow { dir, idle_timeout } => Ok(Box::new(follow::FollowSource::open(
            dir,
            except,
            width,
            height,
            idle_timeout.map(std::time::Duration::from_secs_f64),
            stop,
        )?)),
        Frames::Path(path) if is_video(path) => Ok(Box::new(video::VideoSource::open(
            Path::new(path),
            width,
            height,
        )?)),
        Frames::Recording { path, topic } => Ok(Box::new(mcap::McapSource::open(
            path,
            topic.as_deref(),
            width,
            height,
        )?)),
        Frames::Path(pattern) => Ok(Box::new(folder::FolderSource::open(
            pattern, except, width, height,
        )?)),
        Frames::Stdin { format, size } => Ok(Box::new(stdin::RawSource::new(
            std::io::stdin(),
            size.0,
            size.1,
            *format,
        ))),
    }
}

/// `image`, or the error that says it is not `width` × `height`.
fn check_size(
    path: &Path,
    image: GrayImage,
    width: u32,
    height: u32,
) -> Result<GrayImage, SequenceError> {
    if image.dimensions() == (width, height) {
        return Ok(image);
    }
    Err(SequenceError::WrongSize {
        path: path.to_path_buf(),
        width: image.width(),
        height: image.height(),
        expected_width: width,
        expected_height: height,
    })
}
