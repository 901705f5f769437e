//! ROS `camera_info` YAML, as `camera_calibration_parsers` reads and writes
//! it (and the ROS calibrator saves it).
//!
//! | vsphere model | `distortion_model` | `distortion_coefficients` |
//! |---|---|---|
//! | `pinhole-radtan` | `plumb_bob` | [k1, k2, p1, p2, k3] |
//! | `kannala-brandt` | `equidistant` | [k1, k2, k3, k4] |
//! | `unified`, ξ = 0 (written only) | `plumb_bob` | zeros |
//!
//! `camera_matrix` is K row-major (its skew entry must be 0);
//! `rectification_matrix` and `projection_matrix` describe stereo
//! rectification, which vsphere does not use: they are written for a
//! monocular camera (identity, [K | 0]) and ignored on reading.
//! `rational_polynomial` is read as plumb_bob when its k4–k6 are zero.

use super::cannot_carry;
use crate::camera::{CameraConfig, KannalaBrandtParams, PinholeRadtanParams};

/// The camera of a ROS camera_info YAML text.
pub fn read(text: &str) -> Result<CameraConfig, String> {
    let docs =
        yaml_rust2::YamlLoader::load_from_str(text).map_err(|e| format!("not valid YAML: {e}"))?;
    let doc = docs.first().ok_or("empty YAML document")?;
    let side = |key: &str| -> Result<u32, String> {
        doc[key]
            .as_i64()
            .and_then(|n| u32::try_from(n).ok())
            .filter(|&n| n > 0)
            .ok_or(format!("`{key}` is missing or not a positive whole number"))
    };
    let data = |key: &str| -> Result<Vec<f64>, String> {
        doc[key]["data"]
            .as_vec()
            .ok_or(format!("`{key}.data` is missing or not a list"))?
            .iter()
            .map(|v| {
                v.as_f64()
                    .or_else(|| v.as_i64().map(|i| i as f64))
                    .ok_or(format!("`{key}.data` has a non-number"))
            })
            .collect()
    };
    let (width, height) = (side("image_width")?, side("image_height")?);
    let k = data("camera_matrix")?;
    let [fu, skew, u0, _, fv, v0, ..] = k[..] else {
        return Err(format!(
            "`camera_matrix.data` has {} values: expected 9",
            k.len()
        ));
    };
    if k.len() != 9 {
        return Err(format!(
            "`camera_matrix.data` has {} values: expected 9",
            k.len()
        ));
    }
    if skew != 0.0 {
        return Err(format!(
            "camera_matrix skew = {skew}: the ROS models have no skew"
        ));
    }
    let model = doc["distortion_model"]
        .as_str()
        .ok_or("`distortion_model` is missing")?;
    let d = data("distortion_coefficients")?;
    match model {
        "plumb_bob" | "rational_polynomial" => {
            if let Some(i) = d.iter().skip(5).position(|&c| c != 0.0) {
                return Err(format!(
                    "distortion coefficient k{} = {} is not modelled: pinhole-radtan carries k1, k2, p1, p2, k3",
                    i + 4,
                    d[i + 5]
                ));
            }
            if d.len() < 4 {
                return Err(format!(
                    "`distortion_coefficients.data` has {} values: {model} takes 5",
                    d.len()
                ));
            }
            let c = |i: usize| d.get(i).copied().unwrap_or(0.0);
            Ok(CameraConfig::PinholeRadtan(PinholeRadtanParams {
                fu,
                fv,
                u0,
                v0,
                k1: c(0),
                k2: c(1),
                p1: c(2),
                p2: c(3),
                k3: c(4),
                width,
                height,
            }))
        }
        "equidistant" => {
            let [k1, k2, k3, k4] = d[..] else {
                return Err(format!(
                    "`distortion_coefficients.data` has {} values: equidistant takes 4",
                    d.len()
                ));
            };
            Ok(CameraConfig::KannalaBrandt(KannalaBrandtParams {
                fu,
                fv,
                u0,
                v0,
                k1,
                k2,
                k3,
                k4,
                width,
                height,
            }))
        }
        other => Err(format!(
            "distortion_model `{other}` is not modelled: expected plumb_bob, rational_polynomial or equidistant"
        )),
    }
}

/// ROS camera_info YAML for `config`.
pub fn write(config: &CameraConfig) -> Result<String, String> {
    let (fu, fv, u0, v0, model, d, width, height) = match *config {
        CameraConfig::PinholeRadtan(p) => (
            p.fu,
            p.fv,
            p.u0,
            p.v0,
            "plumb_bob",
            vec![p.k1, p.k2, p.p1, p.p2, p.k3],
            p.width,
            p.height,
        ),
        CameraConfig::KannalaBrandt(p) => (
            p.fu,
            p.fv,
            p.u0,
            p.v0,
            "equidistant",
            vec![p.k1, p.k2, p.k3, p.k4],
            p.width,
            p.height,
        ),
        CameraConfig::Unified(p) if p.xi == 0.0 && p.skew == 0.0 => (
            p.fu,
            p.fv,
            p.u0,
            p.v0,
            "plumb_bob",
            vec![0.0; 5],
            p.width,
            p.height,
        ),
        _ => {
            return Err(cannot_carry(
                config,
                "ROS camera_info",
                "pinhole-radtan as plumb_bob, kannala-brandt as equidistant, and unified with ξ = 0 and no skew",
            ))
        }
    };
    let list = |v: &[f64]| {
        let items: Vec<String> = v.iter().map(|x| x.to_string()).collect();
        format!("[{}]", items.join(", "))
    };
    Ok(format!(
        "image_width: {width}\nimage_height: {height}\ncamera_name: vsphere\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: {}\ndistortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: {}\n  data: {}\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: {}\n",
        list(&[fu, 0.0, u0, 0.0, fv, v0, 0.0, 0.0, 1.0]),
        d.len(),
        list(&d),
        list(&[fu, 0.0, u0, 0.0, 0.0, fv, v0, 0.0, 0.0, 0.0, 1.0, 0.0]),
    ))
}
