//! `vsphere process`: velocities from an image sequence on disk, one row per frame.

use super::{interrupt_flag, progress_bar, Failure};
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ProcessArgs {
    /// The camera's calibration, in any format vsphere reads (vsphere TOML,
    /// Kalibr camchain, OpenCV omnidir YAML, basalt JSON).
    #[arg(long, value_name = "CAL")]
    calib: PathBuf,
    /// The board file (datasets/boards/*.toml).
    #[arg(long, value_name = "BOARD")]
    board: PathBuf,
    /// The image taken at the desired pose.
    #[arg(long, value_name = "DESIRED.png")]
    desired: PathBuf,
    /// A folder of frames, or a glob such as 'seq/*.png'; read in natural order.
    #[arg(long, value_name = "DIR_OR_GLOB")]
    frames: String,
    /// The output file (CSV, or JSON lines with --jsonl).
    #[arg(long, value_name = "OUT.csv")]
    out: PathBuf,
    /// The stages: a file with a [stages] table (a scenario file works) or
    /// with [detector], [control], … at the top; defaults as in `simulate`.
    #[arg(long, value_name = "STAGES.toml")]
    config: Option<PathBuf>,
    /// Write JSON lines instead of CSV.
    #[arg(long)]
    jsonl: bool,
}

/// Where `process` writes its rows: CSV, or JSON lines.
pub enum FrameRows {
    Csv(vsphere::rows::CsvFile<vsphere::sequence::FrameRow>),
    Jsonl(vsphere::rows::RowFile),
}

impl FrameRows {
    fn append(&mut self, result: &vsphere::sequence::FrameResult) -> anyhow::Result<()> {
        match self {
            FrameRows::Csv(file) => Ok(file.append(&[vsphere::sequence::FrameRow::new(result)])?),
            FrameRows::Jsonl(file) => {
                let record = vsphere::sequence::FrameRecord::new(result);
                let line = vsphere::finite::json_text(&record, false).with_context(|| {
                    format!("{}: frame {}", file.path().display(), record.frame)
                })?;
                file.append(format!("{line}\n").as_bytes())
                    .with_context(|| format!("cannot write {}", file.path().display()))
            }
        }
    }
}

pub fn process(args: ProcessArgs) -> Result<ExitCode, Failure> {
    use vsphere::sequence::{self, FrameStatus};
    let mut frames = sequence::Sequence::open(&sequence::SequenceInputs {
        calibration: args.calib.clone(),
        board: args.board.clone(),
        desired: args.desired.clone(),
        frames: args.frames.clone(),
        stages: args.config.clone(),
    })
    .map_err(|e| Failure {
        code: if e.is_usage() { 2 } else { 1 },
        error: e.into(),
    })?;
    super::create_parent(&args.out)?;
    let write_error = |e: &dyn std::fmt::Display| {
        Failure::runtime(anyhow::anyhow!(
            "{e}; the rows before it in {} are complete",
            args.out.display()
        ))
    };
    let mut out = if args.jsonl {
        vsphere::rows::RowFile::create(&args.out, "")
            .map(FrameRows::Jsonl)
            .map_err(|e| write_error(&format!("cannot write {}: {e}", args.out.display())))?
    } else {
        vsphere::rows::CsvFile::create(&args.out)
            .map(FrameRows::Csv)
            .map_err(|e| write_error(&e))?
    };
    let bar = match frames.len_hint() {
        Some(total) => progress_bar(total as u64, "frames"),
        None => indicatif::ProgressBar::hidden(),
    };
    let mut counts = std::collections::BTreeMap::<&str, usize>::new();
    let interrupt = interrupt_flag();
    let mut processed = 0;
    let mut dropped = (0, 0);
    let mut interrupted = false;
    loop {
        if interrupt.load(std::sync::atomic::Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let Some(result) = frames.next() else { break };
        processed += 1;
        // A whole row at a time, so an interrupted or failed run leaves valid rows.
        out.append(&result).map_err(|e| write_error(&e))?;
        *counts.entry(result.status.as_str()).or_default() += 1;
        dropped.0 += result.dropped.duplicates;
        dropped.1 += result.dropped.unknown;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let summary: Vec<String> = [
        FrameStatus::Ok,
        FrameStatus::Lost,
        FrameStatus::DegeneratePair,
        FrameStatus::Unreadable,
        FrameStatus::Failed,
    ]
    .iter()
    .map(|s| {
        format!(
            "{} {}",
            counts.get(s.as_str()).copied().unwrap_or(0),
            s.as_str()
        )
    })
    .collect();
    println!(
        "{} frames: {}; rows in {}",
        processed,
        summary.join(", "),
        args.out.display()
    );
    println!("detector: {}", frames.detector_settings());
    if dropped.0 + dropped.1 > 0 {
        eprintln!(
            "warning: {} detections were dropped for duplicated ids and {} for ids not on the board (columns dropped_duplicates, dropped_unknown)",
            dropped.0, dropped.1
        );
    }
    if interrupted {
        return Err(Failure::runtime(anyhow::anyhow!(
            "interrupted after {processed} frames; the rows written are complete"
        )));
    }
    // A video cut short (a recording that stopped mid-write) decodes fewer
    // frames than its container announces.
    if let Some(total) = frames.len_hint().filter(|total| processed < *total) {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{}: the frames end after {processed} of the {total} announced (a truncated or damaged file?); the rows written are complete",
            args.frames
        )));
    }
    Ok(ExitCode::SUCCESS)
}
