//! `decode` and `encode`: OpenCV's videoio with its FFmpeg back end
//! (Debian's OpenCV decodes and encodes with FFmpeg).

use opencv::core::{Mat, MatTraitConst, MatTraitConstManual, Size};
use opencv::prelude::{
    VideoCaptureTrait, VideoCaptureTraitConst, VideoWriterTrait, VideoWriterTraitConst,
};
use opencv::videoio::{self, VideoCapture, VideoWriter};
use std::io::{Read, Write};
use std::path::Path;
use vsphere::opencv_child::wire::{Decoded, Encoded};

fn say(out: &mut impl Write, line: impl std::fmt::Display) -> Result<(), String> {
    writeln!(out, "{line}").map_err(|e| format!("standard output: {e}"))
}

/// Write every frame of `path` to `out` as grey bytes (colour frames as
/// their luma, OpenCV's BGR → grey), until the video ends or a frame
/// cannot be decoded (decoders cannot skip one).
pub fn decode(path: &Path, out: &mut impl Write) -> Result<(), String> {
    let mut capture =
        VideoCapture::from_file(path.as_os_str(), videoio::CAP_FFMPEG).map_err(|e| e.message)?;
    if !capture.is_opened().unwrap_or(false) {
        return Err(
            "OpenCV's FFmpeg cannot open it (not a video, a codec it lacks, or a file cut before its index)"
                .into(),
        );
    }
    let count = capture.get(videoio::CAP_PROP_FRAME_COUNT).unwrap_or(-1.0);
    let frames = (count.is_finite() && count >= 1.0).then_some(count as usize);
    say(out, Decoded::Opened { frames }.line())?;
    let mut index = 0usize;
    loop {
        let mut frame = Mat::default();
        match capture.read(&mut frame) {
            Ok(true) if !frame.empty() => {}
            _ => break,
        }
        let ms = capture
            .get(videoio::CAP_PROP_POS_MSEC)
            .ok()
            .filter(|ms| ms.is_finite() && *ms >= 0.0);
        match grey(&frame) {
            Ok((width, height, bytes)) => {
                say(out, Decoded::Frame { width, height, ms }.line())?;
                out.write_all(&bytes)
                    .and_then(|()| out.flush())
                    .map_err(|e| format!("standard output: {e}"))?;
            }
            Err(why) => say(out, Decoded::Bad(format!("frame {index}: {why}")).line())?,
        }
        index += 1;
    }
    say(out, Decoded::End.line())
}

/// `frame` (8-bit, 1, 3 or 4 channels) as grey bytes, row after row.
fn grey(frame: &Mat) -> Result<(u32, u32, Vec<u8>), String> {
    let code = match frame.channels() {
        1 => None,
        3 => Some(opencv::imgproc::COLOR_BGR2GRAY),
        4 => Some(opencv::imgproc::COLOR_BGRA2GRAY),
        n => return Err(format!("{n} channels")),
    };
    let mut converted = Mat::default();
    let grey = match code {
        Some(code) => {
            opencv::imgproc::cvt_color_def(frame, &mut converted, code).map_err(|e| e.message)?;
            &converted
        }
        None => frame,
    };
    if grey.depth() != opencv::core::CV_8U {
        return Err("not 8-bit".into());
    }
    let (w, h) = (grey.cols().max(0) as u32, grey.rows().max(0) as u32);
    let bytes = match grey.is_continuous() {
        true => grey.data_bytes().map_err(|e| e.message)?.to_vec(),
        false => grey
            .try_clone()
            .and_then(|m| m.data_bytes().map(<[u8]>::to_vec))
            .map_err(|e| e.message)?,
    };
    if bytes.len() != w as usize * h as usize {
        return Err(format!("{w}×{h} px in {} bytes", bytes.len()));
    }
    Ok((w, h, bytes))
}

/// Write the BGR frames of standard input (`size`, 3 bytes a pixel) into
/// `path` with the codec `fourcc`, until standard input ends.
pub fn encode(
    path: &Path,
    fps: f64,
    size: (u32, u32),
    fourcc: &str,
    out: &mut impl Write,
) -> Result<(), String> {
    let c: Vec<char> = fourcc.chars().collect();
    let [a, b, c, d] = c[..] else {
        return Err(format!("fourcc `{fourcc}`: expected 4 characters"));
    };
    let code = VideoWriter::fourcc(a, b, c, d).map_err(|e| e.message)?;
    let (w, h) = (
        i32::try_from(size.0).map_err(|_| "width too large".to_string())?,
        i32::try_from(size.1).map_err(|_| "height too large".to_string())?,
    );
    let mut writer = VideoWriter::new_with_backend(
        path.as_os_str(),
        videoio::CAP_FFMPEG,
        code,
        fps,
        Size::new(w, h),
        true,
    )
    .map_err(|e| e.message)?;
    if !writer.is_opened().unwrap_or(false) {
        let ending = path
            .extension()
            .map(|e| e.to_string_lossy())
            .unwrap_or_default();
        return Err(format!(
            "OpenCV's videoio cannot write {fourcc} into .{ending} here"
        ));
    }
    say(out, Encoded::Ready.line())?;
    out.flush().map_err(|e| format!("standard output: {e}"))?;
    let frame_bytes = size.0 as usize * size.1 as usize * 3;
    let mut bgr = vec![0u8; frame_bytes];
    let mut frames = 0usize;
    let stdin = std::io::stdin();
    let mut input = stdin.lock();
    loop {
        match read_frame(&mut input, &mut bgr) {
            Ok(false) => break,
            Ok(true) => {}
            Err(why) => return Err(format!("frame {frames}: {why}")),
        }
        let flat = Mat::new_rows_cols_with_data(h, w * 3, &bgr).map_err(|e| e.message)?;
        let frame = flat.reshape(3, h).map_err(|e| e.message)?;
        writer
            .write(&frame.try_clone().map_err(|e| e.message)?)
            .map_err(|e| e.message)?;
        frames += 1;
    }
    writer.release().map_err(|e| e.message)?;
    say(out, Encoded::Done(frames).line())
}

/// Fill `frame` from `input`: false at the end of input before a frame,
/// an error when it ends inside one.
fn read_frame(input: &mut impl Read, frame: &mut [u8]) -> Result<bool, String> {
    let mut filled = 0;
    while filled < frame.len() {
        match input.read(&mut frame[filled..]) {
            Ok(0) if filled == 0 => return Ok(false),
            Ok(0) => {
                return Err(format!(
                    "standard input ended {filled} bytes into a frame of {}",
                    frame.len()
                ))
            }
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(format!("standard input: {e}")),
        }
    }
    Ok(true)
}
