//! Calibration files: vsphere TOML (`calib/*.toml`), Kalibr camchain YAML,
//! OpenCV FileStorage YAML, basalt JSON and ROS camera_info YAML, told apart
//! by content ([`super::formats`]), for every camera model.

use super::formats::{self, CalibrationFormat};
use super::{read, ConfigError};
use crate::camera::{Camera, CameraConfig};
use std::path::Path;

/// Read the camera of a calibration file in any supported format (found by
/// content), unvalidated.
pub fn load_camera_config(path: &Path) -> Result<CameraConfig, ConfigError> {
    let text = read(path)?;
    let parse_error = |message: String| ConfigError::Parse {
        path: path.to_path_buf(),
        message,
    };
    match formats::detect_format(&text) {
        Some(CalibrationFormat::Kalibr) => formats::kalibr::read(&text),
        Some(CalibrationFormat::OpenCv) => formats::opencv::read(path),
        Some(CalibrationFormat::Basalt) => formats::basalt::read(&text),
        Some(CalibrationFormat::Ros) => formats::ros::read(&text),
        // vsphere's TOML, and anything unrecognised, which then gets TOML's
        // own message about what is wrong.
        Some(CalibrationFormat::Vsphere) | None => formats::vsphere::read(&text),
    }
    .map_err(parse_error)
}

/// Load a calibration file in any supported format and validate it into a
/// camera: a vsphere file is `model = "…"` (default `unified`) and the
/// model's fields ([`crate::camera`]).
pub fn load_calibration(path: &Path) -> Result<Camera, ConfigError> {
    load_camera_config(path)?
        .build()
        .map_err(|e| ConfigError::Invalid {
            path: path.to_path_buf(),
            field: e.field.to_string(),
            value: e.value.to_string(),
            expected: e.expected.to_string(),
        })
}

/// Write `camera` to `path` in `format`; a model or coefficient the format
/// cannot carry is an error that names it.
pub fn save_calibration(
    camera: &dyn crate::camera::CentralCamera,
    format: CalibrationFormat,
    path: &Path,
) -> Result<(), ConfigError> {
    let config = camera.config();
    let failed = |message: String| ConfigError::Parse {
        path: path.to_path_buf(),
        message,
    };
    let text = match format {
        CalibrationFormat::Vsphere => formats::vsphere::write(&config),
        CalibrationFormat::Kalibr => formats::kalibr::write(&config),
        CalibrationFormat::Basalt => formats::basalt::write(&config),
        CalibrationFormat::Ros => formats::ros::write(&config),
        CalibrationFormat::OpenCv => return formats::opencv::write(&config, path).map_err(failed),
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
    use crate::camera::{conformance, CentralCamera, UnifiedParams};

    const FORMATS: [CalibrationFormat; 5] = [
        CalibrationFormat::Vsphere,
        CalibrationFormat::Kalibr,
        CalibrationFormat::OpenCv,
        CalibrationFormat::Basalt,
        CalibrationFormat::Ros,
    ];

    /// The example cameras without skew (no format but vsphere's and
    /// OpenCV omnidir carries skew), and their no-skew twins.
    fn cameras() -> Vec<Camera> {
        let mut cameras = conformance::examples();
        for c in cameras.clone() {
            let mut values = c.values();
            if let Some(i) = c.parameters().iter().position(|p| p.name == "skew") {
                values[i] = 0.0;
                cameras.push(c.with_values(&values).unwrap());
            }
        }
        cameras
    }

    /// Which formats carry which cameras: the refusals below are the rest.
    fn carries(format: CalibrationFormat, camera: &dyn CentralCamera) -> bool {
        let values = camera.values();
        let skew = camera
            .parameters()
            .iter()
            .position(|p| p.name == "skew")
            .map_or(0.0, |i| values[i]);
        let model = camera.model();
        match format {
            CalibrationFormat::Vsphere => true,
            CalibrationFormat::OpenCv => !["double-sphere", "eucm"].contains(&model),
            CalibrationFormat::Kalibr => {
                skew == 0.0 && !(model == "pinhole-radtan" && values[8] != 0.0)
            }
            CalibrationFormat::Basalt => {
                skew == 0.0
                    && ["unified", "double-sphere", "eucm", "kannala-brandt"].contains(&model)
            }
            CalibrationFormat::Ros => match model {
                "pinhole-radtan" | "kannala-brandt" => true,
                "unified" => skew == 0.0 && values[5] == 0.0,
                _ => false,
            },
        }
    }

    #[test]
    fn every_model_round_trips_through_every_format_that_carries_it() {
        let dir = tempfile::tempdir().unwrap();
        let mut trips = 0;
        for camera in cameras() {
            for format in FORMATS {
                // A misleading extension: the content decides.
                let path = dir.path().join("calibration.txt");
                let _ = std::fs::remove_file(&path);
                let saved = save_calibration(camera.as_ref(), format, &path);
                if !carries(format, camera.as_ref()) {
                    let err = saved.unwrap_err().to_string();
                    assert!(
                        err.contains("cannot carry") || err.contains("skew") || err.contains("k3"),
                        "{format:?} {}: {err}",
                        camera.model()
                    );
                    continue;
                }
                saved.unwrap_or_else(|e| panic!("{format:?} {}: {e}", camera.model()));
                let text = std::fs::read_to_string(&path).unwrap();
                assert_eq!(formats::detect_format(&text), Some(format), "{text}");
                let back = load_calibration(&path).unwrap();
                // The unified model with ξ = 0 may come back as itself or
                // (ROS) as a distortion-free pinhole-radtan: the same
                // camera, compared by projection below.
                if back.model() == camera.model() {
                    for ((p, a), b) in camera
                        .parameters()
                        .iter()
                        .zip(camera.values())
                        .zip(back.values())
                    {
                        assert!(
                            (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                            "{format:?} {}: {} = {a} came back {b}",
                            camera.model(),
                            p.name
                        );
                    }
                }
                assert_eq!(camera.size(), back.size());
                for p in [
                    nalgebra::Vector3::new(0.2, -0.1, 1.0),
                    nalgebra::Vector3::new(-0.5, 0.4, 1.3),
                ] {
                    let (a, b) = (camera.project(&p).unwrap(), back.project(&p).unwrap());
                    assert!(
                        (a - b).norm() < 1e-9,
                        "{format:?} {}: {a} vs {b}",
                        camera.model()
                    );
                }
                trips += 1;
            }
        }
        assert!(trips >= 25, "{trips}");
    }

    #[test]
    fn basalt_ucm_converts_as_documented() {
        // α = 0.5 → ξ = 1, f_Mei = 2 f_ucm.
        let text = r#"{"value0": {"intrinsics": [{"camera_type": "ucm", "intrinsics":
            {"fx": 150.0, "fy": 151.0, "cx": 652.0, "cy": 511.0, "alpha": 0.5}}], "resolution": [[1304, 1022]]}}"#;
        let CameraConfig::Unified(p) = formats::basalt::read(text).unwrap() else {
            panic!("not unified");
        };
        assert_eq!((p.xi, p.fu, p.fv), (1.0, 300.0, 302.0));
        // The same pixel from both models.
        let ucm = |x: f64, y: f64, z: f64| {
            let d = (x * x + y * y + z * z).sqrt();
            150.0 * x / (0.5 * d + 0.5 * z) + 652.0
        };
        let cam = CameraConfig::Unified(p).build().unwrap();
        let px = cam.project(&nalgebra::Vector3::new(0.3, 0.0, 0.5)).unwrap();
        assert!((px.x - ucm(0.3, 0.0, 0.5)).abs() < 1e-9);
    }

    #[test]
    fn a_kalibr_omni_radtan_camchain_reads_as_unified_radtan() {
        // The new user's file that used to be refused.
        let text = "cam0:\n  camera_model: omni\n  intrinsics: [0.9, 430, 432, 650, 509]\n  distortion_model: radtan\n  distortion_coeffs: [-0.2, 0.04, 0.001, -0.0008]\n  resolution: [1304, 1022]\n";
        let CameraConfig::UnifiedRadtan(p) = formats::kalibr::read(text).unwrap() else {
            panic!("not unified-radtan");
        };
        assert_eq!(
            (p.xi, p.fu, p.fv, p.u0, p.v0),
            (0.9, 430.0, 432.0, 650.0, 509.0)
        );
        assert_eq!((p.k1, p.k2, p.p1, p.p2), (-0.2, 0.04, 0.001, -0.0008));
        let pinhole = "cam0:\n  camera_model: pinhole\n  intrinsics: [900, 900, 652, 511]\n  resolution: [1304, 1022]\n";
        assert_eq!(
            formats::kalibr::read(pinhole).unwrap(),
            CameraConfig::Unified(UnifiedParams {
                fu: 900.0,
                fv: 900.0,
                skew: 0.0,
                u0: 652.0,
                v0: 511.0,
                xi: 0.0,
                width: 1304,
                height: 1022
            })
        );
        // A distortion vsphere does not model is refused by name.
        let fov = "cam0:\n  camera_model: pinhole\n  intrinsics: [900, 900, 652, 511]\n  distortion_model: fov\n  distortion_coeffs: [0.9]\n  resolution: [1304, 1022]\n";
        let err = formats::kalibr::read(fov).unwrap_err();
        assert!(
            err.contains("`fov`") && err.contains("not modelled"),
            "{err}"
        );
    }

    #[test]
    fn a_vsphere_file_without_a_model_is_unified_and_an_unknown_model_is_named() {
        let unified = formats::vsphere::read(
            "fu = 300.0\nfv = 300.0\nu0 = 652.0\nv0 = 511.0\nxi = 1.0\nwidth = 1304\nheight = 1022\n",
        )
        .unwrap();
        assert!(matches!(unified, CameraConfig::Unified(p) if p.xi == 1.0));
        let err = formats::vsphere::read("model = \"fov\"\nfu = 300.0\n").unwrap_err();
        assert!(
            err.contains("\"fov\"") && err.contains("kannala-brandt"),
            "{err}"
        );
        let err = formats::vsphere::read(
            "model = \"kannala-brandt\"\nfu = 300.0\nfv = 300.0\nu0 = 652.0\nv0 = 511.0\nxi = 1.0\nwidth = 1304\nheight = 1022\n",
        )
        .unwrap_err();
        assert!(err.contains("xi"), "{err}");
    }
}
