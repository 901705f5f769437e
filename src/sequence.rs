//! Image sequences from disk: list and read frames, and turn each frame into
//! a row of velocities with the same stages as the simulator (`vsphere
//! process`).

use crate::board::Board;
use crate::camera::CentralCamera;
use crate::detect::{observe_tags, CornerRefinement, DropCounts, TagDetector};
use crate::features::FeatureError;
use crate::geometry::so3;
use crate::observe::Observation;
use crate::pipeline::{Pipeline, PipelineError, StepReport};
use crate::render::GrayImage;
use std::cmp::Ordering;
use std::path::{Path, PathBuf};

/// File endings read as frames.
pub const FRAME_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "pgm", "ppm", "pnm"];

/// Why frames could not be listed or read.
#[derive(Debug, thiserror::Error)]
pub enum SequenceError {
    /// Nothing matched.
    #[error("{pattern}: no frames found (a folder of {FRAME_EXTENSIONS:?} files, or a glob such as 'seq/*.png')")]
    Empty {
        /// The folder or glob given.
        pattern: String,
    },
    /// The glob pattern is malformed.
    #[error("{pattern}: not a valid glob pattern: {message}")]
    BadPattern {
        /// The pattern given.
        pattern: String,
        /// Why.
        message: String,
    },
    /// A folder could not be read.
    #[error("cannot read folder {path}: {source}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An image could not be decoded.
    #[error("cannot decode {path}: {message}")]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// A recording (MCAP file, rosbag2 folder) cannot be read.
    #[error("{path}: {message}")]
    Recording {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// A recording's topic is missing or not an image.
    #[error("{path}: {message}")]
    Topic {
        /// The recording.
        path: PathBuf,
        /// What is wrong, and the image topics it has.
        message: String,
    },
    /// An image has another size than the calibration.
    #[error("{path} is {width}×{height} px but the calibration is for {expected_width}×{expected_height} px")]
    WrongSize {
        /// The file.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The calibration's width.
        expected_width: u32,
        /// The calibration's height.
        expected_height: u32,
    },
}

/// Whether `path` ends in one of `extensions` (lower case), in any case.
pub fn has_extension(path: &Path, extensions: &[&str]) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| extensions.contains(&e.to_ascii_lowercase().as_str()))
}

/// Natural order: digit runs compare as numbers, so `f2.png` < `f10.png`.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (mut x, mut y) = (a.chars().peekable(), b.chars().peekable());
    loop {
        match (x.peek().copied(), y.peek().copied()) {
            (None, None) => return Ordering::Equal,
            (None, Some(_)) => return Ordering::Less,
            (Some(_), None) => return Ordering::Greater,
            (Some(c), Some(d)) if c.is_ascii_digit() && d.is_ascii_digit() => {
                let take = |it: &mut std::iter::Peekable<std::str::Chars>| {
                    let mut s = String::new();
                    while let Some(c) = it.peek().copied().filter(char::is_ascii_digit) {
                        s.push(c);
                        it.next();
                    }
                    s
                };
                let (m, n) = (take(&mut x), take(&mut y));
                let (m, n) = (m.trim_start_matches('0'), n.trim_start_matches('0'));
                let order = m.len().cmp(&n.len()).then_with(|| m.cmp(n));
                if order != Ordering::Equal {
                    return order;
                }
            }
            (Some(c), Some(d)) => {
                if c != d {
                    return c.cmp(&d);
                }
                x.next();
                y.next();
            }
        }
    }
}

/// The frames of `pattern`: every image file of a folder, or the files a
/// glob matches, in natural order of their names.
pub fn list_frames(pattern: &str) -> Result<Vec<PathBuf>, SequenceError> {
    let path = Path::new(pattern);
    let mut frames: Vec<PathBuf> = if path.is_dir() {
        std::fs::read_dir(path)
            .map_err(|source| SequenceError::Folder {
                path: path.to_path_buf(),
                source,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| has_extension(p, FRAME_EXTENSIONS))
            .collect()
    } else {
        glob::glob(pattern)
            .map_err(|e| SequenceError::BadPattern {
                pattern: pattern.to_string(),
                message: e.to_string(),
            })?
            .filter_map(Result::ok)
            .filter(|p| p.is_file())
            .collect()
    };
    frames.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
    if frames.is_empty() {
        return Err(SequenceError::Empty {
            pattern: pattern.to_string(),
        });
    }
    Ok(frames)
}

/// [`list_frames`] without the file `except` (the desired image, which may
/// sit among the frames): compared by canonical path.
pub fn list_frames_except(pattern: &str, except: &Path) -> Result<Vec<PathBuf>, SequenceError> {
    let except = std::fs::canonicalize(except).ok();
    let frames: Vec<PathBuf> = list_frames(pattern)?
        .into_iter()
        .filter(|f| except.is_none() || std::fs::canonicalize(f).ok() != except)
        .collect();
    if frames.is_empty() {
        return Err(SequenceError::Empty {
            pattern: pattern.to_string(),
        });
    }
    Ok(frames)
}

/// Read a frame as 8-bit grey: colour is converted to luma, 16-bit scaled.
/// The size must be the calibration's.
pub fn read_frame(path: &Path, camera: &dyn CentralCamera) -> Result<GrayImage, SequenceError> {
    let image = read_grey(path)?;
    let size = camera.size();
    if image.dimensions() != (size.width, size.height) {
        return Err(SequenceError::WrongSize {
            path: path.to_path_buf(),
            width: image.width(),
            height: image.height(),
            expected_width: size.width,
            expected_height: size.height,
        });
    }
    Ok(image)
}

/// Read an image as 8-bit grey, whatever its size: a JPEG as its luma
/// channel Y (the channel its encoder stored, before any colour
/// conversion, as AprilTag's reader takes it), other colour images
/// converted to luma, 16-bit ones scaled. The format is found from the
/// content.
pub fn read_grey(path: &Path) -> Result<GrayImage, SequenceError> {
    let bytes = std::fs::read(path).map_err(|e| SequenceError::Unreadable {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    decode_grey(&bytes, None).map_err(|message| SequenceError::Unreadable {
        path: path.to_path_buf(),
        message,
    })
}

/// Why an image of `size` (width, height) is not one of `expected`, the
/// calibration's; `None` when it is.
pub(crate) fn size_mismatch(size: (usize, usize), expected: (u32, u32)) -> Option<String> {
    let (w, h) = size;
    let (ew, eh) = expected;
    ((w, h) != (ew as usize, eh as usize))
        .then(|| format!("the image is {w}×{h} px, the calibration's is {ew}×{eh}"))
}

/// Decode an image file's bytes (PNG, JPEG, PNM, found from the content)
/// as 8-bit grey, as [`read_grey`] reads files. With `expected` (width,
/// height), an image of another size is refused from its header, before
/// its pixels are decoded or allocated.
pub fn decode_grey(bytes: &[u8], expected: Option<(u32, u32)>) -> Result<GrayImage, String> {
    let wrong_size = |w: usize, h: usize| expected.and_then(|e| size_mismatch((w, h), e));
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let image = match reader.format() {
        Some(image::ImageFormat::Jpeg) => jpeg_luma(bytes, &wrong_size)?,
        Some(_) => {
            let decoder = reader.into_decoder().map_err(|e| e.to_string())?;
            let (w, h) = image::ImageDecoder::dimensions(&decoder);
            if let Some(message) = wrong_size(w as usize, h as usize) {
                return Err(message);
            }
            image::DynamicImage::from_decoder(decoder)
                .map_err(|e| e.to_string())?
                .to_luma8()
        }
        None => return Err("not an image format vsphere reads (PNG, JPEG, PNM)".into()),
    };
    if image.width() == 0 || image.height() == 0 {
        return Err(format!(
            "the image is empty ({}×{} px)",
            image.width(),
            image.height()
        ));
    }
    Ok(image)
}

/// The luma channel of a JPEG file's bytes; `wrong_size` refuses a size
/// from the headers.
fn jpeg_luma(
    bytes: &[u8],
    wrong_size: &dyn Fn(usize, usize) -> Option<String>,
) -> Result<GrayImage, String> {
    use zune_core::colorspace::ColorSpace;
    use zune_core::options::DecoderOptions;
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::Luma);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(
        zune_core::bytestream::ZCursor::new(bytes),
        options,
    );
    decoder.decode_headers().map_err(|e| e.to_string())?;
    let (width, height) = decoder
        .dimensions()
        .ok_or_else(|| "no image size in the JPEG headers".to_string())?;
    if let Some(message) = wrong_size(width, height) {
        return Err(message);
    }
    let pixels = decoder.decode().map_err(|e| e.to_string())?;
    let size = |n: usize| u32::try_from(n).map_err(|_| format!("{width}×{height} px is too large"));
    GrayImage::from_raw(size(width)?, size(height)?, pixels)
        .ok_or_else(|| format!("the decoder gave fewer pixels than {width}×{height}"))
}

/// The status of one processed frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameStatus {
    /// Velocities computed.
    Ok,
    /// Fewer than 4 board points matched the desired view.
    Lost,
    /// The virtual-sphere pair is degenerate (r below its threshold).
    DegeneratePair,
    /// The file could not be decoded or has the wrong size.
    Unreadable,
    /// Another stage failed (message in the row).
    Failed,
}

impl FrameStatus {
    /// The status as written in the output.
    pub fn as_str(self) -> &'static str {
        match self {
            FrameStatus::Ok => "ok",
            FrameStatus::Lost => "lost",
            FrameStatus::DegeneratePair => "degenerate-pair",
            FrameStatus::Unreadable => "unreadable",
            FrameStatus::Failed => "failed",
        }
    }
}

/// One processed frame.
#[derive(Debug, Clone)]
pub struct FrameResult {
    /// Its name: the file name, or the frame index of a video
    /// ([`crate::source`]).
    pub frame: String,
    /// Its time stamp, when the source has one.
    pub stamp: Option<crate::source::Stamp>,
    /// The camera's frame, when the source names it.
    pub frame_id: Option<String>,
    /// When the source read it ([`crate::source::SourceFrame::arrived`]).
    pub arrived: std::time::Instant,
    /// Its status.
    pub status: FrameStatus,
    /// Tags seen.
    pub tags: usize,
    /// The pipeline's report when the status is `ok`.
    pub report: Option<StepReport>,
    /// The error, when there is one.
    pub message: Option<String>,
    /// Detections dropped (duplicated ids, ids not on the board).
    pub dropped: DropCounts,
    /// The board points seen (detected and matched), in board order.
    pub seen: Vec<crate::observe::ImagePoint>,
}

/// Detect the board in `image` and map it to named points.
pub fn observe_image(
    image: &GrayImage,
    detector: &mut dyn TagDetector,
    refinement: CornerRefinement,
    board: &Board,
    camera: &dyn CentralCamera,
) -> Observation {
    let detections = detector.detect_board(image, &board.tag_ids().collect::<Vec<_>>());
    observe_tags(board, &detections, refinement, image, camera)
}

/// Run one frame of a source through detection and the pipeline.
pub fn process_frame(
    frame: &crate::source::SourceFrame,
    pipeline: &Pipeline,
    detector: &mut dyn TagDetector,
    refinement: CornerRefinement,
    board: &Board,
    camera: &dyn CentralCamera,
) -> FrameResult {
    let result = |status, tags, report, message, dropped, seen| FrameResult {
        frame: frame.name.clone(),
        stamp: frame.stamp,
        frame_id: frame.frame_id.clone(),
        arrived: frame.arrived,
        status,
        tags,
        report,
        message,
        dropped,
        seen,
    };
    let image = match &frame.image {
        Ok(image) => image,
        Err(e) => {
            return result(
                FrameStatus::Unreadable,
                0,
                None,
                Some(e.to_string()),
                DropCounts::default(),
                Vec::new(),
            )
        }
    };
    let observation = observe_image(image, detector, refinement, board, camera);
    let dropped = observation.dropped;
    let mut tags: Vec<u32> = observation.points.iter().map(|p| p.name.tag()).collect();
    tags.dedup();
    let tags = tags.len();
    match pipeline.step(&observation) {
        Ok(report) => result(
            FrameStatus::Ok,
            tags,
            Some(report),
            None,
            dropped,
            observation.points,
        ),
        Err(e) => {
            let status = match &e {
                PipelineError::Lost { .. } => FrameStatus::Lost,
                PipelineError::Control(crate::control::ControlError::Feature(
                    FeatureError::DegeneratePair { .. },
                )) => FrameStatus::DegeneratePair,
                PipelineError::Control(crate::control::ControlError::Feature(
                    FeatureError::MissingPoint { .. },
                )) => FrameStatus::Lost,
                _ => FrameStatus::Failed,
            };
            result(
                status,
                tags,
                None,
                Some(e.to_string()),
                dropped,
                observation.points,
            )
        }
    }
}

/// What a sequence run reads: the paths `vsphere process` takes.
#[derive(Debug, Clone)]
pub struct SequenceInputs {
    /// The calibration, in any format [`crate::config::load_calibration`] reads.
    pub calibration: PathBuf,
    /// The board file.
    pub board: PathBuf,
    /// The image taken at the desired pose.
    pub desired: PathBuf,
    /// Where the frames come from.
    pub frames: crate::source::Frames,
    /// The stages file; the defaults without one.
    pub stages: Option<PathBuf>,
    /// Raised to stop a source that waits for frames (`--follow`), as
    /// Ctrl-C does.
    pub stop: Option<&'static std::sync::atomic::AtomicBool>,
}

/// Why a sequence run could not start. [`OpenError::is_usage`] tells the
/// errors of the inputs (exit 2) from the others (exit 1).
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// A calibration, board or stages file is invalid.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The stages ask for several desired frames, which a sequence does not have.
    #[error("{origin}: [stages.estimation] desired_frames = {value}: process measures the desired view from its one --desired image; desired_frames applies to simulations")]
    DesiredFrames {
        /// The stages file, or `<defaults>`.
        origin: String,
        /// The value given.
        value: u32,
    },
    /// The desired image cannot be read.
    #[error("--desired: {0}")]
    Desired(#[source] SequenceError),
    /// The frames cannot be listed.
    #[error(transparent)]
    Frames(SequenceError),
    /// Raw frames are announced with another size than the calibration's.
    #[error("--size {width}x{height}: the calibration is for {expected_width}x{expected_height} px frames")]
    FrameSize {
        /// The width given.
        width: u32,
        /// The height given.
        height: u32,
        /// The calibration's width.
        expected_width: u32,
        /// The calibration's height.
        expected_height: u32,
    },
    /// The detector cannot be built.
    #[error(transparent)]
    Detector(#[from] crate::detect::DetectorError),
    /// The desired view is unusable.
    #[error("desired image {path}: {source}")]
    Pipeline {
        /// The desired image.
        path: PathBuf,
        /// Why.
        source: PipelineError,
    },
}

impl OpenError {
    /// Whether the inputs are at fault (a usage or configuration error).
    pub fn is_usage(&self) -> bool {
        !matches!(self, OpenError::Detector(_) | OpenError::Pipeline { .. })
    }
}

/// An image sequence being processed: the stages built on the desired
/// image, and the frames still to come. Each [`Iterator::next`] processes
/// one frame ([`process_frame`]).
pub struct Sequence {
    camera: crate::camera::Camera,
    board: Board,
    pipeline: Pipeline,
    detector: Box<dyn TagDetector>,
    refinement: CornerRefinement,
    frames: Box<dyn crate::source::FrameSource>,
    desired: Observation,
}

impl Sequence {
    /// Load the inputs, detect the board in the desired image and build
    /// the stages on it.
    pub fn open(inputs: &SequenceInputs) -> Result<Self, OpenError> {
        let camera = crate::config::load_calibration(&inputs.calibration)?;
        let board = crate::config::load_board(&inputs.board)?;
        let stages = match &inputs.stages {
            Some(path) => crate::config::load_stages_for_board(path, &board)?,
            None => crate::pipeline::StagesConfig::default(),
        };
        if stages.estimation.desired_frames != 1 {
            return Err(OpenError::DesiredFrames {
                origin: inputs
                    .stages
                    .as_ref()
                    .map_or("<defaults>".into(), |p| p.display().to_string()),
                value: stages.estimation.desired_frames,
            });
        }
        let desired_image =
            read_frame(&inputs.desired, camera.as_ref()).map_err(OpenError::Desired)?;
        // The desired image is not a frame, even in the frames' folder.
        let size = camera.size();
        if let crate::source::Frames::Stdin {
            size: (width, height),
            ..
        } = inputs.frames
        {
            if (width, height) != (size.width, size.height) {
                return Err(OpenError::FrameSize {
                    width,
                    height,
                    expected_width: size.width,
                    expected_height: size.height,
                });
            }
        }
        let frames = crate::source::open(
            &inputs.frames,
            &inputs.desired,
            size.width,
            size.height,
            inputs.stop,
        )
        .map_err(OpenError::Frames)?;
        let mut detector = stages.detector.build()?;
        let refinement = stages.detector.refinement();
        let desired = observe_image(
            &desired_image,
            detector.as_mut(),
            refinement,
            &board,
            camera.as_ref(),
        );
        let pipeline = Pipeline::new(
            &stages,
            camera.clone(),
            &board,
            std::slice::from_ref(&desired),
        )
        .map_err(|source| OpenError::Pipeline {
            path: inputs.desired.clone(),
            source,
        })?;
        Ok(Self {
            camera,
            board,
            pipeline,
            detector,
            refinement,
            frames,
            desired,
        })
    }

    /// How many frames the sequence has, when its source knows
    /// ([`crate::source::FrameSource::len_hint`]).
    pub fn len_hint(&self) -> Option<usize> {
        self.frames.len_hint()
    }

    /// Why the frames ended early, once they have
    /// ([`crate::source::FrameSource::cut_short`]).
    pub fn cut_short(&self) -> Option<String> {
        self.frames.cut_short()
    }

    /// The detector's settings ([`TagDetector::settings`]).
    pub fn detector_settings(&self) -> String {
        self.detector.settings()
    }
}

impl Sequence {
    /// The next frame processed, with its image (none when it could not be
    /// read), for those who draw it.
    pub fn next_with_image(&mut self) -> Option<(FrameResult, Option<GrayImage>)> {
        let frame = self.frames.next_frame()?;
        let result = process_frame(
            &frame,
            &self.pipeline,
            self.detector.as_mut(),
            self.refinement,
            &self.board,
            self.camera.as_ref(),
        );
        Some((result, frame.image.ok()))
    }

    /// The board points seen in the desired image.
    pub fn desired_points(&self) -> &[crate::observe::ImagePoint] {
        &self.desired.points
    }

    /// The frames' size (the calibration's), (width, height).
    pub fn frame_size(&self) -> (u32, u32) {
        let size = self.camera.size();
        (size.width, size.height)
    }
}

impl Iterator for Sequence {
    type Item = FrameResult;

    fn next(&mut self) -> Option<FrameResult> {
        self.next_with_image().map(|(result, _)| result)
    }
}

/// One CSV row of `vsphere process`: the frame, its status, the tags seen,
/// e and the screw, the features s, the chosen rotation (θu of cRc*), n*,
/// the decomposition margin, the condition number of L̂, the detections
/// dropped for a duplicated id or an id not on the board, and the error
/// message. Numbers are empty when the frame has no report (and e, s for
/// laws without six features), never NaN.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[allow(missing_docs)] // the columns are documented in the README
pub struct FrameRow {
    pub frame: String,
    pub t: Option<f64>,
    pub status: String,
    pub tags: usize,
    pub e0: Option<f64>,
    pub e1: Option<f64>,
    pub e2: Option<f64>,
    pub e3: Option<f64>,
    pub e4: Option<f64>,
    pub e5: Option<f64>,
    pub vx: Option<f64>,
    pub vy: Option<f64>,
    pub vz: Option<f64>,
    pub wx: Option<f64>,
    pub wy: Option<f64>,
    pub wz: Option<f64>,
    pub s0: Option<f64>,
    pub s1: Option<f64>,
    pub s2: Option<f64>,
    pub s3: Option<f64>,
    pub s4: Option<f64>,
    pub s5: Option<f64>,
    pub tux: Option<f64>,
    pub tuy: Option<f64>,
    pub tuz: Option<f64>,
    pub nx: Option<f64>,
    pub ny: Option<f64>,
    pub nz: Option<f64>,
    pub margin_rad: Option<f64>,
    pub cond: Option<f64>,
    pub dropped_duplicates: usize,
    pub dropped_unknown: usize,
    pub message: String,
}

impl FrameRow {
    /// The row of `r`.
    pub fn new(r: &FrameResult) -> Self {
        let mut row = FrameRow {
            frame: r.frame.clone(),
            t: r.stamp.map(crate::source::Stamp::seconds),
            status: r.status.as_str().to_string(),
            tags: r.tags,
            dropped_duplicates: r.dropped.duplicates,
            dropped_unknown: r.dropped.unknown,
            message: r.message.clone().unwrap_or_default(),
            ..FrameRow::default()
        };
        let Some(report) = &r.report else {
            return row;
        };
        let law = &report.law;
        let motion = report.decomposition.motion();
        let six = |v: Option<nalgebra::Vector6<f64>>| v.map(|v| v.map(Some)).unwrap_or_default();
        let (e, s, v) = (six(law.error6()), six(law.features6()), &law.velocity);
        let theta_u = so3::log(&motion.current_from_desired_rotation);
        let n = motion.normal_desired;
        [row.e0, row.e1, row.e2, row.e3, row.e4, row.e5] = e.into();
        [row.s0, row.s1, row.s2, row.s3, row.s4, row.s5] = s.into();
        [row.vx, row.vy, row.vz, row.wx, row.wy, row.wz] =
            [v[0], v[1], v[2], v[3], v[4], v[5]].map(Some);
        [row.tux, row.tuy, row.tuz] = [theta_u.x, theta_u.y, theta_u.z].map(Some);
        [row.nx, row.ny, row.nz] = [n.x, n.y, n.z].map(Some);
        row.margin_rad = report.decomposition.margin_rad;
        row.cond = Some(law.condition_number());
        row
    }
}

/// One JSON line of `vsphere process --jsonl`: the same content as
/// [`FrameRow`], vectors as arrays; absent values are left out.
#[derive(Debug, Clone, serde::Serialize)]
#[allow(missing_docs)]
pub struct FrameRecord {
    pub frame: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
    pub status: &'static str,
    pub tags: usize,
    pub dropped_duplicates: usize,
    pub dropped_unknown: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 6]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub s: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta_u_current_from_desired: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub normal_desired: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin_rad: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cond: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

impl FrameRecord {
    /// The record of `r`.
    pub fn new(r: &FrameResult) -> Self {
        let report = r.report.as_ref();
        let law = report.map(|report| &report.law);
        let motion = report.map(|report| report.decomposition.motion());
        Self {
            frame: r.frame.clone(),
            t: r.stamp.map(crate::source::Stamp::seconds),
            status: r.status.as_str(),
            tags: r.tags,
            dropped_duplicates: r.dropped.duplicates,
            dropped_unknown: r.dropped.unknown,
            e: law.map(|l| l.error.as_slice().to_vec()),
            velocity: law.map(|l| l.velocity.into()),
            s: law.map(|l| l.features.as_slice().to_vec()),
            theta_u_current_from_desired: motion
                .map(|m| so3::log(&m.current_from_desired_rotation).into()),
            normal_desired: motion.map(|m| m.normal_desired.into()),
            margin_rad: report.and_then(|r| r.decomposition.margin_rad),
            cond: law.map(|l| l.condition_number()),
            message: r.message.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_compares_numbers_as_numbers() {
        let mut names = vec![
            "f10.png", "f2.png", "f1.png", "f002.png", "a.png", "f1b.png",
        ];
        names.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            names,
            ["a.png", "f1.png", "f1b.png", "f2.png", "f002.png", "f10.png"]
        );
    }

    #[test]
    fn rows_without_report_have_the_header_width_and_no_nan() {
        let r = FrameResult {
            frame: "x, \"y\".png".into(),
            stamp: None,
            frame_id: None,
            arrived: std::time::Instant::now(),
            status: FrameStatus::Unreadable,
            tags: 0,
            report: None,
            message: Some("bad, \"file\"\non two lines".into()),
            dropped: DropCounts::default(),
            seen: Vec::new(),
        };
        let path = Path::new("v.csv");
        let text = crate::rows::csv_text(path, &[FrameRow::new(&r)]).unwrap();
        assert!(text.starts_with(
            "frame,t,status,tags,e0,e1,e2,e3,e4,e5,vx,vy,vz,wx,wy,wz,s0,s1,s2,s3,s4,s5,tux,tuy,tuz,nx,ny,nz,margin_rad,cond,dropped_duplicates,dropped_unknown,message\n"
        ));
        assert!(
            text.contains("\"x, \"\"y\"\".png\",,unreadable,0,,"),
            "{text}"
        );
        let back: Vec<FrameRow> = crate::rows::parse_csv(path, &text).unwrap();
        assert_eq!(back, vec![FrameRow::new(&r)]);
        assert_eq!(back[0].message, "bad, \"file\"\non two lines");
        let json = crate::finite::json_text(&FrameRecord::new(&r), false).unwrap();
        assert_eq!(
            json,
            r#"{"frame":"x, \"y\".png","status":"unreadable","tags":0,"dropped_duplicates":0,"dropped_unknown":0,"message":"bad, \"file\"\non two lines"}"#
        );
    }
}
