//! NumPy arrays in and out, shapes checked: a wrong shape is a
//! `ValueError` that names the argument, the shape expected and the shape
//! given. (A wrong dtype is a `TypeError` raised by the conversion of the
//! argument itself.)

use nalgebra::{Matrix3, Matrix4, Vector3};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use vsphere::geometry::Pose;
use vsphere::render::GrayImage;

fn shape_text(shape: &[usize]) -> String {
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    }
}

/// The rows of an (N, `columns`) array.
pub fn rows<const C: usize>(
    array: &PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<Vec<[f64; C]>> {
    let shape = array.shape();
    if shape[1] != C {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an (N, {C}) array, got shape {}",
            shape_text(shape)
        )));
    }
    let view = array.as_array();
    Ok(view
        .rows()
        .into_iter()
        .map(|row| std::array::from_fn(|i| row[i]))
        .collect())
}

/// An (N, C) array of `rows`.
pub fn from_rows<'py, const C: usize>(
    py: Python<'py>,
    rows: &[[f64; C]],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Array2::from_shape_vec((rows.len(), C), flat)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(format!("internal: array shape: {e}")))
}

/// The vectors of an (N, 3) array.
pub fn vectors(array: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<Vector3<f64>>> {
    Ok(rows::<3>(array, what)?
        .into_iter()
        .map(Vector3::from)
        .collect())
}

fn square<const N: usize>(
    array: &PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<[[f64; N]; N]> {
    let shape = array.shape();
    if shape != [N, N] {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a ({N}, {N}) array, got shape {}",
            shape_text(shape)
        )));
    }
    let view = array.as_array();
    Ok(std::array::from_fn(|r| {
        std::array::from_fn(|c| view[[r, c]])
    }))
}

/// A 3 × 3 matrix, every entry finite.
pub fn matrix3(array: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Matrix3<f64>> {
    let m = square::<3>(array, what)?;
    let matrix = Matrix3::from_fn(|r, c| m[r][c]);
    if matrix.iter().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: every entry must be finite"
        )));
    }
    Ok(matrix)
}

/// A (3, 3) array of `m`.
pub fn from_matrix3<'py>(py: Python<'py>, m: &Matrix3<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<[f64; 3]> = (0..3).map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]]).collect();
    from_rows(py, &rows)
}

/// A rigid transform from its 4 × 4 homogeneous matrix: the rotation block
/// must be a rotation (RᵀR = I and det R = 1 to 1e-9) and the last row
/// (0, 0, 0, 1).
pub fn pose(array: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Pose> {
    let m = square::<4>(array, what)?;
    let matrix = Matrix4::from_fn(|r, c| m[r][c]);
    if matrix.iter().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: every entry must be finite"
        )));
    }
    let rotation: Matrix3<f64> = matrix.fixed_view::<3, 3>(0, 0).into_owned();
    let orthonormal = (rotation.transpose() * rotation - Matrix3::identity())
        .abs()
        .max()
        <= 1e-9
        && (rotation.determinant() - 1.0).abs() <= 1e-9;
    let last_row = [
        matrix[(3, 0)],
        matrix[(3, 1)],
        matrix[(3, 2)],
        matrix[(3, 3)],
    ];
    if !orthonormal || last_row != [0.0, 0.0, 0.0, 1.0] {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a 4×4 rigid transform [[R, t], [0, 0, 0, 1]] with R a rotation (RᵀR = I, det R = 1, to 1e-9)"
        )));
    }
    let rotation = nalgebra::Rotation3::from_matrix_unchecked(rotation);
    let translation = nalgebra::Translation3::new(matrix[(0, 3)], matrix[(1, 3)], matrix[(2, 3)]);
    Ok(Pose::from_parts(
        translation,
        nalgebra::UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// The 4 × 4 homogeneous matrix of `pose`.
pub fn from_pose<'py>(py: Python<'py>, pose: &Pose) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = pose.to_homogeneous();
    let rows: Vec<[f64; 4]> = (0..4)
        .map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)], m[(r, 3)]])
        .collect();
    from_rows(py, &rows)
}

/// An 8-bit grey image from an (H, W) array, or from an (H, W, 3) RGB or
/// (H, W, 4) RGBA one through the luma `process` applies to colour files.
pub fn image(array: &PyReadonlyArrayDyn<'_, u8>, what: &str) -> PyResult<GrayImage> {
    let shape = array.shape().to_vec();
    let bad = || {
        PyValueError::new_err(format!(
            "{what}: expected an (H, W) grey or (H, W, 3|4) RGB(A) uint8 array with H, W ≥ 1, got shape {}",
            shape_text(&shape)
        ))
    };
    let (height, width, channels) = match shape[..] {
        [h, w] => (h, w, 1),
        [h, w, c] if c == 3 || c == 4 => (h, w, c),
        _ => return Err(bad()),
    };
    let (Ok(w), Ok(h)) = (u32::try_from(width), u32::try_from(height)) else {
        return Err(bad());
    };
    if w == 0 || h == 0 {
        return Err(bad());
    }
    let view = array.as_array();
    let bytes: Vec<u8> = view.iter().copied().collect();
    let image = match channels {
        1 => GrayImage::from_raw(w, h, bytes),
        3 => image::RgbImage::from_raw(w, h, bytes)
            .map(|rgb| image::DynamicImage::ImageRgb8(rgb).to_luma8()),
        _ => image::RgbaImage::from_raw(w, h, bytes)
            .map(|rgba| image::DynamicImage::ImageRgba8(rgba).to_luma8()),
    };
    image.ok_or_else(bad)
}

/// The (H, W) uint8 array of `image`.
pub fn from_image<'py>(py: Python<'py>, image: &GrayImage) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let (w, h) = image.dimensions();
    Array2::from_shape_vec((h as usize, w as usize), image.as_raw().clone())
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(format!("internal: image shape: {e}")))
}
