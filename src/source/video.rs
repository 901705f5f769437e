//! Frames from a video file through OpenCV's videoio (Debian's OpenCV
//! decodes with FFmpeg): `frame` is the index from 0, `t` the frame's
//! presentation time in seconds from the start, as the container stamps
//! it. Colour frames are read as their luma (OpenCV's BGR → grey).
//!
//! A frame that cannot be decoded ends the video (decoders cannot skip
//! one): the frames before it stay, and a video cut short ends early.

use super::{check_size, FrameSource, SourceFrame};
use crate::render::GrayImage;
use crate::sequence::SequenceError;
use opencv::core::{Mat, MatTraitConst, MatTraitConstManual};
use opencv::prelude::VideoCaptureTrait;
use opencv::prelude::VideoCaptureTraitConst;
use opencv::videoio;
use std::path::{Path, PathBuf};

/// A video being read.
pub struct VideoSource {
    path: PathBuf,
    capture: videoio::VideoCapture,
    next: usize,
    done: bool,
    frames: Option<usize>,
    size: (u32, u32),
}

// SAFETY: the capture is owned by this value alone and used only through
// `&mut self`; OpenCV's VideoCapture keeps no thread-affine state, so it
// may move to the thread that reads it.
unsafe impl Send for VideoSource {}

impl VideoSource {
    /// Open `path`; an error when OpenCV cannot.
    pub fn open(path: &Path, width: u32, height: u32) -> Result<Self, SequenceError> {
        let unreadable = |message: String| SequenceError::Unreadable {
            path: path.to_path_buf(),
            message,
        };
        let capture = videoio::VideoCapture::from_file(path.as_os_str(), videoio::CAP_FFMPEG)
            .map_err(|e| unreadable(e.to_string()))?;
        if !capture.is_opened().unwrap_or(false) {
            return Err(unreadable(
                "OpenCV's FFmpeg cannot open it (not a video, a codec it lacks, or a file cut before its index)".into(),
            ));
        }
        let count = capture.get(videoio::CAP_PROP_FRAME_COUNT).unwrap_or(-1.0);
        Ok(Self {
            path: path.to_path_buf(),
            capture,
            next: 0,
            done: false,
            frames: (count.is_finite() && count >= 1.0).then_some(count as usize),
            size: (width, height),
        })
    }

    /// `frame` (8-bit, 1, 3 or 4 channels) as grey.
    fn grey(&self, frame: &Mat) -> Result<GrayImage, SequenceError> {
        let unreadable = |message: String| SequenceError::Unreadable {
            path: self.path.clone(),
            message,
        };
        let code = match frame.channels() {
            1 => None,
            3 => Some(opencv::imgproc::COLOR_BGR2GRAY),
            4 => Some(opencv::imgproc::COLOR_BGRA2GRAY),
            n => return Err(unreadable(format!("frame {}: {n} channels", self.next))),
        };
        let mut grey = Mat::default();
        let grey = match code {
            Some(code) => {
                opencv::imgproc::cvt_color_def(frame, &mut grey, code)
                    .map_err(|e| unreadable(e.to_string()))?;
                &grey
            }
            None => frame,
        };
        if grey.depth() != opencv::core::CV_8U {
            return Err(unreadable(format!("frame {}: not 8-bit", self.next)));
        }
        let (w, h) = (grey.cols().max(0) as u32, grey.rows().max(0) as u32);
        let bytes = match grey.is_continuous() {
            true => grey
                .data_bytes()
                .map_err(|e| unreadable(e.to_string()))?
                .to_vec(),
            false => grey
                .try_clone()
                .and_then(|m| m.data_bytes().map(<[u8]>::to_vec))
                .map_err(|e| unreadable(e.to_string()))?,
        };
        GrayImage::from_raw(w, h, bytes)
            .ok_or_else(|| unreadable(format!("frame {}: {w}×{h} px, fewer bytes", self.next)))
    }
}

impl FrameSource for VideoSource {
    fn next_frame(&mut self) -> Option<SourceFrame> {
        let mut frame = Mat::default();
        match self.capture.read(&mut frame) {
            Ok(true) if !frame.empty() => {}
            _ => {
                self.done = true;
                return None;
            }
        }
        let stamp = self
            .capture
            .get(videoio::CAP_PROP_POS_MSEC)
            .ok()
            .filter(|ms| ms.is_finite() && *ms >= 0.0)
            .and_then(|ms| super::Stamp::from_seconds(ms / 1e3));
        let (width, height) = self.size;
        let image = self
            .grey(&frame)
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
    /// fewer frames than its container announces.
    fn cut_short(&self) -> Option<String> {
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
