//! `vsphere sweep`: seeded random starts against laws and cameras, the
//! convergence basin (one shard of it with `--shard`).

use super::write_json;
use super::{progress_bar, Failure};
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
