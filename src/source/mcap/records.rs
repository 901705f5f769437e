//! The four MCAP records the recording source needs, parsed here rather
//! than by the `mcap` crate, whose parser reserves a string's claimed
//! length before checking it against the record (a Schema record claiming
//! a 1.5 GB name made it allocate 1.5 GB: found by the `mcap_frames`
//! fuzzer). Every length here is checked against the bytes left first.
//!
//! Layouts (MCAP specification, little-endian; a String is a u32 length
//! and UTF-8 bytes, Bytes the same with raw bytes, a Map a u32 length in
//! bytes and its entries):
//! - Schema (0x03): id u16, name String, encoding String, data Bytes;
//! - Channel (0x04): id u16, schema_id u16, topic String, message_encoding
//!   String, metadata Map<String, String>;
//! - Message (0x05): channel_id u16, sequence u32, log_time u64,
//!   publish_time u64, data (the rest);
//! - Statistics (0x0B): message_count u64, schema_count u16, channel_count
//!   u32, attachment_count u32, metadata_count u32, chunk_count u32,
//!   message_start_time u64, message_end_time u64, channel_message_counts
//!   Map<u16, u64>.

use std::collections::BTreeMap;

/// The opcodes parsed here.
pub const SCHEMA: u8 = 0x03;
/// See [`SCHEMA`].
pub const CHANNEL: u8 = 0x04;
/// See [`SCHEMA`].
pub const MESSAGE: u8 = 0x05;
/// See [`SCHEMA`].
pub const STATISTICS: u8 = 0x0B;

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let left = self.data.len() - self.pos;
        if n > left {
            return Err(format!(
                "{what}: {n} bytes claimed, {left} left in the record"
            ));
        }
        self.pos += n;
        Ok(&self.data[self.pos - n..self.pos])
    }
    fn u16(&mut self, what: &str) -> Result<u16, String> {
        Ok(u16::from_le_bytes(
            self.take(2, what)?.try_into().unwrap_or_default(),
        ))
    }
    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4, what)?.try_into().unwrap_or_default(),
        ))
    }
    fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8, what)?.try_into().unwrap_or_default(),
        ))
    }
    fn bytes(&mut self, what: &str) -> Result<&'a [u8], String> {
        let n = self.u32(what)? as usize;
        self.take(n, what)
    }
    fn string(&mut self, what: &str) -> Result<&'a str, String> {
        std::str::from_utf8(self.bytes(what)?).map_err(|_| format!("{what}: not UTF-8"))
    }
    fn rest(&mut self) -> &'a [u8] {
        let rest = &self.data[self.pos..];
        self.pos = self.data.len();
        rest
    }
}

/// A Schema record: its id and name (the message type).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    /// Its id.
    pub id: u16,
    /// The message type, such as `sensor_msgs/msg/Image`.
    pub name: String,
}

/// Parse a Schema record's body.
pub fn schema(data: &[u8]) -> Result<Schema, String> {
    let mut c = Cursor { data, pos: 0 };
    let id = c.u16("schema id")?;
    let name = c.string("schema name")?.to_string();
    c.string("schema encoding")?;
    c.bytes("schema data")?;
    Ok(Schema { id, name })
}

/// A Channel record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// Its id.
    pub id: u16,
    /// Its schema's id (0: none).
    pub schema_id: u16,
    /// The topic.
    pub topic: String,
    /// How its messages are encoded (`cdr`).
    pub message_encoding: String,
}

/// Parse a Channel record's body.
pub fn channel(data: &[u8]) -> Result<Channel, String> {
    let mut c = Cursor { data, pos: 0 };
    let id = c.u16("channel id")?;
    let schema_id = c.u16("channel schema id")?;
    let topic = c.string("channel topic")?.to_string();
    let message_encoding = c.string("channel message encoding")?.to_string();
    c.bytes("channel metadata")?;
    Ok(Channel {
        id,
        schema_id,
        topic,
        message_encoding,
    })
}

/// A Message record, borrowing its data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message<'a> {
    /// Its channel's id.
    pub channel_id: u16,
    /// The serialised message.
    pub data: &'a [u8],
}

/// Parse a Message record's body.
pub fn message(data: &[u8]) -> Result<Message<'_>, String> {
    let mut c = Cursor { data, pos: 0 };
    let channel_id = c.u16("message channel id")?;
    c.u32("message sequence")?;
    c.u64("message log time")?;
    c.u64("message publish time")?;
    Ok(Message {
        channel_id,
        data: c.rest(),
    })
}

/// A Statistics record's message count per channel id.
pub fn channel_message_counts(data: &[u8]) -> Result<BTreeMap<u16, u64>, String> {
    let mut c = Cursor { data, pos: 0 };
    c.take(8 + 2 + 4 * 4 + 8 + 8, "statistics counts")?;
    let map = c.bytes("statistics channel message counts")?;
    if map.len() % 10 != 0 {
        return Err(format!(
            "statistics channel message counts: {} bytes is not a whole number of (u16, u64) entries",
            map.len()
        ));
    }
    let mut counts = BTreeMap::new();
    for entry in map.chunks_exact(10) {
        let id = u16::from_le_bytes([entry[0], entry[1]]);
        let mut n = [0; 8];
        n.copy_from_slice(&entry[2..]);
        counts.insert(id, u64::from_le_bytes(n));
    }
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        [&(s.len() as u32).to_le_bytes()[..], s.as_bytes()].concat()
    }

    #[test]
    fn records_parse_and_overlong_lengths_are_refused() {
        let body = [
            &3u16.to_le_bytes()[..],
            &string("sensor_msgs/msg/Image"),
            &string("ros2msg"),
            &string("x"),
        ]
        .concat();
        assert_eq!(
            schema(&body).unwrap(),
            Schema {
                id: 3,
                name: "sensor_msgs/msg/Image".into()
            }
        );
        // A name claiming 1.5 GB in a record of a few bytes.
        let lying = [
            &3u16.to_le_bytes()[..],
            &1_530_426_478u32.to_le_bytes(),
            b"abc",
        ]
        .concat();
        let err = schema(&lying).unwrap_err();
        assert!(err.contains("1530426478 bytes claimed, 3 left"), "{err}");
        let body = [
            &1u16.to_le_bytes()[..],
            &3u16.to_le_bytes(),
            &string("/cam"),
            &string("cdr"),
            &0u32.to_le_bytes(),
        ]
        .concat();
        let c = channel(&body).unwrap();
        assert_eq!(
            (
                c.id,
                c.schema_id,
                c.topic.as_str(),
                c.message_encoding.as_str()
            ),
            (1, 3, "/cam", "cdr")
        );
        let body = [&7u16.to_le_bytes()[..], &[0; 20], b"payload"].concat();
        assert_eq!(
            message(&body).unwrap(),
            Message {
                channel_id: 7,
                data: b"payload"
            }
        );
        assert!(message(&body[..10]).is_err());
        let stats = [
            &[0u8; 42][..],
            &20u32.to_le_bytes(),
            &1u16.to_le_bytes(),
            &5u64.to_le_bytes(),
            &2u16.to_le_bytes(),
            &9u64.to_le_bytes(),
        ]
        .concat();
        assert_eq!(
            channel_message_counts(&stats).unwrap(),
            BTreeMap::from([(1, 5), (2, 9)])
        );
    }
}
