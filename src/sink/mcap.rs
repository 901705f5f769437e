//! A ROS 2 recording in MCAP (profile `ros2`), readable by `ros2 bag`,
//! Foxglove and the MCAP readers:
//! - `/vsphere/cmd_vel`, `geometry_msgs/msg/TwistStamped` (CDR): the
//!   velocity screw of each `ok` frame, in the camera frame (m/s, rad/s;
//!   [`crate::ros2`] maps the frames), stamped with the frame's stamp and
//!   its `frame_id` (the input image's, or `camera` when the source names
//!   none);
//! - `/vsphere/status`, JSON with a JSON Schema ([`STATUS_SCHEMA`]): every
//!   frame's record, as `process --jsonl` writes it.
//!
//! A message's log time is its frame's stamp (0 before the epoch), or the
//! wall clock for a frame without one. Each frame is written and flushed
//! as its own chunk, so a run that stops early leaves every frame before
//! it readable.

use super::{FrameSink, SinkError};
use crate::ros2;
use crate::sequence::{FrameRecord, FrameResult, FrameStatus};
use crate::source::Stamp;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The velocity topic.
pub const CMD_VEL_TOPIC: &str = "/vsphere/cmd_vel";
/// The status topic.
pub const STATUS_TOPIC: &str = "/vsphere/status";
/// The frame id of frames whose source names none.
pub const DEFAULT_FRAME_ID: &str = "camera";
/// The status channel's schema name.
pub const STATUS_SCHEMA_NAME: &str = "vsphere/FrameStatus";

/// The JSON Schema (draft 2020-12) of a [`FrameRecord`] on
/// [`STATUS_TOPIC`].
pub const STATUS_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "vsphere/FrameStatus",
  "description": "One frame of vsphere process: its status, and the features, error and velocity screw when ok",
  "type": "object",
  "properties": {
    "frame": {"type": "string", "description": "the frame's name: a file name, or its index in a video or on a topic"},
    "t": {"type": "number", "description": "its time stamp, s"},
    "status": {"enum": ["ok", "lost", "degenerate-pair", "unreadable", "failed"]},
    "tags": {"type": "integer", "minimum": 0, "description": "board tags seen"},
    "dropped_duplicates": {"type": "integer", "minimum": 0},
    "dropped_unknown": {"type": "integer", "minimum": 0},
    "e": {"type": "array", "items": {"type": "number"}, "description": "the task error s - s*"},
    "velocity": {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6, "description": "(vx, vy, vz, wx, wy, wz) in the camera frame, m/s and rad/s"},
    "s": {"type": "array", "items": {"type": "number"}, "description": "the features"},
    "theta_u_current_from_desired": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "theta u of the rotation current from desired, rad"},
    "normal_desired": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "the board's normal in the desired frame"},
    "margin_rad": {"type": "number"},
    "cond": {"type": "number", "description": "condition number of the interaction matrix"},
    "message": {"type": "string"}
  },
  "required": ["frame", "status", "tags", "dropped_duplicates", "dropped_unknown"],
  "additionalProperties": false
}"#;

/// An MCAP file being written.
pub struct McapSink {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    cmd_vel: u16,
    status: u16,
    sequence: u32,
}

impl McapSink {
    /// Create `path` with its schemas and channels.
    pub fn create(path: &Path) -> Result<Self, SinkError> {
        let bad = |e: mcap::McapError| SinkError::write(path, e);
        let file = File::create(path).map_err(|e| SinkError::write(path, e))?;
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("vsphere ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(bad)?;
        let none = BTreeMap::new();
        let twist = writer
            .add_schema(
                ros2::TWIST_STAMPED,
                "ros2msg",
                ros2::TWIST_STAMPED_SCHEMA.as_bytes(),
            )
            .map_err(bad)?;
        let cmd_vel = writer
            .add_channel(twist, CMD_VEL_TOPIC, "cdr", &none)
            .map_err(bad)?;
        let record = writer
            .add_schema(STATUS_SCHEMA_NAME, "jsonschema", STATUS_SCHEMA.as_bytes())
            .map_err(bad)?;
        let status = writer
            .add_channel(record, STATUS_TOPIC, "json", &none)
            .map_err(bad)?;
        writer.flush().map_err(bad)?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            cmd_vel,
            status,
            sequence: 0,
        })
    }
}

/// A stamp's nanoseconds since the epoch as an MCAP log time (0 before it).
fn log_time(stamp: Stamp) -> u64 {
    u64::try_from(stamp.sec)
        .ok()
        .and_then(|s| s.checked_mul(1_000_000_000))
        .and_then(|ns| ns.checked_add(u64::from(stamp.nanosec)))
        .unwrap_or(0)
}

impl FrameSink for McapSink {
    fn write(&mut self, frame: &FrameResult) -> Result<(), SinkError> {
        let path = self.path.clone();
        let Some(writer) = self.writer.as_mut() else {
            return Err(SinkError::write(&path, "already finished"));
        };
        let record_error = |message: String| SinkError::Record {
            target: path.display().to_string(),
            frame: frame.frame.clone(),
            message,
        };
        let stamp = frame.stamp.unwrap_or_else(|| {
            Stamp::from_duration(
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .unwrap_or_default(),
            )
        });
        let time = log_time(stamp);
        let mut put = |channel_id: u16, data: &[u8]| {
            self.sequence = self.sequence.wrapping_add(1);
            writer
                .write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id,
                        sequence: self.sequence,
                        log_time: time,
                        publish_time: time,
                    },
                    data,
                )
                .map_err(|e| SinkError::write(&path, e))
        };
        if let (FrameStatus::Ok, Some(report)) = (frame.status, &frame.report) {
            let v = &report.law.velocity;
            let sec = i32::try_from(stamp.sec).map_err(|_| {
                record_error(format!(
                    "stamp {} s is beyond builtin_interfaces/Time's int32 seconds",
                    stamp.sec
                ))
            })?;
            let twist = ros2::TwistStamped {
                header: ros2::Header {
                    stamp: ros2::Time {
                        sec,
                        nanosec: stamp.nanosec,
                    },
                    frame_id: frame.frame_id.as_deref().unwrap_or(DEFAULT_FRAME_ID),
                },
                linear: [v[0], v[1], v[2]],
                angular: [v[3], v[4], v[5]],
            };
            let bytes = twist
                .encode()
                .ok_or_else(|| record_error("the frame id is too long for CDR".into()))?;
            put(self.cmd_vel, &bytes)?;
        }
        let record = crate::finite::json_text(&FrameRecord::new(frame), false)
            .map_err(|e| record_error(e.to_string()))?;
        put(self.status, record.as_bytes())?;
        writer.flush().map_err(|e| SinkError::write(&path, e))
    }

    fn finish(&mut self) -> Result<(), SinkError> {
        match self.writer.take() {
            Some(mut writer) => writer
                .finish()
                .map(|_| ())
                .map_err(|e| SinkError::write(&self.path, e)),
            None => Ok(()),
        }
    }

    fn target(&self) -> String {
        self.path.display().to_string()
    }
}

impl Drop for McapSink {
    /// A sink dropped unfinished (an error on the way out) still ends its
    /// file with a summary.
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_times_are_the_stamps_nanoseconds() {
        assert_eq!(
            log_time(Stamp {
                sec: 1_700_000_000,
                nanosec: 5
            }),
            1_700_000_000_000_000_005
        );
        assert_eq!(
            log_time(Stamp {
                sec: -1,
                nanosec: 0
            }),
            0
        );
        assert_eq!(
            log_time(Stamp {
                sec: i64::MAX,
                nanosec: 0
            }),
            0
        );
    }

    #[test]
    fn the_status_schema_is_json_and_lists_every_record_field() {
        let schema: serde_json::Value = serde_json::from_str(STATUS_SCHEMA).unwrap();
        let properties = schema["properties"].as_object().unwrap();
        let record = FrameRecord {
            frame: "0".into(),
            t: Some(1.0),
            status: "ok",
            tags: 1,
            dropped_duplicates: 0,
            dropped_unknown: 0,
            e: Some(vec![0.0]),
            velocity: Some([0.0; 6]),
            s: Some(vec![0.0]),
            theta_u_current_from_desired: Some([0.0; 3]),
            normal_desired: Some([0.0; 3]),
            margin_rad: Some(0.0),
            cond: Some(1.0),
            message: Some(String::new()),
        };
        let fields = serde_json::to_value(&record).unwrap();
        let fields = fields.as_object().unwrap();
        assert_eq!(fields.len(), properties.len());
        for name in fields.keys() {
            assert!(properties.contains_key(name), "{name} is not in the schema");
        }
    }
}
