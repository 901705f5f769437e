//! OMG CDR (XCDR1, "plain CDR"), the serialisation ROS 2's DDS layers give
//! messages and that rosbag2 stores in MCAP's `cdr` message encoding.
//!
//! A message is a 4-byte encapsulation header (`00 01`: little-endian,
//! `00 00`: big-endian, then two option bytes) followed by its fields in
//! order. Each primitive is aligned to its own size, counted from the end
//! of the header. A string is a `u32` length that counts its terminating
//! NUL, then the bytes and the NUL; a sequence is a `u32` count, then its
//! elements.
//!
//! The reader trusts no length: every count is checked against the bytes
//! left before anything is sliced or allocated, so a message that claims a
//! 4 GB field is refused at once.

use thiserror::Error;

/// Why a CDR message cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CdrError {
    /// Shorter than the 4-byte encapsulation header.
    #[error("{len} bytes: too short for CDR's 4-byte encapsulation header")]
    NoHeader {
        /// The message's length.
        len: usize,
    },
    /// An encapsulation other than plain CDR.
    #[error(
        "encapsulation {kind:#06x}: only plain CDR (0x0000 big-endian, 0x0001 little-endian) is read"
    )]
    Encapsulation {
        /// The header's first two bytes, big-endian.
        kind: u16,
    },
    /// A field runs past the end of the message.
    #[error("field `{field}` needs {needed} bytes at offset {offset}, but the message has {available} left")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Its offset after the header.
        offset: usize,
        /// The bytes it needs.
        needed: u64,
        /// The bytes left.
        available: usize,
    },
    /// A string without its terminating NUL, or not UTF-8.
    #[error("field `{field}` is not a NUL-terminated UTF-8 string")]
    BadString {
        /// The field.
        field: &'static str,
    },
}

/// Where a message's fields are read from.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// A reader of `message`, header included.
    pub fn new(message: &'a [u8]) -> Result<Self, CdrError> {
        if message.len() < 4 {
            return Err(CdrError::NoHeader { len: message.len() });
        }
        let little_endian = match (message[0], message[1]) {
            (0, 0) => false,
            (0, 1) => true,
            (a, b) => {
                return Err(CdrError::Encapsulation {
                    kind: u16::from_be_bytes([a, b]),
                })
            }
        };
        Ok(Self {
            body: &message[4..],
            pos: 0,
            little_endian,
        })
    }

    /// The next `n` bytes, after aligning to `align`.
    fn take(&mut self, field: &'static str, align: usize, n: u64) -> Result<&'a [u8], CdrError> {
        let start = self.pos.next_multiple_of(align);
        let available = self.body.len().saturating_sub(start);
        let truncated = CdrError::Truncated {
            field,
            offset: start,
            needed: n,
            available,
        };
        let n = usize::try_from(n).map_err(|_| truncated.clone())?;
        if n > available {
            return Err(truncated);
        }
        self.pos = start + n;
        Ok(&self.body[start..start + n])
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let mut bytes = [0; N];
        bytes.copy_from_slice(self.take(field, N, N as u64)?);
        if self.little_endian != cfg!(target_endian = "little") {
            bytes.reverse();
        }
        Ok(bytes)
    }

    /// A `uint8`.
    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(field, 1, 1)?[0])
    }

    /// A `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        self.array(field).map(u32::from_ne_bytes)
    }

    /// An `int32`.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        self.array(field).map(i32::from_ne_bytes)
    }

    /// A `float64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        self.array(field).map(f64::from_ne_bytes)
    }

    /// A `string`, without its NUL.
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let len = self.u32(field)?;
        if len == 0 {
            // Some writers send an empty string as a bare zero length.
            return Ok("");
        }
        let bytes = self.take(field, 1, u64::from(len))?;
        match bytes.split_last() {
            Some((0, text)) => std::str::from_utf8(text).map_err(|_| CdrError::BadString { field }),
            _ => Err(CdrError::BadString { field }),
        }
    }

    /// A `uint8[]` (or `byte[]`), borrowed.
    pub fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], CdrError> {
        let len = self.u32(field)?;
        self.take(field, 1, u64::from(len))
    }
}

/// A message being written, little-endian.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buffer: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// An empty little-endian message: its header alone.
    pub fn new() -> Self {
        Self {
            buffer: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, n: usize) {
        let body = self.buffer.len() - 4;
        self.buffer.resize(4 + body.next_multiple_of(n), 0);
    }

    /// A `uint8`.
    pub fn u8(&mut self, value: u8) {
        self.buffer.push(value);
    }

    /// A `uint32`.
    pub fn u32(&mut self, value: u32) {
        self.align(4);
        self.buffer.extend_from_slice(&value.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, value: i32) {
        self.align(4);
        self.buffer.extend_from_slice(&value.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, value: f64) {
        self.align(8);
        self.buffer.extend_from_slice(&value.to_le_bytes());
    }

    /// A `string`; `None` when it is longer than CDR's `u32` length allows.
    pub fn string(&mut self, value: &str) -> Option<()> {
        self.u32(u32::try_from(value.len() + 1).ok()?);
        self.buffer.extend_from_slice(value.as_bytes());
        self.buffer.push(0);
        Some(())
    }

    /// A `uint8[]`; `None` when it is longer than a `u32` count allows.
    pub fn bytes(&mut self, value: &[u8]) -> Option<()> {
        self.u32(u32::try_from(value.len()).ok()?);
        self.buffer.extend_from_slice(value);
        Some(())
    }

    /// The message, header included.
    pub fn finish(self) -> Vec<u8> {
        self.buffer
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_aligned_from_the_end_of_the_header() {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.5);
        w.string("ab").unwrap();
        w.u8(1);
        w.u32(0xdead_beef);
        let bytes = w.finish();
        // u8 at 0, f64 at 8, string length at 16, "ab\0" at 20..23, u8 at 23, u32 at 24.
        assert_eq!(bytes.len(), 4 + 28);
        assert_eq!(&bytes[4..5], &[7]);
        assert_eq!(&bytes[12..20], &1.5f64.to_le_bytes());
        assert_eq!(&bytes[20..24], &3u32.to_le_bytes());
        assert_eq!(&bytes[24..27], b"ab\0");
        assert_eq!(&bytes[28..32], &0xdead_beefu32.to_le_bytes());
        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.5);
        assert_eq!(r.string("c").unwrap(), "ab");
        assert_eq!(r.u8("d").unwrap(), 1);
        assert_eq!(r.u32("e").unwrap(), 0xdead_beef);
        assert!(matches!(
            r.u8("f"),
            Err(CdrError::Truncated { field: "f", .. })
        ));
    }

    #[test]
    fn big_endian_messages_read_the_same_values() {
        let mut bytes = vec![0, 0, 0, 0];
        bytes.extend_from_slice(&(-3i32).to_be_bytes());
        bytes.extend_from_slice(&[0; 4]);
        bytes.extend_from_slice(&2.25f64.to_be_bytes());
        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!(r.i32("sec").unwrap(), -3);
        assert_eq!(r.f64("x").unwrap(), 2.25);
    }

    #[test]
    fn lengths_beyond_the_message_are_refused_before_reading() {
        let mut bytes = vec![0, 1, 0, 0];
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        bytes.extend_from_slice(b"short");
        let err = CdrReader::new(&bytes).unwrap().bytes("data").unwrap_err();
        assert_eq!(
            err,
            CdrError::Truncated {
                field: "data",
                offset: 4,
                needed: u64::from(u32::MAX),
                available: 5
            }
        );
        assert!(matches!(
            CdrReader::new(&[0, 1]),
            Err(CdrError::NoHeader { len: 2 })
        ));
        assert!(matches!(
            CdrReader::new(&[0, 2, 0, 0]),
            Err(CdrError::Encapsulation { kind: 2 })
        ));
        let mut no_nul = vec![0, 1, 0, 0, 2, 0, 0, 0];
        no_nul.extend_from_slice(b"ab");
        assert!(matches!(
            CdrReader::new(&no_nul).unwrap().string("s"),
            Err(CdrError::BadString { field: "s" })
        ));
    }
}
