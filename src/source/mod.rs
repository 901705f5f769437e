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
//! | [`stdin`] | raw frames on standard input (`--stdin`) | the frame index | its arrival (s after the first frame's) |
//! | [`follow`] | a folder's new images as they are written (`--follow`) | the file name | the file's modification time |

pub mod folder;
pub mod follow;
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
    /// Its time stamp (s), when the source has one.
    pub t: Option<f64>,
    /// When it was read, for the latency from arrival to output.
    pub arrived: std::time::Instant,
    /// The image, 8-bit grey, or why it could not be read.
    pub image: Result<GrayImage, SequenceError>,
}

/// Frames, in order.
pub trait FrameSource: Send {
    /// The next frame, or `None` at the end.
    fn next_frame(&mut self) -> Option<SourceFrame>;

    /// How many frames there are, when the source knows (for progress;
    /// a video's count is its container's estimate).
    fn len_hint(&self) -> Option<usize>;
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
