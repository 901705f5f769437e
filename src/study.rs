//! The accuracy study of `docs/accuracy.md`: the final pose error under
//! the paper's noise for the paper's law as published, each estimation
//! option alone ([`crate::estimation`], the homography's angular
//! refinement), all of them together, and PBVS and classic 2½D, on the
//! same seeds (paired: seed k draws the same noise for every variant, as
//! far as the variant reads the same observations).
//!
//! The final error of a run is the mean translation and rotation error of
//! its last [`FINAL_WINDOW`] iterations; a variant's figures are the median
//! and the 95th percentile (nearest rank) over the seeds whose runs ended
//! converged, settled or at their budget.

use crate::config::{ConfigError, Scenario};
use crate::finite::{median, p95};
use crate::sim::{Simulation, Stop};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// Iterations the final error is averaged over.
pub const FINAL_WINDOW: usize = 50;

/// One way of running a scenario: a name and the `--set` overrides that
/// make it.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// The name in tables and figures.
    pub name: &'static str,
    /// The overrides (`key.path=value`).
    pub overrides: Vec<String>,
}

/// The options of the `-improved` scenarios, as overrides.
const DESIRED_FRAMES: &str = "stages.estimation.desired_frames=10";
const PAIR_THROUGH_H: [&str; 2] = [
    "stages.estimation.pair_bearings=homography",
    "stages.estimation.predict_lost_pair=true",
];
const ANGULAR_REFINEMENT: &str = "stages.homography.refine_steps=3";

/// The variants of the study, in table order: the paper's law as
/// published, each option alone, all of them (the `-improved` scenarios'
/// settings), PBVS and classic 2½D.
pub fn variants() -> Vec<Variant> {
    let owned = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let all = [
        &[DESIRED_FRAMES][..],
        &PAIR_THROUGH_H[..],
        &[ANGULAR_REFINEMENT][..],
    ]
    .concat();
    vec![
        Variant {
            name: "paper",
            overrides: vec![],
        },
        Variant {
            name: "desired-frames=10",
            overrides: owned(&[DESIRED_FRAMES]),
        },
        Variant {
            name: "s1-through-H",
            overrides: owned(&PAIR_THROUGH_H),
        },
        Variant {
            name: "angular-refinement",
            overrides: owned(&[ANGULAR_REFINEMENT]),
        },
        Variant {
            name: "all-options",
            overrides: owned(&all),
        },
        Variant {
            name: "pbvs",
            overrides: owned(&["stages.control={kind = \"pbvs\", lambda = 0.1}"]),
        },
        Variant {
            name: "classic-2.5d",
            overrides: owned(&["stages.control={kind = \"classic-2.5d\", lambda = 0.1}"]),
        },
    ]
}

/// A scenario of the study: its file and the key its noise seed is at.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyScenario {
    /// The experiment (exp1, exp2, exp3-persp, exp3-cata).
    pub experiment: &'static str,
    /// `geometry` or `images`.
    pub setting: &'static str,
    /// The scenario file.
    pub path: PathBuf,
    /// The key of its seed (`observer.seed`, `observer.renderer.seed`).
    pub seed_key: &'static str,
}

/// The paper-setting scenarios of the study under `scenarios` (the
/// `datasets/scenarios` folder); with `images`, the image-in-the-loop ones
/// too.
pub fn scenarios(dir: &Path, images: bool) -> Vec<StudyScenario> {
    let mut out = Vec::new();
    for experiment in ["exp1", "exp2", "exp3-persp", "exp3-cata"] {
        out.push(StudyScenario {
            experiment,
            setting: "geometry",
            path: dir.join(format!("{experiment}-paper.toml")),
            seed_key: "observer.seed",
        });
        if images {
            out.push(StudyScenario {
                experiment,
                setting: "images",
                path: dir.join(format!("{experiment}-images-paper.toml")),
                seed_key: "observer.renderer.seed",
            });
        }
    }
    out
}

/// One run of the study.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StudyRun {
    /// The experiment.
    pub experiment: String,
    /// `geometry` or `images`.
    pub setting: String,
    /// The variant's name.
    pub variant: String,
    /// The noise seed.
    pub seed: u64,
    /// How the run ended ([`Stop::name`]).
    pub stop: String,
    /// Iterations run.
    pub iterations: u32,
    /// Mean ‖c*tc‖ (m) over the last [`FINAL_WINDOW`] iterations, for runs
    /// that ended converged, settled or at their budget.
    pub t_err_m: Option<f64>,
    /// Mean angle of c*Rc (deg) over the same iterations.
    pub r_err_deg: Option<f64>,
}

/// Why a run of the study could not be made.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The scenario with the variant's overrides does not load.
    #[error("{variant} on {path}: {source}")]
    Config {
        /// The variant.
        variant: String,
        /// The scenario file.
        path: PathBuf,
        /// Why.
        source: Box<ConfigError>,
    },
}

/// Run `scenario` with `variant` and noise seed `seed`.
pub fn run(scenario: &StudyScenario, variant: &Variant, seed: u64) -> Result<StudyRun, StudyError> {
    let mut overrides = variant.overrides.clone();
    overrides.push(format!("{}={seed}", scenario.seed_key));
    let loaded =
        Scenario::load(&scenario.path, &overrides).map_err(|source| StudyError::Config {
            variant: variant.name.to_string(),
            path: scenario.path.clone(),
            source: Box::new(source),
        })?;
    let row = |stop: &Stop, iterations: u32, errors: Option<(f64, f64)>| StudyRun {
        experiment: scenario.experiment.to_string(),
        setting: scenario.setting.to_string(),
        variant: variant.name.to_string(),
        seed,
        stop: stop.name().to_string(),
        iterations,
        t_err_m: errors.map(|e| e.0),
        r_err_deg: errors.map(|e| e.1),
    };
    let mut simulation = match Simulation::new(&loaded) {
        Ok(simulation) => simulation,
        Err(e) => {
            let stop = Stop::DesiredUnusable {
                message: e.to_string(),
            };
            return Ok(row(&stop, 0, None));
        }
    };
    let end = run_to_end(&mut simulation);
    let (stop, iterations, errors) = (end.stop, end.iterations, end.errors);
    Ok(row(&stop, iterations, errors))
}

/// How a run ended ([`run_to_end`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RunEnd {
    /// Why it stopped.
    pub stop: Stop,
    /// Iterations run.
    pub iterations: u32,
    /// ‖e‖ at the last iteration.
    pub final_e: Option<f64>,
    /// The mean translation (m) and rotation (degrees) errors of the last
    /// [`FINAL_WINDOW`] iterations (all of them if fewer), for a run that
    /// did not end on a fault.
    pub errors: Option<(f64, f64)>,
}

/// Run `simulation` to its end, keeping what the studies report of it.
pub fn run_to_end(simulation: &mut Simulation) -> RunEnd {
    let mut recent: VecDeque<(f64, f64)> = VecDeque::with_capacity(FINAL_WINDOW + 1);
    let (mut iterations, mut final_e) = (0, None);
    let stop = simulation
        .run(|record| {
            iterations += 1;
            final_e = Some(record.report.law.error.norm());
            recent.push_back((record.t_err_m, record.r_err_deg));
            if recent.len() > FINAL_WINDOW {
                recent.pop_front();
            }
            Ok::<(), std::convert::Infallible>(())
        })
        .unwrap_or_else(|never| match never {});
    let errors = (!stop.is_fault() && !recent.is_empty()).then(|| {
        let n = recent.len() as f64;
        (
            recent.iter().map(|r| r.0).sum::<f64>() / n,
            recent.iter().map(|r| r.1).sum::<f64>() / n,
        )
    });
    RunEnd {
        stop,
        iterations,
        final_e,
        errors,
    }
}

/// A variant's figures on one scenario.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StudyRow {
    /// The experiment.
    pub experiment: String,
    /// `geometry` or `images`.
    pub setting: String,
    /// The variant.
    pub variant: String,
    /// Runs made.
    pub runs: usize,
    /// Runs that ended converged, settled or at their budget.
    pub finished: usize,
    /// Median final translation error (m).
    pub t_median_m: Option<f64>,
    /// 95th percentile of it (m).
    pub t_p95_m: Option<f64>,
    /// Median final rotation error (deg).
    pub r_median_deg: Option<f64>,
    /// 95th percentile of it (deg).
    pub r_p95_deg: Option<f64>,
    /// `t_median_m` over the paper's on the same scenario.
    pub t_median_vs_paper: Option<f64>,
    /// `r_median_deg` over the paper's on the same scenario.
    pub r_median_vs_paper: Option<f64>,
}

/// The rows of `runs`, one per (scenario, variant) in the order met.
pub fn table(runs: &[StudyRun]) -> Vec<StudyRow> {
    let mut keys: Vec<(String, String, String)> = Vec::new();
    for r in runs {
        let key = (r.experiment.clone(), r.setting.clone(), r.variant.clone());
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    let of = |e: &str, s: &str, v: &str| -> Vec<&StudyRun> {
        runs.iter()
            .filter(|r| r.experiment == e && r.setting == s && r.variant == v)
            .collect()
    };
    let medians = |group: &[&StudyRun]| {
        let t: Vec<f64> = group.iter().filter_map(|r| r.t_err_m).collect();
        let r: Vec<f64> = group.iter().filter_map(|r| r.r_err_deg).collect();
        (t, r)
    };
    keys.iter()
        .map(|(e, s, v)| {
            let group = of(e, s, v);
            let (t, r) = medians(&group);
            let (paper_t, paper_r) = medians(&of(e, s, "paper"));
            let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
                (Some(a), Some(b)) if b > 0.0 => Some(a / b),
                _ => None,
            };
            StudyRow {
                experiment: e.clone(),
                setting: s.clone(),
                variant: v.clone(),
                runs: group.len(),
                finished: t.len(),
                t_median_m: median(&t),
                t_p95_m: p95(&t),
                r_median_deg: median(&r),
                r_p95_deg: p95(&r),
                t_median_vs_paper: ratio(median(&t), median(&paper_t)),
                r_median_vs_paper: ratio(median(&r), median(&paper_r)),
            }
        })
        .collect()
}

/// For each scenario with runs that did not finish, how they ended:
/// `exp3-cata images: 35 of 35 target-lost`.
pub fn unfinished(runs: &[StudyRun]) -> Vec<String> {
    let mut groups: Vec<(String, String, Vec<&StudyRun>)> = Vec::new();
    for r in runs {
        match groups
            .iter_mut()
            .find(|(e, s, _)| *e == r.experiment && *s == r.setting)
        {
            Some(group) => group.2.push(r),
            None => groups.push((r.experiment.clone(), r.setting.clone(), vec![r])),
        }
    }
    let mut out = Vec::new();
    for (experiment, setting, group) in groups {
        let mut stops: Vec<(String, usize)> = Vec::new();
        for r in group.iter().filter(|r| r.t_err_m.is_none()) {
            match stops.iter_mut().find(|(s, _)| *s == r.stop) {
                Some(s) => s.1 += 1,
                None => stops.push((r.stop.clone(), 1)),
            }
        }
        if !stops.is_empty() {
            let list: Vec<String> = stops.iter().map(|(s, n)| format!("{n} {s}")).collect();
            out.push(format!(
                "{experiment} {setting}: {} of {} runs did not finish ({})",
                stops.iter().map(|s| s.1).sum::<usize>(),
                group.len(),
                list.join(", ")
            ));
        }
    }
    out
}

/// The table as Markdown: one section per setting.
pub fn markdown(rows: &[StudyRow]) -> String {
    let fmt = |v: Option<f64>, scale: f64, digits: usize| {
        v.map_or("–".to_string(), |v| format!("{:.*}", digits, v * scale))
    };
    let ratio = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2}×"));
    let mut out = String::new();
    let mut settings: Vec<&str> = Vec::new();
    for r in rows {
        if !settings.contains(&r.setting.as_str()) {
            settings.push(&r.setting);
        }
    }
    for setting in settings {
        out.push_str(&format!(
            "### {setting}\n\n| experiment | variant | finished | t median (mm) | t p95 (mm) | r median (°) | r p95 (°) | t vs paper | r vs paper |\n|---|---|---|---|---|---|---|---|---|\n"
        ));
        for r in rows.iter().filter(|r| r.setting == setting) {
            out.push_str(&format!(
                "| {} | {} | {}/{} | {} | {} | {} | {} | {} | {} |\n",
                r.experiment,
                r.variant,
                r.finished,
                r.runs,
                fmt(r.t_median_m, 1e3, 2),
                fmt(r.t_p95_m, 1e3, 2),
                fmt(r.r_median_deg, 1.0, 3),
                fmt(r.r_p95_deg, 1.0, 3),
                ratio(r.t_median_vs_paper),
                ratio(r.r_median_vs_paper),
            ));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_p95_by_nearest_rank() {
        let values: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(median(&values), Some(10.5));
        assert_eq!(p95(&values), Some(19.0));
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(p95(&[5.0]), Some(5.0));
        assert_eq!((median(&[]), p95(&[])), (None, None));
    }

    fn run_row(variant: &str, seed: u64, t: Option<f64>) -> StudyRun {
        StudyRun {
            experiment: "exp1".into(),
            setting: "geometry".into(),
            variant: variant.into(),
            seed,
            stop: "settled".into(),
            iterations: 300,
            t_err_m: t,
            r_err_deg: t.map(|t| t * 10.0),
        }
    }

    #[test]
    fn the_table_counts_unfinished_runs_and_compares_with_the_paper() {
        let runs = vec![
            run_row("paper", 1, Some(0.04)),
            run_row("paper", 2, Some(0.06)),
            run_row("all-options", 1, Some(0.01)),
            run_row("all-options", 2, None),
        ];
        let rows = table(&runs);
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].runs, rows[0].finished), (2, 2));
        assert!((rows[0].t_median_m.unwrap() - 0.05).abs() < 1e-15);
        assert_eq!((rows[1].runs, rows[1].finished), (2, 1));
        assert!((rows[1].t_median_vs_paper.unwrap() - 0.2).abs() < 1e-12);
        assert!((rows[1].r_median_vs_paper.unwrap() - 0.2).abs() < 1e-12);
        let md = markdown(&rows);
        assert!(md.contains("| exp1 | all-options | 1/2 | 10.00 |"), "{md}");
        let mut lost = run_row("all-options", 3, None);
        lost.stop = "target-lost".into();
        let mut runs = runs;
        runs.push(lost);
        assert_eq!(
            unfinished(&runs),
            ["exp1 geometry: 2 of 5 runs did not finish (1 settled, 1 target-lost)"]
        );
    }

    #[test]
    fn every_variant_loads_on_every_study_scenario() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/scenarios");
        for scenario in scenarios(&dir, true) {
            for variant in variants() {
                let mut overrides = variant.overrides.clone();
                overrides.push(format!("{}=7", scenario.seed_key));
                let loaded = Scenario::load(&scenario.path, &overrides).unwrap_or_else(|e| {
                    panic!("{} on {}: {e}", variant.name, scenario.path.display())
                });
                let toml = std::fs::read_to_string(&scenario.path).unwrap();
                assert!(toml.contains("seed = 1"), "{}", scenario.path.display());
                assert_eq!(
                    loaded.stages.control.kind(),
                    match variant.name {
                        "pbvs" => "pbvs",
                        "classic-2.5d" => "classic-2.5d",
                        _ => "virtual-sphere",
                    }
                );
            }
        }
    }
}
