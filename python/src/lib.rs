//! `vsphere._vsphere`: the extension module behind the Python package
//! `vsphere` (python/vsphere/__init__.py wraps it; the stubs are in
//! python/vsphere/_vsphere.pyi). A thin layer: every computation is the
//! library's, and every error carries the message the command line prints.
//!
//! Arrays cross as NumPy arrays of `float64` (points, pixels, matrices) and
//! `uint8` (images); the Python wrapper converts what users pass and checks
//! shapes first, and this module checks them again, so that a call from
//! Python can raise but never crash.

use pyo3::prelude::*;

mod arrays;
mod camera;
mod geometry;
mod pipeline;
mod runs;

pyo3::create_exception!(
    _vsphere,
    VsphereError,
    pyo3::exceptions::PyException,
    "A vsphere computation failed (the command line exits 1 on these)."
);
pyo3::create_exception!(
    _vsphere,
    ConfigError,
    VsphereError,
    "An input file or option is invalid (the command line exits 2 on these)."
);

/// `error` as [`ConfigError`], with the command line's message.
pub(crate) fn config_error(error: &(dyn std::error::Error + 'static)) -> PyErr {
    ConfigError::new_err(vsphere::errors::chain(error))
}

/// `error` as [`VsphereError`], with the command line's message.
pub(crate) fn runtime_error(error: &(dyn std::error::Error + 'static)) -> PyErr {
    VsphereError::new_err(vsphere::errors::chain(error))
}

/// Run `work` with the GIL released on a worker thread, while this thread
/// checks for Python's signals every 20 ms: on Ctrl-C (SIGINT) the flag
/// handed to `work` is raised, `work` stops at its next iteration, and the
/// KeyboardInterrupt is raised once it has (after the files it writes are
/// whole).
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&std::sync::atomic::AtomicBool) -> T + Send,
) -> PyResult<T> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let flag = AtomicBool::new(false);
    let (result, interrupt) = py.detach(|| {
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| work(&flag));
            let mut interrupt = None;
            while !worker.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(20));
                if interrupt.is_none() {
                    interrupt = Python::attach(|py| py.check_signals().err());
                    if interrupt.is_some() {
                        flag.store(true, Ordering::SeqCst);
                    }
                }
            }
            (worker.join(), interrupt)
        })
    });
    if let Some(error) = interrupt {
        return Err(error);
    }
    result.map_err(|_| VsphereError::new_err("internal: the run panicked"))
}

#[pymodule]
fn _vsphere(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("VsphereError", py.get_type::<VsphereError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("MODELS", vsphere::camera::MODELS.to_vec())?;
    m.add_class::<camera::Camera>()?;
    m.add_function(wrap_pyfunction!(camera::load_camera, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::homography_on_sphere, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::decompose, m)?)?;
    m.add_class::<pipeline::Pipeline>()?;
    m.add_function(wrap_pyfunction!(runs::load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(runs::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(runs::render, m)?)?;
    m.add_function(wrap_pyfunction!(runs::detect, m)?)?;
    m.add_function(wrap_pyfunction!(runs::read_image, m)?)?;
    m.add_class::<runs::Process>()?;
    Ok(())
}
