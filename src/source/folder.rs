//! Frames from a folder of images or a glob, in natural order of their
//! names ([`crate::sequence::list_frames`]); `t` is each file's
//! modification time.

use super::{check_size, FrameSource, SourceFrame};
use crate::sequence::{list_frames_except, read_grey, SequenceError};
use std::path::{Path, PathBuf};

/// The image files of a folder or glob.
pub struct FolderSource {
    files: Vec<PathBuf>,
    next: usize,
    size: (u32, u32),
}

impl FolderSource {
    /// The files `pattern` names, but `except`; an error when there are none.
    pub fn open(
        pattern: &str,
        except: &Path,
        width: u32,
        height: u32,
    ) -> Result<Self, SequenceError> {
        Ok(Self {
            files: list_frames_except(pattern, except)?,
            next: 0,
            size: (width, height),
        })
    }
}

/// The modification time of `path` in seconds since the Unix epoch.
pub(super) fn modified(path: &Path) -> Option<super::Stamp> {
    let time = std::fs::metadata(path).ok()?.modified().ok()?;
    let since_epoch = time.duration_since(std::time::UNIX_EPOCH).ok()?;
    Some(super::Stamp::from_duration(since_epoch))
}

impl FrameSource for FolderSource {
    fn next_frame(&mut self) -> Option<SourceFrame> {
        let path = self.files.get(self.next)?;
        self.next += 1;
        let (width, height) = self.size;
        Some(SourceFrame {
            name: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            stamp: modified(path),
            frame_id: None,
            arrived: std::time::Instant::now(),
            image: read_grey(path).and_then(|image| check_size(path, image, width, height)),
        })
    }

    fn len_hint(&self) -> Option<usize> {
        Some(self.files.len())
    }
}
