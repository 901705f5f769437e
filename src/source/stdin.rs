//! Raw frames on a byte stream, as `ffmpeg -f rawvideo` or GStreamer's
//! `fdsink` write them to a pipe: `width × height` pixels a frame, row by
//! row, one byte a pixel (`gray8`) or three (`rgb8`), no header. `frame` is
//! the index from 0; `t` is the time of its arrival in seconds since the
//! first frame's. A stream that ends inside a frame gives that frame as
//! unreadable, then ends.

use super::{FrameSource, SourceFrame};
use crate::render::GrayImage;
use crate::sequence::SequenceError;
use std::io::Read;
use std::time::Instant;

/// The layout of one raw pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// One byte of grey.
    Gray8,
    /// Red, green, blue: a byte each (read as their luma, as an RGB PNG).
    Rgb8,
}

impl PixelFormat {
    /// Bytes per pixel.
    pub fn bytes(self) -> usize {
        match self {
            PixelFormat::Gray8 => 1,
            PixelFormat::Rgb8 => 3,
        }
    }
}

/// Frames read from `reader`.
pub struct RawSource<R> {
    reader: R,
    width: u32,
    height: u32,
    format: PixelFormat,
    next: usize,
    first: Option<Instant>,
    cut: Option<String>,
    ended: bool,
}

impl<R: Read + Send> RawSource<R> {
    /// Frames of `width` × `height` pixels in `format` from `reader`.
    pub fn new(reader: R, width: u32, height: u32, format: PixelFormat) -> Self {
        Self {
            reader,
            width,
            height,
            format,
            next: 0,
            first: None,
            cut: None,
            ended: false,
        }
    }

    fn frame_bytes(&self) -> usize {
        self.width as usize * self.height as usize * self.format.bytes()
    }

    /// Read a whole frame into `buffer`: the bytes read (fewer than its
    /// length only at the end of the stream).
    fn fill(&mut self, buffer: &mut [u8]) -> std::io::Result<usize> {
        let mut filled = 0;
        while filled < buffer.len() {
            match self.reader.read(&mut buffer[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(filled)
    }
}

impl<R: Read + Send> FrameSource for RawSource<R> {
    fn next_frame(&mut self) -> Option<SourceFrame> {
        if self.ended {
            return None;
        }
        let mut buffer = vec![0; self.frame_bytes()];
        let read = self.fill(&mut buffer);
        let arrived = Instant::now();
        let first = *self.first.get_or_insert(arrived);
        let index = self.next;
        self.next += 1;
        let unreadable = |message: String| SequenceError::Unreadable {
            path: "<standard input>".into(),
            message,
        };
        let image = match read {
            Ok(0) => {
                self.ended = true;
                return None;
            }
            Ok(n) if n < buffer.len() => {
                self.ended = true;
                self.cut = Some(format!("standard input ended inside frame {index}"));
                Err(unreadable(format!(
                    "the stream ended {n} bytes into frame {index}, which needs {} ({}×{} px, {} byte(s) a pixel)",
                    buffer.len(),
                    self.width,
                    self.height,
                    self.format.bytes()
                )))
            }
            Ok(_) => {
                let image = match self.format {
                    PixelFormat::Gray8 => GrayImage::from_raw(self.width, self.height, buffer),
                    PixelFormat::Rgb8 => image::RgbImage::from_raw(self.width, self.height, buffer)
                        .map(|rgb| image::DynamicImage::ImageRgb8(rgb).to_luma8()),
                };
                image
                    .ok_or_else(|| unreadable(format!("frame {index}: a buffer of the wrong size")))
            }
            Err(e) => {
                self.ended = true;
                self.cut = Some(format!("standard input failed inside frame {index}: {e}"));
                Err(unreadable(format!("frame {index}: {e}")))
            }
        };
        Some(SourceFrame {
            name: index.to_string(),
            stamp: Some(super::Stamp::from_duration(arrived.duration_since(first))),
            frame_id: None,
            arrived,
            image,
        })
    }

    fn len_hint(&self) -> Option<usize> {
        None
    }

    fn cut_short(&self) -> Option<String> {
        self.cut.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_frames_come_out_as_written_and_a_cut_one_is_unreadable() {
        let (w, h) = (4, 3);
        let mut bytes: Vec<u8> = (0..2 * w * h).map(|i| i as u8).collect();
        bytes.extend_from_slice(&[7, 7, 7]);
        let mut source = RawSource::new(
            std::io::Cursor::new(bytes),
            w as u32,
            h as u32,
            PixelFormat::Gray8,
        );
        let first = source.next_frame().expect("frame 0");
        assert_eq!(first.name, "0");
        assert_eq!(
            first.image.expect("whole").as_raw(),
            &(0..12).collect::<Vec<u8>>()
        );
        let second = source.next_frame().expect("frame 1");
        assert_eq!(second.image.expect("whole").as_raw()[0], 12);
        let cut = source.next_frame().expect("the cut frame");
        let message = cut.image.expect_err("cut").to_string();
        assert!(
            message.contains("3 bytes into frame 2, which needs 12"),
            "{message}"
        );
        assert!(source.next_frame().is_none());
    }

    #[test]
    fn rgb_is_read_as_its_luma_and_an_empty_stream_has_no_frame() {
        let pixel = [200u8, 100, 50];
        let bytes: Vec<u8> = pixel.iter().copied().cycle().take(3 * 4).collect();
        let mut source = RawSource::new(std::io::Cursor::new(bytes), 2, 2, PixelFormat::Rgb8);
        let image = source.next_frame().expect("a frame").image.expect("whole");
        let luma =
            image::DynamicImage::ImageRgb8(image::RgbImage::from_pixel(1, 1, image::Rgb(pixel)))
                .to_luma8();
        assert!(image.pixels().all(|p| p.0 == luma.get_pixel(0, 0).0));
        let mut empty = RawSource::new(std::io::empty(), 2, 2, PixelFormat::Gray8);
        assert!(empty.next_frame().is_none());
    }
}
