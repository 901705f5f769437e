//! Whole runs: `vsphere.simulate`, `vsphere.render`, `vsphere.detect` and
//! the frames of `vsphere.process`, each the command line's computation
//! without its files (or with them, where asked).

use crate::arrays;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArrayDyn};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::Mutex;
use vsphere::config::Scenario;
use vsphere::sequence::{FrameRecord, Sequence, SequenceInputs};

/// A JSON value as Python objects (dicts keep the field order).
fn python_value<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) => u.into_pyobject(py)?.into_any(),
            (_, Some(i), _) => i.into_pyobject(py)?.into_any(),
            (_, _, Some(x)) => x.into_pyobject(py)?.into_any(),
            _ => py.None().into_bound(py),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(python_value(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(fields) => {
            let dict = PyDict::new(py);
            for (key, item) in fields {
                dict.set_item(key, python_value(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// `value` as JSON through the writer of vsphere's files, which refuses
/// non-finite numbers.
fn json<T: serde::Serialize>(value: &T, what: &str) -> PyResult<serde_json::Value> {
    let text = vsphere::finite::json_text(value, false)
        .map_err(|e| crate::VsphereError::new_err(format!("{what}: {e}")))?;
    serde_json::from_str(&text).map_err(|e| crate::VsphereError::new_err(format!("{what}: {e}")))
}

/// The columns of `rows` by their names in `log.csv`: int64 arrays where
/// every value is a whole number ≥ 0, float64 arrays otherwise, with NaN
/// where the file has an empty cell.
fn columns<'py>(py: Python<'py>, rows: &[vsphere::sim::LogRow]) -> PyResult<Bound<'py, PyDict>> {
    let records: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| serde_json::to_value(r).map_err(|e| crate::VsphereError::new_err(e.to_string())))
        .collect::<PyResult<_>>()?;
    let names: Vec<String> = vsphere::rows::csv_header::<vsphere::sim::LogRow>()
        .trim_end()
        .split(',')
        .map(str::to_string)
        .collect();
    let dict = PyDict::new(py);
    for name in names {
        let cells: Vec<&serde_json::Value> = records
            .iter()
            .map(|r| r.get(&name).unwrap_or(&serde_json::Value::Null))
            .collect();
        if !cells.is_empty() && cells.iter().all(|c| c.is_u64()) {
            let ints: Vec<i64> = cells
                .iter()
                .map(|c| c.as_u64().and_then(|u| i64::try_from(u).ok()).unwrap_or(-1))
                .collect();
            dict.set_item(&name, ints.into_pyarray(py))?;
        } else {
            let floats: Vec<f64> = cells
                .iter()
                .map(|c| c.as_f64().unwrap_or(f64::NAN))
                .collect();
            dict.set_item(&name, floats.into_pyarray(py))?;
        }
    }
    Ok(dict)
}

/// Run the scenario at `path` (after `overrides`, as `simulate --set`
/// takes them) and return its `log.csv` columns and its `summary.json`;
/// with `out`, also write every file `vsphere simulate --out` writes. The
/// GIL is released while the loop runs; Ctrl-C stops it after the
/// iteration under way and raises KeyboardInterrupt (the files written are
/// whole, and `summary.json` says `interrupted`).
#[pyfunction]
#[pyo3(signature = (path, overrides = Vec::new(), out = None))]
pub fn simulate<'py>(
    py: Python<'py>,
    path: PathBuf,
    overrides: Vec<String>,
    out: Option<PathBuf>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>)> {
    let scenario = Scenario::load(&path, &overrides).map_err(|e| crate::config_error(&e))?;
    let run = crate::interruptible(py, |interrupt| match &out {
        None => Ok(vsphere::sim::run_in_memory(&scenario, Some(interrupt))),
        Some(dir) => vsphere::sim::write_run_log(
            &scenario,
            dir,
            &indicatif::ProgressBar::hidden(),
            vsphere::sim::RunOptions {
                save_frames: false,
                interrupt: Some(interrupt),
                video: None,
            },
        ),
    })?;
    let run = run.map_err(|e| {
        crate::VsphereError::new_err(format!(
            "scenario {}: {}",
            path.display(),
            vsphere::errors::chain(&e)
        ))
    })?;
    let summary = python_value(py, &json(&run.summary, "summary")?)?;
    Ok((columns(py, &run.log)?, summary))
}

/// The image (H, W) uint8 of the scenario at `path` from `pose`: `desired`,
/// `start`, `iter:N`, or a 4 × 4 matrix c*Mc (the camera in the desired
/// frame), rendered as `vsphere render` renders it (noise included).
#[pyfunction]
#[pyo3(signature = (path, pose = None, overrides = Vec::new()))]
pub fn render<'py>(
    py: Python<'py>,
    path: PathBuf,
    pose: Option<&Bound<'py, PyAny>>,
    overrides: Vec<String>,
) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let scenario = Scenario::load(&path, &overrides).map_err(|e| crate::config_error(&e))?;
    let at_rest = nalgebra::Vector6::zeros();
    let (desired_from_current, moving_with) = match pose {
        None => (vsphere::geometry::Pose::identity(), at_rest),
        Some(pose) => match pose.extract::<String>() {
            Ok(name) => {
                let named = py.detach(|| vsphere::sim::named_pose(&scenario, &name));
                match named {
                    Ok(named) => (named.desired_from_current, named.moving_with),
                    Err(e @ vsphere::sim::NamedPoseError::Unknown(_)) => {
                        return Err(pyo3::exceptions::PyValueError::new_err(e.to_string()))
                    }
                    Err(e) => return Err(crate::runtime_error(&e)),
                }
            }
            Err(_) => {
                let matrix: numpy::PyReadonlyArray2<'py, f64> = pose.extract().map_err(|_| {
                    PyTypeError::new_err(
                        "pose: expected 'desired', 'start', 'iter:N' or a (4, 4) float64 array",
                    )
                })?;
                (arrays::pose(&matrix, "pose")?, at_rest)
            }
        },
    };
    let frame = py
        .detach(|| vsphere::frames::render_view(&scenario, &desired_from_current, &moving_with))
        .map_err(|e| crate::config_error(&e))?;
    arrays::from_image(py, &frame.image)
}

/// The image at `path` as 8-bit grey (H, W), read as `vsphere process`
/// and `vsphere detect` read frames (a JPEG as its luma channel).
#[pyfunction]
pub fn read_image<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let image = py
        .detach(|| vsphere::sequence::read_grey(&path))
        .map_err(|e| crate::config_error(&e))?;
    arrays::from_image(py, &image)
}

/// Every AprilTag in `image` (uint8, grey or colour), no board needed:
/// id, family, the corners (4, 2) in AprilTag's order and vsphere's pixel
/// convention, the centre, the decision margin and the bits corrected,
/// sorted as `vsphere detect` sorts them (by id, then by the first corner).
/// `detector_json` is the `[stages.detector]` table as JSON (the defaults
/// when None).
#[pyfunction]
#[pyo3(signature = (image, detector_json = None))]
pub fn detect<'py>(
    py: Python<'py>,
    image: PyReadonlyArrayDyn<'py, u8>,
    detector_json: Option<&str>,
) -> PyResult<Bound<'py, PyList>> {
    let image = arrays::image(&image, "image")?;
    let config: vsphere::detect::DetectorConfig = match detector_json {
        None => Default::default(),
        Some(json) => serde_json::from_str(json)
            .map_err(|e| crate::ConfigError::new_err(format!("detector: {e}")))?,
    };
    config.validate().map_err(|e| crate::config_error(&e))?;
    let mut detector = config.build().map_err(|e| crate::config_error(&e))?;
    let detections = py.detach(move || {
        let mut found = detector.detect(&image);
        vsphere::detect::report::sort(&mut found);
        found
    });
    let list = PyList::empty(py);
    for d in detections {
        let tag = PyDict::new(py);
        tag.set_item("id", d.id)?;
        tag.set_item("family", "tag36h11")?;
        let corners: Vec<[f64; 2]> = d.corners.iter().map(|c| [c.x, c.y]).collect();
        tag.set_item("corners", arrays::from_rows(py, &corners)?)?;
        tag.set_item("centre", vec![d.centre.x, d.centre.y].into_pyarray(py))?;
        tag.set_item("decision_margin", f64::from(d.decision_margin))?;
        tag.set_item("hamming", d.hamming)?;
        list.append(tag)?;
    }
    Ok(list)
}

/// The frames of an image sequence, one dict per frame as `vsphere process
/// --jsonl` writes its lines; iterating processes the next frame with the
/// GIL released.
#[pyclass(module = "vsphere._vsphere", frozen, name = "Process")]
pub struct Process {
    sequence: Mutex<Sequence>,
    frames: Option<usize>,
}

#[pymethods]
impl Process {
    /// Open the sequence: the paths `vsphere process` takes.
    #[new]
    #[pyo3(signature = (calibration, board, desired, frames, stages = None, topic = None))]
    fn new(
        py: Python<'_>,
        calibration: PathBuf,
        board: PathBuf,
        desired: PathBuf,
        frames: String,
        stages: Option<PathBuf>,
        topic: Option<String>,
    ) -> PyResult<Self> {
        let frames = vsphere::source::Frames::from_arg(&frames, topic)
            .map_err(|e| crate::config_error(&e))?;
        let inputs = SequenceInputs {
            calibration,
            board,
            desired,
            frames,
            stages,
            stop: None,
        };
        let sequence = py
            .detach(|| Sequence::open(&inputs))
            .map_err(|e| match e.is_usage() {
                true => crate::config_error(&e),
                false => crate::runtime_error(&e),
            })?;
        Ok(Self {
            frames: sequence.len_hint(),
            sequence: Mutex::new(sequence),
        })
    }

    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let result = py.detach(|| {
            self.sequence
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .next()
        });
        match result {
            None => Ok(None),
            Some(result) => {
                let record = json(&FrameRecord::new(&result), "frame")?;
                python_value(py, &record).map(Some)
            }
        }
    }

    /// The frame count: exact for a folder, the container's estimate for a
    /// video.
    fn __len__(&self) -> PyResult<usize> {
        self.frames.ok_or_else(|| {
            pyo3::exceptions::PyTypeError::new_err("this video does not say how many frames it has")
        })
    }

    /// The detector's settings, as `process` prints them.
    #[getter]
    fn detector_settings(&self) -> String {
        self.sequence
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .detector_settings()
    }
}

/// What a loop closed outside vsphere needs of the scenario at `path`:
/// its name, the poses (4 × 4: c*Mc at the start, c*Mb the board in the
/// desired frame), the board points (3,) in the board frame by name, the
/// true camera (which observes) and the controller's model, and the loop's
/// dt, tol and max_iterations.
#[pyfunction]
#[pyo3(signature = (path, overrides = Vec::new()))]
pub fn load_scenario<'py>(
    py: Python<'py>,
    path: PathBuf,
    overrides: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = Scenario::load(&path, &overrides).map_err(|e| crate::config_error(&e))?;
    let dict = PyDict::new(py);
    dict.set_item("name", &scenario.name)?;
    dict.set_item("description", &scenario.description)?;
    dict.set_item(
        "desired_from_start",
        arrays::from_pose(py, &scenario.desired_from_start)?,
    )?;
    dict.set_item(
        "desired_from_board",
        arrays::from_pose(py, &scenario.desired_from_board())?,
    )?;
    dict.set_item("desired_depth", scenario.desired_depth)?;
    let points = PyDict::new(py);
    for p in scenario.board.points() {
        points.set_item(
            p.name.to_string(),
            p.p_board.as_slice().to_vec().into_pyarray(py),
        )?;
    }
    dict.set_item("board_points", points)?;
    let camera = |camera: &vsphere::camera::Camera| crate::camera::Camera {
        camera: camera.clone(),
    };
    dict.set_item("true_camera", camera(&scenario.true_camera))?;
    dict.set_item("controller_camera", camera(&scenario.controller_camera))?;
    dict.set_item("dt", scenario.sim.dt)?;
    dict.set_item("tol", scenario.sim.tol)?;
    dict.set_item("max_iterations", scenario.sim.max_iterations)?;
    Ok(dict)
}
