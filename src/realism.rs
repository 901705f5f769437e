//! The realism study of `docs/realism.md`: what each effect of the renderer
//! ([`crate::render`]) does to the detected corners and to the closed loop,
//! alone and all together, and where each breaks.
//!
//! An effect's setting is the one the `-real` scenario gives it, so the
//! rows decompose that scenario. Each effect alone is rendered on the
//! `-ideal` scenario (exact model, no other noise), which isolates it.

use crate::accuracy::{self, MeasureError};
use crate::config::Scenario;
use crate::detect::CornerRefinement;
use crate::finite::median;
use crate::observe::ObserverConfig;
use crate::render::optics::OpticsConfig;
use crate::render::scene::SceneConfig;
use crate::render::sensor::SensorConfig;
use crate::render::{RaycastConfig, RendererConfig};
use crate::sim::{Simulation, Stop};
use nalgebra::Vector6;
use serde::Serialize;
use std::path::Path;

/// Iterations the final error of a run is averaged over (or all of them,
/// if fewer): the accuracy study's.
pub const FINAL_WINDOW: usize = crate::study::FINAL_WINDOW;

/// The screw the corner measurements expose each view with: exp1's peak
/// speeds with images in the loop (|v| = 0.21 m/s, ω = 0.31 rad/s about the
/// optical axis, its first iterations).
pub fn peak_screw() -> Vector6<f64> {
    Vector6::new(0.12, 0.12, 0.12, 0.0, 0.0, 0.31)
}

/// One row of the study: a renderer with some effects on.
#[derive(Debug, Clone, PartialEq)]
pub struct Effect {
    /// The name in tables and figures.
    pub name: String,
    /// The renderer.
    pub renderer: RaycastConfig,
}

/// The renderer of an image scenario, None for a geometry one.
pub fn raycast_config(scenario: &Scenario) -> Option<RaycastConfig> {
    match &scenario.observer {
        ObserverConfig::Images {
            renderer: RendererConfig::Raycast(c),
        } => Some(c.clone()),
        ObserverConfig::Projection { .. } => None,
    }
}

/// `scenario` rendering with `renderer`.
pub fn with_renderer(scenario: &Scenario, renderer: RaycastConfig) -> Scenario {
    let mut s = scenario.clone();
    s.observer = ObserverConfig::Images {
        renderer: RendererConfig::Raycast(renderer),
    };
    s
}

/// Each effect `real` sets, alone, on the plain renderer (its seed and
/// supersampling kept), in the order light meets them, then the
/// environment map at `environment_map` as the scene instead of the room,
/// then all of `real`'s effects together.
pub fn effects_of(real: &RaycastConfig, environment_map: &Path) -> Vec<Effect> {
    let plain = RaycastConfig {
        supersampling: real.supersampling,
        seed: real.seed,
        ..Default::default()
    };
    let mut effects = Vec::new();
    let mut add = |name: &str, set: &dyn Fn(&mut RaycastConfig)| {
        let mut c = plain.clone();
        set(&mut c);
        if c != plain {
            effects.push(Effect {
                name: name.to_string(),
                renderer: c,
            });
        }
    };
    add("room", &|c| c.scene = real.scene.clone());
    add("environment map", &|c| {
        c.scene = Some(SceneConfig::EnvironmentMap {
            image: environment_map.to_path_buf(),
        })
    });
    add("distractors", &|c| c.distractors = real.distractors);
    add("illumination", &|c| c.illumination = real.illumination);
    let optics = real.optics.clone().unwrap_or_default();
    let only = |f: &dyn Fn(&mut OpticsConfig)| {
        let mut o = OpticsConfig {
            body_level: optics.body_level,
            ..Default::default()
        };
        f(&mut o);
        let any = o.field_of_view_deg.is_some()
            || o.body_radius_px > 0.0
            || o.vignetting.is_some()
            || o.defocus.is_some();
        any.then_some(o)
    };
    add("field of view", &|c| {
        c.optics = only(&|o| {
            o.field_of_view_deg = optics.field_of_view_deg;
            o.body_radius_px = optics.body_radius_px;
        })
    });
    add("vignetting", &|c| {
        c.optics = only(&|o| o.vignetting = optics.vignetting.clone())
    });
    add("defocus", &|c| {
        c.optics = only(&|o| o.defocus = optics.defocus)
    });
    add("motion blur", &|c| c.motion = real.motion);
    let sensor = real.sensor.unwrap_or_default();
    let ideal = SensorConfig::default();
    let sensor_only = |s: SensorConfig| (s != ideal).then_some(s);
    add("shot and read noise", &|c| {
        c.sensor = sensor_only(SensorConfig {
            gain: sensor.gain,
            read_noise: sensor.read_noise,
            ..ideal
        })
    });
    add("bit depth and gamma", &|c| {
        c.sensor = sensor_only(SensorConfig {
            bit_depth: sensor.bit_depth,
            gamma: sensor.gamma,
            ..ideal
        })
    });
    add("JPEG", &|c| {
        c.sensor = sensor_only(SensorConfig {
            jpeg_quality: sensor.jpeg_quality,
            ..ideal
        })
    });
    add("all", &|c| *c = real.clone());
    effects
}

/// Corners of one camera under one renderer.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct CornerRow {
    /// The scenario whose camera, board, depth and detector served.
    pub scenario: String,
    /// The effect.
    pub effect: String,
    /// Random poses.
    pub poses: usize,
    /// RMS (px) of the refined corners against the truth.
    pub rms_px: Option<f64>,
    /// RMS (px) of AprilTag's corners.
    pub raw_rms_px: Option<f64>,
    /// The share of the board's corners found.
    pub detection_rate: f64,
}

/// The random poses of [`corners`] and [`median_tag_px`].
fn views(scenario: &Scenario, poses: usize, seed: u64) -> Vec<crate::geometry::Pose> {
    accuracy::random_poses(
        scenario.true_camera.as_ref(),
        &scenario.board,
        scenario.desired_depth,
        poses,
        seed,
    )
}

/// Corners of `scenario`'s camera and detector over `poses` random poses
/// around its desired depth, rendered with `renderer` (no Gaussian noise
/// beyond the renderer's own), the camera moving with `moving_with` while
/// each view is exposed.
pub fn corners(
    scenario: &Scenario,
    effect: &Effect,
    poses: usize,
    seed: u64,
    moving_with: &Vector6<f64>,
) -> Result<CornerRow, MeasureError> {
    let views = views(scenario, poses, seed);
    let runs = accuracy::measure(
        &scenario.true_camera,
        &scenario.board,
        &views,
        &[effect.renderer.noise_sigma],
        &scenario.stages.detector,
        &effect.renderer,
        moving_with,
        seed,
    )?;
    let of = |refinement| runs.iter().find(|r| r.refinement == refinement);
    let (raw, refined) = (
        of(CornerRefinement::None),
        of(CornerRefinement::GreatCircle),
    );
    let corners = 4 * scenario.board.tag_ids().count() * views.len();
    let found = refined.map_or(0, |r| r.errors.len());
    Ok(CornerRow {
        scenario: scenario.name.clone(),
        effect: effect.name.clone(),
        poses: views.len(),
        rms_px: refined.and_then(|r| r.rms(false)),
        raw_rms_px: raw.and_then(|r| r.rms(false)),
        detection_rate: if corners == 0 {
            0.0
        } else {
            found as f64 / corners as f64
        },
    })
}

/// How one closed-loop run ended.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct LoopRow {
    /// The scenario.
    pub scenario: String,
    /// The effect (or the scenario's own renderer).
    pub effect: String,
    /// How it ended ([`Stop::name`]).
    pub status: String,
    /// Why, in words ([`Stop::message`]).
    pub message: String,
    /// Iterations run.
    pub iterations: u32,
    /// ‖e‖ at the last iteration.
    pub final_e: Option<f64>,
    /// Mean ‖c*tc‖ (mm) over the last [`FINAL_WINDOW`] iterations.
    pub t_err_mm: Option<f64>,
    /// Mean rotation error (degrees) over them.
    pub r_err_deg: Option<f64>,
}

/// Run `scenario`'s closed loop and say how it ended.
pub fn closed_loop(scenario: &Scenario, effect: &str) -> LoopRow {
    let row = |status: &str, message: String| LoopRow {
        scenario: scenario.name.clone(),
        effect: effect.to_string(),
        status: status.to_string(),
        message,
        iterations: 0,
        final_e: None,
        t_err_mm: None,
        r_err_deg: None,
    };
    let mut simulation = match Simulation::new(scenario) {
        Ok(s) => s,
        Err(e) => {
            let stop = Stop::DesiredUnusable {
                message: e.to_string(),
            };
            return row(stop.name(), stop.message());
        }
    };
    let end = crate::study::run_to_end(&mut simulation);
    let mut out = row(end.stop.name(), end.stop.message());
    out.iterations = end.iterations;
    out.final_e = end.final_e;
    if let Some((t, r)) = end.errors {
        out.t_err_mm = Some(1e3 * t);
        out.r_err_deg = Some(r);
    }
    out
}

/// The median side (px) of the board's tags in `scenario`'s true camera
/// over the random poses [`corners`] draws: the size that decides what
/// the detector can resolve.
pub fn median_tag_px(scenario: &Scenario, poses: usize, seed: u64) -> Option<f64> {
    use crate::board::PointName;
    let views = views(scenario, poses, seed);
    let mut sides = Vec::new();
    for pose in &views {
        for id in scenario.board.tag_ids() {
            let pixel = |k| {
                let p = scenario.board.point(PointName::Corner(id, k))?;
                scenario
                    .true_camera
                    .project(&(pose * nalgebra::Point3::from(p.p_board)).coords)
                    .ok()
            };
            let corners: Option<Vec<_>> = (0..4).map(pixel).collect();
            if let Some(c) = corners {
                sides.push((0..4).map(|k| (c[k] - c[(k + 1) % 4]).norm()).sum::<f64>() / 4.0);
            }
        }
    }
    median(&sides)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn real() -> RaycastConfig {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/scenarios/exp2-images-real.toml");
        raycast_config(&Scenario::load(&path, &[]).unwrap()).unwrap()
    }

    #[test]
    fn each_effect_sets_only_its_own_option_and_all_sets_them_all() {
        let real = real();
        let effects = effects_of(&real, Path::new("map.png"));
        let names: Vec<&str> = effects.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "room",
                "environment map",
                "distractors",
                "illumination",
                "field of view",
                "vignetting",
                "defocus",
                "motion blur",
                "shot and read noise",
                "bit depth and gamma",
                "JPEG",
                "all"
            ]
        );
        let by = |n: &str| &effects.iter().find(|e| e.name == n).unwrap().renderer;
        assert_eq!(by("all"), &real);
        assert_eq!(by("motion blur").motion, real.motion);
        assert!(by("motion blur").sensor.is_none() && by("motion blur").scene.is_none());
        let o = by("defocus").optics.as_ref().unwrap();
        assert!(o.defocus.is_some() && o.vignetting.is_none() && o.field_of_view_deg.is_none());
        let s = by("JPEG").sensor.unwrap();
        assert_eq!((s.jpeg_quality, s.gain, s.bit_depth), (Some(90), 0.0, 8));
        // Every single effect differs from every other.
        for (i, a) in effects.iter().enumerate() {
            for b in &effects[i + 1..] {
                assert_ne!(a.renderer, b.renderer, "{} and {}", a.name, b.name);
            }
        }
    }
}
