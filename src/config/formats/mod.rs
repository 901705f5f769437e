//! Calibration file formats, told apart by content (never by extension),
//! each converted to and from [`CameraConfig`] in a file of its own that
//! states how its conventions map onto vsphere's:
//!
//! | format | recognised by | models |
//! |---|---|---|
//! | vsphere TOML ([`vsphere`]) | `fu = …` keys | every model, by `model = "…"` |
//! | Kalibr camchain ([`kalibr`]) | a `camera_model:` entry | `omni` ± `radtan`, `pinhole` + `none`/`radtan`/`equi`, `ds`, `eucm` |
//! | OpenCV FileStorage YAML ([`opencv`]) | a `%YAML` header | `omnidir` (K, xi, D), `fisheye` (K, D of 4), `calibrateCamera` (camera_matrix, distortion_coefficients) |
//! | basalt JSON ([`basalt`]) | a `value0` object | `ucm`, `ds`, `eucm`, `kb4`, `pinhole` |
//! | ROS camera_info YAML ([`ros`]) | `camera_matrix:` and `distortion_model:` | `plumb_bob`, `equidistant` |
//!
//! Pixel coordinates are taken as they are: Kalibr, OpenCV, basalt and ROS
//! all put pixel centres at integers
//! ([`crate::conventions::pixel_centre`]). A model or coefficient a format
//! cannot carry is refused with an error that names it, never dropped.

pub mod basalt;
pub mod kalibr;
pub mod opencv;
pub mod ros;
pub mod vsphere;

use crate::camera::CameraConfig;

/// A calibration file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationFormat {
    /// vsphere's TOML.
    Vsphere,
    /// Kalibr's camchain YAML (first camera).
    Kalibr,
    /// OpenCV FileStorage YAML (omnidir, fisheye or calibrateCamera).
    OpenCv,
    /// basalt's calibration JSON (first camera).
    Basalt,
    /// ROS `camera_info` YAML (camera_calibration_parsers).
    Ros,
}

/// Which format `text` is in, by content.
pub fn detect_format(text: &str) -> Option<CalibrationFormat> {
    let trimmed = text.trim_start();
    if trimmed.starts_with("%YAML") {
        Some(CalibrationFormat::OpenCv)
    } else if trimmed.starts_with('{') && text.contains("\"value0\"") {
        Some(CalibrationFormat::Basalt)
    } else if text.contains("camera_model:") {
        Some(CalibrationFormat::Kalibr)
    } else if text.contains("camera_matrix:") && text.contains("distortion_model:") {
        Some(CalibrationFormat::Ros)
    } else if text
        .parse::<toml::Table>()
        .is_ok_and(|t| t.contains_key("fu"))
    {
        Some(CalibrationFormat::Vsphere)
    } else {
        None
    }
}

/// Refuse a non-zero skew, which `format` cannot carry.
pub(crate) fn no_skew(skew: f64, format: &str) -> Result<(), String> {
    if skew == 0.0 {
        Ok(())
    } else {
        Err(format!("skew = {skew}: {format}'s models have no skew"))
    }
}

/// The model's name and the formats that carry it, for refusals.
pub(crate) fn cannot_carry(config: &CameraConfig, format: &str, carried: &str) -> String {
    let model = config.build().map(|c| c.model()).unwrap_or("this");
    format!("{format} cannot carry the {model} model (it carries {carried})")
}
