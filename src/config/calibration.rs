//! Calibration files: vsphere TOML (`calib/*.toml`), Kalibr camchain YAML,
//! OpenCV omnidir YAML and basalt JSON, told apart by content
//! ([`super::formats`]).

use super::formats::{self, CalibrationFormat};
use super::{parse_table, parse_toml_table, read, ConfigError};
use crate::camera::{UnifiedCamera, UnifiedParams};
use std::path::Path;

/// The camera models a vsphere calibration file may name.
const MODELS: &[&str] = &["unified"];

fn vsphere_params(path: &Path, text: &str) -> Result<UnifiedParams, ConfigError> {
    let mut table = parse_toml_table(path, text)?;
    if let Some(model) = table.remove("model") {
        if model.as_str().is_none_or(|m| !MODELS.contains(&m)) {
            return Err(ConfigError::Invalid {
                path: path.to_path_buf(),
                field: "model".into(),
                value: model.to_string(),
                expected: format!("one of {MODELS:?}"),
            });
        }
    }
    parse_table(path, table)
}

/// Load a calibration file in any supported format (found by content) and
/// validate it: a vsphere file is an optional `model = "unified"` and the
/// fields of [`UnifiedParams`].
pub fn load_calibration(path: &Path) -> Result<UnifiedCamera, ConfigError> {
    let text = read(path)?;
    let parse_error = |message: String| ConfigError::Parse {
        path: path.to_path_buf(),
        message,
    };
    let params = match formats::detect_format(&text) {
        Some(CalibrationFormat::Kalibr) => formats::from_kalibr(&text).map_err(parse_error)?,
        Some(CalibrationFormat::OpenCv) => formats::from_opencv(path).map_err(parse_error)?,
        Some(CalibrationFormat::Basalt) => formats::from_basalt(&text).map_err(parse_error)?,
        // vsphere's TOML, and anything unrecognised, which then gets TOML's
        // own message about what is wrong.
        Some(CalibrationFormat::Vsphere) | None => vsphere_params(path, &text)?,
    };
    UnifiedCamera::new(params).map_err(|e| ConfigError::Invalid {
        path: path.to_path_buf(),
        field: e.field.to_string(),
        value: e.value.to_string(),
        expected: e.expected.to_string(),
    })
}

/// Write `camera` to `path` in `format`.
pub fn save_calibration(
    camera: &UnifiedCamera,
    format: CalibrationFormat,
    path: &Path,
) -> Result<(), ConfigError> {
    let p = camera.params();
    let failed = |message: String| ConfigError::Parse {
        path: path.to_path_buf(),
        message,
    };
    let text = match format {
        CalibrationFormat::Vsphere => formats::to_vsphere(p),
        CalibrationFormat::Kalibr => formats::to_kalibr(p),
        CalibrationFormat::Basalt => formats::to_basalt(p),
        CalibrationFormat::OpenCv => return formats::to_opencv(p, path).map_err(failed),
    }
    .map_err(failed)?;
    std::fs::write(path, text).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cameras() -> Vec<UnifiedCamera> {
        vec![
            crate::testing::camera(0.0, 900.0),
            crate::testing::camera(1.0, 303.0),
            crate::testing::camera(0.8, 410.5),
        ]
    }

    #[test]
    fn every_format_round_trips_and_is_found_by_content() {
        let dir = tempfile::tempdir().unwrap();
        for camera in cameras() {
            for format in [
                CalibrationFormat::Vsphere,
                CalibrationFormat::Kalibr,
                CalibrationFormat::OpenCv,
                CalibrationFormat::Basalt,
            ] {
                // A misleading extension: the content decides.
                let path = dir.path().join("calibration.txt");
                save_calibration(&camera, format, &path).unwrap();
                let text = std::fs::read_to_string(&path).unwrap();
                assert_eq!(formats::detect_format(&text), Some(format), "{text}");
                let back = load_calibration(&path).unwrap();
                let (a, b) = (camera.params(), back.params());
                for (x, y) in [
                    (a.fu, b.fu),
                    (a.fv, b.fv),
                    (a.u0, b.u0),
                    (a.v0, b.v0),
                    (a.xi, b.xi),
                ] {
                    assert!(
                        (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                        "{format:?}: {x} vs {y}"
                    );
                }
                assert_eq!((a.width, a.height), (b.width, b.height));
            }
        }
    }

    #[test]
    fn basalt_ucm_converts_as_documented() {
        // α = 0.5 → ξ = 1, f_Mei = 2 f_ucm.
        let text = r#"{"value0": {"intrinsics": [{"camera_type": "ucm", "intrinsics":
            {"fx": 150.0, "fy": 151.0, "cx": 652.0, "cy": 511.0, "alpha": 0.5}}], "resolution": [[1304, 1022]]}}"#;
        let p = formats::from_basalt(text).unwrap();
        assert_eq!((p.xi, p.fu, p.fv), (1.0, 300.0, 302.0));
        // The same pixel from both models.
        let ucm = |x: f64, y: f64, z: f64| {
            let d = (x * x + y * y + z * z).sqrt();
            150.0 * x / (0.5 * d + 0.5 * z) + 652.0
        };
        let cam = UnifiedCamera::new(p).unwrap();
        let px =
            crate::camera::CentralCamera::project(&cam, &nalgebra::Vector3::new(0.3, 0.0, 0.5))
                .unwrap();
        assert!((px.x - ucm(0.3, 0.0, 0.5)).abs() < 1e-9);
    }

    #[test]
    fn kalibr_distortion_is_refused_by_name() {
        let text = "cam0:\n  camera_model: omni\n  intrinsics: [1.0, 300, 300, 652, 511]\n  distortion_model: radtan\n  distortion_coeffs: [0.1, 0, 0, 0]\n  resolution: [1304, 1022]\n";
        let err = formats::from_kalibr(text).unwrap_err();
        assert!(
            err.contains("distortion_coeffs") && err.contains("not modelled"),
            "{err}"
        );
        let pinhole = "cam0:\n  camera_model: pinhole\n  intrinsics: [900, 900, 652, 511]\n  resolution: [1304, 1022]\n";
        let p = formats::from_kalibr(pinhole).unwrap();
        assert_eq!((p.xi, p.fu, p.u0), (0.0, 900.0, 652.0));
    }
}
