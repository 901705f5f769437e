//! vsphere's TOML: `model = "…"` (default `unified`, so that files written
//! before there were other models read unchanged) and the model's fields,
//! named as in [`crate::camera`]. Conventions are vsphere's own.

use crate::camera::{CameraConfig, MODELS};

/// The camera of a vsphere TOML text.
pub fn read(text: &str) -> Result<CameraConfig, String> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
    match table.get("model") {
        None => {
            table.insert("model".into(), "unified".into());
        }
        Some(toml::Value::String(m)) if MODELS.contains(&m.as_str()) => {}
        Some(other) => {
            return Err(format!(
                "`model` = {other}: expected one of {}",
                MODELS.join(", ")
            ))
        }
    }
    table
        .try_into()
        .map_err(|e: toml::de::Error| e.message().to_string())
}

/// vsphere TOML for `config`, `model` first.
pub fn write(config: &CameraConfig) -> Result<String, String> {
    toml::to_string(config).map_err(|e| e.to_string())
}
