//! `vsphere sweep` and `vsphere sweep-merge`.

use super::write_json;
use crate::{progress_bar, Failure};
use anyhow::Context;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::config::Sweep;
use vsphere::sweep::{self, Shard};

#[derive(Args)]
pub struct SweepArgs {
    /// The sweep file (datasets/sweeps/*.toml).
    sweep: PathBuf,
    /// Output folder: runs.csv, table.csv, table.md, sweep.json, figures.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Run only the runs whose number is i modulo N (e.g. a Slurm array
    /// task); merge the shards' folders with `sweep-merge`.
    #[arg(long, value_name = "i/N")]
    shard: Option<String>,
    /// Override a sweep file value, e.g. --set starts=10 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

#[derive(Args)]
pub struct SweepMergeArgs {
    /// The shards' output folders.
    #[arg(required = true, value_name = "DIR")]
    shards: Vec<PathBuf>,
    /// Where the merged runs.csv, table and figures go.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

pub fn sweep(args: SweepArgs) -> Result<ExitCode, Failure> {
    let sweep = Sweep::load(&args.sweep, &args.overrides)?;
    let shard: Option<Shard> =
        args.shard
            .as_deref()
            .map(str::parse)
            .transpose()
            .map_err(|e: sweep::SweepError| Failure {
                code: 2,
                error: e.into(),
            })?;
    let total = sweep.total_runs();
    let mine = shard.map_or(total, |s| (total + s.count - 1 - s.index) / s.count);
    let bar = progress_bar(mine as u64, &sweep.name);
    let rows = sweep::run(&sweep, shard, &|| bar.inc(1)).map_err(Failure::runtime)?;
    bar.finish_and_clear();
    let files = sweep::write_outputs(&args.out, &sweep.name, &rows)
        .with_context(|| format!("cannot write into {}", args.out.display()))
        .map_err(Failure::runtime)?;
    let mut record = json!({
        "name": sweep.name,
        "sweep_file": args.sweep,
        "total_runs": total,
        "runs": rows.len(),
        "threads": rayon::current_num_threads(),
    });
    if let Some(s) = shard {
        record["shard"] = json!(format!("{}/{}", s.index, s.count));
    }
    write_json(&args.out.join("sweep.json"), &record)?;
    print!("{}", sweep::table_markdown(&sweep::table(&rows)));
    println!(
        "{} of {total} runs{}; {} files in {}",
        rows.len(),
        shard.map_or(String::new(), |s| format!(
            " (shard {}/{})",
            s.index, s.count
        )),
        files.len() + 1,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn merge(args: SweepMergeArgs) -> Result<ExitCode, Failure> {
    let mut rows = Vec::new();
    let mut identity: Option<(String, u64)> = None;
    for dir in &args.shards {
        let meta_path = dir.join("sweep.json");
        let meta: serde_json::Value = std::fs::read_to_string(&meta_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| Failure {
                code: 2,
                error: anyhow::anyhow!(
                    "{}: missing or unreadable; is {} the output of `vsphere sweep`?",
                    meta_path.display(),
                    dir.display()
                ),
            })?;
        let this = (
            meta["name"].as_str().unwrap_or_default().to_string(),
            meta["total_runs"].as_u64().unwrap_or_default(),
        );
        match &identity {
            None => identity = Some(this),
            Some(first) if *first != this => {
                return Err(Failure {
                    code: 2,
                    error: anyhow::anyhow!(
                    "{} is from sweep `{}` with {} runs, but the first folder is from `{}` with {}",
                    dir.display(),
                    this.0,
                    this.1,
                    first.0,
                    first.1
                ),
                })
            }
            Some(_) => {}
        }
        rows.extend(sweep::read_runs(&dir.join("runs.csv")).map_err(Failure::runtime)?);
    }
    let (name, total) = identity.unwrap_or_default();
    rows.sort_by_key(|r| r.run);
    let duplicates = rows.windows(2).filter(|w| w[0].run == w[1].run).count();
    if duplicates > 0 {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{duplicates} run(s) appear in more than one folder: give each shard once"
        )));
    }
    if rows.len() as u64 != total || rows.iter().enumerate().any(|(i, r)| r.run != i) {
        return Err(Failure::runtime(anyhow::anyhow!(
            "the folders hold {} of the sweep's {total} runs: a shard is missing",
            rows.len()
        )));
    }
    let files = sweep::write_outputs(&args.out, &name, &rows)
        .with_context(|| format!("cannot write into {}", args.out.display()))
        .map_err(Failure::runtime)?;
    write_json(
        &args.out.join("sweep.json"),
        &json!({"name": name, "total_runs": total, "runs": rows.len(),
                "merged_from": args.shards}),
    )?;
    print!("{}", sweep::table_markdown(&sweep::table(&rows)));
    println!(
        "merged {} runs from {} folders; {} files in {}",
        rows.len(),
        args.shards.len(),
        files.len() + 1,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
