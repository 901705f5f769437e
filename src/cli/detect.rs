//! `vsphere detect`: every AprilTag in each image, no board needed, as
//! JSON lines or CSV, and optionally each image with its tags drawn.

use super::{create_parent, Failure};
use anyhow::Context;
use clap::{Args, ValueEnum};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::detect::report::{TagRecord, TagRow};
use vsphere::detect::DetectorConfig;

/// How `detect` writes its rows.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One JSON object a tag, a line each.
    Jsonl,
    /// One CSV row a tag, after a header.
    Csv,
}

#[derive(Args)]
pub struct DetectArgs {
    /// The images (PNG, JPEG, PNM; colour is read as its luma).
    #[arg(required = true, value_name = "IMAGE")]
    images: Vec<PathBuf>,
    /// The detector: a file with a [stages] table (a scenario works) or a
    /// [detector] table; AprilTag's defaults in vsphere otherwise.
    #[arg(long, value_name = "STAGES.toml")]
    config: Option<PathBuf>,
    /// The rows' format; by default CSV for an --out ending in .csv, JSON
    /// lines otherwise.
    #[arg(long, value_enum)]
    format: Option<Format>,
    /// Where the rows go; standard output by default.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Also write each image with its tags drawn (outline, corners 0–3,
    /// id) into DIR, as <image name>.png.
    #[arg(long, value_name = "DIR")]
    draw: Option<PathBuf>,
    /// How JPEGs are decoded: vsphere's reader (zune-jpeg, as every other
    /// command), or with AprilTag's rounding (vsphere::jpeg: the pixels of
    /// AprilTag's own decoder, baseline JPEGs only), to reproduce
    /// apriltag_demo's numbers to the last digit.
    #[arg(long, value_enum, default_value = "vsphere")]
    jpeg_decoder: JpegDecoder,
}

/// `--jpeg-decoder`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum JpegDecoder {
    /// zune-jpeg's luma channel.
    Vsphere,
    /// AprilTag's inverse DCT and rounding, luma channel.
    Apriltag,
}

/// `path` as grey, its JPEGs decoded by `decoder`.
fn read_image(
    path: &std::path::Path,
    decoder: JpegDecoder,
) -> Result<vsphere::render::GrayImage, String> {
    if decoder == JpegDecoder::Vsphere {
        return vsphere::sequence::read_grey(path).map_err(|e| e.to_string());
    }
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    // A JPEG is known by its content (its start-of-image marker), as
    // read_grey knows every format.
    let decoded = if bytes.starts_with(&[0xFF, 0xD8]) {
        vsphere::jpeg::decode_luma(&bytes).map_err(|e| e.to_string())
    } else {
        vsphere::sequence::decode_grey(&bytes, None)
    };
    decoded.map_err(|e| format!("cannot decode {}: {e}", path.display()))
}

/// Where the rows go: a file written by whole rows, or standard output.
enum Sink {
    File(vsphere::rows::RowFile),
    Stdout(std::io::Stdout),
}

impl Sink {
    fn write(&mut self, text: &str) -> anyhow::Result<()> {
        match self {
            Sink::File(file) => file
                .append(text.as_bytes())
                .with_context(|| format!("cannot write {}", file.path().display())),
            Sink::Stdout(out) => {
                let mut out = out.lock();
                out.write_all(text.as_bytes())
                    .and_then(|_| out.flush())
                    .context("cannot write to standard output")
            }
        }
    }
}

fn rows_text(format: Format, records: &[TagRecord], first_row: usize) -> anyhow::Result<String> {
    match format {
        Format::Jsonl => records
            .iter()
            .map(|r| vsphere::finite::json_text(r, false).map(|line| line + "\n"))
            .collect::<Result<String, _>>()
            .map_err(Into::into),
        Format::Csv => {
            let rows: Vec<TagRow> = records.iter().map(TagRow::from).collect();
            let bytes = vsphere::rows::records(std::path::Path::new("rows"), &rows, first_row)?;
            Ok(String::from_utf8_lossy(&bytes).into_owned())
        }
    }
}

pub fn detect(args: DetectArgs) -> Result<ExitCode, Failure> {
    let usage = |error: anyhow::Error| Failure { code: 2, error };
    let config = match &args.config {
        Some(path) => vsphere::config::load_stages(path)?.detector,
        None => DetectorConfig::default(),
    };
    let mut detector = config.build().map_err(|e| usage(e.into()))?;
    let format = args.format.unwrap_or(match &args.out {
        Some(path)
            if path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("csv")) =>
        {
            Format::Csv
        }
        _ => Format::Jsonl,
    });
    let header = match format {
        Format::Csv => vsphere::rows::csv_header::<TagRow>() + "\n",
        Format::Jsonl => String::new(),
    };
    let mut sink = match &args.out {
        Some(path) => {
            create_parent(path)?;
            let file = vsphere::rows::RowFile::create(path, header.trim_end())
                .with_context(|| format!("cannot write {}", path.display()))
                .map_err(Failure::runtime)?;
            Sink::File(file)
        }
        None => {
            let mut out = Sink::Stdout(std::io::stdout());
            out.write(&header).map_err(Failure::runtime)?;
            out
        }
    };
    if let Some(dir) = &args.draw {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create {}", dir.display()))
            .map_err(Failure::runtime)?;
    }
    let (mut tags, mut unreadable) = (0, Vec::new());
    for path in &args.images {
        let image = match read_image(path, args.jpeg_decoder) {
            Ok(image) => image,
            Err(e) => {
                eprintln!("error: {e}");
                unreadable.push(path.display().to_string());
                continue;
            }
        };
        let mut found = detector.detect(&image);
        vsphere::detect::report::sort(&mut found);
        let name = path.display().to_string();
        let records: Vec<TagRecord> = found.iter().map(|t| TagRecord::new(&name, t)).collect();
        let text = rows_text(format, &records, tags + 1).map_err(Failure::runtime)?;
        sink.write(&text).map_err(Failure::runtime)?;
        tags += records.len();
        if let Some(dir) = &args.draw {
            let stem = path.file_stem().unwrap_or_default().to_string_lossy();
            let target = dir.join(format!("{stem}.png"));
            vsphere::plot::draw_tags(&image, &found)
                .map_err(|m| anyhow::anyhow!("cannot draw {}: {m}", target.display()))
                .and_then(|drawn| {
                    drawn
                        .save(&target)
                        .with_context(|| format!("cannot write {}", target.display()))
                })
                .map_err(Failure::runtime)?;
        }
    }
    let read = args.images.len() - unreadable.len();
    eprintln!(
        "{tags} tags in {read} images ({}){}",
        detector.settings(),
        match &args.out {
            Some(path) => format!("; rows in {}", path.display()),
            None => String::new(),
        }
    );
    if !unreadable.is_empty() {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{} of {} images could not be read ({}); the rows of the others are written",
            unreadable.len(),
            args.images.len(),
            unreadable.join(", ")
        )));
    }
    Ok(ExitCode::SUCCESS)
}
