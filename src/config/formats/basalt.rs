//! basalt's calibration JSON (cereal: `value0`), its first camera.
//!
//! | vsphere model | `camera_type` | `intrinsics` | conversion |
//! |---|---|---|---|
//! | `unified` | `ucm` | fx, fy, cx, cy, alpha | ξ = α/(1 − α), f = f_ucm (1 + ξ) |
//! | `unified`, ξ = 0 (read only) | `pinhole` | fx, fy, cx, cy | as is |
//! | `double-sphere` | `ds` | fx, fy, cx, cy, xi, alpha | as is |
//! | `eucm` | `eucm` | fx, fy, cx, cy, alpha, beta | as is |
//! | `kannala-brandt` | `kb4` | fx, fy, cx, cy, k1, k2, k3, k4 | as is |
//!
//! The UCM conversion follows from u = f_ucm x/(α d + (1 − α) z) + c:
//! dividing by 1 − α gives the unified model's u = f x/(z + ξ d) + c with
//! ξ = α/(1 − α) and f = f_ucm/(1 − α) = f_ucm (1 + ξ). basalt has no skew
//! and no radial–tangential model: such cameras are refused.

use super::{cannot_carry, no_skew};
use crate::camera::{
    CameraConfig, DoubleSphereParams, EucmParams, KannalaBrandtParams, UnifiedParams,
};

/// The first camera of a basalt calibration.
pub fn read(text: &str) -> Result<CameraConfig, String> {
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
    let side = |i: usize| -> Result<u32, String> {
        v["value0"]["resolution"][0][i]
            .as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .ok_or("`value0.resolution[0]` is missing or not [width, height]".into())
    };
    let (width, height) = (side(0)?, side(1)?);
    let (fu, fv, u0, v0) = (field("fx")?, field("fy")?, field("cx")?, field("cy")?);
    Ok(match kind {
        "ucm" | "pinhole" => {
            let alpha = if kind == "ucm" { field("alpha")? } else { 0.0 };
            if !(0.0..1.0).contains(&alpha) {
                return Err(format!("ucm alpha = {alpha}: expected 0 ≤ α < 1"));
            }
            let xi = alpha / (1.0 - alpha);
            CameraConfig::Unified(UnifiedParams {
                fu: fu * (1.0 + xi),
                fv: fv * (1.0 + xi),
                skew: 0.0,
                u0,
                v0,
                xi,
                width,
                height,
            })
        }
        "ds" => CameraConfig::DoubleSphere(DoubleSphereParams {
            fu,
            fv,
            u0,
            v0,
            xi: field("xi")?,
            alpha: field("alpha")?,
            width,
            height,
        }),
        "eucm" => CameraConfig::Eucm(EucmParams {
            fu,
            fv,
            u0,
            v0,
            alpha: field("alpha")?,
            beta: field("beta")?,
            width,
            height,
        }),
        "kb4" => CameraConfig::KannalaBrandt(KannalaBrandtParams {
            fu,
            fv,
            u0,
            v0,
            k1: field("k1")?,
            k2: field("k2")?,
            k3: field("k3")?,
            k4: field("k4")?,
            width,
            height,
        }),
        other => {
            return Err(format!(
                "camera_type `{other}`: expected `ucm`, `ds`, `eucm`, `kb4` or `pinhole`"
            ))
        }
    })
}

/// basalt's JSON for one camera.
pub fn write(config: &CameraConfig) -> Result<String, String> {
    use serde_json::json;
    let (kind, intrinsics, width, height) = match *config {
        CameraConfig::Unified(p) => {
            no_skew(p.skew, "basalt")?;
            let scale = 1.0 / (1.0 + p.xi);
            let alpha = p.xi / (1.0 + p.xi);
            (
                "ucm",
                json!({"fx": p.fu * scale, "fy": p.fv * scale, "cx": p.u0, "cy": p.v0, "alpha": alpha}),
                p.width,
                p.height,
            )
        }
        CameraConfig::DoubleSphere(p) => (
            "ds",
            json!({"fx": p.fu, "fy": p.fv, "cx": p.u0, "cy": p.v0, "xi": p.xi, "alpha": p.alpha}),
            p.width,
            p.height,
        ),
        CameraConfig::Eucm(p) => (
            "eucm",
            json!({"fx": p.fu, "fy": p.fv, "cx": p.u0, "cy": p.v0, "alpha": p.alpha, "beta": p.beta}),
            p.width,
            p.height,
        ),
        CameraConfig::KannalaBrandt(p) => (
            "kb4",
            json!({"fx": p.fu, "fy": p.fv, "cx": p.u0, "cy": p.v0, "k1": p.k1, "k2": p.k2, "k3": p.k3, "k4": p.k4}),
            p.width,
            p.height,
        ),
        CameraConfig::UnifiedRadtan(_) | CameraConfig::PinholeRadtan(_) => {
            return Err(cannot_carry(
                config,
                "basalt",
                "unified as ucm, double-sphere as ds, eucm and kannala-brandt as kb4",
            ))
        }
    };
    let v = json!({
        "value0": {
            "T_imu_cam": [],
            "intrinsics": [{"camera_type": kind, "intrinsics": intrinsics}],
            "resolution": [[width, height]]
        }
    });
    crate::finite::json_text(&v, true).map_err(|e| e.to_string())
}
