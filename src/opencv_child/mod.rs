//! OpenCV's videoio (video files) and ccalib (`cv::omnidir`) run in a
//! child process, the helper program `vsphere-opencv` built beside
//! `vsphere`.
//!
//! Debian's builds of those two modules depend on about 240 shared
//! libraries (FFmpeg, GStreamer, GDAL, Qt, DICOM readers…). Linked into
//! `vsphere`, they were loaded by every run, video or not, and held
//! 66 MiB of its resident memory before the first frame. `vsphere` links
//! only OpenCV's core, imgproc and calib3d; a video read or written, or an
//! omnidir calibration, starts the helper and talks to it through pipes
//! in the line formats of [`wire`]. The helper's source is
//! `src/bin/vsphere-opencv/`; a test pins that `vsphere` does not load
//! the two modules.
//!
//! The helper is found, in this order: the path in `$VSPHERE_OPENCV`;
//! beside the running program (or one folder up, for cargo's test
//! programs in `target/*/deps/`); on `PATH`.

pub mod omnidir;
pub mod wire;

use std::ffi::OsStr;
use std::io::{self, BufRead, BufReader, Read};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{ChildStdout, Command, Stdio};
use thiserror::Error;

/// The helper program's name.
pub const HELPER: &str = "vsphere-opencv";

/// The environment variable that names the helper's path.
pub const HELPER_ENV: &str = "VSPHERE_OPENCV";

/// Why the helper could not do what was asked.
#[derive(Debug, Error)]
pub enum ChildError {
    /// No helper where it is looked for.
    #[error("{HELPER} (it runs OpenCV's videoio and omnidir for vsphere) not found; looked at {looked}. It is built with vsphere (`cargo build --release`); or set {HELPER_ENV} to its path")]
    NotFound {
        /// The places looked at.
        looked: String,
    },
    /// The helper exists but cannot be started.
    #[error("cannot start {path}: {source}")]
    Spawn {
        /// The helper.
        path: PathBuf,
        /// The system's error.
        source: io::Error,
    },
    /// The helper is from another build.
    #[error("{path} greets with `{greeting}`, not `{expected}`: it is from another build of vsphere; rebuild both (`cargo build --release`)")]
    Protocol {
        /// The helper.
        path: PathBuf,
        /// What it said first.
        greeting: String,
        /// What this build expects.
        expected: String,
    },
    /// The helper reported an error (OpenCV's, usually).
    #[error("{0}")]
    Failed(String),
    /// The helper ended, or its pipe broke, mid-conversation.
    #[error("{HELPER} stopped while {doing}: {message}")]
    Broken {
        /// What it was doing.
        doing: &'static str,
        /// What was seen: an I/O error, an exit status, an unexpected line.
        message: String,
    },
}

/// The helper's path (see the module's documentation for the order).
pub fn helper_path() -> Result<PathBuf, ChildError> {
    let mut looked = Vec::new();
    if let Some(path) = std::env::var_os(HELPER_ENV) {
        let path = PathBuf::from(path);
        if path.is_file() {
            return Ok(path);
        }
        return Err(ChildError::NotFound {
            looked: format!("{HELPER_ENV}={} (no such file)", path.display()),
        });
    }
    let name = format!("{HELPER}{}", std::env::consts::EXE_SUFFIX);
    if let Ok(exe) = std::env::current_exe() {
        let mut dir = exe.parent().map(Path::to_path_buf);
        for _ in 0..2 {
            let Some(d) = dir else { break };
            let candidate = d.join(&name);
            if candidate.is_file() {
                return Ok(candidate);
            }
            looked.push(candidate.display().to_string());
            dir = (d.file_name() == Some(OsStr::new("deps")))
                .then(|| d.parent().map(Path::to_path_buf))
                .flatten();
        }
    }
    if let Some(paths) = std::env::var_os("PATH") {
        for d in std::env::split_paths(&paths) {
            let candidate = d.join(&name);
            if candidate.is_file() {
                return Ok(candidate);
            }
        }
        looked.push("every folder on PATH".into());
    }
    Err(ChildError::NotFound {
        looked: looked.join(", "),
    })
}

/// A running helper: its standard input and output, its greeting checked.
/// Its standard input is a socket, not a pipe: a write to a helper that
/// has ended is an error (`send` with `MSG_NOSIGNAL`), where a pipe would
/// raise SIGPIPE, which ends `vsphere` (it keeps the signal's default
/// action for `vsphere … | head`).
pub(crate) struct Child {
    path: PathBuf,
    process: std::process::Child,
    stdin: Option<UnixStream>,
    stdout: BufReader<ChildStdout>,
}

impl Child {
    /// Start the helper with `args` (its standard error is ours: FFmpeg's
    /// warnings reach the user as they did in process).
    pub(crate) fn start(args: &[&OsStr]) -> Result<Self, ChildError> {
        let path = helper_path()?;
        let spawn = |source| ChildError::Spawn {
            path: path.clone(),
            source,
        };
        let (stdin, theirs) = UnixStream::pair().map_err(spawn)?;
        let mut process = Command::new(&path)
            .args(args)
            .stdin(Stdio::from(std::os::fd::OwnedFd::from(theirs)))
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(spawn)?;
        let Some(stdout) = process.stdout.take() else {
            let _ = process.kill();
            return Err(ChildError::Broken {
                doing: "starting",
                message: "its pipes were not opened".into(),
            });
        };
        let mut child = Self {
            path,
            process,
            stdin: Some(stdin),
            stdout: BufReader::with_capacity(1 << 20, stdout),
        };
        let greeting = child.line("greeting")?;
        let expected = wire::greeting();
        if greeting != expected {
            return Err(ChildError::Protocol {
                path: child.path.clone(),
                greeting,
                expected,
            });
        }
        Ok(child)
    }

    /// The helper's standard input; `None` once closed.
    pub(crate) fn stdin(&mut self) -> Option<&mut UnixStream> {
        self.stdin.as_mut()
    }

    /// Close the helper's standard input (its end of the data).
    pub(crate) fn close_stdin(&mut self) {
        self.stdin = None;
    }

    /// The next line the helper writes, without its newline. The end of
    /// its output is an error that says how it exited.
    pub(crate) fn line(&mut self, doing: &'static str) -> Result<String, ChildError> {
        let mut line = String::new();
        match self.stdout.read_line(&mut line) {
            Ok(0) => Err(ChildError::Broken {
                doing,
                message: self.exit_status(),
            }),
            Ok(_) => {
                if line.ends_with('\n') {
                    line.pop();
                }
                Ok(line)
            }
            Err(e) => Err(ChildError::Broken {
                doing,
                message: e.to_string(),
            }),
        }
    }

    /// Fill `buffer` from the helper's output.
    pub(crate) fn read_exact(
        &mut self,
        buffer: &mut [u8],
        doing: &'static str,
    ) -> Result<(), ChildError> {
        self.stdout
            .read_exact(buffer)
            .map_err(|e| ChildError::Broken {
                doing,
                message: match e.kind() {
                    io::ErrorKind::UnexpectedEof => self.exit_status(),
                    _ => e.to_string(),
                },
            })
    }

    /// Wait for the helper to exit; an error unless it exited with 0.
    pub(crate) fn wait(&mut self, doing: &'static str) -> Result<(), ChildError> {
        self.close_stdin();
        match self.process.wait() {
            Ok(status) if status.success() => Ok(()),
            Ok(status) => Err(ChildError::Broken {
                doing,
                message: format!("it exited with {status}"),
            }),
            Err(e) => Err(ChildError::Broken {
                doing,
                message: e.to_string(),
            }),
        }
    }

    /// How the helper ended, once its output has.
    fn exit_status(&mut self) -> String {
        self.close_stdin();
        match self.process.wait() {
            Ok(status) => format!("its output ended ({status})"),
            Err(e) => format!("its output ended ({e})"),
        }
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        self.close_stdin();
        if let Ok(None) = self.process.try_wait() {
            let _ = self.process.kill();
        }
        let _ = self.process.wait();
    }
}
