//! Frames as they are written into a folder (`process --follow DIR`): each
//! new image file, in natural order of names, once it is whole. A file is
//! whole when it was renamed into the folder (write `f.png.part`, then
//! rename to `f.png`: names with other endings are never read), or when its
//! size has stayed the same for one poll. Follows until `idle_timeout`
//! passes with no new frame, or until `stop` is raised (Ctrl-C).

use super::{check_size, FrameSource, SourceFrame};
use crate::sequence::{has_extension, natural_cmp, read_grey, SequenceError, FRAME_EXTENSIONS};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often the folder is listed.
pub const POLL: Duration = Duration::from_millis(10);

/// A folder being followed.
pub struct FollowSource {
    dir: PathBuf,
    except: Option<PathBuf>,
    size: (u32, u32),
    idle_timeout: Option<Duration>,
    stop: Option<&'static AtomicBool>,
    /// Files already handed out.
    done: BTreeSet<PathBuf>,
    /// Files seen but not yet whole, with their last size.
    pending: BTreeMap<PathBuf, u64>,
    last_frame: Instant,
}

impl FollowSource {
    /// Follow `dir` (which must exist), without the file `except`.
    pub fn open(
        dir: &Path,
        except: &Path,
        width: u32,
        height: u32,
        idle_timeout: Option<Duration>,
        stop: Option<&'static AtomicBool>,
    ) -> Result<Self, SequenceError> {
        std::fs::read_dir(dir).map_err(|source| SequenceError::Folder {
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            except: std::fs::canonicalize(except).ok(),
            size: (width, height),
            idle_timeout,
            stop,
            done: BTreeSet::new(),
            pending: BTreeMap::new(),
            last_frame: Instant::now(),
        })
    }

    /// The first whole new frame, if one is there now.
    fn poll(&mut self) -> Option<PathBuf> {
        let entries = std::fs::read_dir(&self.dir).ok()?;
        let mut whole = Vec::new();
        for entry in entries.filter_map(Result::ok) {
            let path = entry.path();
            if !has_extension(&path, FRAME_EXTENSIONS) || self.done.contains(&path) {
                continue;
            }
            if self.except.is_some() && std::fs::canonicalize(&path).ok() == self.except {
                continue;
            }
            let Ok(size) = entry.metadata().map(|m| m.len()) else {
                continue;
            };
            // Whole when its size held since the last poll.
            match self.pending.insert(path.clone(), size) {
                Some(before) if before == size && size > 0 => whole.push(path),
                _ => {}
            }
        }
        whole.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
        whole.into_iter().next()
    }
}

impl FrameSource for FollowSource {
    fn next_frame(&mut self) -> Option<SourceFrame> {
        loop {
            if self.stop.is_some_and(|flag| flag.load(Ordering::SeqCst)) {
                return None;
            }
            if let Some(path) = self.poll() {
                self.pending.remove(&path);
                self.done.insert(path.clone());
                self.last_frame = Instant::now();
                let (width, height) = self.size;
                return Some(SourceFrame {
                    name: path
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                    stamp: super::folder::modified(&path),
                    frame_id: None,
                    arrived: Instant::now(),
                    image: read_grey(&path).and_then(|i| check_size(&path, i, width, height)),
                });
            }
            if self
                .idle_timeout
                .is_some_and(|timeout| self.last_frame.elapsed() >= timeout)
            {
                return None;
            }
            std::thread::sleep(POLL);
        }
    }

    fn len_hint(&self) -> Option<usize> {
        None
    }
}
