//! Kalibr's camchain YAML, its first camera (`cam0`).
//!
//! | vsphere model | `camera_model` | `intrinsics` | `distortion_model` | `distortion_coeffs` |
//! |---|---|---|---|---|
//! | `unified`, ξ = 0 | `pinhole` | [fu, fv, pu, pv] | `none` | [] |
//! | `unified` | `omni` | [ξ, fu, fv, pu, pv] | `none` | [] |
//! | `unified-radtan` | `omni` | [ξ, fu, fv, pu, pv] | `radtan` | [k1, k2, p1, p2] |
//! | `pinhole-radtan` (k3 = 0) | `pinhole` | [fu, fv, pu, pv] | `radtan` | [k1, k2, p1, p2] |
//! | `kannala-brandt` | `pinhole` | [fu, fv, pu, pv] | `equi` | [k1, k2, k3, k4] |
//! | `double-sphere` | `ds` | [ξ, α, fu, fv, pu, pv] | `none` | [] |
//! | `eucm` | `eucm` | [α, β, fu, fv, pu, pv] | `none` | [] |
//!
//! Kalibr's radtan calls the tangential terms r1, r2; they are OpenCV's and
//! vsphere's p1, p2, in that order. Kalibr has no skew and no k3: a camera
//! with either is refused. Kalibr's `pinhole` without distortion reads as
//! the unified model with ξ = 0 (what vsphere wrote before it had other
//! models).

use super::no_skew;
use crate::camera::{
    CameraConfig, DoubleSphereParams, EucmParams, KannalaBrandtParams, PinholeRadtanParams,
    UnifiedParams, UnifiedRadtanParams,
};

/// The camera of a Kalibr camchain's `cam0`.
pub fn read(text: &str) -> Result<CameraConfig, String> {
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
    let [width, height] = resolution[..] else {
        return Err(format!(
            "`cam0.resolution` = {resolution:?}: expected [width, height]"
        ));
    };
    if !(width >= 1.0 && height >= 1.0 && width.fract() == 0.0 && height.fract() == 0.0) {
        return Err(format!(
            "`cam0.resolution` = {resolution:?}: expected whole numbers of pixels ≥ 1"
        ));
    }
    let (width, height) = (width as u32, height as u32);
    let distortion = cam["distortion_model"].as_str().unwrap_or("none");
    let coeffs = if cam["distortion_coeffs"].is_badvalue() {
        Vec::new()
    } else {
        numbers("distortion_coeffs")?
    };
    let coefficients = |n: usize| -> Result<Vec<f64>, String> {
        match coeffs.len() {
            0 => Ok(vec![0.0; n]),
            len if len == n => Ok(coeffs.clone()),
            len => Err(format!(
                "`cam0.distortion_coeffs` has {len} values: `{distortion}` takes {n}"
            )),
        }
    };
    let expected = "`omni` with [xi, fu, fv, pu, pv], `pinhole` with [fu, fv, pu, pv], `ds` with [xi, alpha, fu, fv, pu, pv] or `eucm` with [alpha, beta, fu, fv, pu, pv]";
    Ok(match (model, distortion, intrinsics.as_slice()) {
        ("pinhole", "none", &[fu, fv, u0, v0]) => {
            coefficients(0)?;
            CameraConfig::Unified(UnifiedParams {
                fu,
                fv,
                skew: 0.0,
                u0,
                v0,
                xi: 0.0,
                width,
                height,
            })
        }
        ("omni", "none", &[xi, fu, fv, u0, v0]) => {
            coefficients(0)?;
            CameraConfig::Unified(UnifiedParams {
                fu,
                fv,
                skew: 0.0,
                u0,
                v0,
                xi,
                width,
                height,
            })
        }
        ("omni", "radtan", &[xi, fu, fv, u0, v0]) => {
            let k = coefficients(4)?;
            CameraConfig::UnifiedRadtan(UnifiedRadtanParams {
                fu,
                fv,
                skew: 0.0,
                u0,
                v0,
                xi,
                k1: k[0],
                k2: k[1],
                p1: k[2],
                p2: k[3],
                width,
                height,
            })
        }
        ("pinhole", "radtan", &[fu, fv, u0, v0]) => {
            let k = coefficients(4)?;
            CameraConfig::PinholeRadtan(PinholeRadtanParams {
                fu,
                fv,
                u0,
                v0,
                k1: k[0],
                k2: k[1],
                p1: k[2],
                p2: k[3],
                k3: 0.0,
                width,
                height,
            })
        }
        ("pinhole", "equi", &[fu, fv, u0, v0]) => {
            let k = coefficients(4)?;
            CameraConfig::KannalaBrandt(KannalaBrandtParams {
                fu,
                fv,
                u0,
                v0,
                k1: k[0],
                k2: k[1],
                k3: k[2],
                k4: k[3],
                width,
                height,
            })
        }
        ("ds", "none", &[xi, alpha, fu, fv, u0, v0]) => {
            coefficients(0)?;
            CameraConfig::DoubleSphere(DoubleSphereParams {
                fu,
                fv,
                u0,
                v0,
                xi,
                alpha,
                width,
                height,
            })
        }
        ("eucm", "none", &[alpha, beta, fu, fv, u0, v0]) => {
            coefficients(0)?;
            CameraConfig::Eucm(EucmParams {
                fu,
                fv,
                u0,
                v0,
                alpha,
                beta,
                width,
                height,
            })
        }
        (m, d, i) if ["pinhole", "omni", "ds", "eucm"].contains(&m) && !["none", "radtan", "equi"].contains(&d) => {
            return Err(format!(
                "`cam0`: distortion_model `{d}` with camera_model `{m}` and intrinsics {i:?} is not modelled: expected `none`, `radtan` (pinhole, omni) or `equi` (pinhole)"
            ))
        }
        (m, d, i) => {
            return Err(format!(
                "`cam0`: camera_model `{m}` with distortion_model `{d}` and intrinsics {i:?}: expected {expected}, and `radtan` only with pinhole or omni, `equi` only with pinhole"
            ))
        }
    })
}

/// A Kalibr camchain with one camera.
pub fn write(config: &CameraConfig) -> Result<String, String> {
    let list = |v: &[f64]| {
        let items: Vec<String> = v.iter().map(|x| x.to_string()).collect();
        format!("[{}]", items.join(", "))
    };
    let (model, intrinsics, distortion, coeffs, width, height) = match *config {
        CameraConfig::Unified(p) => {
            no_skew(p.skew, "Kalibr")?;
            if p.xi == 0.0 {
                (
                    "pinhole",
                    vec![p.fu, p.fv, p.u0, p.v0],
                    "none",
                    vec![],
                    p.width,
                    p.height,
                )
            } else {
                let i = vec![p.xi, p.fu, p.fv, p.u0, p.v0];
                ("omni", i, "none", vec![], p.width, p.height)
            }
        }
        CameraConfig::UnifiedRadtan(p) => {
            no_skew(p.skew, "Kalibr")?;
            let i = vec![p.xi, p.fu, p.fv, p.u0, p.v0];
            let k = vec![p.k1, p.k2, p.p1, p.p2];
            ("omni", i, "radtan", k, p.width, p.height)
        }
        CameraConfig::PinholeRadtan(p) => {
            if p.k3 != 0.0 {
                return Err(format!(
                    "k3 = {}: Kalibr's radtan has no k3 (it carries k1, k2, p1, p2)",
                    p.k3
                ));
            }
            let k = vec![p.k1, p.k2, p.p1, p.p2];
            let i = vec![p.fu, p.fv, p.u0, p.v0];
            ("pinhole", i, "radtan", k, p.width, p.height)
        }
        CameraConfig::KannalaBrandt(p) => {
            let k = vec![p.k1, p.k2, p.k3, p.k4];
            let i = vec![p.fu, p.fv, p.u0, p.v0];
            ("pinhole", i, "equi", k, p.width, p.height)
        }
        CameraConfig::DoubleSphere(p) => {
            let i = vec![p.xi, p.alpha, p.fu, p.fv, p.u0, p.v0];
            ("ds", i, "none", vec![], p.width, p.height)
        }
        CameraConfig::Eucm(p) => {
            let i = vec![p.alpha, p.beta, p.fu, p.fv, p.u0, p.v0];
            ("eucm", i, "none", vec![], p.width, p.height)
        }
    };
    Ok(format!(
        "cam0:\n  camera_model: {model}\n  intrinsics: {}\n  distortion_model: {distortion}\n  distortion_coeffs: {}\n  resolution: [{width}, {height}]\n",
        list(&intrinsics),
        list(&coeffs)
    ))
}
