//! Subcommands of the `vsphere` binary that have their own file, and the
//! output helpers every subcommand shares.

pub mod accuracy_study;
pub mod calibration;
pub mod sweep;

use crate::Failure;
use anyhow::Context;
use std::path::Path;

/// Create the folder `path` goes in, if it names one.
pub fn create_parent(path: &Path) -> Result<(), Failure> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))
            .map_err(Failure::runtime)?;
    }
    Ok(())
}

/// Write `text` to `path`, creating its folder.
pub fn write_text(path: &Path, text: &str) -> Result<(), Failure> {
    create_parent(path)?;
    std::fs::write(path, text)
        .with_context(|| format!("cannot write {}", path.display()))
        .map_err(Failure::runtime)
}

/// Write `value` as JSON, refusing NaN, infinity and null
/// ([`vsphere::finite::json_text`]).
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), Failure> {
    let text = vsphere::finite::json_text(value, true)
        .with_context(|| format!("cannot write {}", path.display()))
        .map_err(Failure::runtime)?;
    write_text(path, &(text + "\n"))
}
