//! The subcommands of the `vsphere` binary, one file each, and what they
//! share: the exit-code error, Ctrl-C, progress bars, output helpers.

pub mod accuracy_study;
pub mod bench_loop;
pub mod calibrate;
pub mod check_calibration;
pub mod corners;
pub mod detect;
pub mod process;
pub mod realism_study;
pub mod render;
pub mod simulate;
pub mod sweep;
pub mod sweep_merge;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use vsphere::config::ConfigError;

/// An error with the exit code it maps to: 2 for usage and configuration,
/// 1 for runtime failures.
pub struct Failure {
    /// The exit code.
    pub code: u8,
    /// What went wrong.
    pub error: anyhow::Error,
}

impl Failure {
    fn runtime(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: 1,
            error: error.into(),
        }
    }
}

impl From<ConfigError> for Failure {
    fn from(e: ConfigError) -> Self {
        Self {
            code: 2,
            error: e.into(),
        }
    }
}

/// A flag set by SIGINT (Ctrl-C): long runs stop after the row they are
/// writing, keep their files valid and say `interrupted`.
pub fn interrupt_flag() -> &'static std::sync::atomic::AtomicBool {
    static FLAG: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    static INSTALL: std::sync::Once = std::sync::Once::new();
    INSTALL.call_once(|| {
        // Without a handler (e.g. one already installed) Ctrl-C just kills
        // the process; the rows written so far are still whole.
        let _ = ctrlc::set_handler(|| FLAG.store(true, std::sync::atomic::Ordering::SeqCst));
    });
    &FLAG
}

pub fn progress_bar(len: u64, label: &str) -> ProgressBar {
    // indicatif draws to stderr and hides itself when stderr is not a terminal.
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>18} [{bar:40}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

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

/// `--moving-with vx,vy,vz,ωx,ωy,ωz`: the screw (m/s, rad/s, camera frame)
/// the camera moved with while a view was exposed.
#[derive(clap::Args)]
pub struct MovingWith {
    /// The screw (vx,vy,vz,ωx,ωy,ωz in m/s and rad/s, camera frame) the
    /// camera moves with while a view is exposed; only a renderer with
    /// `[observer.renderer.motion]` blurs with it. `render` takes the
    /// loop's own at `--pose iter:N`; otherwise the camera is at rest.
    #[arg(
        long = "moving-with",
        value_delimiter = ',',
        value_name = "V,V,V,V,V,V",
        allow_negative_numbers = true
    )]
    values: Option<Vec<f64>>,
}

impl MovingWith {
    /// The screw given, or `default` when the option is absent.
    pub fn screw(
        &self,
        default: nalgebra::Vector6<f64>,
    ) -> Result<nalgebra::Vector6<f64>, Failure> {
        match self.values.as_deref() {
            None => Ok(default),
            Some(v) if v.len() == 6 && v.iter().all(|x| x.is_finite()) => {
                Ok(nalgebra::Vector6::from_column_slice(v))
            }
            Some(v) => Err(Failure {
                code: 2,
                error: anyhow::anyhow!(
                    "--moving-with {v:?}: expected 6 finite numbers vx,vy,vz,ωx,ωy,ωz (m/s, rad/s)"
                ),
            }),
        }
    }
}

/// Markdown image links, relative to the folder of `report`, to the PNGs
/// among `figures`, one paragraph each.
pub fn figure_links<'a>(
    report: &Path,
    figures: impl IntoIterator<Item = &'a std::path::PathBuf>,
) -> String {
    let base = report.parent().unwrap_or(Path::new(""));
    let mut text = String::new();
    for figure in figures
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
    {
        let name = figure
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let link = figure
            .strip_prefix(base)
            .unwrap_or(figure)
            .to_string_lossy();
        text.push_str(&format!("![{name}]({link})\n\n"));
    }
    text
}
