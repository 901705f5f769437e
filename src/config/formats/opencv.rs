//! OpenCV FileStorage YAML, read and written through OpenCV's own parser,
//! in the three layouts OpenCV's calibration functions produce:
//!
//! | vsphere model | layout | keys |
//! |---|---|---|
//! | `unified`, `unified-radtan` | `cv::omnidir` | `K` (3 × 3: fu, skew, u0; fv, v0), `xi`, `D` = (k1, k2, p1, p2) |
//! | `kannala-brandt` | `cv::fisheye` | `K` (no skew), `D` = (k1, k2, k3, k4), no `xi` |
//! | `pinhole-radtan` | `cv::calibrateCamera` | `camera_matrix`, `distortion_coefficients` = (k1, k2, p1, p2[, k3]) |
//!
//! and `image_width`, `image_height`. omnidir's D and vsphere's
//! unified-radtan coefficients are the same (Mei's k1, k2, p1, p2); OpenCV's
//! fisheye θ_d = θ (1 + k1 θ² + …) is KB4's r(θ); calibrateCamera's first
//! five coefficients are vsphere's, and further non-zero ones (k4–k6,
//! thin prism, tilt) are refused by name. OpenCV has neither the double
//! sphere nor EUCM.

use super::{cannot_carry, no_skew};
use crate::camera::{
    CameraConfig, KannalaBrandtParams, PinholeRadtanParams, UnifiedParams, UnifiedRadtanParams,
};
use opencv::core::{
    FileNode, FileNodeTraitConst, FileStorage, FileStorageTrait, FileStorageTraitConst, Mat,
    MatTraitConst,
};
use std::path::Path;

fn cv(e: opencv::Error) -> String {
    e.message
}

/// The names calibrateCamera gives its coefficients, in order.
const CALIBRATE_CAMERA_COEFFICIENTS: [&str; 14] = [
    "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "τx", "τy",
];

/// The largest matrix side a calibration file holds (14 coefficients).
const MAX_MATRIX_SIDE: i64 = 16;

fn numbers(node: &FileNode, key: &str) -> Result<Vec<f64>, String> {
    if node.is_none().map_err(cv)? {
        return Err(format!("`{key}` is missing"));
    }
    if node.is_real().map_err(cv)? || node.is_int().map_err(cv)? {
        return Ok(vec![node.real().map_err(cv)?]);
    }
    // OpenCV allocates rows × cols from the header before it reads the
    // data (a `rows:` of 2³¹ made it ask for 64 GB: found by the
    // config_files fuzzer), so the header is checked against the data first.
    if node.is_map().map_err(cv)? {
        let dimension = |name: &str| -> Result<i64, String> {
            let n = node.get(name).map_err(cv)?;
            if !n.is_int().map_err(cv)? {
                return Err(format!("`{key}`: `{name}` is missing or not an integer"));
            }
            Ok(i64::from(n.to_i32().map_err(cv)?))
        };
        let (rows, cols) = (dimension("rows")?, dimension("cols")?);
        let data = node.get("data").map_err(cv)?.size().map_err(cv)? as i64;
        if !(1..=MAX_MATRIX_SIDE).contains(&rows)
            || !(1..=MAX_MATRIX_SIDE).contains(&cols)
            || rows * cols != data
        {
            return Err(format!(
                "`{key}` is a {rows}×{cols} matrix with {data} data values: expected sides in 1..={MAX_MATRIX_SIDE} and rows × cols values"
            ));
        }
    }
    let m = node.mat().map_err(cv)?;
    let mut m64 = Mat::default();
    m.convert_to(&mut m64, opencv::core::CV_64F, 1.0, 0.0)
        .map_err(cv)?;
    (0..m64.total() as i32)
        .map(|i| m64.at::<f64>(i).copied().map_err(cv))
        .collect()
}

/// The camera of an OpenCV FileStorage file at `path`.
pub fn read(path: &Path) -> Result<CameraConfig, String> {
    let fs = FileStorage::new(path, opencv::core::FileStorage_Mode::READ as i32, "").map_err(cv)?;
    if !fs.is_opened().map_err(cv)? {
        return Err("OpenCV cannot open it".into());
    }
    let has = |key: &str| -> Result<bool, String> {
        Ok(!fs.get(key).map_err(cv)?.is_none().map_err(cv)?)
    };
    let get = |key: &str| -> Result<Vec<f64>, String> { numbers(&fs.get(key).map_err(cv)?, key) };
    let size = |key: &str| -> Result<u32, String> {
        let n = fs.get(key).map_err(cv)?;
        if n.is_none().map_err(cv)? {
            return Err(format!("`{key}` is missing"));
        }
        u32::try_from(n.to_i32().map_err(cv)?).map_err(|_| format!("`{key}` is negative"))
    };
    let (width, height) = (size("image_width")?, size("image_height")?);
    let matrix = |key: &str| -> Result<[f64; 9], String> {
        let k = get(key)?;
        <[f64; 9]>::try_from(k.as_slice())
            .map_err(|_| format!("`{key}` has {} entries: expected a 3×3 matrix", k.len()))
    };
    if has("camera_matrix")? {
        let k = matrix("camera_matrix")?;
        no_skew(k[1], "OpenCV calibrateCamera")?;
        let d = if has("distortion_coefficients")? {
            get("distortion_coefficients")?
        } else {
            Vec::new()
        };
        if ![0, 4, 5, 8, 12, 14].contains(&d.len()) {
            return Err(format!(
                "`distortion_coefficients` has {} values: expected 4, 5, 8, 12 or 14",
                d.len()
            ));
        }
        if let Some(i) = d.iter().skip(5).position(|&c| c != 0.0) {
            return Err(format!(
                "distortion coefficient {} = {} is not modelled: pinhole-radtan carries k1, k2, p1, p2, k3",
                CALIBRATE_CAMERA_COEFFICIENTS[i + 5],
                d[i + 5]
            ));
        }
        let c = |i: usize| d.get(i).copied().unwrap_or(0.0);
        return Ok(CameraConfig::PinholeRadtan(PinholeRadtanParams {
            fu: k[0],
            fv: k[4],
            u0: k[2],
            v0: k[5],
            k1: c(0),
            k2: c(1),
            p1: c(2),
            p2: c(3),
            k3: c(4),
            width,
            height,
        }));
    }
    let k = matrix("K")?;
    let d = if has("D")? { get("D")? } else { Vec::new() };
    if !has("xi")? {
        // cv::fisheye: K and four coefficients.
        no_skew(k[1], "OpenCV fisheye")?;
        let [k1, k2, k3, k4] = d[..] else {
            return Err(format!(
                "`D` has {} values and there is no `xi`: a cv::fisheye file has 4 (k1..k4), a cv::omnidir file has `xi`",
                d.len()
            ));
        };
        return Ok(CameraConfig::KannalaBrandt(KannalaBrandtParams {
            fu: k[0],
            fv: k[4],
            u0: k[2],
            v0: k[5],
            k1,
            k2,
            k3,
            k4,
            width,
            height,
        }));
    }
    let xi = get("xi")?;
    let [xi] = xi[..] else {
        return Err(format!("`xi` has {} values: expected one", xi.len()));
    };
    let coefficients = match d.len() {
        0 => [0.0; 4],
        4 => [d[0], d[1], d[2], d[3]],
        n => {
            return Err(format!(
                "`D` has {n} values: cv::omnidir takes 4 (k1, k2, p1, p2)"
            ))
        }
    };
    Ok(if coefficients.iter().all(|&c| c == 0.0) {
        CameraConfig::Unified(UnifiedParams {
            fu: k[0],
            fv: k[4],
            skew: k[1],
            u0: k[2],
            v0: k[5],
            xi,
            width,
            height,
        })
    } else {
        CameraConfig::UnifiedRadtan(UnifiedRadtanParams {
            fu: k[0],
            fv: k[4],
            skew: k[1],
            u0: k[2],
            v0: k[5],
            xi,
            k1: coefficients[0],
            k2: coefficients[1],
            p1: coefficients[2],
            p2: coefficients[3],
            width,
            height,
        })
    })
}

/// Write `config` to `path` in the layout of its model.
pub fn write(config: &CameraConfig, path: &Path) -> Result<(), String> {
    let k = |fu: f64, skew: f64, u0: f64, fv: f64, v0: f64| {
        Mat::from_slice_2d(&[[fu, skew, u0], [0.0, fv, v0], [0.0, 0.0, 1.0]]).map_err(cv)
    };
    let row = |values: &[f64]| Mat::from_slice_2d(&[values]).map_err(cv);
    // (matrix key, K, optional ξ, coefficient key, D, width, height)
    let (k_key, k_mat, xi, d_key, d, width, height) = match *config {
        CameraConfig::Unified(p) => (
            "K",
            k(p.fu, p.skew, p.u0, p.fv, p.v0)?,
            Some(p.xi),
            "D",
            row(&[0.0; 4])?,
            p.width,
            p.height,
        ),
        CameraConfig::UnifiedRadtan(p) => (
            "K",
            k(p.fu, p.skew, p.u0, p.fv, p.v0)?,
            Some(p.xi),
            "D",
            row(&[p.k1, p.k2, p.p1, p.p2])?,
            p.width,
            p.height,
        ),
        CameraConfig::KannalaBrandt(p) => (
            "K",
            k(p.fu, 0.0, p.u0, p.fv, p.v0)?,
            None,
            "D",
            row(&[p.k1, p.k2, p.k3, p.k4])?,
            p.width,
            p.height,
        ),
        CameraConfig::PinholeRadtan(p) => (
            "camera_matrix",
            k(p.fu, 0.0, p.u0, p.fv, p.v0)?,
            None,
            "distortion_coefficients",
            row(&[p.k1, p.k2, p.p1, p.p2, p.k3])?,
            p.width,
            p.height,
        ),
        CameraConfig::DoubleSphere(_) | CameraConfig::Eucm(_) => {
            return Err(cannot_carry(
                config,
                "OpenCV",
                "unified and unified-radtan as omnidir, kannala-brandt as fisheye, pinhole-radtan as calibrateCamera",
            ))
        }
    };
    let mut fs =
        FileStorage::new(path, opencv::core::FileStorage_Mode::WRITE as i32, "").map_err(cv)?;
    fs.write_i32("image_width", width as i32).map_err(cv)?;
    fs.write_i32("image_height", height as i32).map_err(cv)?;
    fs.write_mat(k_key, &k_mat).map_err(cv)?;
    if let Some(xi) = xi {
        fs.write_f64("xi", xi).map_err(cv)?;
    }
    fs.write_mat(d_key, &d).map_err(cv)?;
    fs.release().map_err(cv)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The config_files fuzzer's find: `rows: %1` made OpenCV allocate
    /// 64 GB in `FileNode::mat`; a header that does not match its data is
    /// now refused before that.
    #[test]
    fn a_matrix_header_that_does_not_match_its_data_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let seed = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fuzz/seeds/config_files/found-opencv-matrix-rows-overflow.yaml");
        let err = read(&seed).unwrap_err();
        assert!(err.contains("`D`") && err.contains("rows"), "{err}");
        let text = std::fs::read_to_string(&seed)
            .unwrap()
            .replace("rows: %1", "rows: 2");
        let path = dir.path().join("two-rows.yaml");
        std::fs::write(&path, text).unwrap();
        let err = read(&path).unwrap_err();
        assert!(err.contains("2×4 matrix with 4 data values"), "{err}");
        let fixed = std::fs::read_to_string(&path)
            .unwrap()
            .replace("rows: 2", "rows: 1");
        std::fs::write(&path, fixed).unwrap();
        assert!(
            matches!(read(&path), Ok(CameraConfig::UnifiedRadtan(_))),
            "{:?}",
            read(&path)
        );
    }
}
