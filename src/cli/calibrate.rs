//! `vsphere calibrate`: a camera model fitted to board images (or to
//! corners from a CSV file), and the helpers `check-calibration` shares.

use super::{create_parent, write_json};
use super::{progress_bar, Failure};
use anyhow::Context;
use clap::{Args, ValueEnum};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use vsphere::baseline::opencv_calibration;
use vsphere::calibrate::{CameraModel, Correspondence, SkippedView, View};
use vsphere::camera::{CentralCamera, ImageSize};
use vsphere::config::formats::CalibrationFormat;
use vsphere::shots::{self, Shot};

/// `--model NAME`: `pinhole` (the unified model with ξ = 0) or any camera
/// model.
fn parse_model(name: &str) -> Result<CameraModel, String> {
    CameraModel::from_name(name).ok_or_else(|| {
        format!(
            "unknown model `{name}`: expected one of {}",
            CameraModel::names().join(", ")
        )
    })
}

/// `--size WxH`.
fn parse_size(text: &str) -> Result<ImageSize, String> {
    let parse = |s: &str| s.trim().parse::<u32>().ok().filter(|&n| n > 0);
    match text.split_once(['x', '×']) {
        Some((w, h)) => match (parse(w), parse(h)) {
            (Some(width), Some(height)) => Ok(ImageSize { width, height }),
            _ => Err(format!(
                "`{text}`: expected WIDTHxHEIGHT in whole pixels ≥ 1, e.g. 1304x1022"
            )),
        },
        None => Err(format!("`{text}`: expected WIDTHxHEIGHT, e.g. 1304x1022")),
    }
}

/// The calibration file format to write.
#[derive(Clone, Copy, ValueEnum)]
pub enum FormatArg {
    /// vsphere TOML (calib/*.toml).
    Vsphere,
    /// Kalibr camchain YAML.
    Kalibr,
    /// OpenCV FileStorage YAML (omnidir, fisheye or calibrateCamera, by model).
    Opencv,
    /// basalt JSON (ucm, ds, eucm, kb4).
    Basalt,
    /// ROS camera_info YAML (plumb_bob, equidistant).
    Ros,
}

/// Which solver's result is written.
#[derive(Clone, Copy, ValueEnum)]
pub enum SolverArg {
    /// vsphere's: sphere-homography start, then Levenberg–Marquardt.
    Vsphere,
    /// OpenCV's: omnidir::calibrate, fisheye::calibrate or calibrateCamera,
    /// by model.
    Opencv,
}

#[derive(Args)]
pub struct CalibrateArgs {
    /// A folder of board images, or a glob such as 'shots/*.png'.
    #[arg(
        long,
        value_name = "DIR_OR_GLOB",
        required_unless_present = "corners",
        conflicts_with = "corners"
    )]
    images: Option<String>,
    /// Corners detected elsewhere instead of images: a CSV with columns
    /// view,point,u,v (point names as the board's, t{id}k{0..3} or c{id};
    /// pixels with integer pixel centres). Needs --size.
    #[arg(long, value_name = "CORNERS.csv", requires = "size")]
    corners: Option<PathBuf>,
    /// The image size of --corners, as WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    size: Option<ImageSize>,
    /// The board file (datasets/boards/*.toml).
    #[arg(long, value_name = "BOARD.toml")]
    board: PathBuf,
    /// The model to fit: pinhole (ξ = 0), unified, unified-radtan,
    /// pinhole-radtan, kannala-brandt, double-sphere or eucm.
    #[arg(long, value_parser = parse_model, default_value = "unified")]
    model: CameraModel,
    /// The calibration file to write.
    #[arg(long, value_name = "CAL")]
    out: PathBuf,
    /// Its format.
    #[arg(long, value_enum, default_value = "vsphere")]
    format: FormatArg,
    /// The detector: a file with a [stages] table (a scenario works) or a
    /// [detector] table; with refine = "great-circle" the corners are
    /// refined through a first calibration and calibrated again. Without
    /// it: AprilTag's defaults with that refinement.
    #[arg(long, value_name = "STAGES.toml")]
    config: Option<PathBuf>,
    /// Whose result is written; the other is printed beside it.
    #[arg(long, value_enum, default_value = "vsphere")]
    solver: SolverArg,
    /// Also write the full report (per view, σ, skipped views) as JSON.
    #[arg(long, value_name = "REPORT.json")]
    report: Option<PathBuf>,
}

pub(super) fn usage(error: anyhow::Error) -> Failure {
    Failure { code: 2, error }
}

fn format_of(arg: FormatArg) -> CalibrationFormat {
    match arg {
        FormatArg::Vsphere => CalibrationFormat::Vsphere,
        FormatArg::Kalibr => CalibrationFormat::Kalibr,
        FormatArg::Opencv => CalibrationFormat::OpenCv,
        FormatArg::Basalt => CalibrationFormat::Basalt,
        FormatArg::Ros => CalibrationFormat::Ros,
    }
}

/// One row of a `--corners` file.
#[derive(Default, serde::Serialize, serde::Deserialize)]
struct CornerRow {
    view: String,
    point: String,
    u: f64,
    v: f64,
}

/// The views of a `--corners` file, in the order their names first appear.
fn read_corners(
    path: &std::path::Path,
    board: &vsphere::board::Board,
) -> Result<Vec<View>, Failure> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {}", path.display()))
        .map_err(usage)?;
    let rows: Vec<CornerRow> = vsphere::rows::parse_csv(path, &text)
        .map_err(|e| usage(anyhow::anyhow!("{e} (expected columns view,point,u,v)")))?;
    let mut views: Vec<View> = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let line = i + 2;
        let name: vsphere::board::PointName = row.point.parse().map_err(|e| {
            usage(anyhow::anyhow!(
                "{}, line {line}: point `{}`: {e}",
                path.display(),
                row.point
            ))
        })?;
        let point = board.point(name).ok_or_else(|| {
            usage(anyhow::anyhow!(
                "{}, line {line}: point `{}` is not on the board",
                path.display(),
                row.point
            ))
        })?;
        if !(row.u.is_finite() && row.v.is_finite()) {
            return Err(usage(anyhow::anyhow!(
                "{}, line {line}: pixel ({}, {}) is not finite",
                path.display(),
                row.u,
                row.v
            )));
        }
        let correspondence = Correspondence {
            board: nalgebra::Point2::new(point.p_board.x, point.p_board.y),
            pixel: nalgebra::Point2::new(row.u, row.v),
        };
        match views.iter_mut().find(|v| v.name == row.view) {
            Some(view) => view.points.push(correspondence),
            None => views.push(View {
                name: row.view.clone(),
                points: vec![correspondence],
            }),
        }
    }
    if views.is_empty() {
        return Err(usage(anyhow::anyhow!("{}: no corner rows", path.display())));
    }
    Ok(views)
}

/// Read every image; the first readable one sets the size. Unreadable and
/// other-size images are skipped with the reason.
fn read_shots(pattern: &str) -> Result<(Vec<Shot>, ImageSize, Vec<SkippedView>), Failure> {
    let paths = vsphere::sequence::list_frames(pattern).map_err(|e| usage(e.into()))?;
    let mut shots = Vec::new();
    let mut skipped = Vec::new();
    let mut size: Option<ImageSize> = None;
    let bar = progress_bar(paths.len() as u64, "reading");
    for path in &paths {
        bar.inc(1);
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        match vsphere::sequence::read_grey(path) {
            Ok(image) => {
                let this = ImageSize {
                    width: image.width(),
                    height: image.height(),
                };
                let expected = *size.get_or_insert(this);
                if this != expected {
                    skipped.push(SkippedView {
                        name,
                        reason: format!(
                            "{}×{} px, but the first image is {}×{} px",
                            this.width, this.height, expected.width, expected.height
                        ),
                    });
                } else {
                    shots.push(Shot { name, image });
                }
            }
            Err(e) => skipped.push(SkippedView {
                name,
                reason: e.to_string(),
            }),
        }
    }
    bar.finish_and_clear();
    let Some(size) = size else {
        return Err(Failure::runtime(anyhow::anyhow!(
            "{pattern}: none of the {} image(s) could be read: {}",
            paths.len(),
            skipped
                .iter()
                .map(|s| s.reason.as_str())
                .collect::<Vec<_>>()
                .join("; ")
        )));
    };
    Ok((shots, size, skipped))
}

/// The model and every parameter by name, and the image size.
pub(super) fn camera_json(camera: &dyn CentralCamera) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    map.insert("model".into(), json!(camera.model()));
    for (p, v) in camera.parameters().iter().zip(camera.values()) {
        map.insert(p.name.into(), json!(v));
    }
    let size = camera.size();
    map.insert("width".into(), json!(size.width));
    map.insert("height".into(), json!(size.height));
    serde_json::Value::Object(map)
}

pub fn calibrate(args: CalibrateArgs) -> Result<ExitCode, Failure> {
    let board = vsphere::config::load_board(&args.board)?;
    let stages = match &args.config {
        Some(path) => vsphere::config::load_stages(path)?,
        // Without a configuration, the most accurate corners: the
        // great-circle refinement through a first calibration (the
        // detector's other defaults find small tags by themselves).
        None => vsphere::pipeline::StagesConfig {
            detector: vsphere::detect::DetectorConfig::Apriltag(vsphere::detect::ApriltagConfig {
                refine: vsphere::detect::CornerRefinement::GreatCircle,
                ..Default::default()
            }),
            ..Default::default()
        },
    };
    let model = args.model;
    let (result, source, mut unread, offered) = match (&args.images, &args.corners, args.size) {
        (Some(images), _, _) => {
            let (shots, size, unread) = read_shots(images)?;
            let bar = progress_bar(1, "calibrating");
            let result = shots::calibrate_shots(&shots, &board, &stages.detector, model, size)
                .with_context(|| format!("calibrating from {images}"))
                .map_err(Failure::runtime)?;
            bar.finish_and_clear();
            let offered = shots.len();
            (result, images.clone(), unread, offered)
        }
        (None, Some(path), Some(size)) => {
            let views = read_corners(path, &board)?;
            let options = vsphere::calibrate::CalibrationOptions { model, size };
            let calibration = vsphere::calibrate::calibrate(&views, &options)
                .with_context(|| format!("calibrating from {}", path.display()))
                .map_err(Failure::runtime)?;
            let offered = views.len();
            let result = shots::ImageCalibration {
                calibration,
                views,
                refined: false,
                left_raw: Default::default(),
                detector: "none: corners from the file".into(),
            };
            (result, path.display().to_string(), Vec::new(), offered)
        }
        _ => {
            return Err(usage(anyhow::anyhow!(
                "give --images DIR_OR_GLOB, or --corners FILE.csv with --size WxH"
            )))
        }
    };
    let c = &result.calibration;
    let size = c.camera.size();
    let opencv = opencv_calibration::calibrate(&result.views, model, size, Some(c.camera.as_ref()));
    let mut skipped = c.skipped.clone();
    skipped.append(&mut unread);

    println!(
        "vsphere ({}): {} of {} views used, RMS {:.4} px ({}; {} evaluations; best of {} start(s))",
        model.label(),
        c.views.len(),
        offered + skipped.len() - c.skipped.len(),
        c.rms_px,
        c.termination,
        c.evaluations,
        c.starts
    );
    for (p, v) in c.camera.parameters().iter().zip(c.camera.values()) {
        let sd = c.std_dev.get(p.name);
        if sd > 0.0 {
            println!("  {:<5} = {v:.6} ± {sd:.6}", p.name);
        } else {
            println!("  {:<5} = {v:.6} (held)", p.name);
        }
    }
    match &opencv {
        Ok(o) => {
            let values: Vec<String> = o
                .camera
                .parameters()
                .iter()
                .zip(o.camera.values())
                .map(|(p, v)| format!("{} = {v:.6}", p.name))
                .collect();
            println!(
                "OpenCV: {} views used, RMS {:.4} px: {}",
                o.used.len(),
                o.rms_px,
                values.join(", ")
            )
        }
        Err(e) => println!("OpenCV: {e}"),
    }
    println!("detector: {}", result.detector);
    if result.left_raw.raw_corners() > 0 {
        println!(
            "corners: {}, left out",
            result.left_raw.describe_raw_corners()
        );
    }
    println!("per view (px):");
    for v in &c.views {
        println!(
            "  {:<28} {:>3} points  RMS {:.4}",
            v.name, v.points, v.rms_px
        );
    }
    for k in &skipped {
        println!("  {:<28} skipped: {}", k.name, k.reason);
    }
    let camera = match args.solver {
        SolverArg::Vsphere => c.camera.clone(),
        SolverArg::Opencv => opencv
            .as_ref()
            .map_err(|e| {
                Failure::runtime(anyhow::anyhow!("--solver opencv, but OpenCV failed: {e}"))
            })?
            .camera
            .clone(),
    };
    create_parent(&args.out)?;
    vsphere::config::save_calibration(camera.as_ref(), format_of(args.format), &args.out)
        .map_err(Failure::runtime)?;
    println!("calibration written to {}", args.out.display());
    if let Some(path) = &args.report {
        let report = json!({
            "source": source,
            "model": model,
            "refined_corners": result.refined,
            "corners_left_raw": {
                "total": result.left_raw.raw_corners(),
                "unrefined_tags": result.left_raw.unrefined,
                "poor_edge_fit": result.left_raw.raw_poor_fit,
                "far_shift": result.left_raw.raw_far_shift,
            },
            "detector": result.detector,
            "vsphere": {
                "camera": camera_json(c.camera.as_ref()),
                "std_dev": c.std_dev,
                "rms_px": c.rms_px,
                "views": c.views,
                "termination": c.termination,
                "starts": c.starts,
            },
            "skipped": skipped,
            "opencv": match &opencv {
                Ok(o) => json!({"camera": camera_json(o.camera.as_ref()), "rms_px": o.rms_px,
                                "used": o.used.iter().map(|&i| result.views[i].name.clone()).collect::<Vec<_>>()}),
                Err(e) => json!({"error": e.to_string()}),
            },
        });
        write_json(path, &report)?;
        println!("report written to {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
