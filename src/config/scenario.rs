//! Scenario files (`datasets/scenarios/*.toml`): the camera, the board, the
//! poses, the observer, the controller's model error, the stages and the
//! simulation settings of one closed-loop run.

use super::{
    apply_override, load_calibration, parse, parse_table, parse_toml_table, read, ConfigError,
};
use crate::board::{Board, BoardSpec};
use crate::camera::{Camera, CentralCamera, InvalidCameraParameter};
use crate::control::{ControlConfig, VirtualSphere2dConfig, VirtualSphereConfig};
use crate::geometry::{so3, Pose};
use crate::observe::ObserverConfig;
use crate::pipeline::StagesConfig;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A pose given as a translation (m) and a rotation vector θu (degrees):
/// the transform `Translation(t) · exp([θu]×)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Translation (m).
    pub t: [f64; 3],
    /// Rotation vector θu (degrees).
    pub theta_u_deg: [f64; 3],
}

impl PoseSpec {
    fn to_pose(self) -> Pose {
        let theta_u = Vector3::from(self.theta_u_deg).map(f64::to_radians);
        Pose::from_parts(
            Translation3::from(Vector3::from(self.t)),
            UnitQuaternion::from_rotation_matrix(&so3::exp(&theta_u)),
        )
    }
}

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Sampling period (s); the screw is held constant over it.
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// The run stops after this many iterations.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: u32,
    /// The run stops when ‖e‖ < tol (e = s − s*, θu in rad).
    #[serde(default = "default_tol")]
    pub tol: f64,
    /// A fault this scenario is known to end in (a documented limitation
    /// of a law or of the detector): `simulate --all` reports it and does
    /// not count it as a failure. A run that ends otherwise is not a
    /// failure either; a fault of another kind is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expect: Option<ExpectedFault>,
}

/// A fault a scenario may declare in `[sim] expect`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExpectedFault {
    /// The target is lost (too few points, or a pair point not seen).
    TargetLost,
    /// A stage fails (e.g. a degenerate pair).
    Failed,
    /// The desired view is unusable.
    DesiredUnusable,
}

fn default_dt() -> f64 {
    1.0
}
fn default_max_iterations() -> u32 {
    1000
}
fn default_tol() -> f64 {
    1e-4
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt: default_dt(),
            max_iterations: default_max_iterations(),
            tol: default_tol(),
            expect: None,
        }
    }
}

/// Multiplicative errors of the controller's model: each parameter of the
/// true calibration is multiplied by its factor (the paper's §IV adds 10%:
/// factors 1.1; ξ = 0 stays 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelError {
    /// Factor on fu.
    #[serde(default = "one")]
    pub fu: f64,
    /// Factor on fv.
    #[serde(default = "one")]
    pub fv: f64,
    /// Factor on the skew.
    #[serde(default = "one")]
    pub skew: f64,
    /// Factor on u0.
    #[serde(default = "one")]
    pub u0: f64,
    /// Factor on v0.
    #[serde(default = "one")]
    pub v0: f64,
    /// Factor on ξ.
    #[serde(default = "one")]
    pub xi: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for ModelError {
    fn default() -> Self {
        Self {
            fu: 1.0,
            fv: 1.0,
            skew: 1.0,
            u0: 1.0,
            v0: 1.0,
            xi: 1.0,
        }
    }
}

impl ModelError {
    /// The factors by parameter name.
    fn factors(&self) -> [(&'static str, f64); 6] {
        [
            ("fu", self.fu),
            ("fv", self.fv),
            ("skew", self.skew),
            ("u0", self.u0),
            ("v0", self.v0),
            ("xi", self.xi),
        ]
    }

    /// `camera` with each parameter named here multiplied by its factor; a
    /// factor other than 1 for a parameter the model does not have is the
    /// `Err` of its name.
    fn apply(
        &self,
        camera: &dyn CentralCamera,
    ) -> Result<Result<Camera, InvalidCameraParameter>, &'static str> {
        let mut values = camera.values();
        for (name, factor) in self.factors() {
            match camera.parameters().iter().position(|p| p.name == name) {
                Some(i) => values[i] *= factor,
                None if factor != 1.0 => return Err(name),
                None => {}
            }
        }
        Ok(camera.with_values(&values))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSection {
    /// Calibration file of the true camera, relative to the scenario file.
    calib: PathBuf,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PosesSection {
    /// Depth d* (m) of the board along the desired optical axis.
    desired_depth: f64,
    /// cMc*: the desired camera in the start camera frame.
    desired_in_start: Option<PoseSpec>,
    /// c*Mc: the start camera in the desired camera frame.
    start_in_desired: Option<PoseSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Option<String>,
    #[serde(default)]
    description: String,
    camera: CameraSection,
    /// A board file path (string) or an inline board table.
    board: toml::Value,
    poses: PosesSection,
    #[serde(default)]
    observer: ObserverConfig,
    #[serde(default)]
    model_error: ModelError,
    #[serde(default)]
    stages: StagesConfig,
    #[serde(default)]
    sim: SimConfig,
}

/// A validated scenario, ready to run.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The scenario's name (defaults to the file stem).
    pub name: String,
    /// Its description.
    pub description: String,
    /// The file it was read from.
    pub path: PathBuf,
    /// The camera that observes (true parameters).
    pub true_camera: Camera,
    /// The model the controller lifts with (true parameters × model error).
    pub controller_camera: Camera,
    /// The board.
    pub board: Board,
    /// d* (m).
    pub desired_depth: f64,
    /// c*Mc at the start.
    pub desired_from_start: Pose,
    /// The observer.
    pub observer: ObserverConfig,
    /// The stages.
    pub stages: StagesConfig,
    /// Simulation settings.
    pub sim: SimConfig,
}

impl Scenario {
    /// Read and validate the scenario at `path`, after applying `overrides`
    /// (`key.path=value`).
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let text = read(path)?;
        let file: ScenarioFile = if overrides.is_empty() {
            parse(path, &text)?
        } else {
            let mut table = parse_toml_table(path, &text)?;
            for arg in overrides {
                apply_override(&mut table, arg)?;
            }
            parse_table(path, table)?
        };
        Self::validate(path, file)
    }

    /// c*Mb: the board in the desired camera frame, centred on the optical
    /// axis at depth d* and facing the camera ([`crate::conventions::frames`]).
    pub fn desired_from_board(&self) -> Pose {
        Pose::translation(0.0, 0.0, self.desired_depth)
    }

    fn validate(path: &Path, file: ScenarioFile) -> Result<Self, ConfigError> {
        let invalid = |field: &str, value: String, expected: &str| ConfigError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            value,
            expected: expected.to_string(),
        };
        let base = path.parent().unwrap_or(Path::new("."));
        let true_camera = load_calibration(&base.join(&file.camera.calib))?;

        let board_spec: BoardSpec = match file.board {
            toml::Value::String(board_path) => {
                let board_path = base.join(board_path);
                parse(&board_path, &read(&board_path)?)?
            }
            toml::Value::Table(table) => parse_table(path, table)?,
            other => {
                return Err(invalid(
                    "board",
                    other.to_string(),
                    "a board file path (string) or an inline [board] table",
                ))
            }
        };
        let board = Board::new(board_spec).map_err(|e| match e {
            crate::board::BoardError::Invalid {
                field,
                value,
                expected,
            } => invalid(&format!("board.{field}"), value.to_string(), &expected),
        })?;

        let m = &file.model_error;
        for (field, value) in m.factors() {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(
                    &format!("model_error.{field}"),
                    value.to_string(),
                    "a finite factor > 0 (1 = exact, 1.1 = +10% as in the paper)",
                ));
            }
        }
        let controller_camera = m
            .apply(true_camera.as_ref())
            .map_err(|name| {
                invalid(
                    &format!("model_error.{name}"),
                    m.factors()
                        .iter()
                        .find(|(n, _)| *n == name)
                        .map_or(String::new(), |(_, f)| f.to_string()),
                    &format!(
                        "1: the {} camera model has no `{name}`",
                        true_camera.model()
                    ),
                )
            })?
            .map_err(|e| {
                invalid(
                    &format!("model_error.{}", e.field),
                    e.value.to_string(),
                    "a factor that keeps the controller's model valid",
                )
            })?;

        let d = file.poses.desired_depth;
        if !(d.is_finite() && d > 0.0) {
            return Err(invalid(
                "poses.desired_depth",
                d.to_string(),
                "a finite depth > 0 m",
            ));
        }
        let desired_from_start = match (file.poses.desired_in_start, file.poses.start_in_desired) {
            (Some(spec), None) => check_pose(path, "poses.desired_in_start", spec)?.inverse(),
            (None, Some(spec)) => check_pose(path, "poses.start_in_desired", spec)?,
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "poses",
                    "both desired_in_start and start_in_desired".into(),
                    "exactly one of desired_in_start (cMc*) or start_in_desired (c*Mc)",
                ))
            }
            (None, None) => {
                return Err(invalid(
                    "poses",
                    "neither desired_in_start nor start_in_desired".into(),
                    "exactly one of desired_in_start (cMc*) or start_in_desired (c*Mc)",
                ))
            }
        };

        let sim = file.sim;
        if !(sim.dt.is_finite() && sim.dt > 0.0) {
            return Err(invalid(
                "sim.dt",
                sim.dt.to_string(),
                "a finite period > 0 s",
            ));
        }
        if sim.max_iterations == 0 {
            return Err(invalid(
                "sim.max_iterations",
                "0".into(),
                "at least 1 iteration",
            ));
        }
        if !(sim.tol.is_finite() && sim.tol > 0.0) {
            return Err(invalid(
                "sim.tol",
                sim.tol.to_string(),
                "a finite tolerance > 0",
            ));
        }
        if let Err(e) = file.observer.validate() {
            return Err(invalid(
                &format!("observer.{}", e.field),
                e.value.to_string(),
                e.expected,
            ));
        }
        let mut observer = file.observer;
        check_renderer_scene(path, base, &mut observer, &board)?;
        validate_stages(path, &file.stages, "stages.")?;
        if matches!(file.stages.control, ControlConfig::IbvsPoints(_))
            && !controller_camera.sees_only_ahead()
        {
            return Err(invalid(
                "stages.control.kind",
                "\"ibvs-points\"".into(),
                &format!(
                    "a law valid for the {} camera: ibvs-points needs a camera that sees only ahead (a pinhole, or ξ = 0); ibvs-sphere works for every camera",
                    controller_camera.model()
                ),
            ));
        }
        check_pair_on_board(path, &file.stages, &board, "stages.")?;
        let name = file.name.unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into())
        });
        Ok(Self {
            name,
            description: file.description,
            path: path.to_path_buf(),
            true_camera,
            controller_camera,
            board,
            desired_depth: d,
            desired_from_start,
            observer,
            stages: file.stages,
            sim,
        })
    }
}

fn invalid_at(path: &Path, field: String, value: String, expected: &str) -> ConfigError {
    ConfigError::Invalid {
        path: path.to_path_buf(),
        field,
        value,
        expected: expected.to_string(),
    }
}

/// Check every stage's options; `prefix` is the fields' path (`stages.`).
pub(super) fn validate_stages(
    path: &Path,
    stages: &StagesConfig,
    prefix: &str,
) -> Result<(), ConfigError> {
    if let Err(crate::detect::DetectorError::Invalid {
        field,
        value,
        expected,
    }) = stages.detector.validate()
    {
        return Err(invalid_at(
            path,
            format!("{prefix}detector.{field}"),
            value.to_string(),
            expected,
        ));
    }
    match stages.control.validate() {
        Ok(()) => {}
        Err(crate::control::ControlError::InvalidParameter {
            field,
            value,
            expected,
        }) => {
            return Err(invalid_at(
                path,
                format!("{prefix}control.{field}"),
                value.to_string(),
                expected,
            ))
        }
        Err(other) => {
            return Err(invalid_at(
                path,
                format!("{prefix}control.pair"),
                other.to_string(),
                "two distinct points",
            ))
        }
    }
    if stages.estimation.validate().is_err() {
        return Err(invalid_at(
            path,
            format!("{prefix}estimation.desired_frames"),
            stages.estimation.desired_frames.to_string(),
            "at least 1 frame (1, the paper's method, by default)",
        ));
    }
    if let Err(message) = stages.decomposer.build() {
        return Err(invalid_at(
            path,
            format!("{prefix}decomposer.prior_normal"),
            message,
            "a finite, non-zero vector",
        ));
    }
    Ok(())
}

/// Check that the points a law names (the virtual-sphere pair, the
/// classic-2.5d reference point) are points of `board`.
pub fn check_pair_on_board(
    path: &Path,
    stages: &StagesConfig,
    board: &Board,
    prefix: &str,
) -> Result<(), ConfigError> {
    let mut named = Vec::new();
    match &stages.control {
        ControlConfig::VirtualSphere(VirtualSphereConfig { pair, .. })
        | ControlConfig::VirtualSphere2d(VirtualSphere2dConfig { pair, .. }) => {
            named.push(("pair.p1", pair.p1));
            if let crate::features::PairRule::Named(p2) = pair.p2 {
                named.push(("pair.p2", p2));
            }
        }
        ControlConfig::Classic25d(control) => named.push(("point", control.point)),
        ControlConfig::Pbvs(_) | ControlConfig::IbvsPoints(_) | ControlConfig::IbvsSphere(_) => {}
    }
    for (key, name) in named {
        if board.point(name).is_none() {
            return Err(invalid_at(
                path,
                format!("{prefix}control.{key}"),
                name.to_string(),
                "a point of the board: c<id> or t<id>k<0..3> with the board's tag ids",
            ));
        }
    }
    Ok(())
}

fn check_pose(path: &Path, field: &str, spec: PoseSpec) -> Result<Pose, ConfigError> {
    if spec
        .t
        .iter()
        .chain(&spec.theta_u_deg)
        .all(|x| x.is_finite())
    {
        Ok(spec.to_pose())
    } else {
        Err(ConfigError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            value: format!("t = {:?}, theta_u_deg = {:?}", spec.t, spec.theta_u_deg),
            expected: "finite numbers".into(),
        })
    }
}

/// Resolve the environment map's path against the scenario's folder and
/// read it, and place the distractors, so that a scene that cannot be
/// rendered is a configuration error at load, naming its field.
fn check_renderer_scene(
    path: &Path,
    base: &Path,
    observer: &mut ObserverConfig,
    board: &Board,
) -> Result<(), ConfigError> {
    use crate::render::scene::{Distractors, EnvironmentMap, SceneConfig};
    let ObserverConfig::Images {
        renderer: crate::render::RendererConfig::Raycast(config),
    } = observer
    else {
        return Ok(());
    };
    let invalid = |field: &str, value: String, expected: String| ConfigError::Invalid {
        path: path.to_path_buf(),
        field: field.to_string(),
        value,
        expected,
    };
    if let Some(SceneConfig::EnvironmentMap { image }) = &mut config.scene {
        *image = base.join(&*image);
        let shown = image.display().to_string();
        let grey = image::open(&*image)
            .map_err(|e| {
                invalid(
                    "observer.renderer.scene.image",
                    shown.clone(),
                    format!("a readable equirectangular PNG or JPEG ({e})"),
                )
            })?
            .to_luma8();
        EnvironmentMap::new(&grey).map_err(|e| {
            invalid(
                "observer.renderer.scene.image",
                shown.clone(),
                e.to_string(),
            )
        })?;
    }
    if let Some(d) = &config.distractors {
        Distractors::new(d, board).map_err(|e| {
            invalid(
                "observer.renderer.distractors",
                format!("{} tags, pattern {}", d.tags, d.pattern),
                e.to_string(),
            )
        })?;
    }
    Ok(())
}
