//! Helpers shared by the integration tests that drive the binary.

// Not every test binary uses every helper.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The built `vsphere` binary, to run in `cwd`.
pub fn command(cwd: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_vsphere"));
    command.current_dir(cwd);
    command
}

/// Run the built `vsphere` binary with `args` in `cwd`; see [`run`].
pub fn vsphere(args: &[&str], cwd: &Path) -> Output {
    run(command(cwd).args(args))
}

/// `vsphere process` in `cwd` with the paper's perspective camera and
/// board, the `desired` image, the `frames` folder or glob and the stages
/// of `config`, then `extra` (e.g. `--out v.csv`); see [`run`].
pub fn process(cwd: &Path, desired: &Path, frames: &str, config: &Path, extra: &[&str]) -> Output {
    run(&mut process_command(cwd, desired, frames, config, extra))
}

/// The command [`process`] runs, for a test that adds to it (an
/// environment variable) before running it.
pub fn process_command(
    cwd: &Path,
    desired: &Path,
    frames: &str,
    config: &Path,
    extra: &[&str],
) -> Command {
    let calib = root().join("calib/paper-perspective.toml");
    let board = root().join("datasets/boards/paper-3x3.toml");
    let mut command = command(cwd);
    command
        .arg("process")
        .arg("--calib")
        .arg(calib)
        .arg("--board")
        .arg(board)
        .arg("--desired")
        .arg(desired)
        .args(["--frames", frames])
        .arg("--config")
        .arg(config)
        .args(extra);
    command
}

/// Run `command` to its end, then check every text file it wrote (below
/// its working folder, and below every temporary folder named in its
/// arguments) with [`assert_text_is_finite`]: no test's command may write
/// NaN, inf or a JSON `null`, whether the test looks at that file or not.
pub fn run(command: &mut Command) -> Output {
    let start = std::time::SystemTime::now();
    let output = command.output().unwrap();
    let mut roots: Vec<PathBuf> = command
        .get_current_dir()
        .map(Path::to_path_buf)
        .into_iter()
        .collect();
    let temp = std::env::temp_dir();
    for arg in command.get_args() {
        let path = Path::new(arg);
        if path.is_absolute() && path.starts_with(&temp) {
            roots.push(if path.is_dir() {
                path.to_path_buf()
            } else {
                path.parent().unwrap_or(path).to_path_buf()
            });
        }
    }
    for root in roots {
        check_written_since(&root, start);
    }
    output
}

/// [`assert_text_is_finite`] on every text file below `dir` modified at or
/// after `start` (the build folder and git's are not looked into).
fn check_written_since(dir: &Path, start: std::time::SystemTime) {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(path) = stack.pop() {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            if !["target", ".git", "fuzz"].contains(&name) {
                if let Ok(entries) = std::fs::read_dir(&path) {
                    stack.extend(entries.filter_map(|e| e.ok().map(|e| e.path())));
                }
            }
            continue;
        }
        let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        let fresh = std::fs::metadata(&path)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t >= start);
        if fresh && ["csv", "json", "jsonl", "md", "toml"].contains(&extension) {
            if let Ok(text) = std::fs::read_to_string(&path) {
                assert_text_is_finite(&path.display().to_string(), extension, &text);
            }
        }
    }
}

/// Panic if any text output under `dir` (CSV, JSON, JSON lines, Markdown,
/// TOML) holds a NaN or an infinity, as Rust, serde or printf would write it,
/// or a JSON `null` (serde_json writes a non-finite float as `null`, and
/// vsphere leaves absent values out instead of writing `null`).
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
        let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !["csv", "json", "jsonl", "md", "toml"].contains(&extension) {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        assert_text_is_finite(&path.display().to_string(), extension, &text);
        checked += 1;
    }
    assert!(checked > 0, "no output file under {}", dir.display());
}

/// [`assert_no_non_finite`] on one text, `extension` telling its kind.
pub fn assert_text_is_finite(name: &str, extension: &str, text: &str) {
    for token in text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-')) {
        let t = token.trim_start_matches('-').to_ascii_lowercase();
        assert!(
            !matches!(t.as_str(), "nan" | "inf" | "infinity"),
            "{name} holds `{token}`"
        );
    }
    let documents: Vec<&str> = match extension {
        "json" => vec![text],
        "jsonl" => text.lines().filter(|l| !l.trim().is_empty()).collect(),
        _ => return,
    };
    for (line, document) in documents.iter().enumerate() {
        let value: serde_json::Value = serde_json::from_str(document)
            .unwrap_or_else(|e| panic!("{name}, document {line}: not JSON: {e}"));
        if let Some(field) = first_null(&value, String::new()) {
            panic!("{name}, document {line}: `{field}` is null");
        }
    }
}

fn first_null(value: &serde_json::Value, path: String) -> Option<String> {
    match value {
        serde_json::Value::Null => Some(path),
        serde_json::Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, v)| first_null(v, format!("{path}[{i}]"))),
        serde_json::Value::Object(fields) => fields
            .iter()
            .find_map(|(k, v)| first_null(v, format!("{path}.{k}"))),
        _ => None,
    }
}

/// A CSV file read with the csv crate: its header and its rows as text.
/// A row of another width than the header fails to read.
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each as wide as the header.
    pub rows: Vec<Vec<String>>,
}

/// [`Table`] of the CSV file at `path`.
pub fn read_table(path: &Path) -> Table {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    parse_table(&text)
}

/// [`Table`] of a CSV text.
pub fn parse_table(text: &str) -> Table {
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(String::from).collect())
        .collect();
    Table { header, rows }
}

impl Table {
    /// The index of column `name` (panics when there is none).
    pub fn index(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column `{name}` in {:?}", self.header))
    }

    /// Column `name` as text.
    pub fn column(&self, name: &str) -> Vec<String> {
        let i = self.index(name);
        self.rows.iter().map(|r| r[i].clone()).collect()
    }

    /// Column `name` as numbers; a blank or non-numeric field panics.
    pub fn numbers(&self, name: &str) -> Vec<f64> {
        self.column(name)
            .iter()
            .enumerate()
            .map(|(row, v)| {
                v.parse()
                    .unwrap_or_else(|_| panic!("column `{name}`, row {row}: `{v}` is not a number"))
            })
            .collect()
    }

    /// The columns `names` of every row as numbers; a blank or non-numeric
    /// field becomes NaN, so that any comparison of it fails.
    pub fn number_rows(&self, names: &[&str]) -> Vec<Vec<f64>> {
        let idx: Vec<usize> = names.iter().map(|n| self.index(n)).collect();
        self.rows
            .iter()
            .map(|r| {
                idx.iter()
                    .map(|&i| r[i].parse().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect()
    }
}
