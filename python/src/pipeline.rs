//! `vsphere.Pipeline`: the stages built on a desired view, stepped by the
//! caller on observations it makes (a dict of pixels, or an image), for
//! loops closed outside vsphere.

use crate::arrays;
use numpy::{IntoPyArray, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Mutex;
use vsphere::board::{Board, PointName};
use vsphere::camera::{Camera as CameraModel, Pixel};
use vsphere::detect::{CornerRefinement, TagDetector};
use vsphere::observe::{ImagePoint, Observation};
use vsphere::pipeline::{Pipeline as Stages, StagesConfig};

/// The stages built on a desired view.
#[pyclass(module = "vsphere._vsphere", frozen, name = "Pipeline")]
pub struct Pipeline {
    stages: Stages,
    camera: CameraModel,
    board: Board,
    detector: Mutex<Box<dyn TagDetector>>,
    refinement: CornerRefinement,
}

/// What a caller observed: board points by name, or an image to detect
/// them in.
enum Given {
    Points(Observation),
    Image(vsphere::render::GrayImage),
}

fn given(board: &Board, camera: &CameraModel, observation: &Bound<'_, PyAny>) -> PyResult<Given> {
    if let Ok(points) = observation.cast::<PyDict>() {
        let mut seen = Vec::with_capacity(points.len());
        for (key, value) in points.iter() {
            let name: String = key.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "observation: the key {key} is not a point name (str)"
                ))
            })?;
            let parsed = PointName::from_str(&name)
                .ok()
                .filter(|n| board.points().iter().any(|p| p.name == *n))
                .ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "observation: `{name}` is not a point of the board (its points are c<id> and t<id>k<0..3> for its tags)"
                    ))
                })?;
            let [u, v]: [f64; 2] = value.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "observation[{name:?}]: expected a pixel (u, v) of two numbers"
                ))
            })?;
            if !(u.is_finite() && v.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "observation[{name:?}] = ({u}, {v}): a pixel must be finite"
                )));
            }
            seen.push(ImagePoint {
                name: parsed,
                pixel: Pixel::new(u, v),
            });
        }
        // The stages take points in board order, which is name order.
        seen.sort_by_key(|p| p.name);
        let hidden = board.points().len() - seen.len();
        return Ok(Given::Points(Observation {
            points: seen,
            hidden,
            ..Observation::default()
        }));
    }
    let array: PyReadonlyArrayDyn<'_, u8> = observation.extract().map_err(|_| {
        PyTypeError::new_err(
            "observation: expected a dict of pixels by point name, or an image (a uint8 NumPy array)",
        )
    })?;
    let image = arrays::image(&array, "observation")?;
    let size = camera.size();
    if image.dimensions() != (size.width, size.height) {
        return Err(PyValueError::new_err(format!(
            "observation: the image is {}×{} px but the camera is {}×{} px",
            image.width(),
            image.height(),
            size.width,
            size.height
        )));
    }
    Ok(Given::Image(image))
}

/// The observation `given` stands for: as given, or detected in the image
/// (with the detection time, s).
fn observe(
    detector: &mut dyn TagDetector,
    refinement: CornerRefinement,
    board: &Board,
    camera: &CameraModel,
    given: Given,
) -> (Observation, Option<f64>) {
    match given {
        Given::Points(observation) => (observation, None),
        Given::Image(image) => {
            let clock = std::time::Instant::now();
            let observation = vsphere::sequence::observe_image(
                &image,
                detector,
                refinement,
                board,
                camera.as_ref(),
            );
            (observation, Some(clock.elapsed().as_secs_f64()))
        }
    }
}

fn points_dict<'py>(py: Python<'py>, observation: &Observation) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for p in &observation.points {
        dict.set_item(p.name.to_string(), (p.pixel.x, p.pixel.y))?;
    }
    Ok(dict)
}

#[pymethods]
impl Pipeline {
    /// The stages of `stages_json` (the `[stages]` table as JSON; the
    /// defaults when None) for `camera` and the board file `board`, built
    /// on the desired observation `desired`.
    #[new]
    #[pyo3(signature = (camera, board, desired, stages_json = None))]
    fn new(
        py: Python<'_>,
        camera: &crate::camera::Camera,
        board: PathBuf,
        desired: &Bound<'_, PyAny>,
        stages_json: Option<&str>,
    ) -> PyResult<Self> {
        let origin = std::path::Path::new("Pipeline(config)['stages']");
        let board = vsphere::config::load_board(&board).map_err(|e| crate::config_error(&e))?;
        let stages = match stages_json {
            None => StagesConfig::default(),
            Some(json) => {
                let table: toml::Table = serde_json::from_str(json).map_err(|e| {
                    crate::ConfigError::new_err(format!(
                        "{}: not a table of stages: {e}",
                        origin.display()
                    ))
                })?;
                vsphere::config::stages_from_table(origin, table, &board)
                    .map_err(|e| crate::config_error(&e))?
            }
        };
        if stages.estimation.desired_frames != 1 {
            return Err(crate::ConfigError::new_err(format!(
                "{}: estimation.desired_frames = {}: a Pipeline is built on the one desired observation given",
                origin.display(),
                stages.estimation.desired_frames
            )));
        }
        let camera = camera.camera.clone();
        let mut detector = stages
            .detector
            .build()
            .map_err(|e| crate::config_error(&e))?;
        let refinement = stages.detector.refinement();
        let given = given(&board, &camera, desired)?;
        let (observation, _) =
            py.detach(|| observe(detector.as_mut(), refinement, &board, &camera, given));
        let stages = Stages::new(
            &stages,
            camera.clone(),
            &board,
            std::slice::from_ref(&observation),
        )
        .map_err(|e| {
            crate::VsphereError::new_err(format!("the desired observation is unusable: {e}"))
        })?;
        Ok(Self {
            stages,
            camera,
            board,
            detector: Mutex::new(detector),
            refinement,
        })
    }

    /// The stages of the scenario at `path` (after `overrides`, `key=value`
    /// as `simulate --set` takes them), built on its desired view as
    /// `simulate` builds them: the controller's camera model, the board,
    /// the detector.
    #[staticmethod]
    #[pyo3(signature = (path, overrides = Vec::new()))]
    fn from_scenario(py: Python<'_>, path: PathBuf, overrides: Vec<String>) -> PyResult<Self> {
        let scenario = vsphere::config::Scenario::load(&path, &overrides)
            .map_err(|e| crate::config_error(&e))?;
        let stages = py
            .detach(|| vsphere::sim::Simulation::new(&scenario).map(|s| s.into_pipeline().0))
            .map_err(|e| crate::runtime_error(&e))?;
        let detector = scenario
            .stages
            .detector
            .build()
            .map_err(|e| crate::config_error(&e))?;
        Ok(Self {
            stages,
            camera: scenario.controller_camera.clone(),
            refinement: scenario.stages.detector.refinement(),
            board: scenario.board,
            detector: Mutex::new(detector),
        })
    }

    /// The controller's camera.
    #[getter]
    fn camera(&self) -> crate::camera::Camera {
        crate::camera::Camera {
            camera: self.camera.clone(),
        }
    }

    /// The desired view: the unit bearing (3,) of each point, by name.
    #[getter]
    fn desired<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (name, s) in self.stages.desired().iter() {
            dict.set_item(name.to_string(), s.as_slice().to_vec().into_pyarray(py))?;
        }
        Ok(dict)
    }

    /// The law's virtual-sphere pair (P1, P2), or None.
    #[getter]
    fn pair(&self) -> Option<(String, String)> {
        self.stages
            .pair()
            .map(|(a, b)| (a.to_string(), b.to_string()))
    }

    /// Every stage on one observation: a dict of pixels (u, v) by point
    /// name, or an image (uint8, (H, W) grey or (H, W, 3|4) colour) in which
    /// the board is detected. Returns e, s, s*, the screw (v, ω), the
    /// chosen motion and every candidate, the margin, and the stage timings
    /// (s); raises VsphereError when the target is lost or a stage fails.
    fn step<'py>(
        &self,
        py: Python<'py>,
        observation: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let given = given(&self.board, &self.camera, observation)?;
        let (observation, detect_s, report) = py.detach(|| {
            let mut detector = self
                .detector
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let (observation, detect_s) = observe(
                detector.as_mut(),
                self.refinement,
                &self.board,
                &self.camera,
                given,
            );
            let report = self.stages.step(&observation);
            (observation, detect_s, report)
        });
        let report = report.map_err(|e| crate::runtime_error(&e))?;
        let law = &report.law;
        let dict = crate::geometry::decomposition_dict(py, &report.decomposition)?;
        let vector = |v: &[f64]| v.to_vec().into_pyarray(py);
        dict.set_item("e", vector(law.error.as_slice()))?;
        dict.set_item("s", vector(law.features.as_slice()))?;
        dict.set_item("s_desired", vector(law.desired_features.as_slice()))?;
        dict.set_item("e_norm", law.error.norm())?;
        dict.set_item("velocity", vector(law.velocity.as_slice()))?;
        dict.set_item("v", vector(&law.velocity.as_slice()[..3]))?;
        dict.set_item("omega", vector(&law.velocity.as_slice()[3..]))?;
        let interaction: Vec<[f64; 6]> = (0..law.interaction.nrows())
            .map(|r| std::array::from_fn(|c| law.interaction[(r, c)]))
            .collect();
        dict.set_item("interaction", arrays::from_rows(py, &interaction)?)?;
        dict.set_item("radius", law.radius)?;
        dict.set_item("cond", law.condition_number())?;
        dict.set_item("correspondences", report.correspondences)?;
        dict.set_item("unliftable", report.unliftable)?;
        dict.set_item("pair_predicted", report.pair_predicted)?;
        dict.set_item("points", points_dict(py, &observation)?)?;
        let timings = PyDict::new(py);
        if let Some(seconds) = detect_s {
            timings.set_item("detect", seconds)?;
        }
        let t = report.timings;
        timings.set_item("lift", t.lift.as_secs_f64())?;
        timings.set_item("homography", t.homography.as_secs_f64())?;
        timings.set_item("decompose", t.decompose.as_secs_f64())?;
        timings.set_item("control", t.control.as_secs_f64())?;
        dict.set_item("timings", timings)?;
        Ok(dict)
    }
}
