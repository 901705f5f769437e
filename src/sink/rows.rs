//! Rows: CSV ([`crate::sequence::FrameRow`]) or JSON lines
//! ([`crate::sequence::FrameRecord`]), to a file or to standard output,
//! a whole row at a time.

use super::{FrameSink, SinkError};
use crate::rows::{CsvFile, RowFile};
use crate::sequence::{FrameRecord, FrameResult, FrameRow};
use std::io::Write;
use std::path::Path;

/// The JSON line of `frame`, newline included.
fn line(target: &str, frame: &FrameResult) -> Result<String, SinkError> {
    let record = FrameRecord::new(frame);
    crate::finite::json_text(&record, false)
        .map(|line| line + "\n")
        .map_err(|e| SinkError::Record {
            target: target.to_string(),
            frame: record.frame,
            message: e.to_string(),
        })
}

/// A CSV file.
pub struct CsvSink(CsvFile<FrameRow>);

impl CsvSink {
    /// Create `path`, its header written.
    pub fn create(path: &Path) -> Result<Self, SinkError> {
        CsvFile::create(path)
            .map(Self)
            .map_err(|e| SinkError::write(path, e))
    }
}

impl FrameSink for CsvSink {
    fn write(&mut self, frame: &FrameResult) -> Result<(), SinkError> {
        self.0
            .append(&[FrameRow::new(frame)])
            .map_err(|e| SinkError::write(self.0.path(), e))
    }

    fn target(&self) -> String {
        self.0.path().display().to_string()
    }
}

/// A JSON-lines file.
pub struct JsonlSink(RowFile);

impl JsonlSink {
    /// Create `path`, empty.
    pub fn create(path: &Path) -> Result<Self, SinkError> {
        RowFile::create(path, "")
            .map(Self)
            .map_err(|e| SinkError::write(path, e))
    }
}

impl FrameSink for JsonlSink {
    fn write(&mut self, frame: &FrameResult) -> Result<(), SinkError> {
        let text = line(&self.target(), frame)?;
        self.0
            .append(text.as_bytes())
            .map_err(|e| SinkError::write(self.0.path(), e))
    }

    fn target(&self) -> String {
        self.0.path().display().to_string()
    }
}

/// JSON lines on standard output, flushed a frame at a time.
pub struct StdoutSink;

impl FrameSink for StdoutSink {
    fn write(&mut self, frame: &FrameResult) -> Result<(), SinkError> {
        let text = line("standard output", frame)?;
        let mut out = std::io::stdout().lock();
        out.write_all(text.as_bytes())
            .and_then(|_| out.flush())
            .map_err(|e| SinkError::Write {
                target: "standard output".into(),
                message: e.to_string(),
            })
    }

    fn target(&self) -> String {
        "standard output".into()
    }
}
