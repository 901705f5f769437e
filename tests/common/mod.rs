//! Helpers shared by the integration tests that drive the binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Run the built `vsphere` binary with `args` in `cwd`.
pub fn vsphere(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vsphere"))
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap()
}
