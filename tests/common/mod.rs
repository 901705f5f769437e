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

/// Panic if any text output under `dir` (CSV, JSON, JSON lines, Markdown,
/// TOML) holds a NaN or an infinity, as Rust, serde or printf would write it.
#[allow(dead_code)] // not every test binary uses every helper
pub fn assert_no_non_finite(dir: &Path) {
    let mut checked = 0;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(path) = stack.pop() {
        if path.is_dir() {
            for entry in std::fs::read_dir(&path).unwrap() {
                stack.push(entry.unwrap().path());
            }
            continue;
        }
        let text_file = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| ["csv", "json", "jsonl", "md", "toml"].contains(&e));
        if !text_file {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for token in text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-')) {
            let t = token.trim_start_matches('-').to_ascii_lowercase();
            assert!(
                !matches!(t.as_str(), "nan" | "inf" | "infinity"),
                "{} holds `{token}`",
                path.display()
            );
        }
        checked += 1;
    }
    assert!(checked > 0, "no output file under {}", dir.display());
}
