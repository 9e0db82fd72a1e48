//! MCAP storage (`.mcap`, rosbag2's default since ROS 2 Iron): records streamed from the file
//! through the `mcap` crate's sans-io reader, chunks decompressed (zstd, lz4 or none) and their
//! CRCs checked, every record no longer than [`RECORD_LIMIT`] — memory stays bounded whatever
//! the file declares. Message records are sliced here without copying; only the messages of
//! wanted topics reach the [`Sink`].

use super::Sink;
use crate::error::{Error, Result};
use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// Largest record (and decompressed chunk) accepted, bytes.
pub const RECORD_LIMIT: usize = 256 << 20;

/// A one-line description of an MCAP reading error.
fn describe(e: McapError) -> String {
    match e {
        McapError::UnsupportedCompression(c) => {
            format!("chunk compression '{c}' is not supported (zstd, lz4 and uncompressed chunks are)")
        }
        McapError::BadMagic => "not an MCAP file (its magic bytes are wrong)".into(),
        McapError::UnexpectedEof | McapError::UnexpectedEoc => {
            "truncated: the file ends inside a record (an interrupted recording?)".into()
        }
        McapError::BadChunkCrc { saved, calculated } => {
            format!("a chunk is corrupt (CRC {calculated:08x}, the file says {saved:08x})")
        }
        McapError::ChunkTooLarge(n) | McapError::ChunkBufferTooLarge(n) | McapError::RecordTooLarge { len: n, .. } => {
            format!("a record of {n} bytes, above the limit of {RECORD_LIMIT} bytes (a corrupt file?)")
        }
        e => format!("corrupt MCAP data: {}", e.to_string().lines().next().unwrap_or_default()),
    }
}

/// The fields of a Channel record this reader uses.
struct Channel<'a> {
    id: u16,
    schema_id: u16,
    topic: &'a str,
    encoding: &'a str,
}

/// Fields read from the front of a record's bytes, each length prefix checked against the bytes
/// left before anything is taken (the `mcap` crate's record parser allocates a string's declared
/// length first, so a crafted prefix aborts the process; these records are parsed here).
struct Fields<'a> {
    data: &'a [u8],
    what: &'static str,
}

impl<'a> Fields<'a> {
    fn take(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
        if n > self.data.len() {
            return Err(format!("corrupt MCAP data: a {} record shorter than its fields", self.what));
        }
        let (head, rest) = self.data.split_at(n);
        self.data = rest;
        Ok(head)
    }
    fn u16(&mut self) -> std::result::Result<u16, String> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn string(&mut self) -> std::result::Result<&'a str, String> {
        let b = self.take(4)?;
        let len = u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize;
        let what = self.what;
        std::str::from_utf8(self.take(len)?)
            .map_err(|_| format!("corrupt MCAP data: a {what} record's string is not UTF-8"))
    }
}

/// A Schema record's id and name (the message type).
fn schema(data: &[u8]) -> std::result::Result<(u16, &str), String> {
    let mut f = Fields { data, what: "schema" };
    Ok((f.u16()?, f.string()?))
}

/// A Channel record's id, schema id, topic and message encoding.
fn channel(data: &[u8]) -> std::result::Result<Channel<'_>, String> {
    let mut f = Fields { data, what: "channel" };
    Ok(Channel { id: f.u16()?, schema_id: f.u16()?, topic: f.string()?, encoding: f.string()? })
}

/// Reads every record of the MCAP file `path`, telling `sink` about each channel (topic) and
/// each message of the channels it wants.
pub fn read(path: &Path, sink: &mut dyn Sink) -> Result<()> {
    let mut file = crate::data::input::open(path)?;
    let bad = |e: McapError| Error::parse(path, None, describe(e));
    let opts = LinearReaderOptions::default().with_validate_chunk_crcs(true).with_record_length_limit(RECORD_LIMIT);
    let mut reader = LinearReader::new_with_options(opts);
    let mut schemas: HashMap<u16, String> = HashMap::new();
    // channel id → the sink's topic number, when its messages are wanted
    let mut channels: HashMap<u16, Option<usize>> = HashMap::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(bad)? {
            LinearReadEvent::ReadRequest(n) => {
                let got = file.read(reader.insert(n)).map_err(|e| Error::io(path, e))?;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { opcode: op::MESSAGE, data } => {
                if data.len() < 22 {
                    return Err(Error::parse(
                        path,
                        None,
                        "corrupt MCAP data: a message record shorter than its header",
                    ));
                }
                let channel = u16::from_le_bytes([data[0], data[1]]);
                let log_time = u64::from_le_bytes(data[6..14].try_into().expect("8 bytes"));
                match channels.get(&channel) {
                    Some(Some(topic)) => sink.message(*topic, log_time, &data[22..])?,
                    Some(None) => {}
                    None => {
                        return Err(Error::parse(
                            path,
                            None,
                            format!(
                                "corrupt MCAP data: a message on channel {channel}, which no channel record declares"
                            ),
                        ))
                    }
                }
            }
            LinearReadEvent::Record { opcode: op::SCHEMA, data } => {
                let (id, name) = schema(data).map_err(|e| Error::parse(path, None, e))?;
                schemas.insert(id, name.to_string());
            }
            LinearReadEvent::Record { opcode: op::CHANNEL, data } => {
                let c = channel(data).map_err(|e| Error::parse(path, None, e))?;
                if channels.contains_key(&c.id) {
                    continue; // channels may be repeated (in the summary, in every chunk)
                }
                let type_name = if c.schema_id == 0 { "" } else { schemas.get(&c.schema_id).map_or("", |s| s) };
                let wanted = sink.topic(c.topic, type_name, c.encoding)?;
                channels.insert(c.id, wanted);
            }
            LinearReadEvent::Record { .. } => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Channel record's bytes: id, schema id, topic, encoding, an empty metadata map.
    fn channel_record(topic_len: u32, topic: &[u8]) -> Vec<u8> {
        let mut b = vec![3, 0, 1, 0];
        b.extend(topic_len.to_le_bytes());
        b.extend(topic);
        b.extend(3u32.to_le_bytes());
        b.extend(b"cdr");
        b.extend(0u32.to_le_bytes());
        b
    }

    #[test]
    fn records_are_read_within_their_bytes() {
        let ok = channel_record(13, b"/joint_states");
        let c = channel(&ok).unwrap();
        assert_eq!((c.id, c.schema_id, c.topic, c.encoding), (3, 1, "/joint_states", "cdr"));
        // a declared length past the record (the crate's parser allocated it first: 4 GiB)
        let e = channel(&channel_record(u32::MAX, b"/joint_states")).err().unwrap();
        assert!(e.contains("shorter than its fields"), "{e}");
        assert!(channel(&ok[..3]).is_err() && schema(&[1]).is_err());
        let e = channel(&channel_record(2, b"\xff\xfe")).err().unwrap();
        assert!(e.contains("UTF-8"), "{e}");
        let mut s = vec![7, 0];
        s.extend(26u32.to_le_bytes());
        s.extend(b"sensor_msgs/msg/JointState");
        assert_eq!(schema(&s).unwrap(), (7, "sensor_msgs/msg/JointState"));
    }
}
