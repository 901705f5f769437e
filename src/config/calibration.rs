//! Calibration files (`calib/*.toml`).

use super::{parse_table, read, ConfigError};
use crate::camera::{UnifiedCamera, UnifiedParams};
use std::path::Path;

/// The camera models a calibration file may name.
const MODELS: &[&str] = &["unified"];

/// Load a vsphere calibration file: an optional `model = "unified"` and the
/// fields of [`UnifiedParams`], validated.
pub fn load_calibration(path: &Path) -> Result<UnifiedCamera, ConfigError> {
    let text = read(path)?;
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
    if let Some(model) = table.remove("model") {
        if model.as_str().is_none_or(|m| !MODELS.contains(&m)) {
            return Err(ConfigError::Invalid {
                path: path.to_path_buf(),
                field: "model".into(),
                value: model.to_string(),
                expected: format!("one of {MODELS:?}"),
            });
        }
    }
    let params: UnifiedParams = parse_table(path, table)?;
    UnifiedCamera::new(params).map_err(|e| ConfigError::Invalid {
        path: path.to_path_buf(),
        field: e.field.to_string(),
        value: e.value.to_string(),
        expected: e.expected.to_string(),
    })
}
