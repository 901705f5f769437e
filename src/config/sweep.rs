//! Sweep files (`datasets/sweeps/*.toml`): seeded random start poses run
//! against every listed law, camera, noise level and model error. A base
//! scenario that observes through images (`[observer] kind = "images"`)
//! runs as images; the others run on projected points with the sweep's
//! noise.

use super::{apply_override, parse_table, parse_toml_table, read, ConfigError, Scenario};
use crate::control::ControlConfig;
use serde::Deserialize;
use std::path::Path;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    #[serde(default)]
    name: Option<String>,
    bases: Vec<String>,
    #[serde(default = "default_seed")]
    seed: u64,
    starts: usize,
    rotation_deg: [f64; 2],
    translation_m: [f64; 2],
    laws: Vec<ControlConfig>,
    #[serde(default = "zero")]
    noise_variance_px2: Vec<f64>,
    #[serde(default = "one")]
    model_error: Vec<f64>,
    #[serde(default)]
    max_iterations: Option<u32>,
    #[serde(default = "default_converged_t")]
    converged_t_m: f64,
    #[serde(default = "default_converged_r")]
    converged_r_deg: f64,
    #[serde(default)]
    stop_within_bounds_for: Option<usize>,
}

/// The stem of the calibration file a scenario names, read from its
/// `[camera] calib` (the scenario's file stem if that cannot be read).
fn camera_name(scenario: &Path) -> String {
    let calib = std::fs::read_to_string(scenario)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|t| {
            t.get("camera")?.get("calib")?.as_str().map(|c| {
                Path::new(c)
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
            })
        })
        .flatten();
    calib.unwrap_or_else(|| {
        scenario
            .file_stem()
            .map_or_else(|| "camera".into(), |s| s.to_string_lossy().into_owned())
    })
}

fn default_seed() -> u64 {
    1
}
fn zero() -> Vec<f64> {
    vec![0.0]
}
fn one() -> Vec<f64> {
    vec![1.0]
}
fn default_converged_t() -> f64 {
    0.15
}
fn default_converged_r() -> f64 {
    5.0
}

/// A base scenario of a sweep, with the name its camera goes by.
#[derive(Debug, Clone)]
pub struct SweepBase {
    /// The stem of the scenario's calibration file, as written in the tables.
    pub camera: String,
    /// The scenario: camera, board, desired depth, stages other than the
    /// law, simulation settings.
    pub scenario: Scenario,
}

/// A validated sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Its name (defaults to the file stem).
    pub name: String,
    /// The scenarios the runs start from, one per camera.
    pub bases: Vec<SweepBase>,
    /// Seed of the start poses (and, with the run index, of the noise).
    pub seed: u64,
    /// Random start poses.
    pub starts: usize,
    /// Range of the start rotation angle (deg), uniform; the axis is uniform.
    pub rotation_deg: [f64; 2],
    /// Range of the start translation's length (m), uniform; the direction
    /// is uniform.
    pub translation_m: [f64; 2],
    /// The laws.
    pub laws: Vec<ControlConfig>,
    /// Noise levels (variance of the uniform pixel noise, px²).
    pub noise_variance_px2: Vec<f64>,
    /// Model errors: factors on fu, fv, u0, v0 and ξ of the controller's model.
    pub model_error: Vec<f64>,
    /// A run with noise counts as converged when it ends this close (m)...
    pub converged_t_m: f64,
    /// ... and this close (deg) to the goal, if ‖e‖ < tol was not reached.
    pub converged_r_deg: f64,
    /// A run stops, converged, once it has stayed this many consecutive
    /// iterations within those bounds; None: every run takes all its
    /// iterations (or stops on ‖e‖ < tol or a fault).
    pub stop_within_bounds_for: Option<usize>,
}

impl Sweep {
    /// Read and validate the sweep at `path`, after applying `overrides`
    /// (`key.path=value`, e.g. `starts=10`).
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut table = parse_toml_table(path, &read(path)?)?;
        for arg in overrides {
            apply_override(&mut table, arg)?;
        }
        let file: SweepFile = parse_table(path, table)?;
        let invalid = |field: &str, value: String, expected: &str| ConfigError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            value,
            expected: expected.to_string(),
        };
        let dir = path.parent().unwrap_or(Path::new("."));
        if file.bases.is_empty() {
            return Err(invalid("bases", "[]".into(), "at least one scenario file"));
        }
        let mut bases = Vec::new();
        for b in &file.bases {
            let scenario_path = dir.join(b);
            let mut scenario = Scenario::load(&scenario_path, &[])?;
            if let Some(n) = file.max_iterations {
                if n == 0 {
                    return Err(invalid("max_iterations", "0".into(), "at least 1"));
                }
                scenario.sim.max_iterations = n;
            }
            let camera = camera_name(&scenario_path);
            bases.push(SweepBase { camera, scenario });
        }
        if file.starts == 0 {
            return Err(invalid("starts", "0".into(), "at least 1 start pose"));
        }
        let range = |field: &str, r: [f64; 2], max: f64| {
            if r.iter().all(|x| x.is_finite()) && 0.0 <= r[0] && r[0] <= r[1] && r[1] <= max {
                Ok(())
            } else {
                Err(invalid(
                    field,
                    format!("{r:?}"),
                    &format!("[lo, hi] with 0 ≤ lo ≤ hi ≤ {max}"),
                ))
            }
        };
        range("rotation_deg", file.rotation_deg, 180.0)?;
        range("translation_m", file.translation_m, 1e3)?;
        if file.laws.is_empty() {
            return Err(invalid("laws", "[]".into(), "at least one [[laws]] table"));
        }
        for (i, law) in file.laws.iter().enumerate() {
            if let Err(e) = law.validate() {
                return Err(invalid(
                    &format!("laws[{i}]"),
                    law.kind().into(),
                    &e.to_string(),
                ));
            }
            let perspective_only = matches!(law, crate::control::ControlConfig::IbvsPoints(_));
            if let Some(b) = bases
                .iter()
                .find(|b| perspective_only && !b.scenario.controller_camera.sees_only_ahead())
            {
                return Err(invalid(
                    &format!("laws[{i}]"),
                    law.kind().into(),
                    &format!(
                        "a law valid for every base: ibvs-points needs a camera that sees only ahead (ξ = 0), but {} has a wider {} camera (use ibvs-sphere, or a sweep of perspective bases)",
                        b.scenario.path.display(),
                        b.scenario.controller_camera.model()
                    ),
                ));
            }
        }
        if let Some(v) = file
            .noise_variance_px2
            .iter()
            .find(|v| !(v.is_finite() && **v >= 0.0))
        {
            return Err(invalid(
                "noise_variance_px2",
                v.to_string(),
                "finite variances ≥ 0 px²",
            ));
        }
        if let Some(v) = file
            .model_error
            .iter()
            .find(|v| !(v.is_finite() && **v > 0.0))
        {
            return Err(invalid(
                "model_error",
                v.to_string(),
                "finite factors > 0 (1.1 is the paper's +10%)",
            ));
        }
        for (field, v) in [
            ("converged_t_m", file.converged_t_m),
            ("converged_r_deg", file.converged_r_deg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(field, v.to_string(), "a finite bound > 0"));
            }
        }
        if file.stop_within_bounds_for == Some(0) {
            return Err(invalid(
                "stop_within_bounds_for",
                "0".into(),
                "at least 1 iteration (or leave it out to run every iteration)",
            ));
        }
        if let Some(b) = bases.iter().find(|b| {
            matches!(
                b.scenario.observer,
                crate::observe::ObserverConfig::Images { .. }
            )
        }) {
            if file.noise_variance_px2.iter().any(|&v| v != 0.0) {
                return Err(invalid(
                    "noise_variance_px2",
                    format!("{:?}", file.noise_variance_px2),
                    &format!(
                        "[0.0] with an image base ({}): its noise is the renderer's ([observer.renderer] noise_sigma), seeded per run",
                        b.scenario.path.display()
                    ),
                ));
            }
        }
        if file.noise_variance_px2.is_empty() || file.model_error.is_empty() {
            return Err(invalid(
                "noise_variance_px2 / model_error",
                "[]".into(),
                "at least one value each (defaults: [0.0] and [1.0])",
            ));
        }
        Ok(Self {
            name: file.name.unwrap_or_else(|| {
                path.file_stem()
                    .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned())
            }),
            bases,
            seed: file.seed,
            starts: file.starts,
            rotation_deg: file.rotation_deg,
            translation_m: file.translation_m,
            laws: file.laws,
            noise_variance_px2: file.noise_variance_px2,
            model_error: file.model_error,
            converged_t_m: file.converged_t_m,
            converged_r_deg: file.converged_r_deg,
            stop_within_bounds_for: file.stop_within_bounds_for,
        })
    }

    /// Whether a pose `t_m` from the goal and `r_deg` off its rotation is
    /// within the convergence bounds.
    pub fn within_bounds(&self, t_m: f64, r_deg: f64) -> bool {
        t_m < self.converged_t_m && r_deg < self.converged_r_deg
    }

    /// Runs in all: starts × laws × bases × noise levels × model errors.
    pub fn total_runs(&self) -> usize {
        self.starts
            * self.laws.len()
            * self.bases.len()
            * self.noise_variance_px2.len()
            * self.model_error.len()
    }
}
