//! Stage `sink`: where the rows of `vsphere process` go, one file per
//! kind. Each frame reaches every sink as soon as it is processed, and a
//! sink keeps what it has written whole when the run stops early: a
//! failed or interrupted run leaves valid files.
//!
//! | kind | chosen by | writes |
//! |---|---|---|
//! | [`rows`] | `--out FILE.csv`, `--out FILE --jsonl`, or no `--out` | one CSV row or JSON line per frame (standard output: JSON lines, flushed a frame at a time) |
//! | [`video`] | `--video FILE.mp4` (also in `simulate`) | every frame with the points seen, their desired positions and trails drawn |
//! | [`mcap`] | `--out FILE.mcap` | a ROS 2 recording: `geometry_msgs/msg/TwistStamped` on `/vsphere/cmd_vel` per `ok` frame, every frame's record as JSON on `/vsphere/status` |

pub mod mcap;
pub mod rows;
pub mod video;

use crate::sequence::FrameResult;
use std::path::Path;
use thiserror::Error;

/// Why a sink cannot write.
#[derive(Debug, Error)]
pub enum SinkError {
    /// The file cannot be created or written.
    #[error("cannot write {target}: {message}")]
    Write {
        /// The file, or `standard output`.
        target: String,
        /// Why.
        message: String,
    },
    /// A frame's record has a value that cannot be written (a NaN).
    #[error("{target}: frame {frame}: {message}")]
    Record {
        /// The file, or `standard output`.
        target: String,
        /// The frame.
        frame: String,
        /// Why.
        message: String,
    },
}

impl SinkError {
    pub(crate) fn write(target: &Path, error: impl std::fmt::Display) -> Self {
        SinkError::Write {
            target: target.display().to_string(),
            message: error.to_string(),
        }
    }
}

/// Where processed frames go.
pub trait FrameSink {
    /// Write one frame, whole.
    fn write(&mut self, frame: &FrameResult) -> Result<(), SinkError>;

    /// End the output (an MCAP file's summary); what was written stays
    /// readable without it.
    fn finish(&mut self) -> Result<(), SinkError> {
        Ok(())
    }

    /// Where it writes, for messages.
    fn target(&self) -> String;
}

/// The sink of `--out PATH` (an `.mcap` ending picks [`mcap`]; otherwise
/// CSV, or JSON lines with `jsonl`), or JSON lines on standard output.
pub fn open(out: Option<&Path>, jsonl: bool) -> Result<Box<dyn FrameSink>, SinkError> {
    Ok(match out {
        None => Box::new(rows::StdoutSink),
        Some(path) if crate::sequence::has_extension(path, &["mcap"]) => {
            Box::new(mcap::McapSink::create(path)?)
        }
        Some(path) if jsonl => Box::new(rows::JsonlSink::create(path)?),
        Some(path) => Box::new(rows::CsvSink::create(path)?),
    })
}
