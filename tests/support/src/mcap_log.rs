//! Writes MCAP logs for the replay tests with the `mcap` crate: JSON messages, and ROS 2 CDR
//! `sensor_msgs/msg/JointState` and `std_msgs/msg/Float64` messages encoded here, by a second
//! implementation of CDR independent of `lda-runtime`'s decoder (the round trips test both).
//!
//! Each topic's schema and channel is registered once, at its first message: JSON topics with
//! schema encoding `jsonschema` and message encoding `json`, CDR topics with schema encoding
//! `ros2msg` and message encoding `cdr`. A message's publish time is its log time minus the
//! lag set with [`McapLog::publish_lag`] (0 by default). Errors panic: this is a test utility.
#![allow(dead_code)]

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use mcap::{WriteOptions, Writer};

/// The `ros2msg` text of `sensor_msgs/msg/JointState` (with its dependencies, as rosbag2
/// writes it).
const JOINT_STATE_MSG: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\n\
float64[] velocity\nfloat64[] effort\n\
================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// An MCAP file being written.
pub struct McapLog {
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    channels: HashMap<String, u16>,
    sequence: u32,
    lag: u64,
}

impl McapLog {
    /// Creates `path`: lz4-compressed chunks, with a summary (the crate's defaults otherwise).
    pub fn create(path: &Path) -> McapLog {
        McapLog::create_with(
            path,
            WriteOptions::new().compression(Some(mcap::Compression::Lz4)),
        )
    }

    /// Creates `path` with the given writer options (e.g. no summary, no chunks).
    pub fn create_with(path: &Path, options: WriteOptions) -> McapLog {
        let file = File::create(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let writer = options
            .create(BufWriter::new(file))
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        McapLog {
            path: path.to_path_buf(),
            writer,
            channels: HashMap::new(),
            sequence: 0,
            lag: 0,
        }
    }

    /// Makes the publish time of the next messages their log time minus `ns`.
    pub fn publish_lag(&mut self, ns: u64) -> &mut McapLog {
        self.lag = ns;
        self
    }

    /// A JSON message: a flat object of numbers (non-finite ones as `null`).
    pub fn json(&mut self, topic: &str, log_time_ns: u64, fields: &[(&str, f64)]) -> &mut McapLog {
        let mut text = String::from("{");
        for (i, (name, value)) in fields.iter().enumerate() {
            if i > 0 {
                text.push(',');
            }
            let name = serde_json::to_string(name).unwrap_or_else(|e| panic!("{e}"));
            // `{:?}` writes the shortest text that reads back to the same f64.
            let value = if value.is_finite() {
                format!("{value:?}")
            } else {
                "null".to_owned()
            };
            text.push_str(&format!("{name}:{value}"));
        }
        text.push('}');
        self.json_text(topic, log_time_ns, &text)
    }

    /// A JSON message of any text (nested objects, arrays, a malformed document…).
    pub fn json_text(&mut self, topic: &str, log_time_ns: u64, text: &str) -> &mut McapLog {
        let channel = self.channel(
            topic,
            "Object",
            "jsonschema",
            "json",
            br#"{"type":"object"}"#,
        );
        self.write(channel, log_time_ns, text.as_bytes())
    }

    /// A `sensor_msgs/msg/JointState`, CDR little-endian.
    #[allow(clippy::too_many_arguments)]
    pub fn joint_state(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        stamp: (i32, u32),
        names: &[&str],
        position: &[f64],
        velocity: &[f64],
        effort: &[f64],
    ) -> &mut McapLog {
        let mut cdr = Cdr::new();
        cdr.i32(stamp.0);
        cdr.u32(stamp.1);
        cdr.string("base_link");
        cdr.u32(len(names.len()));
        for name in names {
            cdr.string(name);
        }
        for values in [position, velocity, effort] {
            cdr.doubles(values);
        }
        self.cdr(
            topic,
            "sensor_msgs/msg/JointState",
            JOINT_STATE_MSG,
            log_time_ns,
            &cdr.0,
        )
    }

    /// A `std_msgs/msg/Float64`, CDR little-endian.
    pub fn float64(&mut self, topic: &str, log_time_ns: u64, data: f64) -> &mut McapLog {
        let mut cdr = Cdr::new();
        cdr.double(data);
        self.cdr(
            topic,
            "std_msgs/msg/Float64",
            "float64 data\n",
            log_time_ns,
            &cdr.0,
        )
    }

    /// A CDR message of any bytes (a truncated one…) on a topic of schema `schema`.
    pub fn cdr(
        &mut self,
        topic: &str,
        schema: &str,
        text: &str,
        log_time_ns: u64,
        bytes: &[u8],
    ) -> &mut McapLog {
        let channel = self.channel(topic, schema, "ros2msg", "cdr", text.as_bytes());
        self.write(channel, log_time_ns, bytes)
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) {
        let path = self.path.clone();
        let fail = |e: &dyn std::fmt::Display| panic!("{}: {e}", path.display());
        self.writer
            .finish()
            .map(|_| ())
            .unwrap_or_else(|e| fail(&e));
        let mut file = self.writer.into_inner();
        file.flush().unwrap_or_else(|e| fail(&e));
    }

    fn channel(
        &mut self,
        topic: &str,
        schema: &str,
        schema_encoding: &str,
        message_encoding: &str,
        data: &[u8],
    ) -> u16 {
        if let Some(&id) = self.channels.get(topic) {
            return id;
        }
        let path = &self.path;
        let schema_id = self
            .writer
            .add_schema(schema, schema_encoding, data)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let id = self
            .writer
            .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        self.channels.insert(topic.to_owned(), id);
        id
    }

    fn write(&mut self, channel_id: u16, log_time: u64, data: &[u8]) -> &mut McapLog {
        self.sequence += 1;
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time.saturating_sub(self.lag),
        };
        let path = &self.path;
        self.writer
            .write_to_known_channel(&header, data)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        self
    }
}

fn len(n: usize) -> u32 {
    u32::try_from(n).unwrap_or_else(|e| panic!("{e}"))
}

/// A little-endian CDR message: the encapsulation header, then primitives aligned to their
/// size from the byte after it.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Cdr {
        Cdr(vec![0x00, 0x01, 0x00, 0x00])
    }

    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn double(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn string(&mut self, s: &str) {
        self.u32(len(s.len() + 1));
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }

    /// A sequence of doubles (an empty one has no padding).
    fn doubles(&mut self, values: &[f64]) {
        self.u32(len(values.len()));
        for &v in values {
            self.double(v);
        }
    }
}

/// A record of an MCAP file, as [`records`] finds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordAt {
    /// Byte offset of its opcode.
    pub offset: usize,
    /// Its opcode.
    pub opcode: u8,
    /// The length its header claims.
    pub len: u64,
    /// For a chunk: the offset of its records and their (stored) length.
    pub chunk_records: Option<(usize, usize)>,
}

/// The top-level records of a whole MCAP file (after the 8-byte magic, up to the footer),
/// walked from the file format's specification: opcode (1 byte), length (u64 LE), body; a
/// chunk's body is start and end times, uncompressed size (u64 each), CRC (u32), compression
/// name (u32 length, bytes), records length (u64), records. Panics on a malformed file.
pub fn records(bytes: &[u8]) -> Vec<RecordAt> {
    let u64_at = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() - 8 {
        let (opcode, len) = (bytes[at], u64_at(at + 1));
        let body = at + 9;
        let chunk_records = (opcode == 0x06).then(|| {
            let name_len =
                u32::from_le_bytes(bytes[body + 28..body + 32].try_into().expect("4 bytes"));
            let records_len_at = body + 32 + name_len as usize;
            (records_len_at + 8, u64_at(records_len_at) as usize)
        });
        out.push(RecordAt {
            offset: at,
            opcode,
            len,
            chunk_records,
        });
        if opcode == 0x02 {
            break;
        }
        at = body + len as usize;
    }
    out
}
