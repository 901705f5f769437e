//! `vsphere.Camera` and `vsphere.load_camera`: every camera model, as the
//! library's `CentralCamera` trait sees it.

use crate::arrays;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use vsphere::camera::{Camera as CameraModel, Pixel};

/// A calibrated central camera: `project` points to pixels and `lift`
/// pixels to unit rays. Rows that have no pixel (behind the camera, beyond
/// the model's valid region) or no ray (outside the image's valid region)
/// come back as NaN.
#[pyclass(module = "vsphere._vsphere", frozen, name = "Camera")]
pub struct Camera {
    pub(crate) camera: CameraModel,
}

/// `f` of every row of an (N, I) array, with the GIL released; NaN rows
/// where `f` has no value.
fn rows_or_nan<'py, const I: usize, const O: usize>(
    py: Python<'py>,
    input: &PyReadonlyArray2<'py, f64>,
    what: &str,
    f: impl Fn([f64; I]) -> Option<[f64; O]> + Sync,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows = arrays::rows::<I>(input, what)?;
    let output: Vec<[f64; O]> = py.detach(|| {
        rows.iter()
            .map(|&row| f(row).unwrap_or([f64::NAN; O]))
            .collect()
    });
    arrays::from_rows(py, &output)
}

#[pymethods]
impl Camera {
    /// The model's name, as `model = "…"` in a vsphere calibration file.
    #[getter]
    fn model(&self) -> &'static str {
        self.camera.model()
    }

    /// The image width (px).
    #[getter]
    fn width(&self) -> u32 {
        self.camera.size().width
    }

    /// The image height (px).
    #[getter]
    fn height(&self) -> u32 {
        self.camera.size().height
    }

    /// The intrinsic parameters, by name, in the model's order.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (parameter, value) in self.camera.parameters().iter().zip(self.camera.values()) {
            dict.set_item(parameter.name, value)?;
        }
        Ok(dict)
    }

    /// Whether every point the camera sees has Z > 0.
    #[getter]
    fn sees_only_ahead(&self) -> bool {
        self.camera.sees_only_ahead()
    }

    /// The pixels (N, 2) of points (N, 3) given in the camera frame; NaN rows
    /// for points without a pixel.
    fn project<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let camera = &self.camera;
        rows_or_nan(py, &points, "points", |[x, y, z]| {
            camera
                .project(&nalgebra::Vector3::new(x, y, z))
                .ok()
                .map(|pixel| [pixel.x, pixel.y])
        })
    }

    /// The unit rays (N, 3), in the camera frame, through pixels (N, 2)
    /// (vsphere's pixel convention: (0, 0) is the centre of the top-left
    /// pixel); NaN rows for pixels without a ray.
    fn lift<'py>(
        &self,
        py: Python<'py>,
        pixels: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let camera = &self.camera;
        rows_or_nan(py, &pixels, "pixels", |[u, v]| {
            camera
                .lift(&Pixel::new(u, v))
                .ok()
                .map(|ray| [ray.x, ray.y, ray.z])
        })
    }

    /// Whether each pixel (N, 2) has a ray: the rows `lift` does not fill
    /// with NaN.
    fn valid<'py>(
        &self,
        py: Python<'py>,
        pixels: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let pixels = arrays::rows::<2>(&pixels, "pixels")?;
        let mask: Vec<bool> = pixels
            .iter()
            .map(|&[u, v]| self.camera.lift(&Pixel::new(u, v)).is_ok())
            .collect();
        Ok(mask.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        let size = self.camera.size();
        let values: Vec<String> = self
            .camera
            .parameters()
            .iter()
            .zip(self.camera.values())
            .map(|(p, v)| format!("{}={v}", p.name))
            .collect();
        format!(
            "Camera(model='{}', {}x{}, {})",
            self.camera.model(),
            size.width,
            size.height,
            values.join(", ")
        )
    }
}

/// The camera of a calibration file in any format vsphere reads (vsphere
/// TOML of every model, Kalibr camchain, OpenCV omnidir or fisheye YAML,
/// basalt JSON, ROS camera_info).
#[pyfunction]
pub fn load_camera(path: PathBuf) -> PyResult<Camera> {
    vsphere::config::load_calibration(&path)
        .map(|camera| Camera { camera })
        .map_err(|e| crate::config_error(&e))
}
