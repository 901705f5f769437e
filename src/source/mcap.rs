//! Frames from a ROS 2 recording: an MCAP file, or a rosbag2 folder (its
//! `metadata.yaml` beside the `.mcap` files it lists, read in its order).
//!
//! One topic is read, of type `sensor_msgs/msg/Image` (encodings `mono8`,
//! `mono16`, `rgb8`, `bgr8`, `rgba8`, `bgra8`) or
//! `sensor_msgs/msg/CompressedImage` (JPEG or PNG), CDR-encoded
//! ([`crate::ros2`]). `frame` is the message's index on the topic from 0,
//! `t` its `header.stamp`, kept exact to the nanosecond.
//!
//! Conversions to 8-bit grey, as the other sources make them: colour is
//! taken as its luma (Rec. 709 weights, as an RGB PNG is read), `mono16`
//! as round(v / 257) (full range to full range), a JPEG as its stored luma
//! channel.
//!
//! A recording comes from another machine, so nothing in it is trusted:
//! MCAP records are read with a length limit (four raw RGBA images, or 64
//! MiB if that is more) by the `mcap` crate's sans-io reader, and the four
//! records needed are parsed in `mcap/records.rs`, every length checked first;
//! an image must have the calibration's size, checked from its header
//! before a pixel is decoded. A message that cannot be
//! decoded is an `unreadable` frame; a recording that ends inside a record
//! (cut while written) ends the frames with one `unreadable` frame that
//! says so, after every message before the cut.

use super::{FrameSource, SourceFrame, Stamp};
use crate::render::GrayImage;
use crate::ros2;
use crate::sequence::SequenceError;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

mod records;

/// A topic of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic {
    /// Its name.
    pub name: String,
    /// Its message type (the schema's name), empty without a schema.
    pub message_type: String,
    /// Its message encoding (`cdr` for ROS 2).
    pub encoding: String,
    /// Its message count, when every file's summary gives it.
    pub messages: Option<u64>,
}

impl Topic {
    /// Whether vsphere reads its messages as images.
    pub fn is_image(&self) -> bool {
        self.encoding == "cdr"
            && [ros2::IMAGE, ros2::COMPRESSED_IMAGE].contains(&self.message_type.as_str())
    }
}

/// Whether `frames` names a recording: an `.mcap` file, or a folder with a
/// rosbag2 `metadata.yaml`.
pub fn is_recording(frames: &str) -> bool {
    let path = Path::new(frames);
    (path.is_file() && crate::sequence::has_extension(path, &["mcap"]))
        || (path.is_dir() && path.join("metadata.yaml").is_file())
}

/// The `.mcap` files of a recording, in order.
pub fn recording_files(path: &Path) -> Result<Vec<PathBuf>, SequenceError> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let metadata = path.join("metadata.yaml");
    let bad = |message: String| SequenceError::Recording {
        path: metadata.clone(),
        message,
    };
    let text = std::fs::read_to_string(&metadata).map_err(|e| bad(e.to_string()))?;
    let docs = yaml_rust2::YamlLoader::load_from_str(&text)
        .map_err(|e| bad(format!("not valid YAML: {e}")))?;
    let info = &docs.first().ok_or_else(|| bad("empty".into()))?["rosbag2_bagfile_information"];
    if info.is_badvalue() {
        return Err(bad(
            "no `rosbag2_bagfile_information` (not a rosbag2 metadata file)".into(),
        ));
    }
    match info["storage_identifier"].as_str() {
        Some("mcap") => {}
        Some(other) => {
            return Err(bad(format!(
                "storage_identifier: {other}: vsphere reads MCAP recordings (convert with `ros2 bag convert`, storage mcap)"
            )))
        }
        None => return Err(bad("no storage_identifier".into())),
    }
    let files = info["relative_file_paths"]
        .as_vec()
        .ok_or_else(|| bad("no relative_file_paths list".into()))?;
    let files: Vec<PathBuf> = files
        .iter()
        .map(|f| {
            f.as_str()
                .map(|name| path.join(name))
                .ok_or_else(|| bad(format!("relative_file_paths: {f:?} is not a file name")))
        })
        .collect::<Result<_, _>>()?;
    if files.is_empty() {
        return Err(bad("relative_file_paths is empty".into()));
    }
    Ok(files)
}

/// The longest MCAP record read for frames of `width` × `height`.
pub fn record_limit(width: u32, height: u32) -> usize {
    const FLOOR: usize = 64 << 20;
    (width as usize)
        .saturating_mul(height as usize)
        .saturating_mul(4 * 4)
        .max(FLOOR)
}

/// The topics of a recording's files: from each file's summary, or, in a
/// file without one (cut while written), from its channel records up to
/// the cut.
pub fn topics(files: &[PathBuf], limit: usize) -> Result<Vec<Topic>, SequenceError> {
    let mut merged: BTreeMap<String, Topic> = BTreeMap::new();
    for path in files {
        let found = file_topics(path, limit)?;
        let counted = found.iter().all(|t| t.messages.is_some());
        for topic in found {
            match merged.get_mut(&topic.name) {
                Some(known) => {
                    known.messages = match (known.messages, topic.messages) {
                        (Some(a), Some(b)) if counted => Some(a + b),
                        _ => None,
                    }
                }
                None => {
                    merged.insert(topic.name.clone(), topic);
                }
            }
        }
        if !counted {
            merged.values_mut().for_each(|t| t.messages = None);
        }
    }
    Ok(merged.into_values().collect())
}

fn file_topics(path: &Path, limit: usize) -> Result<Vec<Topic>, SequenceError> {
    let bad = |message: String| SequenceError::Recording {
        path: path.to_path_buf(),
        message,
    };
    let mut file = File::open(path).map_err(|e| bad(e.to_string()))?;
    let mut index = TopicIndex::default();
    if let Some(summary) = read_summary(&mut file, limit).map_err(|e| bad(e.to_string()))? {
        // A summary that does not parse is a damaged file: read it linearly.
        let counted = walk_records(&summary, |opcode, data| index.add(opcode, data));
        if counted.is_ok() && !index.channels.is_empty() {
            return Ok(index.topics());
        }
        index = TopicIndex::default();
    }
    // No summary (cut while written): the channel records up to the end,
    // or to the cut.
    file.rewind().map_err(|e| bad(e.to_string()))?;
    let mut read_anything = false;
    let read = Records::new(file, limit).until(|opcode, data| {
        read_anything = true;
        match index.add(opcode, data) {
            Ok(()) => ControlFlow::Continue(()),
            Err(_) => ControlFlow::Break(()),
        }
    });
    match read {
        Err(ReadFailure::Io(e)) => return Err(bad(e)),
        Err(ReadFailure::Mcap(e)) if !read_anything => {
            return Err(bad(format!("not an MCAP file: {e}")))
        }
        _ => {}
    }
    index.counts = None;
    Ok(index.topics())
}

/// Schemas, channels and message counts, as records arrive.
#[derive(Default)]
struct TopicIndex {
    schemas: BTreeMap<u16, String>,
    channels: BTreeMap<u16, records::Channel>,
    counts: Option<BTreeMap<u16, u64>>,
}

impl TopicIndex {
    fn add(&mut self, opcode: u8, data: &[u8]) -> Result<(), String> {
        match opcode {
            records::SCHEMA => {
                let schema = records::schema(data)?;
                self.schemas.insert(schema.id, schema.name);
            }
            records::CHANNEL => {
                let channel = records::channel(data)?;
                self.channels.insert(channel.id, channel);
            }
            records::STATISTICS => self.counts = Some(records::channel_message_counts(data)?),
            _ => {}
        }
        Ok(())
    }

    fn topics(&self) -> Vec<Topic> {
        self.channels
            .values()
            .map(|c| Topic {
                name: c.topic.clone(),
                message_type: self.schemas.get(&c.schema_id).cloned().unwrap_or_default(),
                encoding: c.message_encoding.clone(),
                messages: self
                    .counts
                    .as_ref()
                    .map(|counts| counts.get(&c.id).copied().unwrap_or(0)),
            })
            .collect()
    }
}

/// The MCAP magic, at both ends of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// The footer record (opcode, length, summary start, summary offset
/// start, summary CRC) and the end magic.
const FOOTER_AND_MAGIC: u64 = 1 + 8 + 8 + 8 + 4 + 8;

/// A file's summary section (its records' bytes), when its footer points
/// to one; `None` for a file without one, or cut before its footer.
fn read_summary(file: &mut File, limit: usize) -> std::io::Result<Option<Vec<u8>>> {
    use std::io::SeekFrom;
    let size = file.metadata()?.len();
    if size < 8 + FOOTER_AND_MAGIC {
        return Ok(None);
    }
    let footer_start = size - FOOTER_AND_MAGIC;
    file.seek(SeekFrom::Start(footer_start))?;
    let mut footer = [0u8; FOOTER_AND_MAGIC as usize];
    file.read_exact(&mut footer)?;
    let field = |at: usize| u64::from_le_bytes(footer[at..at + 8].try_into().unwrap_or_default());
    if footer[0] != 0x02 || field(1) != 20 || &footer[29..] != MAGIC {
        return Ok(None);
    }
    let (start, offsets) = (field(9), field(17));
    let end = if offsets == 0 { footer_start } else { offsets };
    if start == 0 || start >= end || end > footer_start || end - start > limit as u64 {
        return Ok(None);
    }
    file.seek(SeekFrom::Start(start))?;
    let mut summary = vec![0; (end - start) as usize];
    file.read_exact(&mut summary)?;
    Ok(Some(summary))
}

/// Each record of `bytes` (opcode u8, length u64, body) to `each`.
fn walk_records(
    bytes: &[u8],
    mut each: impl FnMut(u8, &[u8]) -> Result<(), String>,
) -> Result<(), String> {
    let mut at = 0;
    while at < bytes.len() {
        let header = bytes
            .get(at..at + 9)
            .ok_or_else(|| format!("a record header cut at byte {at}"))?;
        let len = u64::from_le_bytes(header[1..9].try_into().unwrap_or_default());
        let body = usize::try_from(len)
            .ok()
            .and_then(|len| bytes.get(at + 9..(at + 9).checked_add(len)?))
            .ok_or_else(|| format!("a record of {len} bytes at byte {at} runs past the summary"))?;
        each(header[0], body)?;
        at += 9 + body.len();
    }
    Ok(())
}

/// Which of a recording's topics to read: `wanted`, or its one image topic.
pub fn choose_topic(
    path: &Path,
    topics: &[Topic],
    wanted: Option<&str>,
) -> Result<Topic, SequenceError> {
    let images: Vec<&Topic> = topics.iter().filter(|t| t.is_image()).collect();
    let listed = || {
        if images.is_empty() {
            "it has no image topic (sensor_msgs/msg/Image or CompressedImage, CDR)".to_string()
        } else {
            let names: Vec<String> = images
                .iter()
                .map(|t| format!("{} ({})", t.name, t.message_type))
                .collect();
            format!("its image topics: {}", names.join(", "))
        }
    };
    let err = |message: String| SequenceError::Topic {
        path: path.to_path_buf(),
        message,
    };
    match wanted {
        Some(name) => match topics.iter().find(|t| t.name == name) {
            None => Err(err(format!("no topic {name}; {}", listed()))),
            Some(t) if !t.is_image() => Err(err(format!(
                "topic {name} is {} ({} encoded), not an image; {}",
                if t.message_type.is_empty() {
                    "schemaless"
                } else {
                    &t.message_type
                },
                t.encoding,
                listed()
            ))),
            Some(t) => Ok(t.clone()),
        },
        None => match images.as_slice() {
            [one] => Ok((*one).clone()),
            [] => Err(err(listed())),
            _ => Err(err(format!("choose one with --topic; {}", listed()))),
        },
    }
}

/// A file's records, read by the `mcap` crate's sans-io reader (records
/// and chunks bounded by the limit, chunks decompressed).
struct Records {
    file: BufReader<File>,
    reader: LinearReader,
}

/// Why reading a file's records stopped before its end.
enum ReadFailure {
    /// The file could not be read.
    Io(String),
    /// The bytes are not MCAP, or stop inside a record.
    Mcap(String),
}

impl Records {
    fn new(file: File, limit: usize) -> Self {
        Self {
            file: BufReader::new(file),
            reader: LinearReader::new_with_options(
                LinearReaderOptions::default().with_record_length_limit(limit),
            ),
        }
    }

    /// Each record (opcode, body) to `each` until it breaks (its value),
    /// or the file ends (`None`), or reading fails.
    fn until<T>(
        &mut self,
        mut each: impl FnMut(u8, &[u8]) -> ControlFlow<T>,
    ) -> Result<Option<T>, ReadFailure> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = self
                        .file
                        .read(self.reader.insert(need))
                        .map_err(|e| ReadFailure::Io(e.to_string()))?;
                    self.reader.notify_read(n);
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    if let ControlFlow::Break(value) = each(opcode, data) {
                        return Ok(Some(value));
                    }
                }
                Err(e) => return Err(ReadFailure::Mcap(e.to_string())),
            }
        }
        Ok(None)
    }
}

/// One of a recording's files being read: its records, and the ids its
/// channel records gave the topic read.
struct OpenFile {
    path: PathBuf,
    records: Records,
    channels: std::collections::BTreeSet<u16>,
}

/// What the next message of the topic in a file is.
enum Step {
    /// The file ended whole.
    End,
    /// A message of the topic.
    Message(Vec<u8>),
    /// The file is cut or damaged here.
    Cut(String),
}

impl OpenFile {
    fn step(&mut self, topic: &str) -> Step {
        let channels = &mut self.channels;
        let found = self.records.until(|opcode, data| match opcode {
            records::CHANNEL => match records::channel(data) {
                Ok(c) => {
                    if c.topic == topic {
                        channels.insert(c.id);
                    }
                    ControlFlow::Continue(())
                }
                Err(e) => ControlFlow::Break(Err(e)),
            },
            records::MESSAGE => match records::message(data) {
                Ok(m) if channels.contains(&m.channel_id) => {
                    ControlFlow::Break(Ok(m.data.to_vec()))
                }
                Ok(_) => ControlFlow::Continue(()),
                Err(e) => ControlFlow::Break(Err(e)),
            },
            _ => ControlFlow::Continue(()),
        });
        match found {
            Ok(None) => Step::End,
            Ok(Some(Ok(data))) => Step::Message(data),
            Ok(Some(Err(e))) | Err(ReadFailure::Io(e) | ReadFailure::Mcap(e)) => Step::Cut(e),
        }
    }
}

/// A recording being read.
pub struct McapSource {
    files: std::vec::IntoIter<PathBuf>,
    current: Option<OpenFile>,
    topic: Topic,
    size: (u32, u32),
    limit: usize,
    next: usize,
    ended: bool,
    cut: Option<String>,
}

impl McapSource {
    /// Open the recording at `path` (a file or a rosbag2 folder) and choose
    /// its topic (`topic`, or its only image topic). Frames must be `width`
    /// × `height`.
    pub fn open(
        path: &Path,
        topic: Option<&str>,
        width: u32,
        height: u32,
    ) -> Result<Self, SequenceError> {
        let files = recording_files(path)?;
        let limit = record_limit(width, height);
        let found = topics(&files, limit)?;
        let topic = choose_topic(path, &found, topic)?;
        Ok(Self {
            files: files.into_iter(),
            current: None,
            topic,
            size: (width, height),
            limit,
            next: 0,
            ended: false,
            cut: None,
        })
    }

    /// The topic read.
    pub fn topic(&self) -> &Topic {
        &self.topic
    }

    fn frame(
        &mut self,
        stamp: Option<Stamp>,
        frame_id: Option<String>,
        image: Result<GrayImage, SequenceError>,
    ) -> SourceFrame {
        let index = self.next;
        self.next += 1;
        SourceFrame {
            name: index.to_string(),
            stamp,
            frame_id,
            arrived: std::time::Instant::now(),
            image,
        }
    }
}

impl FrameSource for McapSource {
    fn next_frame(&mut self) -> Option<SourceFrame> {
        loop {
            if self.ended {
                return None;
            }
            let Some(open) = &mut self.current else {
                let Some(path) = self.files.next() else {
                    self.ended = true;
                    return None;
                };
                match File::open(&path) {
                    Ok(file) => {
                        self.current = Some(OpenFile {
                            path,
                            records: Records::new(file, self.limit),
                            channels: Default::default(),
                        });
                    }
                    Err(e) => {
                        self.ended = true;
                        let message = e.to_string();
                        return Some(self.frame(
                            None,
                            None,
                            Err(SequenceError::Unreadable { path, message }),
                        ));
                    }
                }
                continue;
            };
            let path = open.path.clone();
            match open.step(&self.topic.name) {
                Step::End => self.current = None,
                Step::Cut(e) => {
                    // The rest of the recording cannot be trusted.
                    self.ended = true;
                    let message = format!(
                        "the recording ends inside a record after frame {} of {} (a file cut while written, or damaged): {e}",
                        self.next, self.topic.name
                    );
                    self.cut = Some(format!("{}: {message}", path.display()));
                    return Some(self.frame(
                        None,
                        None,
                        Err(SequenceError::Recording { path, message }),
                    ));
                }
                Step::Message(data) => {
                    let unreadable = |message: String, k: usize| SequenceError::Unreadable {
                        path: path.clone(),
                        message: format!("message {k}: {message}"),
                    };
                    let k = self.next;
                    let (stamp, frame_id, image) =
                        match decode(&data, &self.topic.message_type, self.size) {
                            Ok(((time, frame_id), image)) => (
                                Some(Stamp {
                                    sec: i64::from(time.sec),
                                    nanosec: time.nanosec,
                                }),
                                Some(frame_id),
                                image.map_err(|m| unreadable(m, k)),
                            ),
                            Err(message) => (None, None, Err(unreadable(message, k))),
                        };
                    return Some(self.frame(stamp, frame_id, image));
                }
            }
        }
    }

    fn len_hint(&self) -> Option<usize> {
        self.topic.messages.and_then(|n| usize::try_from(n).ok())
    }

    fn cut_short(&self) -> Option<String> {
        self.cut.clone()
    }
}

/// A message's header (stamp, frame id) and its image as grey, or why not.
#[allow(clippy::type_complexity)]
fn decode(
    message: &[u8],
    message_type: &str,
    size: (u32, u32),
) -> Result<((ros2::Time, String), Result<GrayImage, String>), String> {
    if message_type == ros2::COMPRESSED_IMAGE {
        let m = ros2::CompressedImage::decode(message).map_err(|e| e.to_string())?;
        let header = (m.header.stamp, m.header.frame_id.to_string());
        return Ok((header, compressed_grey(&m, size)));
    }
    let m = ros2::Image::decode(message).map_err(|e| e.to_string())?;
    let header = (m.header.stamp, m.header.frame_id.to_string());
    Ok((header, raw_grey(&m, size)))
}

/// A `sensor_msgs/msg/CompressedImage` as grey.
pub fn compressed_grey(m: &ros2::CompressedImage, size: (u32, u32)) -> Result<GrayImage, String> {
    // image_transport writes "jpeg", or "bgr8; jpeg compressed bgr8".
    let format = m.format.to_ascii_lowercase();
    let named = ["jpeg", "jpg", "png"].into_iter().find(|f| {
        format
            .split(|c: char| !c.is_ascii_alphanumeric())
            .any(|w| w == *f)
    });
    if named.is_none() {
        return Err(format!(
            "compressed format `{}`: vsphere reads jpeg and png",
            m.format
        ));
    }
    crate::sequence::decode_grey(m.data, Some(size))
}

/// A `sensor_msgs/msg/Image` as grey.
pub fn raw_grey(m: &ros2::Image, (width, height): (u32, u32)) -> Result<GrayImage, String> {
    let bytes_per_pixel = match m.encoding {
        "mono8" | "8UC1" => 1,
        "mono16" | "16UC1" => 2,
        "rgb8" | "bgr8" => 3,
        "rgba8" | "bgra8" => 4,
        other => {
            return Err(format!(
                "encoding `{other}`: vsphere reads mono8, mono16, rgb8, bgr8, rgba8 and bgra8"
            ))
        }
    };
    let size = (m.width as usize, m.height as usize);
    if let Some(message) = crate::sequence::size_mismatch(size, (width, height)) {
        return Err(message);
    }
    let row = width as usize * bytes_per_pixel;
    let step = m.step as usize;
    let needed = step
        .checked_mul((height as usize).saturating_sub(1))
        .and_then(|n| n.checked_add(row));
    if step < row || needed.is_none_or(|n| m.data.len() < n) {
        return Err(format!(
            "step {} and {} data bytes do not hold {height} rows of {row} bytes",
            m.step,
            m.data.len()
        ));
    }
    let rows = || (0..height as usize).map(|y| &m.data[y * step..y * step + row]);
    let mut grey = Vec::with_capacity(width as usize * height as usize);
    match m.encoding {
        "mono8" | "8UC1" => rows().for_each(|r| grey.extend_from_slice(r)),
        "mono16" | "16UC1" => {
            let big = m.is_bigendian != 0;
            for r in rows() {
                grey.extend(r.chunks_exact(2).map(|p| {
                    let v = if big {
                        u16::from_be_bytes([p[0], p[1]])
                    } else {
                        u16::from_le_bytes([p[0], p[1]])
                    };
                    ((u32::from(v) + 128) / 257) as u8
                }));
            }
        }
        encoding => {
            let bgr = encoding.starts_with("bgr");
            let mut rgb = Vec::with_capacity(width as usize * height as usize * 3);
            for r in rows() {
                for p in r.chunks_exact(bytes_per_pixel) {
                    if bgr {
                        rgb.extend_from_slice(&[p[2], p[1], p[0]]);
                    } else {
                        rgb.extend_from_slice(&p[..3]);
                    }
                }
            }
            let rgb = image::RgbImage::from_raw(width, height, rgb)
                .ok_or_else(|| "pixel buffer size".to_string())?;
            return Ok(image::DynamicImage::ImageRgb8(rgb).to_luma8());
        }
    }
    GrayImage::from_raw(width, height, grey).ok_or_else(|| "pixel buffer size".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image<'a>(encoding: &'a str, step: u32, data: &'a [u8], big: u8) -> ros2::Image<'a> {
        ros2::Image {
            header: ros2::Header::default(),
            height: 2,
            width: 2,
            encoding,
            is_bigendian: big,
            step,
            data,
        }
    }

    #[test]
    fn every_raw_encoding_gives_the_grey_it_holds() {
        // Rows padded to 8 bytes: the padding must be skipped.
        let mono8 = [10, 20, 99, 99, 99, 99, 99, 99, 30, 40];
        let g = raw_grey(&image("mono8", 8, &mono8, 0), (2, 2)).unwrap();
        assert_eq!(g.into_raw(), vec![10, 20, 30, 40]);
        let mono16: Vec<u8> = [128u16, 257 * 20, 65535, 129]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let g = raw_grey(&image("mono16", 4, &mono16, 1), (2, 2)).unwrap();
        // 128 / 257 = 0.498 rounds down, 129 / 257 = 0.502 up.
        assert_eq!(g.into_raw(), vec![0, 20, 255, 1]);
        // Grey in colour stays the same grey; pure red is Rec. 709's 0.2126.
        let rgb = [50, 50, 50, 255, 0, 0, 0, 0, 255, 7, 7, 7];
        let g = raw_grey(&image("rgb8", 6, &rgb, 0), (2, 2)).unwrap();
        assert_eq!(g.into_raw(), vec![50, 54, 18, 7]);
        let bgr = [50, 50, 50, 0, 0, 255, 255, 0, 0, 7, 7, 7];
        let g = raw_grey(&image("bgr8", 6, &bgr, 0), (2, 2)).unwrap();
        assert_eq!(g.into_raw(), vec![50, 54, 18, 7]);
        let bgra = [50, 50, 50, 1, 0, 0, 255, 1, 255, 0, 0, 1, 7, 7, 7, 1];
        let g = raw_grey(&image("bgra8", 8, &bgra, 0), (2, 2)).unwrap();
        assert_eq!(g.into_raw(), vec![50, 54, 18, 7]);
    }

    #[test]
    fn wrong_images_are_refused_with_their_numbers() {
        let data = [0u8; 4];
        let err = raw_grey(&image("yuv422", 4, &data, 0), (2, 2)).unwrap_err();
        assert!(err.contains("yuv422"), "{err}");
        let err = raw_grey(&image("mono8", 2, &data, 0), (3, 2)).unwrap_err();
        assert!(err.contains("2×2 px") && err.contains("3×2"), "{err}");
        let err = raw_grey(&image("mono8", 2, &data[..3], 0), (2, 2)).unwrap_err();
        assert!(err.contains("3 data bytes"), "{err}");
        // A message claiming a huge image is refused from its fields alone.
        let mut huge = image("mono8", u32::MAX, &data, 0);
        huge.width = 65535;
        huge.height = 65535;
        assert!(raw_grey(&huge, (65535, 65535)).is_err());
        let c = ros2::CompressedImage {
            header: ros2::Header::default(),
            format: "tiff",
            data: &data,
        };
        assert!(compressed_grey(&c, (2, 2)).unwrap_err().contains("tiff"));
    }

    #[test]
    fn topics_are_chosen_by_name_or_as_the_only_image_one() {
        let topic = |name: &str, ty: &str| Topic {
            name: name.into(),
            message_type: ty.into(),
            encoding: "cdr".into(),
            messages: Some(3),
        };
        let topics = [
            topic("/cam/image_raw", ros2::IMAGE),
            topic("/cam/compressed", ros2::COMPRESSED_IMAGE),
            topic("/chatter", "std_msgs/msg/String"),
        ];
        let p = Path::new("bag.mcap");
        let err = choose_topic(p, &topics, None).unwrap_err().to_string();
        assert!(
            err.contains("--topic")
                && err.contains("/cam/image_raw (sensor_msgs/msg/Image)")
                && err.contains("/cam/compressed"),
            "{err}"
        );
        let err = choose_topic(p, &topics, Some("/chatter"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("std_msgs/msg/String")
                && err.contains("not an image")
                && err.contains("/cam/image_raw"),
            "{err}"
        );
        let err = choose_topic(p, &topics, Some("/nope"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("no topic /nope"), "{err}");
        assert_eq!(
            choose_topic(p, &topics, Some("/cam/compressed")).unwrap(),
            topics[1]
        );
        assert_eq!(choose_topic(p, &topics[..1], None).unwrap(), topics[0]);
    }
}
