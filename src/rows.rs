//! Append-only output files written by whole rows: a row that fails to
//! reach the disk (a full disk, say) is cut off again, so the file always
//! ends with a complete row and every row before the fault stays valid.
//!
//! Every CSV file vsphere writes or reads goes through the `csv` crate with
//! a serde row type ([`CsvFile`], [`csv_text`], [`read_csv`]): the header
//! is the type's field names, text with commas, quotes or newlines is
//! quoted as RFC 4180 says, and every number is checked finite first
//! ([`crate::finite`]); an absent value (`None`) is an empty field.

use crate::finite::NonFinite;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// Why CSV rows could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be written or read.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A row holds a number that is not finite.
    #[error("{path}: row {row}: {source}")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The row (1 is the first after the header).
        row: usize,
        /// The field and its value.
        source: NonFinite,
    },
    /// A row could not be encoded or decoded.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// The csv crate's message (line and field included).
        message: String,
    },
}

/// The CSV records of `rows`, without header, the first numbered
/// `first_row` in errors (1 is the first after the header); `path` names
/// the file. For rows streamed to a pipe after [`csv_header`].
pub fn records<T: Serialize>(
    path: &Path,
    rows: &[T],
    first_row: usize,
) -> Result<Vec<u8>, CsvError> {
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    for (i, row) in rows.iter().enumerate() {
        crate::finite::check(row).map_err(|source| CsvError::NonFinite {
            path: path.to_path_buf(),
            row: first_row + i,
            source,
        })?;
        writer.serialize(row).map_err(|e| CsvError::Format {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    }
    writer.into_inner().map_err(|e| CsvError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// The header line of row type `T` (its serde field names, comma-separated).
pub fn csv_header<T: Serialize + Default>() -> String {
    let mut writer = csv::Writer::from_writer(Vec::new());
    // A default row of plain fields always serialises; its header line is
    // everything up to the first newline (field names hold none).
    let _ = writer.serialize(T::default());
    let bytes = writer.into_inner().unwrap_or_default();
    let text = String::from_utf8_lossy(&bytes);
    text.lines().next().unwrap_or("").to_string()
}

/// A whole CSV text: the header of `T`, then `rows`.
pub fn csv_text<T: Serialize + Default>(path: &Path, rows: &[T]) -> Result<String, CsvError> {
    let body = records(path, rows, 1)?;
    Ok(format!(
        "{}\n{}",
        csv_header::<T>(),
        String::from_utf8_lossy(&body)
    ))
}

/// Rows of a CSV text whose header is `T`'s; `path` names it in errors.
/// A missing or different header, a short or long row, and a field of the
/// wrong type are errors naming the line.
pub fn parse_csv<T: Serialize + Default + DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<Vec<T>, CsvError> {
    let format = |message: String| CsvError::Format {
        path: path.to_path_buf(),
        message,
    };
    let expected = csv_header::<T>();
    let first = text.lines().next().unwrap_or("");
    if first != expected {
        return Err(format(format!(
            "expected the header `{expected}`, found `{first}`"
        )));
    }
    csv::Reader::from_reader(text.as_bytes())
        .deserialize()
        .map(|row| row.map_err(|e| format(e.to_string())))
        .collect()
}

/// [`parse_csv`] of the file at `path`.
pub fn read_csv<T: Serialize + Default + DeserializeOwned>(
    path: &Path,
) -> Result<Vec<T>, CsvError> {
    let text = std::fs::read_to_string(path).map_err(|source| CsvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_csv(path, &text)
}

/// A CSV file of rows of type `T`, appended a batch of whole rows at a
/// time ([`RowFile`]).
pub struct CsvFile<T> {
    rows: RowFile,
    written: usize,
    row: PhantomData<fn(&T)>,
}

impl<T: Serialize + Default> CsvFile<T> {
    /// Create (truncate) `path` with `T`'s header.
    pub fn create(path: &Path) -> Result<Self, CsvError> {
        let rows = RowFile::create(path, &csv_header::<T>()).map_err(|source| CsvError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self {
            rows,
            written: 0,
            row: PhantomData,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        self.rows.path()
    }

    /// Append `rows`, all of them or none.
    pub fn append(&mut self, rows: &[T]) -> Result<(), CsvError> {
        let bytes = records(self.rows.path(), rows, self.written + 1)?;
        self.rows.append(&bytes).map_err(|source| CsvError::Io {
            path: self.rows.path().to_path_buf(),
            source,
        })?;
        self.written += rows.len();
        Ok(())
    }

    /// Remove the last appended rows again (once).
    pub fn forget_last(&mut self) {
        self.rows.forget_last();
    }
}

/// An output file of whole rows.
pub struct RowFile {
    path: PathBuf,
    file: File,
    /// Bytes of whole rows on disk.
    committed: u64,
    /// Length of the last row appended.
    last: u64,
}

impl RowFile {
    /// Create (truncate) `path` and write `header` as its first row, unless
    /// it is empty (for files without a header, such as JSON lines).
    pub fn create(path: &Path, header: &str) -> std::io::Result<Self> {
        let mut this = Self {
            path: path.to_path_buf(),
            file: File::create(path)?,
            committed: 0,
            last: 0,
        };
        if !header.is_empty() {
            this.append(format!("{header}\n").as_bytes())?;
        }
        Ok(this)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Write `bytes` (one or more whole rows) entirely, or leave the file
    /// as it was and return the error.
    pub fn append(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        match self.file.write_all(bytes) {
            Ok(()) => {
                self.committed += bytes.len() as u64;
                self.last = bytes.len() as u64;
                Ok(())
            }
            Err(e) => {
                self.cut();
                Err(e)
            }
        }
    }

    /// Remove the last appended rows again (once), e.g. when a companion
    /// file failed to record the same step.
    pub fn forget_last(&mut self) {
        self.committed -= self.last;
        self.last = 0;
        self.cut();
    }

    /// Cut the file back to its whole rows; shrinking needs no free space.
    fn cut(&mut self) {
        // Best effort: if this fails too, the error already returned stands.
        let _ = self.file.set_len(self.committed);
        let _ = self.file.seek(SeekFrom::Start(self.committed));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_row_leaves_the_file_at_its_last_whole_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        let mut rows = RowFile::create(&path, "a,b").unwrap();
        rows.append(b"1,2\n").unwrap();
        rows.append(b"3,4\n").unwrap();
        rows.forget_last();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n1,2\n");
        rows.append(b"5,6\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n1,2\n5,6\n");
    }

    #[derive(Debug, Default, PartialEq, Serialize, serde::Deserialize)]
    struct Row {
        frame: String,
        value: Option<f64>,
        count: usize,
    }

    #[test]
    fn a_name_with_a_comma_a_quote_and_a_newline_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        let rows = vec![
            Row {
                frame: "a, \"b\"\nc.png".into(),
                value: Some(-0.1),
                count: 3,
            },
            Row {
                frame: "plain.png".into(),
                value: None,
                count: 0,
            },
        ];
        let mut file = CsvFile::<Row>::create(&path).unwrap();
        file.append(&rows[..1]).unwrap();
        file.append(&rows[1..]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "frame,value,count\n\"a, \"\"b\"\"\nc.png\",-0.1,3\nplain.png,,0\n"
        );
        assert_eq!(read_csv::<Row>(&path).unwrap(), rows);
        assert_eq!(csv_text(&path, &rows).unwrap(), text);
    }

    #[test]
    fn a_non_finite_number_is_refused_and_nothing_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        let mut file = CsvFile::<Row>::create(&path).unwrap();
        let good = Row::default();
        let bad = Row {
            value: Some(f64::NAN),
            ..Row::default()
        };
        let e = file.append(&[good, bad]).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("row 2: `value` is NaN, where a finite number belongs"),
            "{e}"
        );
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "frame,value,count\n"
        );
    }

    #[test]
    fn reading_refuses_another_header_and_a_short_row() {
        let path = Path::new("x.csv");
        let e = parse_csv::<Row>(path, "frame,count\na,1\n").unwrap_err();
        assert!(
            e.to_string()
                .contains("expected the header `frame,value,count`"),
            "{e}"
        );
        assert!(parse_csv::<Row>(path, "frame,value,count\na,1\n").is_err());
        assert!(parse_csv::<Row>(path, "frame,value,count\na,x,1\n").is_err());
        assert_eq!(
            parse_csv::<Row>(path, "frame,value,count\n").unwrap(),
            vec![]
        );
    }

    #[test]
    fn a_full_device_returns_the_error() {
        if !Path::new("/dev/full").exists() {
            return crate::testing::cannot_run("no /dev/full on this machine");
        }
        let err = RowFile::create(Path::new("/dev/full"), "a,b")
            .err()
            .unwrap();
        assert_eq!(err.raw_os_error(), Some(28), "{err}"); // ENOSPC
    }
}
