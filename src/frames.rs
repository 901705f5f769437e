//! Frame files: a rendered image `NAME.png` with its ground truth
//! `NAME.json` (the camera pose and the exact pixel of every visible board
//! point, [`crate::conventions::pixel_centre`]). `vsphere render` and
//! `vsphere simulate --save-frames` write them.

use crate::config::Scenario;
use crate::geometry::{so3, Pose};
use crate::observe::{Frame, ImagePoint, ObserverConfig};
use crate::render::{RendererConfig, RendererError};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The view of `scenario`'s board from the camera pose
/// `desired_from_current` (c*Mc), taken while the camera moved with
/// `camera_velocity` (the screw; only motion blur sees it), rendered
/// through its true camera with its image observer's renderer (the default
/// renderer for geometry scenarios), with the exact pixel of every visible
/// board point.
pub fn render_view(
    scenario: &Scenario,
    desired_from_current: &Pose,
    camera_velocity: &nalgebra::Vector6<f64>,
) -> Result<Frame, RendererError> {
    let renderer_config = match &scenario.observer {
        ObserverConfig::Images { renderer } => renderer.clone(),
        _ => RendererConfig::default(),
    };
    let mut renderer = renderer_config.build(scenario.true_camera.clone(), &scenario.board)?;
    let current_from_board = desired_from_current.inverse() * scenario.desired_from_board();
    let image = renderer.render_moving(&current_from_board, camera_velocity);
    Ok(Frame {
        image: std::sync::Arc::new(image),
        truth: crate::observe::true_pixels(
            scenario.true_camera.as_ref(),
            &scenario.board,
            &current_from_board,
        ),
    })
}

/// A pose as written to files: translation (m) and θu (degrees).
#[derive(Debug, Clone, Serialize)]
pub struct PoseRecord {
    /// Translation (m).
    pub t: [f64; 3],
    /// Rotation vector (degrees).
    pub theta_u_deg: [f64; 3],
}

impl From<&Pose> for PoseRecord {
    fn from(pose: &Pose) -> Self {
        let t = pose.translation.vector;
        let r = so3::log(&pose.rotation.to_rotation_matrix()).map(f64::to_degrees);
        Self {
            t: [t.x, t.y, t.z],
            theta_u_deg: [r.x, r.y, r.z],
        }
    }
}

/// The ground truth of one frame.
#[derive(Debug, Clone, Serialize)]
pub struct FrameTruth {
    /// Iteration of the run, if the frame comes from one (absent for the
    /// desired view and for `render`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iteration: Option<u32>,
    /// Which transforms the poses are.
    pub convention: &'static str,
    /// The camera pose c*Mc (the current camera in the desired frame).
    pub desired_from_current: PoseRecord,
    /// The board pose cMb (the board in the current camera frame).
    pub current_from_board: PoseRecord,
    /// Exact pixels of the visible board points, by name.
    pub truth: BTreeMap<String, [f64; 2]>,
    /// Detected pixels, by name, when a detector ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detected: Option<BTreeMap<String, [f64; 2]>>,
}

fn by_name(points: &[ImagePoint]) -> BTreeMap<String, [f64; 2]> {
    points
        .iter()
        .map(|p| (p.name.to_string(), [p.pixel.x, p.pixel.y]))
        .collect()
}

impl FrameTruth {
    /// The record of `frame`, seen from `desired_from_current`.
    pub fn new(
        iteration: Option<u32>,
        desired_from_current: &Pose,
        current_from_board: &Pose,
        frame: &Frame,
        detected: Option<&[ImagePoint]>,
    ) -> Self {
        Self {
            iteration,
            convention: "desired_from_current = c*Mc, current_from_board = cMb (vsphere::conventions::frames)",
            desired_from_current: desired_from_current.into(),
            current_from_board: current_from_board.into(),
            truth: by_name(&frame.truth),
            detected: detected.map(by_name),
        }
    }
}

/// Why a frame could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {message}")]
pub struct FrameWriteError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

/// Write `stem.png` and `stem.json`.
pub fn write_frame(stem: &Path, frame: &Frame, truth: &FrameTruth) -> Result<(), FrameWriteError> {
    let png = stem.with_extension("png");
    frame.image.save(&png).map_err(|e| FrameWriteError {
        path: png.clone(),
        message: e.to_string(),
    })?;
    let json_path = stem.with_extension("json");
    let text = crate::finite::json_text(truth, true).map_err(|e| FrameWriteError {
        path: json_path.clone(),
        message: e.to_string(),
    })?;
    std::fs::write(&json_path, text + "\n").map_err(|e| FrameWriteError {
        path: json_path,
        message: e.to_string(),
    })
}
