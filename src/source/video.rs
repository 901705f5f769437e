//! Frames from a video file, decoded by OpenCV's videoio in the helper
//! `vsphere-opencv` ([`crate::opencv_child`]; Debian's OpenCV decodes with
//! FFmpeg): `frame` is the index from 0, `t` the frame's presentation time
//! in seconds from the start, as the container stamps it. Colour frames
//! are read as their luma (OpenCV's BGR → grey).
//!
//! A frame that cannot be decoded ends the video (decoders cannot skip
//! one): the frames before it stay, and a video cut short ends early.

use super::{check_size, FrameSource, SourceFrame};
use crate::opencv_child::wire::Decoded;
use crate::opencv_child::{Child, ChildError};
use crate::render::GrayImage;
use crate::sequence::SequenceError;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// A video being read.
pub struct VideoSource {
    path: PathBuf,
    child: Child,
    next: usize,
    done: bool,
    /// Why the frames stopped early, when the helper failed.
    failure: Option<String>,
    frames: Option<usize>,
    size: (u32, u32),
}

impl VideoSource {
    /// Open `path`; an error when OpenCV cannot, or the helper is missing.
    pub fn open(path: &Path, width: u32, height: u32) -> Result<Self, SequenceError> {
        let unreadable = |message: String| SequenceError::Unreadable {
            path: path.to_path_buf(),
            message,
        };
        let mut child = Child::start(&[OsStr::new("decode"), path.as_os_str()])
            .map_err(|e| unreadable(e.to_string()))?;
        let line = child
            .line("opening the video")
            .map_err(|e| unreadable(e.to_string()))?;
        let frames = match Decoded::parse(&line) {
            Ok(Decoded::Opened { frames }) => frames,
            Ok(Decoded::Error(why)) => return Err(unreadable(why)),
            Ok(other) => {
                return Err(unreadable(format!(
                    "the helper said `{}` first",
                    other.line()
                )))
            }
            Err(why) => return Err(unreadable(why)),
        };
        Ok(Self {
            path: path.to_path_buf(),
            child,
            next: 0,
            done: false,
            failure: None,
            frames,
            size: (width, height),
        })
    }

    /// The next frame: its presentation time (ms) and its grey image (or
    /// why it has none); `None` at the end of the video. An error when the
    /// helper fails.
    #[allow(clippy::type_complexity)]
    fn read(&mut self) -> Result<Option<(Option<f64>, Result<GrayImage, String>)>, String> {
        let broken = |e: ChildError| e.to_string();
        let line = self.child.line("decoding").map_err(broken)?;
        match Decoded::parse(&line)? {
            Decoded::Frame { width, height, ms } => {
                let mut bytes = vec![0u8; width as usize * height as usize];
                self.child
                    .read_exact(&mut bytes, "sending a frame")
                    .map_err(broken)?;
                let image = GrayImage::from_raw(width, height, bytes).ok_or_else(|| {
                    format!("frame {}: {width}×{height} px, fewer bytes", self.next)
                });
                Ok(Some((ms, image)))
            }
            Decoded::Bad(why) => Ok(Some((None, Err(why)))),
            Decoded::End => Ok(None),
            Decoded::Error(why) => Err(why),
            Decoded::Opened { .. } => Err(format!("unexpected line `{line}`")),
        }
    }
}

impl FrameSource for VideoSource {
    fn next_frame(&mut self) -> Option<SourceFrame> {
        if self.done {
            return None;
        }
        let (ms, image) = match self.read() {
            Ok(Some(frame)) => frame,
            Ok(None) => {
                self.done = true;
                return None;
            }
            Err(why) => {
                self.done = true;
                self.failure = Some(why);
                return None;
            }
        };
        let stamp = ms.and_then(|ms| super::Stamp::from_seconds(ms / 1e3));
        let (width, height) = self.size;
        let image = image
            .map_err(|message| SequenceError::Unreadable {
                path: self.path.clone(),
                message,
            })
            .and_then(|image| check_size(&self.path, image, width, height));
        let index = self.next;
        self.next += 1;
        Some(SourceFrame {
            name: index.to_string(),
            stamp,
            frame_id: None,
            arrived: std::time::Instant::now(),
            image,
        })
    }

    fn len_hint(&self) -> Option<usize> {
        self.frames
    }

    /// A video cut short (a recording that stopped mid-write) decodes
    /// fewer frames than its container announces; a helper that failed
    /// says why.
    fn cut_short(&self) -> Option<String> {
        if let Some(why) = &self.failure {
            return Some(format!(
                "{}: the frames end after {}: {why}",
                self.path.display(),
                self.next
            ));
        }
        let total = self.frames.filter(|total| self.done && self.next < *total);
        total.map(|total| {
            format!(
                "{}: the frames end after {} of the {total} announced (a truncated or damaged file?)",
                self.path.display(),
                self.next
            )
        })
    }
}
