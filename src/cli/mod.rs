//! Subcommands of the `vsphere` binary that have their own file.

pub mod calibration;
pub mod sweep;
