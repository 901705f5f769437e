//! Append-only output files written by whole rows: a row that fails to
//! reach the disk (a full disk, say) is cut off again, so the file always
//! ends with a complete row and every row before the fault stays valid.

use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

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

    #[test]
    fn a_full_device_returns_the_error() {
        if !Path::new("/dev/full").exists() {
            return;
        }
        let err = RowFile::create(Path::new("/dev/full"), "a,b")
            .err()
            .unwrap();
        assert_eq!(err.raw_os_error(), Some(28), "{err}"); // ENOSPC
    }
}
