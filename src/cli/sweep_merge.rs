//! `vsphere sweep-merge`: the output folders of `sweep --shard` runs
//! merged into one table.

use super::write_json;
use super::Failure;
use anyhow::Context;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::sweep;

#[derive(Args)]
pub struct SweepMergeArgs {
    /// The shards' output folders.
    #[arg(required = true, value_name = "DIR")]
    shards: Vec<PathBuf>,
    /// Where the merged runs.csv, table and figures go.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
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
