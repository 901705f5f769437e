//! A run people can watch: every frame with the points seen, their
//! desired positions and their trails drawn ([`crate::plot::draw_servo_frame`]),
//! written through OpenCV's videoio (Debian's OpenCV encodes with FFmpeg).
//! The container comes from the ending: `.mp4` (MPEG-4 part 2, `mp4v`),
//! `.avi` (Motion JPEG), `.mkv` (FFV1, lossless).

use super::SinkError;
use crate::board::PointName;
use crate::camera::Pixel;
use crate::observe::ImagePoint;
use crate::render::GrayImage;
use opencv::core::{Mat, Size};
use opencv::prelude::{MatTraitConst, VideoWriterTrait, VideoWriterTraitConst};
use opencv::videoio::VideoWriter;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The endings a video can be written with, and their codecs.
pub const VIDEO_CODECS: &[(&str, [char; 4])] = &[
    ("mp4", ['m', 'p', '4', 'v']),
    ("avi", ['M', 'J', 'P', 'G']),
    ("mkv", ['F', 'F', 'V', '1']),
];

/// A video being written.
pub struct VideoSink {
    path: PathBuf,
    writer: VideoWriter,
    size: (u32, u32),
    desired: Vec<ImagePoint>,
    trails: BTreeMap<PointName, Vec<Pixel>>,
    frames: usize,
}

// SAFETY: the writer is owned by this value alone and used only through
// `&mut self`; OpenCV's VideoWriter keeps no thread-affine state.
unsafe impl Send for VideoSink {}

impl VideoSink {
    /// Create `path` for frames of `size` (width, height) at `fps`, with the
    /// `desired` points drawn on every frame.
    pub fn create(
        path: &Path,
        fps: f64,
        size: (u32, u32),
        desired: &[ImagePoint],
    ) -> Result<Self, SinkError> {
        let bad = |message: String| SinkError::write(path, message);
        if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
            return Err(bad(format!(
                "--fps {fps}: expected frames per second in (0, 1000]"
            )));
        }
        let ending = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let Some((_, c)) = VIDEO_CODECS.iter().find(|(e, _)| *e == ending) else {
            let endings: Vec<&str> = VIDEO_CODECS.iter().map(|(e, _)| *e).collect();
            return Err(bad(format!(
                "a video ends in one of {endings:?}, not `.{ending}`"
            )));
        };
        let fourcc = VideoWriter::fourcc(c[0], c[1], c[2], c[3]).map_err(|e| bad(e.to_string()))?;
        let (w, h) = (size.0 as i32, size.1 as i32);
        let writer = VideoWriter::new_with_backend(
            path.as_os_str(),
            opencv::videoio::CAP_FFMPEG,
            fourcc,
            fps,
            Size::new(w, h),
            true,
        )
        .map_err(|e| bad(e.to_string()))?;
        if !writer.is_opened().unwrap_or(false) {
            return Err(bad(format!(
                "OpenCV's videoio cannot write {}{}{}{} into .{ending} here",
                c[0], c[1], c[2], c[3]
            )));
        }
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            size,
            desired: desired.to_vec(),
            trails: BTreeMap::new(),
            frames: 0,
        })
    }

    /// Draw and write one frame: `image` (none for a geometry run: a white
    /// frame), the points seen now, and `caption`.
    pub fn push(
        &mut self,
        image: Option<&GrayImage>,
        seen: &[ImagePoint],
        caption: &str,
    ) -> Result<(), SinkError> {
        for p in seen {
            self.trails.entry(p.name).or_default().push(p.pixel);
        }
        let image = image.filter(|i| i.dimensions() == self.size);
        let rgb = crate::plot::draw_servo_frame(
            image,
            self.size,
            &self.desired,
            seen,
            &self.trails,
            caption,
        )
        .map_err(|e| SinkError::write(&self.path, e))?;
        // RGB to OpenCV's BGR.
        let bgr: Vec<u8> = rgb
            .pixels()
            .flat_map(|p| [p.0[2], p.0[1], p.0[0]])
            .collect();
        let (w, h) = (self.size.0 as i32, self.size.1 as i32);
        let flat = Mat::new_rows_cols_with_data(h, w * 3, &bgr)
            .map_err(|e| SinkError::write(&self.path, e))?;
        let frame = flat
            .reshape(3, h)
            .map_err(|e| SinkError::write(&self.path, e))?;
        self.writer
            .write(
                &frame
                    .try_clone()
                    .map_err(|e| SinkError::write(&self.path, e))?,
            )
            .map_err(|e| SinkError::write(&self.path, e))?;
        self.frames += 1;
        Ok(())
    }

    /// Frames written.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Close the file (the container's index is written then).
    pub fn finish(&mut self) -> Result<(), SinkError> {
        self.writer
            .release()
            .map_err(|e| SinkError::write(&self.path, e))
    }
}

impl Drop for VideoSink {
    fn drop(&mut self) {
        let _ = self.writer.release();
    }
}
