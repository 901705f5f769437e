//! The few ROS 2 messages vsphere reads and writes, in CDR ([`cdr`]):
//! `sensor_msgs/msg/Image` and `sensor_msgs/msg/CompressedImage` in,
//! `geometry_msgs/msg/TwistStamped` out. Pure: no I/O.
//!
//! Conventions ([`crate::conventions`]): a ROS image's pixel (col, row)
//! is vsphere's pixel (u, v), row 0 at the top, with the same centre
//! convention as the image files the calibration was made from. ROS's
//! optical frame (x right, y down, z forward) is vsphere's camera frame,
//! so the twist is the camera's velocity screw (v, ω) in the camera frame,
//! unchanged; its `frame_id` is the camera's.

pub mod cdr;

use cdr::{CdrError, CdrReader, CdrWriter};

/// `sensor_msgs/msg/Image`'s type name.
pub const IMAGE: &str = "sensor_msgs/msg/Image";
/// `sensor_msgs/msg/CompressedImage`'s type name.
pub const COMPRESSED_IMAGE: &str = "sensor_msgs/msg/CompressedImage";
/// `geometry_msgs/msg/TwistStamped`'s type name.
pub const TWIST_STAMPED: &str = "geometry_msgs/msg/TwistStamped";

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, in [0, 10⁹).
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header<'a> {
    /// The time of the data.
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: &'a str,
}

impl<'a> Header<'a> {
    fn read(r: &mut CdrReader<'a>) -> Result<Self, CdrError> {
        Ok(Self {
            stamp: Time {
                sec: r.i32("header.stamp.sec")?,
                nanosec: r.u32("header.stamp.nanosec")?,
            },
            frame_id: r.string("header.frame_id")?,
        })
    }

    fn write(&self, w: &mut CdrWriter) -> Option<()> {
        w.i32(self.stamp.sec);
        w.u32(self.stamp.nanosec);
        w.string(self.frame_id)
    }
}

/// `sensor_msgs/msg/Image`, borrowing its strings and pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<'a> {
    /// Stamp and camera frame.
    pub header: Header<'a>,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// The pixel layout: `mono8`, `rgb8`, …
    pub encoding: &'a str,
    /// Whether 16-bit pixels are big-endian.
    pub is_bigendian: u8,
    /// Bytes from one row's start to the next's.
    pub step: u32,
    /// The pixels, row after row.
    pub data: &'a [u8],
}

impl<'a> Image<'a> {
    /// Decode a CDR message.
    pub fn decode(message: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(message)?;
        Ok(Self {
            header: Header::read(&mut r)?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            encoding: r.string("encoding")?,
            is_bigendian: r.u8("is_bigendian")?,
            step: r.u32("step")?,
            data: r.bytes("data")?,
        })
    }

    /// Encode as CDR; `None` when a field is too long for CDR.
    pub fn encode(&self) -> Option<Vec<u8>> {
        let mut w = CdrWriter::new();
        self.header.write(&mut w)?;
        w.u32(self.height);
        w.u32(self.width);
        w.string(self.encoding)?;
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes(self.data)?;
        Some(w.finish())
    }
}

/// `sensor_msgs/msg/CompressedImage`, borrowing its bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct CompressedImage<'a> {
    /// Stamp and camera frame.
    pub header: Header<'a>,
    /// `jpeg`, `png`, or image_transport's `"<encoding>; jpeg compressed <encoding>"`.
    pub format: &'a str,
    /// The compressed image.
    pub data: &'a [u8],
}

impl<'a> CompressedImage<'a> {
    /// Decode a CDR message.
    pub fn decode(message: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(message)?;
        Ok(Self {
            header: Header::read(&mut r)?,
            format: r.string("format")?,
            data: r.bytes("data")?,
        })
    }
}

/// `geometry_msgs/msg/TwistStamped`: a velocity screw (m/s, rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct TwistStamped<'a> {
    /// Stamp and the frame the screw is expressed in.
    pub header: Header<'a>,
    /// Linear velocity (x, y, z).
    pub linear: [f64; 3],
    /// Angular velocity (x, y, z).
    pub angular: [f64; 3],
}

impl<'a> TwistStamped<'a> {
    /// Encode as CDR; `None` when the frame id is too long for CDR.
    pub fn encode(&self) -> Option<Vec<u8>> {
        let mut w = CdrWriter::new();
        self.header.write(&mut w)?;
        for x in self.linear.iter().chain(&self.angular) {
            w.f64(*x);
        }
        Some(w.finish())
    }

    /// Decode a CDR message.
    pub fn decode(message: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(message)?;
        let header = Header::read(&mut r)?;
        let mut v = [0.0; 6];
        for (x, field) in v.iter_mut().zip([
            "twist.linear.x",
            "twist.linear.y",
            "twist.linear.z",
            "twist.angular.x",
            "twist.angular.y",
            "twist.angular.z",
        ]) {
            *x = r.f64(field)?;
        }
        Ok(Self {
            header,
            linear: [v[0], v[1], v[2]],
            angular: [v[3], v[4], v[5]],
        })
    }
}

/// The `ros2msg` schema text of `geometry_msgs/msg/TwistStamped`, its
/// dependencies after it, as rosbag2 writes schemas into MCAP.
pub const TWIST_STAMPED_SCHEMA: &str = "\
std_msgs/Header header
geometry_msgs/Twist twist
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Twist
geometry_msgs/Vector3 linear
geometry_msgs/Vector3 angular
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
";

#[cfg(test)]
mod tests {
    use super::*;

    /// A TwistStamped laid out by hand from the CDR rules: 4 + 4 + 4 bytes
    /// of stamp, a 4-byte length and "cam\0", then six f64 from body
    /// offset 16.
    #[test]
    fn twist_stamped_bytes_are_laid_out_as_cdr_says() {
        let twist = TwistStamped {
            header: Header {
                stamp: Time {
                    sec: 12,
                    nanosec: 345,
                },
                frame_id: "cam",
            },
            linear: [1.0, -2.0, 0.5],
            angular: [0.25, 0.0, -1.0],
        };
        let bytes = twist.encode().unwrap();
        let mut expected = vec![0, 1, 0, 0];
        expected.extend_from_slice(&12i32.to_le_bytes());
        expected.extend_from_slice(&345u32.to_le_bytes());
        expected.extend_from_slice(&4u32.to_le_bytes());
        expected.extend_from_slice(b"cam\0");
        for x in [1.0f64, -2.0, 0.5, 0.25, 0.0, -1.0] {
            expected.extend_from_slice(&x.to_le_bytes());
        }
        assert_eq!(bytes, expected);
        assert_eq!(TwistStamped::decode(&bytes).unwrap(), twist);
    }

    #[test]
    fn images_round_trip_and_a_cut_one_names_its_field() {
        let pixels = [1u8, 2, 3, 4, 5, 6];
        let image = Image {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "camera_optical",
            },
            height: 2,
            width: 3,
            encoding: "mono8",
            is_bigendian: 0,
            step: 3,
            data: &pixels,
        };
        let bytes = image.encode().unwrap();
        assert_eq!(Image::decode(&bytes).unwrap(), image);
        let cut = &bytes[..bytes.len() - 1];
        assert!(matches!(
            Image::decode(cut),
            Err(CdrError::Truncated { field: "data", .. })
        ));
        // The same bytes read as a CompressedImage fail cleanly or give
        // borrowed slices, never a panic.
        let _ = CompressedImage::decode(&bytes);
    }
}
