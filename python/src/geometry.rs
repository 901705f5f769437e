//! `vsphere.homography_on_sphere` and `vsphere.decompose`: the homography
//! and decomposition stages on bearings given by the caller (§III of the
//! paper).

use crate::arrays;
use nalgebra::Vector3;
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use vsphere::decompose::{DecomposerConfig, Decomposition, PlanarMotion};
use vsphere::geometry::so3;
use vsphere::homography::{HomographyConfig, HomographyKind};

/// Unit bearings, one per point.
type Bearings = Vec<Vector3<f64>>;

/// Matching bearings of the two views, each row made unit: same length,
/// every row finite and non-zero.
fn bearing_pairs(
    current: &PyReadonlyArray2<'_, f64>,
    desired: &PyReadonlyArray2<'_, f64>,
) -> PyResult<(Bearings, Bearings)> {
    let unit = |rows: Bearings, what: &str| -> PyResult<Bearings> {
        rows.into_iter()
            .enumerate()
            .map(|(i, v)| {
                v.try_normalize(1e-300)
                    .filter(|u| u.iter().all(|x| x.is_finite()))
                    .ok_or_else(|| {
                        PyValueError::new_err(format!(
                            "{what}[{i}] = {:?}: a bearing must be finite and non-zero",
                            [v.x, v.y, v.z]
                        ))
                    })
            })
            .collect()
    };
    let current = unit(arrays::vectors(current, "current")?, "current")?;
    let desired = unit(arrays::vectors(desired, "desired")?, "desired")?;
    if current.len() != desired.len() {
        return Err(PyValueError::new_err(format!(
            "current has {} rows and desired {}: the rows must match point for point",
            current.len(),
            desired.len()
        )));
    }
    Ok((current, desired))
}

/// H with S ∝ H S* for each row pair (S = `current[i]`, S* = `desired[i]`),
/// scaled so that its middle singular value is 1 and signed so that
/// Σ Sᵀ H S* > 0, as the pipeline's homography stage computes it; with
/// `refine_steps` > 0, refined by that many Gauss–Newton steps on the
/// angular error (`[stages.homography] refine_steps`).
#[pyfunction]
#[pyo3(signature = (current, desired, refine_steps = 0))]
pub fn homography_on_sphere<'py>(
    py: Python<'py>,
    current: PyReadonlyArray2<'py, f64>,
    desired: PyReadonlyArray2<'py, f64>,
    refine_steps: u32,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let (current, desired) = bearing_pairs(&current, &desired)?;
    let estimator = HomographyConfig {
        kind: HomographyKind::SphereDlt,
        refine_steps,
    }
    .build();
    let h = py
        .detach(|| estimator.estimate(&desired, &current))
        .map_err(|e| crate::runtime_error(&e))?;
    arrays::from_matrix3(py, &h)
}

fn motion_dict<'py>(py: Python<'py>, motion: &PlanarMotion) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    let rotation = motion.current_from_desired_rotation;
    dict.set_item(
        "rotation_current_from_desired",
        arrays::from_matrix3(py, rotation.matrix())?,
    )?;
    let theta_u = so3::log(&rotation);
    dict.set_item(
        "theta_u_current_from_desired",
        theta_u.as_slice().to_vec().into_pyarray(py),
    )?;
    dict.set_item(
        "translation_over_depth",
        motion
            .translation_over_depth
            .as_slice()
            .to_vec()
            .into_pyarray(py),
    )?;
    dict.set_item(
        "normal_desired",
        motion.normal_desired.as_slice().to_vec().into_pyarray(py),
    )?;
    Ok(dict)
}

/// A decomposition as a dict: the chosen motion's entries at the top, with
/// `homography`, `candidates`, `chosen`, `margin_rad` and `cheiral`.
pub fn decomposition_dict<'py>(
    py: Python<'py>,
    decomposition: &Decomposition,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = motion_dict(py, decomposition.motion())?;
    dict.set_item(
        "homography",
        arrays::from_matrix3(py, &decomposition.homography)?,
    )?;
    let candidates = PyList::empty(py);
    for motion in &decomposition.candidates {
        candidates.append(motion_dict(py, motion)?)?;
    }
    dict.set_item("candidates", candidates)?;
    dict.set_item("chosen", decomposition.chosen)?;
    dict.set_item("margin_rad", decomposition.margin_rad)?;
    dict.set_item("cheiral", decomposition.cheiral)?;
    Ok(dict)
}

/// Every motion (cRc*, ctc*/d*, n*) of H and the one the decomposition
/// stage chooses: the candidates that keep every desired point in front of
/// the plane, the one whose n* is nearest `prior_normal`
/// (`[stages.decomposer] prior_normal`).
#[pyfunction]
#[pyo3(signature = (homography, desired, current, prior_normal = [0.0, 0.0, 1.0]))]
pub fn decompose<'py>(
    py: Python<'py>,
    homography: PyReadonlyArray2<'py, f64>,
    desired: PyReadonlyArray2<'py, f64>,
    current: PyReadonlyArray2<'py, f64>,
    prior_normal: [f64; 3],
) -> PyResult<Bound<'py, PyDict>> {
    let h = arrays::matrix3(&homography, "homography")?;
    let (current, desired) = bearing_pairs(&current, &desired)?;
    let decomposer = DecomposerConfig::Svd { prior_normal }
        .build()
        .map_err(|message| crate::ConfigError::new_err(format!("prior_normal: {message}")))?;
    let decomposition = py
        .detach(|| decomposer.decompose(&h, &desired, &current))
        .map_err(|e| crate::runtime_error(&e))?;
    decomposition_dict(py, &decomposition)
}
