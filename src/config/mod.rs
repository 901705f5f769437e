//! Configuration files: scenarios, boards and calibrations. The files are
//! data (`deny_unknown_fields`); loading validates them into ready-to-use
//! objects, and every error names the file, the field, the value and what
//! was expected.

mod calibration;
pub mod formats;
mod scenario;
mod sweep;

pub use calibration::{load_calibration, load_camera_config, save_calibration};

/// Load a board file (`datasets/boards/*.toml`), validated.
pub fn load_board(path: &Path) -> Result<crate::board::Board, ConfigError> {
    let spec: crate::board::BoardSpec = parse(path, &read(path)?)?;
    crate::board::Board::new(spec).map_err(
        |crate::board::BoardError::Invalid {
             field,
             value,
             expected,
         }| {
            ConfigError::Invalid {
                path: path.to_path_buf(),
                field: field.to_string(),
                value: value.to_string(),
                expected,
            }
        },
    )
}

/// Load the stages of a pipeline: a file with the `[stages]` table of a
/// scenario (a scenario file itself works), or with its sub-tables
/// (`[detector]`, `[lifter]`, `[homography]`, `[decomposer]`, `[control]`)
/// at the top level. Values are validated as `simulate` validates them.
pub fn load_stages(path: &Path) -> Result<crate::pipeline::StagesConfig, ConfigError> {
    load_stages_with_prefix(path).map(|(stages, _)| stages)
}

/// [`load_stages`], then check that the points the control law names are
/// on `board`; an error names the field as the file spells it
/// (`stages.control.pair.p1` in a scenario, `control.pair.p1` in a stages file).
pub fn load_stages_for_board(
    path: &Path,
    board: &crate::board::Board,
) -> Result<crate::pipeline::StagesConfig, ConfigError> {
    let (stages, prefix) = load_stages_with_prefix(path)?;
    check_pair_on_board(path, &stages, board, prefix)?;
    Ok(stages)
}

fn load_stages_with_prefix(
    path: &Path,
) -> Result<(crate::pipeline::StagesConfig, &'static str), ConfigError> {
    let text = read(path)?;
    let mut table = parse_toml_table(path, &text)?;
    let (stages, prefix) = match table.remove("stages") {
        Some(toml::Value::Table(t)) => (t, "stages."),
        Some(other) => {
            return Err(ConfigError::Invalid {
                path: path.to_path_buf(),
                field: "stages".into(),
                value: other.to_string(),
                expected: "a table of stages".into(),
            })
        }
        None => (table, ""),
    };
    let stages: crate::pipeline::StagesConfig = parse_table(path, stages)?;
    scenario::validate_stages(path, &stages, prefix)?;
    Ok((stages, prefix))
}

/// The stages of a `[stages]` table given as data rather than as a file
/// (the Python package's `Pipeline(config)`), validated as
/// [`load_stages_for_board`] validates a file; errors name `origin` where
/// they would name the file.
pub fn stages_from_table(
    origin: &Path,
    table: toml::Table,
    board: &crate::board::Board,
) -> Result<crate::pipeline::StagesConfig, ConfigError> {
    let stages: crate::pipeline::StagesConfig = parse_table(origin, table)?;
    scenario::validate_stages(origin, &stages, "")?;
    check_pair_on_board(origin, &stages, board, "")?;
    Ok(stages)
}
pub use scenario::{check_pair_on_board, ExpectedFault, PoseSpec, Scenario, SimConfig};
pub use sweep::{Sweep, SweepBase};

use std::path::{Path, PathBuf};

/// A configuration error; the binary exits with code 2 on any of these.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML, or does not match the schema.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with a suggestion for misspelt keys.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}: `{field}` = {value} is invalid: expected {expected}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The dotted path of the field.
        field: String,
        /// The value given.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// A `--set key=value` override is malformed.
    #[error("--set {arg}: {message}")]
    Override {
        /// The argument as given.
        arg: String,
        /// What is wrong.
        message: String,
    },
}

/// Parse `text` (read from `path`) as a TOML table.
fn parse_toml_table(path: &Path, text: &str) -> Result<toml::Table, ConfigError> {
    text.parse()
        .map_err(|e: toml::de::Error| ConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })
}

fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Parse `text` as a `T`, turning serde's message into a [`ConfigError`]
/// with a "did you mean" for unknown keys.
fn parse<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| parse_error(path, e.to_string()))
}

fn parse_table<T: serde::de::DeserializeOwned>(
    path: &Path,
    table: toml::Table,
) -> Result<T, ConfigError> {
    T::deserialize(toml::Value::Table(table)).map_err(|e| parse_error(path, e.to_string()))
}

fn parse_error(path: &Path, message: String) -> ConfigError {
    let message = message.trim_end().replace('\n', " ");
    let message = match suggest_key(&message) {
        Some(s) => format!("{}; did you mean `{s}`?", message.trim_end()),
        None => message.trim_end().to_string(),
    };
    ConfigError::Parse {
        path: path.to_path_buf(),
        message,
    }
}

/// For serde's "unknown field `x`, expected one of `a`, `b`" (or
/// "expected `a`"), the listed key nearest to `x` by edit distance, if it is
/// close enough to be a typo.
fn suggest_key(message: &str) -> Option<String> {
    let rest = message.split("unknown field `").nth(1)?;
    let (unknown, rest) = rest.split_once('`')?;
    let expected = rest.split("expected").nth(1)?;
    let listed = expected.split(" in `").next()?;
    listed
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|k| (edit_distance(unknown, k), k))
        .filter(|&(d, k)| d <= 2.max(k.len() / 3))
        .min()
        .map(|(_, k)| k.to_string())
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut previous = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitution = previous + usize::from(ca != *cb);
            previous = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(previous + 1);
        }
    }
    row[b.len()]
}

/// Apply `key.path=value` to `table`. The value is read as a TOML value
/// (`0.5`, `"closest"`, `[1, 2, 3]`); a bare word that is not one is taken as
/// a string, so `--set stages.control.pair.p2=closest` works unquoted.
pub fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let bad = |message: &str| ConfigError::Override {
        arg: arg.to_string(),
        message: message.to_string(),
    };
    let (key, value) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected key=value, e.g. sim.tol=1e-8"))?;
    let value = match format!("v = {value}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").ok_or_else(|| bad("no value after `=`"))?,
        Err(_) => toml::Value::String(value.to_string()),
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(bad(
            "the key has an empty part; use dotted names such as stages.control.lambda",
        ));
    }
    let (last, parents) = parts.split_last().ok_or_else(|| bad("empty key"))?;
    let mut node = table;
    for part in parents {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = entry
            .as_table_mut()
            .ok_or_else(|| bad(&format!("`{part}` is not a table")))?;
    }
    node.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn misspelt_keys_get_a_suggestion() {
        let m = "unknown field `lamda`, expected one of `lambda`, `r_hat`, `pair`";
        assert_eq!(suggest_key(m).as_deref(), Some("lambda"));
        let m = "unknown field `zzzzzz`, expected one of `lambda`, `r_hat`";
        assert_eq!(suggest_key(m), None);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }

    #[test]
    fn overrides_set_nested_values() {
        let mut t: toml::Table = "[sim]\ntol = 1e-4\n".parse().unwrap();
        apply_override(&mut t, "sim.tol=1e-8").unwrap();
        apply_override(&mut t, "stages.control.pair.p2=closest").unwrap();
        apply_override(&mut t, "poses.t=[1, 2, 3]").unwrap();
        assert_eq!(t["sim"]["tol"].as_float(), Some(1e-8));
        assert_eq!(
            t["stages"]["control"]["pair"]["p2"].as_str(),
            Some("closest")
        );
        assert_eq!(t["poses"]["t"].as_array().map(|a| a.len()), Some(3));
        assert!(apply_override(&mut t, "novalue").is_err());
        assert!(apply_override(&mut t, "sim..tol=1").is_err());
        assert!(apply_override(&mut t, "sim.tol.x=1").is_err());
    }
}
