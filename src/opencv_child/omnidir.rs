//! `cv::omnidir::calibrate` (OpenCV contrib's ccalib, Mei's model) through
//! the helper: the question and the answer as JSON (exact for every
//! `f64`). [`crate::baseline::opencv_calibration`] asks it.

use super::{wire, Child, ChildError};
use serde::{Deserialize, Serialize};
use std::ffi::OsStr;
use std::io::Write;

/// What to calibrate: the views' board points (z = 0, metres) and pixels
/// (OpenCV's convention: pixel centres at integers).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Hold k1, k2, p1, p2 at 0 (the `unified` model); free for
    /// `unified-radtan`. The skew is always held at 0.
    pub fix_distortion: bool,
    /// Per view, its points' (x, y) on the board.
    pub board: Vec<Vec<[f64; 2]>>,
    /// Per view, its points' pixels, in the order of `board`.
    pub pixels: Vec<Vec<[f64; 2]>>,
    /// The solver's stop: at most this many iterations…
    pub max_iterations: u32,
    /// …or a change below this.
    pub epsilon: f64,
}

/// What `cv::omnidir::calibrate` returned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// K, by rows.
    pub k: [[f64; 3]; 3],
    /// ξ.
    pub xi: f64,
    /// D: k1, k2, p1, p2.
    pub d: Vec<f64>,
    /// Indices (into the request's views) of the views it used.
    pub used: Vec<usize>,
    /// Per used view, θu of camera_from_board (OpenCV's `rvec`).
    pub rvecs: Vec<[f64; 3]>,
    /// Per used view, the translation of camera_from_board (`tvec`, m).
    pub tvecs: Vec<[f64; 3]>,
}

/// Run `cv::omnidir::calibrate` on `request` in the helper.
pub fn calibrate(request: &Request) -> Result<Solution, ChildError> {
    let mut child = Child::start(&[OsStr::new("omnidir")])?;
    let json = serde_json::to_vec(request).map_err(|e| ChildError::Broken {
        doing: "omnidir",
        message: e.to_string(),
    })?;
    if let Some(stdin) = child.stdin() {
        // A write error means the helper stopped: its last line says why.
        let _ = stdin.write_all(&json).and_then(|()| stdin.flush());
    }
    child.close_stdin();
    let line = child.line("calibrating with omnidir")?;
    if let Some(why) = wire::error_of(&line) {
        let _ = child.wait("omnidir");
        return Err(ChildError::Failed(why.to_string()));
    }
    let solution = line
        .strip_prefix("result ")
        .ok_or_else(|| ChildError::Broken {
            doing: "omnidir",
            message: format!("unexpected line `{line}`"),
        })
        .and_then(|json| {
            serde_json::from_str::<Solution>(json).map_err(|e| ChildError::Broken {
                doing: "omnidir",
                message: format!("its answer is not a solution: {e}"),
            })
        })?;
    child.wait("omnidir")?;
    let views = solution.used.len();
    if solution.rvecs.len() != views
        || solution.tvecs.len() != views
        || solution.used.iter().any(|&i| i >= request.board.len())
    {
        return Err(ChildError::Broken {
            doing: "omnidir",
            message: format!(
                "its answer has {} used views of {}, {} rvecs, {} tvecs",
                views,
                request.board.len(),
                solution.rvecs.len(),
                solution.tvecs.len()
            ),
        });
    }
    Ok(solution)
}
