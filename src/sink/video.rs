//! A run people can watch: every frame with the points seen, their
//! desired positions and their trails drawn ([`crate::plot::draw_servo_frame`]),
//! written by OpenCV's videoio in the helper `vsphere-opencv`
//! ([`crate::opencv_child`]; Debian's OpenCV encodes with FFmpeg).
//! The container comes from the ending: `.mp4` (MPEG-4 part 2, `mp4v`),
//! `.avi` (Motion JPEG), `.mkv` (FFV1, lossless).

use super::SinkError;
use crate::board::PointName;
use crate::camera::Pixel;
use crate::observe::ImagePoint;
use crate::opencv_child::wire::Encoded;
use crate::opencv_child::Child;
use crate::render::GrayImage;
use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::io::Write;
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
    /// The helper, until the file is closed.
    writer: Option<Child>,
    size: (u32, u32),
    desired: Vec<ImagePoint>,
    trails: BTreeMap<PointName, Vec<Pixel>>,
    frames: usize,
}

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
        let fourcc: String = c.iter().collect();
        let (fps, width, height) = (fps.to_string(), size.0.to_string(), size.1.to_string());
        let args: Vec<&OsStr> = vec![
            OsStr::new("encode"),
            path.as_os_str(),
            OsStr::new(&fps),
            OsStr::new(&width),
            OsStr::new(&height),
            OsStr::new(&fourcc),
        ];
        let mut writer = Child::start(&args).map_err(|e| bad(e.to_string()))?;
        let line = writer
            .line("opening the video")
            .map_err(|e| bad(e.to_string()))?;
        match Encoded::parse(&line) {
            Ok(Encoded::Ready) => {}
            Ok(Encoded::Error(why)) => return Err(bad(why)),
            Ok(Encoded::Done(_)) => return Err(bad(format!("unexpected line `{line}`"))),
            Err(why) => return Err(bad(why)),
        }
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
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
        let Some(writer) = self.writer.as_mut() else {
            return Err(SinkError::write(&self.path, "the video is already closed"));
        };
        let sent = match writer.stdin() {
            Some(stdin) => stdin.write_all(&bgr),
            None => Err(std::io::ErrorKind::BrokenPipe.into()),
        };
        if let Err(e) = sent {
            // The helper stopped: its last line says why.
            let why = match writer.line("encoding") {
                Ok(line) => Encoded::parse(&line)
                    .map(|said| match said {
                        Encoded::Error(why) => why,
                        other => format!("{e} (it said `{}`)", other.line()),
                    })
                    .unwrap_or_else(|why| why),
                Err(broken) => broken.to_string(),
            };
            self.writer = None;
            return Err(SinkError::write(&self.path, why));
        }
        self.frames += 1;
        Ok(())
    }

    /// Frames written.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Close the file (the container's index is written then).
    pub fn finish(&mut self) -> Result<(), SinkError> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.close_stdin();
        let bad = |why: String| SinkError::write(&self.path, why);
        let line = writer
            .line("closing the video")
            .map_err(|e| bad(e.to_string()))?;
        match Encoded::parse(&line).map_err(bad)? {
            Encoded::Done(n) if n == self.frames => {}
            Encoded::Done(n) => {
                return Err(bad(format!("{n} frames written of {}", self.frames)));
            }
            Encoded::Error(why) => return Err(bad(why)),
            Encoded::Ready => return Err(bad(format!("unexpected line `{line}`"))),
        }
        writer
            .wait("closing the video")
            .map_err(|e| bad(e.to_string()))
    }
}

impl Drop for VideoSink {
    /// A sink dropped without [`VideoSink::finish`] (a run that failed)
    /// still closes its file, so that the frames written so far play.
    fn drop(&mut self) {
        let _ = self.finish();
    }
}
