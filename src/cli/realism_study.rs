//! `vsphere realism-study`: each renderer effect alone and all together,
//! against the corners and the closed loop, and where each breaks
//! ([`vsphere::realism`]).

use super::{create_parent, progress_bar, write_text, Failure};
use anyhow::Context;
use clap::Args;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use vsphere::config::Scenario;
use vsphere::realism::{self, CornerRow, Effect, LoopRow};
use vsphere::render::optics::OpticsConfig;
use vsphere::render::sensor::SensorConfig;

#[derive(Args)]
pub struct RealismStudyArgs {
    /// Output folder: the tables (CSV), the figures and the frames.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Also write the report (Markdown, figures linked relative to it).
    #[arg(long, value_name = "FILE.md")]
    report: Option<PathBuf>,
    /// Random poses per corner measurement.
    #[arg(long, default_value_t = 30)]
    poses: usize,
    /// Iterations of every closed-loop run (the scenarios' own is 200).
    #[arg(long, default_value_t = 200)]
    iterations: u32,
    /// Iterations of the rows that run the `-real` files as shipped
    /// (default: their own `sim.max_iterations`; their tolerance is kept).
    #[arg(long)]
    shipped_iterations: Option<u32>,
    /// The folder of the exp1/exp2 `-images-ideal`, `-paper` and `-real`
    /// scenarios.
    #[arg(long, value_name = "DIR", default_value = "datasets/scenarios")]
    scenarios: PathBuf,
    /// The environment map of the "environment map" rows.
    #[arg(
        long,
        value_name = "IMG",
        default_value = "datasets/environments/courtyard.png"
    )]
    environment_map: PathBuf,
}

/// The tolerance the study's runs stop at: none reaches it, so every run
/// goes its whole horizon.
const FULL_HORIZON_TOL: f64 = 1e-12;

/// exposure (s, the loop's dt = 1 s) × λ of the motion sweep.
const EXPOSURES: [f64; 5] = [0.05, 0.1, 0.2, 0.4, 0.8];
const LAMBDAS: [f64; 3] = [0.05, 0.1, 0.2];
/// Sensor gains (grey levels per electron) × depth factors of the noise sweep.
const GAINS: [f64; 5] = [0.06, 0.25, 1.0, 4.0, 16.0];
const DEPTH_FACTORS: [f64; 4] = [0.5, 1.0, 2.0, 3.0];
/// Camera-body radii (px) of the catadioptric sweep.
const BODY_RADII: [f64; 7] = [0.0, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0];

#[derive(Debug, Clone, Default, Serialize)]
struct MotionRow {
    lambda: f64,
    exposure: f64,
    status: String,
    iterations: u32,
    t_err_mm: Option<f64>,
    r_err_deg: Option<f64>,
    message: String,
}

#[derive(Debug, Clone, Default, Serialize)]
struct NoiseRow {
    scenario: String,
    gain: f64,
    depth_m: f64,
    tag_px: Option<f64>,
    rms_px: Option<f64>,
    detection_rate: f64,
}

#[derive(Debug, Clone, Default, Serialize)]
struct BodyRow {
    body_radius_px: f64,
    status: String,
    iterations: u32,
    t_err_mm: Option<f64>,
    message: String,
}

/// One unit of work.
enum Job {
    Corners(Scenario, Effect),
    Loop(Scenario, String),
    Motion(Scenario, f64, f64),
    Noise(Scenario, Effect, f64),
    Body(Scenario, f64),
}

enum Outcome {
    Corners(CornerRow),
    Loop(LoopRow),
    Motion(MotionRow),
    Noise(NoiseRow),
    Body(BodyRow),
}

/// The loaded bases of one experiment.
struct Bases {
    ideal: Scenario,
    paper: Scenario,
    real: Scenario,
    /// The `-real` scenario with its own horizon and tolerance.
    real_as_shipped: Scenario,
    real_renderer: vsphere::render::RaycastConfig,
}

fn load_bases(args: &RealismStudyArgs, experiment: &str) -> Result<Bases, Failure> {
    let load = |variant: &str, overrides: &[String]| {
        let path = args
            .scenarios
            .join(format!("{experiment}-images-{variant}.toml"));
        Scenario::load(&path, overrides).map_err(|e| Failure {
            code: 2,
            error: anyhow::anyhow!(e),
        })
    };
    // Every run goes its whole horizon (no stop at sim.tol), so that every
    // row's final error is the mean of the same iterations.
    let limit = [
        format!("sim.max_iterations={}", args.iterations),
        format!("sim.tol={FULL_HORIZON_TOL}"),
    ];
    let real = load("real", &limit)?;
    let real_renderer = realism::raycast_config(&real).ok_or_else(|| Failure {
        code: 2,
        error: anyhow::anyhow!("{}: not an image scenario", real.path.display()),
    })?;
    Ok(Bases {
        ideal: load("ideal", &limit)?,
        paper: load("paper", &limit)?,
        real_as_shipped: load(
            "real",
            &args
                .shipped_iterations
                .map(|n| format!("sim.max_iterations={n}"))
                .into_iter()
                .collect::<Vec<_>>(),
        )?,
        real,
        real_renderer,
    })
}

pub fn realism_study(args: RealismStudyArgs) -> Result<ExitCode, Failure> {
    if args.poses == 0 || args.iterations == 0 || args.shipped_iterations == Some(0) {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!("--poses, --iterations and --shipped-iterations must be ≥ 1"),
        });
    }
    let environment_map = std::path::absolute(&args.environment_map).map_err(|e| Failure {
        code: 2,
        error: anyhow::anyhow!("{}: {e}", args.environment_map.display()),
    })?;
    if !environment_map.is_file() {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!(
                "--environment-map {}: no such file",
                environment_map.display()
            ),
        });
    }
    let experiments = ["exp1", "exp2"];
    let bases: Vec<Bases> = experiments
        .iter()
        .map(|e| load_bases(&args, e))
        .collect::<Result<_, _>>()?;
    let mut jobs = Vec::new();
    for b in &bases {
        let effects = realism::effects_of(&b.real_renderer, &environment_map);
        jobs.push(Job::Corners(
            b.ideal.clone(),
            Effect {
                name: "none".into(),
                renderer: realism::raycast_config(&b.ideal).unwrap_or_default(),
            },
        ));
        for effect in &effects {
            jobs.push(Job::Corners(b.ideal.clone(), effect.clone()));
            let scenario = realism::with_renderer(&b.ideal, effect.renderer.clone());
            jobs.push(Job::Loop(scenario, effect.name.clone()));
        }
        jobs.push(Job::Loop(b.ideal.clone(), "none (-ideal)".into()));
        jobs.push(Job::Loop(b.paper.clone(), "σ = 2 noise (-paper)".into()));
        jobs.push(Job::Loop(b.real.clone(), "all (-real)".into()));
        jobs.push(Job::Loop(
            b.real_as_shipped.clone(),
            "-real as shipped".into(),
        ));
        // Noise against tag size: the shot noise of each gain, at depths
        // that shrink and grow the tags.
        for &gain in &GAINS {
            for &factor in &DEPTH_FACTORS {
                let mut s = b.ideal.clone();
                s.desired_depth *= factor;
                let effect = Effect {
                    name: format!("gain {gain}"),
                    renderer: vsphere::render::RaycastConfig {
                        sensor: Some(SensorConfig {
                            gain,
                            read_noise: b.real_renderer.sensor.unwrap_or_default().read_noise,
                            ..Default::default()
                        }),
                        ..Default::default()
                    },
                };
                jobs.push(Job::Noise(s, effect, gain));
            }
        }
    }
    // Motion blur against λ, on the perspective camera.
    for &lambda in &LAMBDAS {
        for &exposure in &EXPOSURES {
            let path = args.scenarios.join("exp1-images-ideal.toml");
            let scenario = Scenario::load(
                &path,
                &[
                    format!("sim.max_iterations={}", args.iterations),
                    format!("sim.tol={FULL_HORIZON_TOL}"),
                    format!("stages.control.lambda={lambda}"),
                    format!("observer.renderer.motion.exposure={exposure}"),
                ],
            )
            .map_err(|e| Failure {
                code: 2,
                error: anyhow::anyhow!(e),
            })?;
            jobs.push(Job::Motion(scenario, lambda, exposure));
        }
    }
    // The catadioptric camera's own body, on the mirror's axis.
    let cata = &bases[1];
    for &radius in &BODY_RADII {
        let optics = cata.real_renderer.optics.clone().map(|o| OpticsConfig {
            body_radius_px: radius,
            vignetting: None,
            defocus: None,
            ..o
        });
        let renderer = vsphere::render::RaycastConfig {
            optics,
            ..Default::default()
        };
        jobs.push(Job::Body(
            realism::with_renderer(&cata.ideal, renderer),
            radius,
        ));
    }

    let bar = progress_bar(jobs.len() as u64, "realism study");
    let seed = 1;
    let screw = realism::peak_screw();
    let outcomes: Vec<Outcome> = jobs
        .into_par_iter()
        .map(|job| {
            let outcome = match job {
                Job::Corners(s, effect) => {
                    realism::corners(&s, &effect, args.poses, seed, &screw).map(Outcome::Corners)
                }
                Job::Loop(s, name) => Ok(Outcome::Loop(realism::closed_loop(&s, &name))),
                Job::Motion(s, lambda, exposure) => {
                    let r = realism::closed_loop(&s, "motion");
                    Ok(Outcome::Motion(MotionRow {
                        lambda,
                        exposure,
                        status: r.status,
                        iterations: r.iterations,
                        t_err_mm: r.t_err_mm,
                        r_err_deg: r.r_err_deg,
                        message: r.message,
                    }))
                }
                Job::Noise(s, effect, gain) => {
                    realism::corners(&s, &effect, args.poses, seed, &screw).map(|row| {
                        Outcome::Noise(NoiseRow {
                            scenario: s.name.clone(),
                            gain,
                            depth_m: s.desired_depth,
                            tag_px: realism::median_tag_px(&s, args.poses, seed),
                            rms_px: row.rms_px,
                            detection_rate: row.detection_rate,
                        })
                    })
                }
                Job::Body(s, radius) => {
                    let r = realism::closed_loop(&s, "body");
                    Ok(Outcome::Body(BodyRow {
                        body_radius_px: radius,
                        status: r.status,
                        iterations: r.iterations,
                        t_err_mm: r.t_err_mm,
                        message: r.message,
                    }))
                }
            };
            bar.inc(1);
            outcome
        })
        .collect::<Result<_, _>>()
        .map_err(Failure::runtime)?;
    bar.finish_and_clear();

    let mut tables = Tables::default();
    for outcome in outcomes {
        match outcome {
            Outcome::Corners(r) => tables.corners.push(r),
            Outcome::Loop(r) => tables.loops.push(r),
            Outcome::Motion(r) => tables.motion.push(r),
            Outcome::Noise(r) => tables.noise.push(r),
            Outcome::Body(r) => tables.body.push(r),
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))
        .map_err(Failure::runtime)?;
    let csv = |file: &str, text: Result<String, vsphere::rows::CsvError>| {
        let path = args.out.join(file);
        let text = text
            .with_context(|| format!("cannot write {}", path.display()))
            .map_err(Failure::runtime)?;
        write_text(&path, &text)
    };
    let at = |f: &str| args.out.join(f);
    csv(
        "corners.csv",
        vsphere::rows::csv_text(&at("corners.csv"), &tables.corners),
    )?;
    csv(
        "loop.csv",
        vsphere::rows::csv_text(&at("loop.csv"), &tables.loops),
    )?;
    csv(
        "motion.csv",
        vsphere::rows::csv_text(&at("motion.csv"), &tables.motion),
    )?;
    csv(
        "noise.csv",
        vsphere::rows::csv_text(&at("noise.csv"), &tables.noise),
    )?;
    csv(
        "body.csv",
        vsphere::rows::csv_text(&at("body.csv"), &tables.body),
    )?;
    let mut figures = write_figures(&args.out, &tables).map_err(Failure::runtime)?;
    figures.extend(write_frames(&args.out, &bases)?);
    let text = tables.markdown(&args);
    print!("{text}");
    if let Some(report) = &args.report {
        create_parent(report)?;
        write_text(report, &report_text(&args, report, &text, &figures))?;
        println!("report in {}", report.display());
    }
    println!(
        "corners.csv, loop.csv, motion.csv, noise.csv, body.csv, figures and frames in {}",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

#[derive(Default)]
struct Tables {
    corners: Vec<CornerRow>,
    loops: Vec<LoopRow>,
    motion: Vec<MotionRow>,
    noise: Vec<NoiseRow>,
    body: Vec<BodyRow>,
}

/// The `-ideal` scenario of an experiment's `-paper` or `-real` one: the
/// column its loop rows go in.
fn ideal_name(scenario: &str) -> String {
    scenario
        .replace("-paper", "-ideal")
        .replace("-real", "-ideal")
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".into(), |x| format!("{x:.digits$}"))
}

impl Tables {
    /// The effects in table order, as the first experiment lists them
    /// (the second adds its own).
    fn effect_names(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for r in &self.corners {
            if !names.contains(&r.effect) {
                names.push(r.effect.clone());
            }
        }
        // "all" last.
        if let Some(i) = names.iter().position(|n| n == "all") {
            let all = names.remove(i);
            names.push(all);
        }
        names
    }

    fn scenarios(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for r in &self.corners {
            if !names.contains(&r.scenario) {
                names.push(r.scenario.clone());
            }
        }
        names
    }

    fn corner(&self, scenario: &str, effect: &str) -> Option<&CornerRow> {
        self.corners
            .iter()
            .find(|r| r.scenario == scenario && r.effect == effect)
    }

    /// What costs most, per camera: the effect alone whose refined corner
    /// RMS and whose closed loop's final error grow most over the plain
    /// render's, in words.
    fn worst_effects(&self) -> String {
        let mut s = String::from("## What breaks first\n\n");
        let effects = self.effect_names();
        for scenario in self.scenarios() {
            let Some(none) = self.corner(&scenario, "none").and_then(|r| r.rms_px) else {
                continue;
            };
            let single = |name: &str| name != "none" && name != "all";
            let worst_corner = self
                .corners
                .iter()
                .filter(|r| r.scenario == scenario && single(&r.effect))
                .filter_map(|r| r.rms_px.map(|v| (v, r)))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((v, r)) = worst_corner {
                s.push_str(&format!(
                    "- {scenario}, corners: {} costs most alone, refined RMS {v:.3} px against {none:.3} px plain ({:.1}×).\n",
                    r.effect,
                    v / none
                ));
            }
            let plain_loop = self
                .loops
                .iter()
                .find(|r| r.scenario == scenario && r.effect == "none (-ideal)")
                .and_then(|r| r.t_err_mm);
            let worst_loop = self
                .loops
                .iter()
                .filter(|r| {
                    r.scenario == scenario && single(&r.effect) && effects.contains(&r.effect)
                })
                .filter_map(|r| r.t_err_mm.map(|v| (v, r)))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let (Some(plain), Some((v, r))) = (plain_loop, worst_loop) {
                s.push_str(&format!(
                    "- {scenario}, closed loop: {} costs most alone, final translation error {v:.2} mm against {plain:.2} mm plain ({:.1}×).\n",
                    r.effect,
                    v / plain
                ));
            }
        }
        s.push_str(&breaking_motion(&self.motion));
        if let Some(first) = self.body.iter().find(|r| r.t_err_mm.is_none()) {
            s.push_str(&format!(
                "- exp2: a camera body of {} px radius on the mirror's axis already loses the target ({}).\n",
                first.body_radius_px, first.status
            ));
        }
        s.push_str(
            "\nThe corner error under motion blur is mostly the exposure's lag: the truth is the pose \
at the end of the exposure (the frame's instant), and a blurred corner is found near the middle of its \
trail, half an exposure earlier. The closed loop barely feels it, since the camera slows as it \
converges; it fails when the first, fastest iterations smear the tags beyond detection.\n\n",
        );
        s
    }

    fn markdown(&self, args: &RealismStudyArgs) -> String {
        let mut t = self.worst_effects();
        let scenarios = self.scenarios();
        let effects = self.effect_names();
        t.push_str(&format!(
            "## Corners, each effect alone\n\n{} random poses per camera around the desired depth, \
each view exposed while the camera moves with exp1's peak screw (|v| = 0.21 m/s, ω = 0.31 rad/s \
about the axis; only motion blur sees it). RMS of the refined corners (great-circle) and of \
AprilTag's own against the truth, and the share of the board's corners found. (What each \
effect costs to render: `make bench`, rows `render/<camera> <effect>`.)\n\n",
            args.poses
        ));
        t.push_str("| effect |");
        for s in &scenarios {
            t.push_str(&format!(" {s}: RMS px | raw px | found |"));
        }
        t.push('\n');
        t.push_str(&format!("|---|{}\n", "---:|".repeat(3 * scenarios.len())));
        for e in &effects {
            t.push_str(&format!("| {e} |"));
            for s in &scenarios {
                match self.corner(s, e) {
                    Some(r) => t.push_str(&format!(
                        " {} | {} | {:.1}% |",
                        num(r.rms_px, 3),
                        num(r.raw_rms_px, 3),
                        100.0 * r.detection_rate,
                    )),
                    None => t.push_str(" n/a | | |"),
                }
            }
            t.push('\n');
        }
        t.push_str("\n## The closed loop under each effect\n\n");
        t.push_str(&format!(
            "Each effect alone on the `-ideal` scenario (exact model, no other noise), then the \
scenarios themselves: `-ideal`, `-paper` (σ = 2 Gaussian noise, +10% model error) and `-real` \
(every effect, +10% model error). Every run goes {} iterations (no stop at `sim.tol`, so that \
the final errors, the means of the last {} iterations, compare like with like): *settled* is at its \
noise floor, *max-iterations* still falling (README, *What to expect*). The last row runs the \
`-real` files as shipped, with their own `[sim]` horizon and tolerance.\n\n",
            args.iterations,
            realism::FINAL_WINDOW
        ));
        let loop_scenarios: Vec<String> = {
            let mut v: Vec<String> = Vec::new();
            for r in &self.loops {
                let base = ideal_name(&r.scenario);
                if !v.contains(&base) {
                    v.push(base);
                }
            }
            v
        };
        t.push_str("| effect |");
        for s in &loop_scenarios {
            t.push_str(&format!(" {s}: outcome | t mm | r ° |"));
        }
        t.push('\n');
        t.push_str(&format!(
            "|---|{}\n",
            "---|---:|---:|".repeat(loop_scenarios.len())
        ));
        let mut loop_effects: Vec<String> = Vec::new();
        for r in &self.loops {
            if !loop_effects.contains(&r.effect) {
                loop_effects.push(r.effect.clone());
            }
        }
        loop_effects.sort_by_key(|e| {
            effects.iter().position(|n| n == e).unwrap_or(
                effects.len()
                    + usize::from(e.contains("-real"))
                    + usize::from(e.contains("shipped")),
            )
        });
        for e in &loop_effects {
            t.push_str(&format!("| {e} |"));
            for s in &loop_scenarios {
                let row = self
                    .loops
                    .iter()
                    .find(|r| &r.effect == e && ideal_name(&r.scenario) == *s);
                match row {
                    Some(r) => t.push_str(&format!(
                        " {} ({}) | {} | {} |",
                        r.status,
                        r.iterations,
                        num(r.t_err_mm, 2),
                        num(r.r_err_deg, 3),
                    )),
                    None => t.push_str(" n/a | | |"),
                }
            }
            t.push('\n');
        }
        let faults: Vec<&LoopRow> = self.loops.iter().filter(|r| r.t_err_mm.is_none()).collect();
        if !faults.is_empty() {
            t.push_str("\nRuns that did not finish:\n\n");
            for r in faults {
                t.push_str(&format!("- {} / {}: {}\n", r.scenario, r.effect, r.message));
            }
        }
        t.push_str("\n## Motion blur against the gain λ (exp1, perspective)\n\n");
        t.push_str(
            "The `-ideal` scenario with motion blur alone (8 sub-frames, the default), the exposure a \
share of the loop's period (dt = 1 s); final translation error (mm) with how the run ended and its \
iterations, or how it failed.\n\n| exposure |",
        );
        for l in &LAMBDAS {
            t.push_str(&format!(" λ = {l} |"));
        }
        t.push_str(&format!("\n|---:|{}\n", "---:|".repeat(LAMBDAS.len())));
        for e in &EXPOSURES {
            t.push_str(&format!("| {e} |"));
            for l in &LAMBDAS {
                let r = self
                    .motion
                    .iter()
                    .find(|r| r.lambda == *l && r.exposure == *e);
                t.push_str(&match r {
                    Some(r) if r.t_err_mm.is_some() => {
                        format!(" {} ({}, {}) |", num(r.t_err_mm, 2), r.status, r.iterations)
                    }
                    Some(r) => format!(" **{}** at {} |", r.status, r.iterations),
                    None => " – |".into(),
                });
            }
            t.push('\n');
        }
        t.push_str(&breaking_motion(&self.motion));
        t.push_str("\n## Shot noise against tag size\n\n");
        t.push_str("Corners with Poisson–Gaussian noise alone (read noise as `-real`), the random poses \
around a scaled desired depth: refined RMS (px) and the share of corners found, per gain (grey levels \
per electron; 0.06 is `-real`'s 4000 e⁻ full well) and median tag side (px).\n\n");
        for s in &scenarios {
            let rows: Vec<&NoiseRow> = self.noise.iter().filter(|r| &r.scenario == s).collect();
            if rows.is_empty() {
                continue;
            }
            let mut depths: Vec<(f64, Option<f64>)> = Vec::new();
            for r in &rows {
                if !depths.iter().any(|d| d.0 == r.depth_m) {
                    depths.push((r.depth_m, r.tag_px));
                }
            }
            t.push_str(&format!("**{s}**\n\n| gain |"));
            for (d, px) in &depths {
                t.push_str(&format!(" {d:.2} m, {} px |", num(*px, 0)));
            }
            t.push_str(&format!("\n|---:|{}\n", "---:|".repeat(depths.len())));
            for g in &GAINS {
                t.push_str(&format!("| {g} |"));
                for (d, _) in &depths {
                    let r = rows.iter().find(|r| r.gain == *g && r.depth_m == *d);
                    t.push_str(&match r {
                        Some(r) => format!(
                            " {} px, {:.0}% |",
                            num(r.rms_px, 3),
                            100.0 * r.detection_rate
                        ),
                        None => " – |".into(),
                    });
                }
                t.push('\n');
            }
            t.push('\n');
        }
        t.push_str(&breaking_noise(&self.noise));
        t.push_str("\n## The catadioptric camera's body (exp2)\n\n");
        t.push_str(
            "The `-ideal` scenario with the mirror's rim of `-real` and a dark disk of the given \
radius at the image of the mirror's axis, where the paper's exp2 puts the target.\n\n\
| body radius px | outcome | t mm |\n|---:|---|---:|\n",
        );
        for r in &self.body {
            t.push_str(&format!(
                "| {} | {} ({}) | {} |\n",
                r.body_radius_px,
                r.status,
                r.iterations,
                num(r.t_err_mm, 2)
            ));
        }
        if let Some(first) = self.body.iter().find(|r| r.t_err_mm.is_none()) {
            t.push_str(&format!(
                "\nThe loop first fails at a body of {} px: {}\n",
                first.body_radius_px, first.message
            ));
        } else {
            t.push_str("\nNo body radius tried loses the target.\n");
        }
        t
    }
}

/// The first exposure at which each λ's run fails, in words.
fn breaking_motion(rows: &[MotionRow]) -> String {
    let mut s = String::from("\n");
    for l in &LAMBDAS {
        let first = EXPOSURES.iter().find(|e| {
            rows.iter()
                .any(|r| r.lambda == *l && r.exposure == **e && r.t_err_mm.is_none())
        });
        s.push_str(&match first {
            Some(e) => {
                format!("- λ = {l}: the loop first fails at an exposure of {e} of the period.\n")
            }
            None => format!(
                "- λ = {l}: the loop finishes at every exposure tried (up to {}).\n",
                EXPOSURES[EXPOSURES.len() - 1]
            ),
        });
    }
    s
}

/// The smallest tags that keep every corner, per gain, in words.
fn breaking_noise(rows: &[NoiseRow]) -> String {
    let mut s = String::new();
    let mut scenarios: Vec<&str> = Vec::new();
    for r in rows {
        if !scenarios.contains(&r.scenario.as_str()) {
            scenarios.push(&r.scenario);
        }
    }
    for sc in scenarios {
        for g in &GAINS {
            let lost: Vec<&NoiseRow> = rows
                .iter()
                .filter(|r| r.scenario == sc && r.gain == *g && r.detection_rate < 0.99)
                .collect();
            let largest_lost = lost
                .iter()
                .filter_map(|r| r.tag_px)
                .fold(f64::NEG_INFINITY, f64::max);
            s.push_str(&if lost.is_empty() {
                format!("- {sc}, gain {g}: at least 99% of the corners found at every tag size tried.\n")
            } else {
                format!(
                    "- {sc}, gain {g}: fewer than 99% of the corners found with tags of {largest_lost:.0} px and smaller.\n"
                )
            });
        }
    }
    s
}

/// The figures: corner RMS per effect, final error against exposure per
/// λ, corner RMS against gain per tag size.
fn write_figures(dir: &Path, tables: &Tables) -> anyhow::Result<Vec<PathBuf>> {
    let fig = |r: Result<Vec<PathBuf>, (PathBuf, String)>| {
        r.map_err(|(path, message)| anyhow::anyhow!("{}: {message}", path.display()))
    };
    let mut written = Vec::new();
    let effects = tables.effect_names();
    let groups: Vec<(String, Vec<Vec<f64>>)> = tables
        .scenarios()
        .iter()
        .map(|s| {
            let values = effects
                .iter()
                .map(|e| {
                    tables
                        .corner(s, e)
                        .and_then(|r| r.rms_px)
                        .into_iter()
                        .collect()
                })
                .collect();
            (s.clone(), values)
        })
        .collect();
    written.extend(fig(vsphere::plot::write_strip_figure(
        dir,
        "corners_by_effect",
        ("refined corner RMS, each effect alone", "RMS (px)"),
        &effects,
        &groups,
    ))?);
    let exposures: Vec<String> = EXPOSURES.iter().map(|e| format!("exposure {e}")).collect();
    let groups: Vec<(String, Vec<Vec<f64>>)> = LAMBDAS
        .iter()
        .map(|l| {
            let values = EXPOSURES
                .iter()
                .map(|e| {
                    tables
                        .motion
                        .iter()
                        .filter(|r| r.lambda == *l && r.exposure == *e)
                        .filter_map(|r| r.t_err_mm)
                        .collect()
                })
                .collect();
            (format!("λ = {l}"), values)
        })
        .collect();
    written.extend(fig(vsphere::plot::write_strip_figure(
        dir,
        "motion_blur",
        (
            "exp1: final translation error under motion blur (a missing dot: the run failed)",
            "error (mm)",
        ),
        &exposures,
        &groups,
    ))?);
    for s in tables.scenarios() {
        let gains: Vec<String> = GAINS.iter().map(|g| format!("gain {g}")).collect();
        let mut depths: Vec<(f64, Option<f64>)> = Vec::new();
        for r in tables.noise.iter().filter(|r| r.scenario == s) {
            if !depths.iter().any(|d| d.0 == r.depth_m) {
                depths.push((r.depth_m, r.tag_px));
            }
        }
        let groups: Vec<(String, Vec<Vec<f64>>)> = depths
            .iter()
            .map(|(d, px)| {
                let values = GAINS
                    .iter()
                    .map(|g| {
                        tables
                            .noise
                            .iter()
                            .filter(|r| r.scenario == s && r.gain == *g && r.depth_m == *d)
                            .filter_map(|r| r.rms_px)
                            .collect()
                    })
                    .collect();
                (format!("tags {} px", num(*px, 0)), values)
            })
            .collect();
        written.extend(fig(vsphere::plot::write_strip_figure(
            dir,
            &format!("noise_{s}"),
            (
                &format!("{s}: refined corner RMS under shot noise"),
                "RMS (px)",
            ),
            &gains,
            &groups,
        ))?);
    }
    Ok(written)
}

/// A realistic frame per camera: the `-real` scenario's view at iteration
/// 1, the camera moving with its first command.
fn write_frames(dir: &Path, bases: &[Bases]) -> Result<Vec<PathBuf>, Failure> {
    let mut written = Vec::new();
    for b in bases {
        let named = vsphere::sim::named_pose(&b.real, "iter:1").map_err(Failure::runtime)?;
        let frame =
            vsphere::frames::render_view(&b.real, &named.desired_from_current, &named.moving_with)
                .map_err(Failure::runtime)?;
        let path = dir.join(format!("{}-iter1.png", b.real.name));
        frame
            .image
            .save(&path)
            .with_context(|| format!("cannot write {}", path.display()))
            .map_err(Failure::runtime)?;
        written.push(path);
    }
    Ok(written)
}

/// The report: how to run it again, what the effects are, the tables and
/// the figures.
fn report_text(
    args: &RealismStudyArgs,
    report: &Path,
    tables: &str,
    figures: &[PathBuf],
) -> String {
    let mut text = format!(
        "# Images that look like a real camera's\n\n\
Regenerate (this file, the tables in `{out}/` and the figures):\n\n\
```sh\n\
vsphere realism-study --poses {poses} --iterations {iterations}{shipped} --out {out} --report {report}\n\
```\n\n\
The renderer's effects (`[observer.renderer]`, all off by default; README, *Realistic renders*) \
are measured here one at a time with the settings of `exp1-images-real` (perspective) and \
`exp2-images-real` (catadioptric, ξ = 1), whose files say why each value. \"field of view\" is \
the mirror's rim; the perspective scenario sets none. The environment map is \
`datasets/environments/courtyard.png` (written by `scripts/panorama.py`).\n\n",
        out = args.out.display(),
        report = report.display(),
        poses = args.poses,
        iterations = args.iterations,
        shipped = args
            .shipped_iterations
            .map(|n| format!(" --shipped-iterations {n}"))
            .unwrap_or_default(),
    );
    let is_frame = |p: &&PathBuf| p.to_string_lossy().ends_with("-iter1.png");
    let frames: Vec<&PathBuf> = figures.iter().filter(is_frame).collect();
    if !frames.is_empty() {
        text.push_str(
            "## Realistic frames\n\nEach `-real` scenario's view at iteration 1, the camera moving \
with its first command during the exposure:\n\n",
        );
        text.push_str(&super::figure_links(report, frames));
    }
    text.push_str(tables);
    text.push_str("\n## Figures\n\n");
    text.push_str(&super::figure_links(
        report,
        figures.iter().filter(|p| !is_frame(p)),
    ));
    text
}
