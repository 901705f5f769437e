//! Baselines from other libraries, run in the same process as ours: the
//! cross-checks in the tests and the denominators of the benchmark ratios.
//! Only this module and the I/O stages touch C libraries.

pub mod opencv;
pub mod opencv_calibration;
