//! `vsphere accuracy-study`: the final pose error of the estimation
//! options against the paper's law and the baselines ([`vsphere::study`]).

use super::{create_parent, write_text};
use super::{progress_bar, Failure};
use anyhow::Context;
use clap::Args;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use vsphere::study::{self, StudyRun};

#[derive(Args)]
pub struct AccuracyStudyArgs {
    /// Output folder: runs.csv, table.csv, the figures.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Also write the report (Markdown, figures linked relative to it).
    #[arg(long, value_name = "FILE.md")]
    report: Option<PathBuf>,
    /// Seeds per scenario and variant in geometry (1, 2, …).
    #[arg(long, default_value_t = 20)]
    seeds: u64,
    /// Seeds per scenario and variant with images in the loop (0: none).
    #[arg(long, default_value_t = 0)]
    image_seeds: u64,
    /// The folder of the paper-setting scenarios.
    #[arg(long, value_name = "DIR", default_value = "datasets/scenarios")]
    scenarios: PathBuf,
}

pub fn accuracy_study(args: AccuracyStudyArgs) -> Result<ExitCode, Failure> {
    if args.seeds == 0 {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!("--seeds 0: the study needs at least one seed"),
        });
    }
    let scenarios = study::scenarios(&args.scenarios, args.image_seeds > 0);
    for scenario in &scenarios {
        if !scenario.path.is_file() {
            return Err(Failure {
                code: 2,
                error: anyhow::anyhow!(
                    "{}: no such scenario (--scenarios names the folder of the -paper scenarios)",
                    scenario.path.display()
                ),
            });
        }
    }
    let variants = study::variants();
    let jobs: Vec<_> = scenarios
        .iter()
        .flat_map(|scenario| {
            let seeds = if scenario.setting == "images" {
                args.image_seeds
            } else {
                args.seeds
            };
            variants
                .iter()
                .flat_map(move |variant| (1..=seeds).map(move |seed| (scenario, variant, seed)))
        })
        .collect();
    let bar = progress_bar(jobs.len() as u64, "accuracy study");
    // Images first: they are the long runs.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| jobs[i].0.setting != "images");
    let mut runs: Vec<(usize, StudyRun)> = order
        .into_par_iter()
        .map(|i| {
            let (scenario, variant, seed) = jobs[i];
            let run = study::run(scenario, variant, seed);
            bar.inc(1);
            run.map(|r| (i, r))
        })
        .collect::<Result<_, _>>()
        .map_err(|e| Failure {
            code: 2,
            error: e.into(),
        })?;
    bar.finish_and_clear();
    runs.sort_by_key(|(i, _)| *i);
    let runs: Vec<StudyRun> = runs.into_iter().map(|(_, r)| r).collect();
    let rows = study::table(&runs);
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
    csv(
        "runs.csv",
        vsphere::rows::csv_text(&args.out.join("runs.csv"), &runs),
    )?;
    csv(
        "table.csv",
        vsphere::rows::csv_text(&args.out.join("table.csv"), &rows),
    )?;
    let figures = write_figures(&args.out, &runs).map_err(Failure::runtime)?;
    let mut table = study::markdown(&rows);
    let unfinished = study::unfinished(&runs);
    if !unfinished.is_empty() {
        table.push_str("Runs that did not finish (left out above):\n\n");
        for line in &unfinished {
            table.push_str(&format!("- {line}\n"));
        }
        table.push('\n');
    }
    print!("{table}");
    if let Some(report) = &args.report {
        create_parent(report)?;
        write_text(report, &report_text(&args, report, &table, &figures))?;
        println!("report in {}", report.display());
    }
    println!(
        "runs.csv, table.csv and figures (PNG and SVG) in {}",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// One figure per setting and quantity: each variant's final errors, a dot
/// a seed, a colour an experiment.
fn write_figures(dir: &Path, runs: &[StudyRun]) -> anyhow::Result<Vec<PathBuf>> {
    let variants: Vec<String> = study::variants()
        .iter()
        .map(|v| v.name.to_string())
        .collect();
    let mut written = Vec::new();
    for setting in ["geometry", "images"] {
        let of_setting: Vec<&StudyRun> = runs.iter().filter(|r| r.setting == setting).collect();
        if of_setting.is_empty() {
            continue;
        }
        let mut experiments: Vec<String> = Vec::new();
        for r in &of_setting {
            if !experiments.contains(&r.experiment) {
                experiments.push(r.experiment.clone());
            }
        }
        for (stem, label, scale, value) in [
            (
                "translation",
                "final translation error (mm)",
                1e3,
                (|r: &StudyRun| r.t_err_m) as fn(&StudyRun) -> Option<f64>,
            ),
            (
                "rotation",
                "final rotation error (°)",
                1.0,
                |r: &StudyRun| r.r_err_deg,
            ),
        ] {
            let groups: Vec<(String, Vec<Vec<f64>>)> = experiments
                .iter()
                .map(|e| {
                    let per_variant = variants
                        .iter()
                        .map(|v| {
                            of_setting
                                .iter()
                                .filter(|r| &r.experiment == e && &r.variant == v)
                                .filter_map(|r| value(r).map(|x| x * scale))
                                .collect()
                        })
                        .collect();
                    (e.clone(), per_variant)
                })
                .collect();
            let title = format!("{setting}: {label}, the last 50 iterations' mean, a dot a seed");
            let files = vsphere::plot::write_strip_figure(
                dir,
                &format!("accuracy_{setting}_{stem}"),
                (&title, label),
                &variants,
                &groups,
            )
            .map_err(|(path, message)| anyhow::anyhow!("{}: {message}", path.display()))?;
            written.extend(files);
        }
    }
    Ok(written)
}

/// The report: what was run, how to run it again, the tables and the
/// figures.
fn report_text(
    args: &AccuracyStudyArgs,
    report: &Path,
    table: &str,
    figures: &[PathBuf],
) -> String {
    let mut text = format!(
        "# Accuracy under noise: the estimation options\n\n\
Regenerate (this file, `{out}/runs.csv`, `{out}/table.csv` and the figures):\n\n\
```sh\n\
vsphere accuracy-study --seeds {seeds} --image-seeds {image_seeds} --out {out} --report {report}\n\
```\n\n\
**Setting.** The `-paper` scenarios of experiments 1, 2 and 3 (§IV): uniform \
pixel noise of 2 px² on every coordinate in geometry, rendered images with \
Gaussian intensity noise of σ = 2 grey levels with images in the loop, and \
+10% error on fu, fv, u0, v0 and ξ of the controller's model. Seeds 1…{seeds} \
in geometry and 1…{image_seeds} with images; seed k draws the same noise for \
every variant (paired). The final error of a run is the mean translation and \
rotation error of its last {window} iterations; *finished* counts the runs that \
ended converged, settled or at their budget (the others are left out of the \
figures); p95 is the nearest rank (the 19th of 20).\n\n\
**Variants.** `paper`: the law as published (the `-paper` files). \
`desired-frames=10`: the desired view averaged on the sphere over 10 frames \
(`[stages.estimation] desired_frames`). `s1-through-H`: the bearings of P1 and \
P2 predicted through the homography estimated from every point, \
Ŝ = H S*/‖H S*‖, and a lost P1 or P2 predicted (`pair_bearings = \"homography\"`, \
`predict_lost_pair = true`). `angular-refinement`: three Gauss–Newton steps \
on the angular error after the DLT (`[stages.homography] refine_steps = 3`). \
`all-options`: the three together, the settings of the `-paper-improved` \
scenarios. `pbvs` and `classic-2.5d`: the baselines, λ = 0.1, on the same noise.\n\n\
**Reading.** Experiment 3 starts elsewhere than experiments 1 and 2 but \
uses the same camera, desired view and noise seeds, and the loop forgets \
its start (a contraction of 0.9 per iteration over 300): its geometry runs \
end where exp1's (perspective) and exp2's (catadioptric) do, to the \
printed digits. With images in the loop the corners come from rendered \
images, whose noise moves a corner far less than 2 px² does: the errors are \
about a hundred times smaller.\n\n",
        out = args.out.display(),
        report = report.display(),
        seeds = args.seeds,
        image_seeds = args.image_seeds,
        window = study::FINAL_WINDOW,
    );
    text.push_str(table);
    text.push_str("## Figures\n\n");
    text.push_str(&super::figure_links(report, figures));
    text
}
