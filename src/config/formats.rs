//! Calibration file formats, told apart by content (never by extension),
//! each converted to and from the unified model's parameters.
//!
//! | format | recognised by | conversion |
//! |---|---|---|
//! | vsphere TOML | `fu = …` keys (optional `model = "unified"`) | as is |
//! | Kalibr `camchain.yaml` | a `camera_model:` entry | `omni`: intrinsics `[ξ, fu, fv, pu, pv]`; `pinhole`: `[fu, fv, pu, pv]`, ξ = 0 |
//! | OpenCV omnidir (FileStorage YAML) | a `%YAML` header | `K` (3 × 3: fu, skew, u0; fv, v0), `xi`, `D` |
//! | basalt (JSON) | a `value0` object | `ucm`: ξ = α/(1 − α), f_Mei = f_ucm (1 + ξ); `pinhole`: ξ = 0 |
//!
//! The UCM conversion follows from u = f_ucm x/(α d + (1 − α) z) + c: dividing
//! by 1 − α gives the unified model's u = f_Mei x/(z + ξ d) + c with
//! ξ = α/(1 − α) and f_Mei = f_ucm/(1 − α) = f_ucm (1 + ξ).
//!
//! The unified model here has no lens distortion: a file with non-zero
//! distortion coefficients is refused with an error that names them.
//! Pixel coordinates are taken as they are: Kalibr, OpenCV and basalt all put
//! pixel centres at integers ([`crate::conventions::pixel_centre`]).

use crate::camera::UnifiedParams;
use opencv::core::{
    FileNodeTraitConst, FileStorage, FileStorageTrait, FileStorageTraitConst, Mat, MatTraitConst,
};

/// A calibration file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationFormat {
    /// vsphere's TOML.
    Vsphere,
    /// Kalibr's camchain YAML (first camera).
    Kalibr,
    /// OpenCV omnidir FileStorage YAML.
    OpenCv,
    /// basalt's calibration JSON (first camera).
    Basalt,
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
    } else if text
        .parse::<toml::Table>()
        .is_ok_and(|t| t.contains_key("fu"))
    {
        Some(CalibrationFormat::Vsphere)
    } else {
        None
    }
}

fn no_distortion(coefficients: &[f64], what: &str) -> Result<(), String> {
    if coefficients.iter().all(|c| *c == 0.0) {
        Ok(())
    } else {
        Err(format!(
            "{what} = {coefficients:?}: lens distortion is not modelled; give a distortion-free unified calibration"
        ))
    }
}

/// Parameters from a Kalibr camchain (its first camera, `cam0`).
pub fn from_kalibr(text: &str) -> Result<UnifiedParams, String> {
    let docs =
        yaml_rust2::YamlLoader::load_from_str(text).map_err(|e| format!("not valid YAML: {e}"))?;
    let doc = docs.first().ok_or("empty YAML document")?;
    let cam = &doc["cam0"];
    if cam.is_badvalue() {
        return Err("no `cam0` entry".into());
    }
    let numbers = |key: &str| -> Result<Vec<f64>, String> {
        cam[key]
            .as_vec()
            .ok_or(format!("`cam0.{key}` is missing or not a list"))?
            .iter()
            .map(|v| {
                v.as_f64()
                    .or_else(|| v.as_i64().map(|i| i as f64))
                    .ok_or(format!("`cam0.{key}` has a non-number"))
            })
            .collect()
    };
    let model = cam["camera_model"]
        .as_str()
        .ok_or("`cam0.camera_model` is missing")?;
    let intrinsics = numbers("intrinsics")?;
    let resolution = numbers("resolution")?;
    if resolution.len() != 2 {
        return Err(format!(
            "`cam0.resolution` = {resolution:?}: expected [width, height]"
        ));
    }
    if let Ok(d) = numbers("distortion_coeffs") {
        no_distortion(&d, "cam0.distortion_coeffs")?;
    }
    let (xi, k) = match (model, intrinsics.as_slice()) {
        ("omni", [xi, fu, fv, pu, pv]) => (*xi, [*fu, *fv, *pu, *pv]),
        ("pinhole", [fu, fv, pu, pv]) => (0.0, [*fu, *fv, *pu, *pv]),
        (m, i) => {
            return Err(format!(
                "`cam0`: camera_model `{m}` with intrinsics {i:?}: expected `omni` with [xi, fu, fv, pu, pv] or `pinhole` with [fu, fv, pu, pv]"
            ))
        }
    };
    Ok(UnifiedParams {
        fu: k[0],
        fv: k[1],
        skew: 0.0,
        u0: k[2],
        v0: k[3],
        xi,
        width: resolution[0] as u32,
        height: resolution[1] as u32,
    })
}

/// A Kalibr camchain with one camera (`omni`, or `pinhole` when ξ = 0 and
/// there is no skew).
pub fn to_kalibr(p: &UnifiedParams) -> Result<String, String> {
    if p.skew != 0.0 {
        return Err(format!("skew = {}: Kalibr's models have no skew", p.skew));
    }
    let (model, intrinsics) = if p.xi == 0.0 {
        (
            "pinhole",
            format!("[{}, {}, {}, {}]", p.fu, p.fv, p.u0, p.v0),
        )
    } else {
        (
            "omni",
            format!("[{}, {}, {}, {}, {}]", p.xi, p.fu, p.fv, p.u0, p.v0),
        )
    };
    Ok(format!(
        "cam0:\n  camera_model: {model}\n  intrinsics: {intrinsics}\n  distortion_model: none\n  distortion_coeffs: []\n  resolution: [{}, {}]\n",
        p.width, p.height
    ))
}

/// basalt's JSON: its first camera, `ucm` or `pinhole`.
pub fn from_basalt(text: &str) -> Result<UnifiedParams, String> {
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
    let cam = &v["value0"]["intrinsics"][0];
    let kind = cam["camera_type"]
        .as_str()
        .ok_or("`value0.intrinsics[0].camera_type` is missing")?;
    let field = |k: &str| {
        cam["intrinsics"][k]
            .as_f64()
            .ok_or(format!("`value0.intrinsics[0].intrinsics.{k}` is missing"))
    };
    let (w, h) = (
        v["value0"]["resolution"][0][0]
            .as_u64()
            .ok_or("`value0.resolution[0]` is missing")?,
        v["value0"]["resolution"][0][1]
            .as_u64()
            .ok_or("`value0.resolution[0]` is missing")?,
    );
    let (fx, fy, cx, cy) = (field("fx")?, field("fy")?, field("cx")?, field("cy")?);
    let (xi, scale) = match kind {
        "ucm" => {
            let alpha = field("alpha")?;
            if !(0.0..1.0).contains(&alpha) {
                return Err(format!("ucm alpha = {alpha}: expected 0 ≤ α < 1"));
            }
            let xi = alpha / (1.0 - alpha);
            (xi, 1.0 + xi)
        }
        "pinhole" => (0.0, 1.0),
        other => {
            return Err(format!(
                "camera_type `{other}`: expected `ucm` or `pinhole`"
            ))
        }
    };
    Ok(UnifiedParams {
        fu: fx * scale,
        fv: fy * scale,
        skew: 0.0,
        u0: cx,
        v0: cy,
        xi,
        width: w as u32,
        height: h as u32,
    })
}

/// basalt's JSON for one `ucm` camera (α = ξ/(1 + ξ), f_ucm = f_Mei/(1 + ξ)).
pub fn to_basalt(p: &UnifiedParams) -> Result<String, String> {
    if p.skew != 0.0 {
        return Err(format!("skew = {}: basalt's models have no skew", p.skew));
    }
    let alpha = p.xi / (1.0 + p.xi);
    let v = serde_json::json!({
        "value0": {
            "T_imu_cam": [],
            "intrinsics": [{
                "camera_type": "ucm",
                "intrinsics": { "fx": p.fu / (1.0 + p.xi), "fy": p.fv / (1.0 + p.xi), "cx": p.u0, "cy": p.v0, "alpha": alpha }
            }],
            "resolution": [[p.width, p.height]]
        }
    });
    crate::finite::json_text(&v, true).map_err(|e| e.to_string())
}

fn cv(e: opencv::Error) -> String {
    e.message
}

/// OpenCV omnidir FileStorage YAML (`K`, `xi`, `D`, and `image_width`,
/// `image_height`), read through OpenCV's own parser from `path`.
pub fn from_opencv(path: &std::path::Path) -> Result<UnifiedParams, String> {
    let fs = FileStorage::new(path, opencv::core::FileStorage_Mode::READ as i32, "").map_err(cv)?;
    if !fs.is_opened().map_err(cv)? {
        return Err("OpenCV cannot open it".into());
    }
    let k = fs.get("K").map_err(cv)?.mat().map_err(cv)?;
    if k.rows() != 3 || k.cols() != 3 {
        return Err(format!("`K` is {}×{}: expected 3×3", k.rows(), k.cols()));
    }
    let at = |r, c| k.at_2d::<f64>(r, c).copied().map_err(cv);
    let xi = fs.get("xi").map_err(cv)?;
    let xi = if xi.is_seq().map_err(cv)? || xi.typ().map_err(cv)? == opencv::core::FileNode_MAP {
        xi.mat().map_err(cv)?.at::<f64>(0).copied().map_err(cv)?
    } else {
        xi.real().map_err(cv)?
    };
    let d = fs.get("D").map_err(cv)?;
    if !d.is_none().map_err(cv)? {
        let d = d.mat().map_err(cv)?;
        let coefficients: Vec<f64> = (0..d.total() as i32)
            .filter_map(|i| d.at::<f64>(i).ok().copied())
            .collect();
        no_distortion(&coefficients, "D")?;
    }
    let size = |key: &str| -> Result<u32, String> {
        let n = fs.get(key).map_err(cv)?;
        if n.is_none().map_err(cv)? {
            return Err(format!("`{key}` is missing"));
        }
        Ok(n.to_i32().map_err(cv)? as u32)
    };
    Ok(UnifiedParams {
        fu: at(0, 0)?,
        skew: at(0, 1)?,
        u0: at(0, 2)?,
        fv: at(1, 1)?,
        v0: at(1, 2)?,
        xi,
        width: size("image_width")?,
        height: size("image_height")?,
    })
}

/// Write OpenCV omnidir FileStorage YAML to `path`.
pub fn to_opencv(p: &UnifiedParams, path: &std::path::Path) -> Result<(), String> {
    let mut fs =
        FileStorage::new(path, opencv::core::FileStorage_Mode::WRITE as i32, "").map_err(cv)?;
    let k = Mat::from_slice_2d(&[[p.fu, p.skew, p.u0], [0.0, p.fv, p.v0], [0.0, 0.0, 1.0]])
        .map_err(cv)?;
    let d = Mat::from_slice_2d(&[[0.0f64, 0.0, 0.0, 0.0]]).map_err(cv)?;
    fs.write_mat("K", &k).map_err(cv)?;
    fs.write_f64("xi", p.xi).map_err(cv)?;
    fs.write_mat("D", &d).map_err(cv)?;
    fs.write_i32("image_width", p.width as i32).map_err(cv)?;
    fs.write_i32("image_height", p.height as i32).map_err(cv)?;
    fs.release().map_err(cv)
}

/// vsphere's TOML.
pub fn to_vsphere(p: &UnifiedParams) -> Result<String, String> {
    let body = toml::to_string(p).map_err(|e| e.to_string())?;
    Ok(format!("model = \"unified\"\n{body}"))
}
