//! MCAP logs (ROS 2, Foxglove) as tables: [`McapSource`] streams the file message by message
//! (the `mcap` crate's linear reader over a buffered file, never the whole file in memory)
//! and turns the messages of the wanted topics into rows of numbers.
//!
//! # Columns
//!
//! A column is named `<topic>.<field>`. Its topic is the longest topic of the file's summary
//! that the name starts with, followed by a `.`; in a file without a summary, the name up to
//! its first `.` (ROS topic names have none). The fields:
//!
//! - **Every topic**: `<topic>.log_time` and `<topic>.publish_time`, the message's times in
//!   seconds: for `ns` the `u64` nanoseconds, `(ns / 10⁹) as f64 + (ns % 10⁹) as f64 / 1e9`
//!   (integer division and remainder, so that whole seconds stay exact).
//!   These two names are always the record's times, even if a message has a field so named.
//! - **JSON messages** (`message_encoding` `json`): any number by its path, object keys
//!   joined by `.` and array elements as `[i]`: `/servo.a_g`, `/imu.linear_acceleration.z`,
//!   `/arr.values[2]`; booleans as 0 and 1. A path that names an object with numeric `sec`
//!   and `nanosec` (or `nsec`) members is that time in seconds, `sec + nanosec / 1e9`
//!   (`/joints.header.stamp`, Foxglove's `timestamp`). `<topic>.position.<joint>`,
//!   `.velocity.<joint>` and `.effort.<joint>`, where the message has no such path, are the
//!   element of that array at the index of `<joint>` in the message's `name` array (JSON
//!   `JointState`). Numbers are read from their text exactly (correctly rounded).
//! - **ROS 2 CDR messages** (`message_encoding` `cdr`):
//!   - `sensor_msgs/msg/JointState`: `<topic>.header.stamp` (`sec as f64 + nanosec as f64 / 1e9`),
//!     `.header.stamp.sec`, `.header.stamp.nanosec`; `.position.<joint>`,
//!     `.velocity.<joint>`, `.effort.<joint>` by joint name (the index of the name in
//!     `name`; a joint name may contain dots), and `.position[<i>]`, `.velocity[<i>]`,
//!     `.effort[<i>]` by index;
//!   - `std_msgs/msg/Float64`: `<topic>.data`.
//! - Messages of any other encoding or schema give only the two time columns.
//!
//! # Rows
//!
//! The **clock topic** is the topic of the first wanted column: there is one row per message
//! of the clock topic, at its log time. The clock topic's columns come from that message; the
//! columns of every other topic hold the value of that topic's latest message at or before
//! the row's log time (zero-order hold). Messages are taken in file order, and a message whose
//! log time equals the row's counts as before it even where it comes later in the file: a
//! row is emitted once a message with a later log time (of any topic) or the end of the file
//! has been read, or at the next clock message (two clock messages at the same log time make
//! two rows, the first holding what was read before the second). A message whose log time is
//! before a row already emitted (a file not in log-time order) updates the held values for
//! the rows after it.
//!
//! Rows are **skipped** until every wanted topic has had a message: a held value never
//! comes from nothing. [`Source::row`] counts the clock topic's messages from 1, the skipped
//! ones included, so a row number is the clock message's number in the file.
//!
//! # Errors
//!
//! - A wanted column whose topic is not in the file: [`SourceError::MissingColumn`] (with
//!   the file's topics), at [`McapSource::open`] when the file has a summary, otherwise at the
//!   end of the file. A CDR column that is not one of its schema's fields, and a data column
//!   of a topic whose messages are not decoded, are refused at open (or at the topic's first
//!   message, without a summary).
//! - A field absent from a message (or null, or not a number; a joint not in `name`; an index
//!   past the array's end): [`SourceError::Value`] naming the column, the message (its number
//!   among its topic's messages, from 1) and its log time, at the row of that message (for
//!   the clock topic) or of the first row that would hold it (for another topic).
//! - A message that does not decode (a malformed JSON document or CDR message), a malformed
//!   file, or chunks compressed with zstd in a build without the cargo feature `zstd`:
//!   [`SourceError::Format`].
//!
//! [`Source::fraction`] is the bytes read over the file's size. Memory: the reader holds at
//! most one chunk's records (writers default to 1 MiB chunks) and one message, whatever the
//! file's size; a record over 1 GiB is refused.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{McapError, Message};

use super::cdr::{self, JointState};
use super::source::{listed, Source, SourceError};

/// The largest record read (a corrupt length must not allocate without bound).
const RECORD_LIMIT: usize = 1 << 30;

/// The schema names of the decoded CDR messages.
const JOINT_STATE: [&str; 2] = ["sensor_msgs/msg/JointState", "sensor_msgs/JointState"];
const FLOAT64: [&str; 2] = ["std_msgs/msg/Float64", "std_msgs/Float64"];

/// An MCAP file read as a table (see the [module docs](self)).
pub struct McapSource {
    path: PathBuf,
    columns: Vec<String>,
    messages: mcap::io::MessageReader<BufReader<Counted>>,
    /// Bytes read from the file so far, and its size.
    read: Arc<AtomicU64>,
    size: u64,
    /// The wanted topics; the first is the clock topic.
    topics: Vec<Topic>,
    slots: Slots,
    /// Each channel's decoding (`None`: a topic not wanted).
    routes: HashMap<u16, Option<Route>>,
    /// The file's topics seen so far (from the summary, then the messages), described.
    file_topics: BTreeMap<String, String>,
    scratch: Scratch,
    /// The clock row waiting for the messages at its log time: (log time, clock number).
    pending: Option<(u64, u64)>,
    /// A message read to know that the pending row was complete, to apply next.
    stash: Option<Message<'static>>,
    clocks: u64,
    row: u64,
    done: bool,
}

/// Each column's (topic, field): indices in `McapSource::topics` and `Topic::fields`.
type Slots = Vec<(usize, usize)>;

/// A wanted topic: the fields asked of it, and their latest values.
struct Topic {
    name: String,
    fields: Vec<String>,
    values: Vec<f64>,
    messages: u64,
}

/// How a channel's messages are decoded.
struct Route {
    topic: usize,
    kind: Kind,
    fields: Vec<Field>,
}

enum Kind {
    Json(JsonPlan),
    JointState,
    Float64,
    /// Not decoded: only the time fields.
    Opaque,
}

/// A field of a topic, resolved for its channel's encoding.
enum Field {
    LogTime,
    PublishTime,
    Json(JsonField),
    Joint(JointField),
    Data,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Array {
    Position,
    Velocity,
    Effort,
}

impl Array {
    const ALL: [Array; 3] = [Array::Position, Array::Velocity, Array::Effort];

    fn name(self) -> &'static str {
        match self {
            Array::Position => "position",
            Array::Velocity => "velocity",
            Array::Effort => "effort",
        }
    }

    fn of(self, js: &JointState) -> &[f64] {
        match self {
            Array::Position => &js.position,
            Array::Velocity => &js.velocity,
            Array::Effort => &js.effort,
        }
    }
}

/// A `JointState` field.
#[derive(Debug, Clone, PartialEq)]
enum JointField {
    Stamp,
    Sec,
    Nanosec,
    Index(Array, usize),
    Name(Array, String),
}

/// A JSON field: the capture of its path, of its `sec`/`nanosec`/`nsec` members, and the
/// joint it names (`position.<joint>`), if any.
struct JsonField {
    slot: usize,
    stamp: [usize; 3],
    joint: Option<(Array, String)>,
}

/// The paths a JSON channel captures.
struct JsonPlan {
    paths: HashMap<String, usize>,
    /// Whether `name` and which arrays are captured (for fields by joint name).
    names: bool,
    arrays: [bool; 3],
}

/// The reusable buffers of decoding.
#[derive(Default)]
struct Scratch {
    joint: JointState,
    captures: Vec<Capture>,
    names: Vec<(usize, String)>,
    arrays: [Vec<(usize, Capture)>; 3],
    float: f64,
}

/// A JSON leaf captured at a wanted path.
#[derive(Debug, Clone, PartialEq)]
enum Capture {
    Absent,
    Number(f64),
    Null,
    /// Not a number: its text (shortened).
    Text(String),
}

/// Why a message could not be decoded.
enum DecodeError {
    /// The message is malformed.
    Message(String),
    /// A field has no value: (field, why).
    Field(usize, String),
}

/// Why a channel cannot serve its topic's fields.
enum RouteError {
    Undecodable(String),
    UnknownField { field: String, available: String },
}

/// A channel: from the summary, or from the first message on it.
struct ChannelInfo {
    id: u16,
    topic: String,
    encoding: String,
    schema: Option<String>,
}

impl ChannelInfo {
    fn of(channel: &mcap::Channel<'_>) -> ChannelInfo {
        ChannelInfo {
            id: channel.id,
            topic: channel.topic.clone(),
            encoding: channel.message_encoding.clone(),
            schema: channel.schema.as_ref().map(|s| s.name.clone()),
        }
    }

    fn describe(&self) -> String {
        match &self.schema {
            Some(s) if !s.is_empty() => format!("{}.* ({} {s})", self.topic, self.encoding),
            _ => format!("{}.* ({})", self.topic, self.encoding),
        }
    }
}

/// The file, counting the bytes read from it (for [`Source::fraction`]).
struct Counted {
    file: File,
    read: Arc<AtomicU64>,
}

impl Read for Counted {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.file.read(buf)?;
        self.read.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

impl McapSource {
    /// Opens `path` for the columns `wanted` (in that order; the first one's topic is the
    /// clock topic).
    ///
    /// # Errors
    /// The file cannot be read or is not MCAP; with a summary, a wanted topic is not in the
    /// file or a column is not a field of its topic's messages ([`SourceError`]).
    pub fn open(path: &Path, wanted: &[String]) -> Result<McapSource, SourceError> {
        let io = |source| SourceError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = File::open(path).map_err(io)?;
        let size = file.metadata().map_err(io)?.len();
        check_magic(path, &mut file)?;
        let summary = summary_channels(&mut file, size);
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        let known: Option<Vec<&str>> = summary
            .as_ref()
            .map(|s| s.iter().map(|c| c.topic.as_str()).collect());
        let (topics, slots) = plan_topics(path, wanted, known.as_deref())?;
        let read = Arc::new(AtomicU64::new(0));
        let counted = Counted {
            file,
            read: Arc::clone(&read),
        };
        let options = LinearReaderOptions::default().with_record_length_limit(RECORD_LIMIT);
        let mut source = McapSource {
            path: path.to_path_buf(),
            columns: wanted.to_vec(),
            messages: mcap::io::MessageReader::new_with_options(
                BufReader::with_capacity(1 << 16, counted),
                options,
            ),
            read,
            size,
            topics,
            slots,
            routes: HashMap::new(),
            file_topics: BTreeMap::new(),
            scratch: Scratch::default(),
            pending: None,
            stash: None,
            clocks: 0,
            row: 0,
            done: false,
        };
        if let Some(channels) = summary {
            source.check_summary(&channels)?;
        }
        Ok(source)
    }

    /// Routes the summary's channels, so that a missing topic or an unknown field is an error
    /// before the first row.
    fn check_summary(&mut self, channels: &[ChannelInfo]) -> Result<(), SourceError> {
        for channel in channels {
            self.add_channel(channel)?;
        }
        match self
            .topics
            .iter()
            .find(|t| !self.file_topics.contains_key(&t.name))
        {
            Some(topic) => Err(self.missing_topic(topic)),
            None => Ok(()),
        }
    }

    fn missing_topic(&self, topic: &Topic) -> SourceError {
        let column = self
            .columns
            .iter()
            .zip(&self.slots)
            .find(|(_, (t, _))| self.topics[*t].name == topic.name)
            .map_or_else(|| topic.name.clone(), |(c, _)| c.clone());
        let available = if self.file_topics.is_empty() {
            "no topics".to_owned()
        } else {
            listed(self.file_topics.values().map(String::as_str))
        };
        SourceError::MissingColumn {
            path: self.path.clone(),
            column,
            available,
        }
    }

    /// Resolves the decoding of a channel (once per channel id).
    fn add_channel(&mut self, channel: &ChannelInfo) -> Result<(), SourceError> {
        if self.routes.contains_key(&channel.id) {
            return Ok(());
        }
        self.file_topics
            .insert(channel.topic.clone(), channel.describe());
        let route = match self.topics.iter().position(|t| t.name == channel.topic) {
            None => None,
            Some(topic) => Some(
                route(topic, &self.topics[topic], channel)
                    .map_err(|e| self.route_error(&channel.topic, e))?,
            ),
        };
        self.routes.insert(channel.id, route);
        Ok(())
    }

    fn route_error(&self, topic: &str, error: RouteError) -> SourceError {
        match error {
            RouteError::Undecodable(message) => SourceError::Format {
                path: self.path.clone(),
                message,
            },
            RouteError::UnknownField { field, available } => SourceError::MissingColumn {
                path: self.path.clone(),
                column: format!("{topic}.{field}"),
                available,
            },
        }
    }

    fn next_message(&mut self) -> Result<Option<Message<'static>>, SourceError> {
        if let Some(message) = self.stash.take() {
            return Ok(Some(message));
        }
        match self.messages.next() {
            None => Ok(None),
            Some(Ok(message)) => Ok(Some(message)),
            Some(Err(e)) => Err(self.mcap_error(e)),
        }
    }

    fn mcap_error(&self, e: McapError) -> SourceError {
        let at = self.read.load(Ordering::Relaxed);
        let message = match e {
            McapError::Io(source) => {
                return SourceError::Io {
                    path: self.path.clone(),
                    source,
                }
            }
            McapError::UnsupportedCompression(c) if c == "zstd" && !cfg!(feature = "zstd") => {
                "chunks compressed with zstd: this build does not decode zstd, build with `--features zstd`".to_owned()
            }
            McapError::UnexpectedEof => format!(
                "the file ends in the middle of a record, at byte {at} (a recording cut short? \
                 `mcap recover` rewrites what it holds as a whole file)"
            ),
            e => format!("not a readable MCAP file: {e} (before byte {at})"),
        };
        SourceError::Format {
            path: self.path.clone(),
            message,
        }
    }

    /// Decodes a message of a wanted topic into its topic's values.
    fn apply(&mut self, message: &Message<'_>) -> Result<(), SourceError> {
        let id = message.channel.id;
        if !self.routes.contains_key(&id) {
            self.add_channel(&ChannelInfo::of(&message.channel))?;
        }
        let Some(Some(route)) = self.routes.get(&id) else {
            return Ok(());
        };
        let t = route.topic;
        if t == 0 {
            self.clocks += 1;
            self.pending = Some((message.log_time, self.clocks));
        }
        // The row this message's values first appear in.
        let row = if self.pending.is_some() {
            self.clocks
        } else {
            self.clocks + 1
        };
        let topic = &mut self.topics[t];
        topic.messages += 1;
        let result = decode(route, &mut self.scratch, message, &mut topic.values);
        result.map_err(|e| self.decode_error(t, row, message.log_time, e))
    }

    fn decode_error(&self, t: usize, row: u64, log_time: u64, e: DecodeError) -> SourceError {
        let topic = &self.topics[t];
        let which = format!(
            "message {} of `{}` (log_time {} s)",
            topic.messages,
            topic.name,
            seconds_text(log_time)
        );
        match e {
            DecodeError::Message(why) => SourceError::Format {
                path: self.path.clone(),
                message: format!("{which}: {why}"),
            },
            DecodeError::Field(field, why) => SourceError::Value {
                path: self.path.clone(),
                row,
                column: format!("{}.{}", topic.name, topic.fields[field]),
                message: format!("{why}, in {which}"),
            },
        }
    }

    /// Whether the pending row is complete on reading a message at `log_time` (of the clock
    /// topic or not).
    fn completes(&self, message: &Message<'_>) -> bool {
        let Some((time, _)) = self.pending else {
            return false;
        };
        let clock = self.topics.first().map(|t| t.name.as_str());
        message.log_time > time || clock == Some(message.channel.topic.as_str())
    }

    /// Emits the pending row into `row` if every topic has had a message; `false` if skipped.
    fn emit(&mut self, row: &mut [f64]) -> bool {
        let Some((_, number)) = self.pending.take() else {
            return false;
        };
        if self.topics.iter().any(|t| t.messages == 0) {
            return false;
        }
        for (slot, &(t, f)) in row.iter_mut().zip(&self.slots) {
            *slot = self.topics[t].values[f];
        }
        self.row = number;
        true
    }

    /// At the end of the file: the last row, or why there were none.
    fn end(&mut self, row: &mut [f64]) -> Result<bool, SourceError> {
        if self.emit(row) {
            return Ok(true);
        }
        self.done = true;
        let Some(topic) = self.topics.iter().find(|t| t.messages == 0) else {
            return Ok(false);
        };
        if !self.file_topics.contains_key(&topic.name) {
            return Err(self.missing_topic(topic));
        }
        Err(SourceError::Format {
            path: self.path.clone(),
            message: format!(
                "topic `{}` has no message: no row has all the wanted columns",
                topic.name
            ),
        })
    }
}

impl Source for McapSource {
    fn columns(&self) -> &[String] {
        &self.columns
    }

    fn next_row(&mut self, row: &mut [f64]) -> Result<bool, SourceError> {
        if self.done {
            return Ok(false);
        }
        loop {
            let Some(message) = self.next_message()? else {
                return self.end(row);
            };
            if self.completes(&message) && self.emit(row) {
                self.stash = Some(message);
                return Ok(true);
            }
            self.apply(&message)?;
        }
    }

    fn row(&self) -> u64 {
        self.row
    }

    fn fraction(&self) -> Option<f64> {
        if self.size == 0 {
            return Some(1.0);
        }
        let read = self.read.load(Ordering::Relaxed);
        Some((read as f64 / self.size as f64).min(1.0))
    }
}

/// Seconds from nanoseconds, split so that the whole seconds stay exact.
fn seconds(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 / 1e9
}

/// Seconds from nanoseconds as exact decimal text, for messages (`0.003`, `12.5`).
fn seconds_text(ns: u64) -> String {
    let fraction = format!("{:09}", ns % 1_000_000_000);
    let fraction = fraction.trim_end_matches('0');
    let fraction = if fraction.is_empty() { "0" } else { fraction };
    format!("{}.{fraction}", ns / 1_000_000_000)
}

fn check_magic(path: &Path, file: &mut File) -> Result<(), SourceError> {
    let mut magic = [0u8; 8];
    let ok = file.read_exact(&mut magic).is_ok() && magic == mcap::MAGIC;
    if ok {
        return Ok(());
    }
    Err(SourceError::Format {
        path: path.to_path_buf(),
        message: "not an MCAP file (it does not start with the MCAP magic)".into(),
    })
}

/// The channels listed in the file's summary section, or `None` if it has none, lists no
/// channel, or cannot be read (the stream then reports what is wrong where it is). Reads the
/// footer, then the summary record by record.
fn summary_channels(file: &mut File, size: u64) -> Option<Vec<ChannelInfo>> {
    // Footer record (opcode, length, 20-byte body) and the end magic.
    const TAIL: u64 = 1 + 8 + 20 + 8;
    if size < 8 + TAIL {
        return None;
    }
    file.seek(SeekFrom::Start(size - TAIL)).ok()?;
    let mut tail = [0u8; TAIL as usize];
    file.read_exact(&mut tail).ok()?;
    if tail[0] != op::FOOTER || &tail[29..] != mcap::MAGIC {
        return None;
    }
    let start = u64::from_le_bytes(tail[9..17].try_into().ok()?);
    if start == 0 || start >= size {
        return None;
    }
    file.seek(SeekFrom::Start(start)).ok()?;
    let limit = usize::try_from(size - start).unwrap_or(RECORD_LIMIT);
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_record_length_limit(limit.min(RECORD_LIMIT));
    read_summary(LinearReader::new_with_options(options), file)
}

fn read_summary(mut reader: LinearReader, file: &mut File) -> Option<Vec<ChannelInfo>> {
    let mut schemas = HashMap::new();
    let mut channels = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            LinearReadEvent::ReadRequest(n) => {
                let read = file.read(reader.insert(n)).ok()?;
                reader.notify_read(read);
            }
            LinearReadEvent::Record { opcode, data } => {
                if opcode != op::SCHEMA && opcode != op::CHANNEL {
                    continue;
                }
                match mcap::parse_record(opcode, data).ok()? {
                    Record::Schema { header, .. } => {
                        schemas.insert(header.id, header.name);
                    }
                    Record::Channel(c) => channels.push(c),
                    _ => {}
                }
            }
        }
    }
    // A summary without its channels (not repeated there) tells nothing about the topics.
    if channels.is_empty() {
        return None;
    }
    let info = channels.into_iter().map(|c| ChannelInfo {
        id: c.id,
        schema: schemas.get(&c.schema_id).cloned(),
        topic: c.topic,
        encoding: c.message_encoding,
    });
    Some(info.collect())
}

/// The wanted topics (the clock topic first) and each column's (topic, field).
fn plan_topics(
    path: &Path,
    wanted: &[String],
    known: Option<&[&str]>,
) -> Result<(Vec<Topic>, Slots), SourceError> {
    let mut topics: Vec<Topic> = Vec::new();
    let mut slots = Vec::with_capacity(wanted.len());
    for column in wanted {
        let (name, field) = split_column(column, known).ok_or_else(|| SourceError::Format {
            path: path.to_path_buf(),
            message: format!("column `{column}` is not `<topic>.<field>`"),
        })?;
        let t = match topics.iter().position(|t| t.name == name) {
            Some(t) => t,
            None => {
                topics.push(Topic {
                    name: name.to_owned(),
                    fields: Vec::new(),
                    values: Vec::new(),
                    messages: 0,
                });
                topics.len() - 1
            }
        };
        topics[t].fields.push(field.to_owned());
        topics[t].values.push(f64::NAN);
        slots.push((t, topics[t].fields.len() - 1));
    }
    Ok((topics, slots))
}

/// `<topic>.<field>`: by the longest known topic, else at the first `.` after the first
/// character.
fn split_column<'a>(column: &'a str, known: Option<&[&str]>) -> Option<(&'a str, &'a str)> {
    let by_topic = known.into_iter().flatten().filter_map(|topic| {
        let field = column.strip_prefix(topic)?.strip_prefix('.')?;
        (!field.is_empty()).then(|| (&column[..topic.len()], field))
    });
    if let Some(best) = by_topic.max_by_key(|(topic, _)| topic.len()) {
        return Some(best);
    }
    let dot = column.get(1..)?.find('.')? + 1;
    let (topic, field) = (&column[..dot], &column[dot + 1..]);
    (!field.is_empty()).then_some((topic, field))
}

/// How `channel`'s messages serve the fields of `topic`.
fn route(t: usize, topic: &Topic, channel: &ChannelInfo) -> Result<Route, RouteError> {
    let schema = channel.schema.as_deref().unwrap_or("");
    let kind = match channel.encoding.as_str() {
        "json" => Kind::Json(JsonPlan {
            paths: HashMap::new(),
            names: false,
            arrays: [false; 3],
        }),
        "cdr" if JOINT_STATE.contains(&schema) => Kind::JointState,
        "cdr" if FLOAT64.contains(&schema) => Kind::Float64,
        _ => Kind::Opaque,
    };
    let mut route = Route {
        topic: t,
        kind,
        fields: Vec::with_capacity(topic.fields.len()),
    };
    for name in &topic.fields {
        let field = route.field(name, &topic.name, channel)?;
        route.fields.push(field);
    }
    Ok(route)
}

impl Route {
    fn field(
        &mut self,
        name: &str,
        topic: &str,
        channel: &ChannelInfo,
    ) -> Result<Field, RouteError> {
        match name {
            "log_time" => return Ok(Field::LogTime),
            "publish_time" => return Ok(Field::PublishTime),
            _ => {}
        }
        let unknown = |fields: &[&str]| {
            let columns: Vec<String> = fields.iter().map(|f| format!("{topic}.{f}")).collect();
            RouteError::UnknownField {
                field: name.to_owned(),
                available: listed(columns.iter().map(String::as_str)),
            }
        };
        match &mut self.kind {
            Kind::Json(plan) => Ok(Field::Json(plan.add(name))),
            Kind::JointState => joint_field(name).map(Field::Joint).ok_or_else(|| {
                unknown(&[
                    "log_time",
                    "publish_time",
                    "header.stamp",
                    "header.stamp.sec",
                    "header.stamp.nanosec",
                    "position.<joint>",
                    "position[<i>]",
                    "velocity.<joint>",
                    "velocity[<i>]",
                    "effort.<joint>",
                    "effort[<i>]",
                ])
            }),
            Kind::Float64 if name == "data" => Ok(Field::Data),
            Kind::Float64 => Err(unknown(&["log_time", "publish_time", "data"])),
            Kind::Opaque => Err(RouteError::Undecodable(format!(
                "column `{topic}.{name}`: the messages of `{topic}` are `{}`{}, which this reader \
                 does not decode (it decodes JSON, and ROS 2 CDR sensor_msgs/msg/JointState and \
                 std_msgs/msg/Float64); of this topic, only `{topic}.log_time` and \
                 `{topic}.publish_time` can be read",
                channel.encoding,
                channel
                    .schema
                    .as_deref()
                    .map_or_else(String::new, |s| format!(" (schema `{s}`)")),
            ))),
        }
    }
}

/// A `JointState` field by its name (`header.stamp`, `position.<joint>`, `effort[2]`…).
fn joint_field(name: &str) -> Option<JointField> {
    match name {
        "header.stamp" => return Some(JointField::Stamp),
        "header.stamp.sec" => return Some(JointField::Sec),
        "header.stamp.nanosec" => return Some(JointField::Nanosec),
        _ => {}
    }
    Array::ALL.into_iter().find_map(|array| {
        let rest = name.strip_prefix(array.name())?;
        if let Some(joint) = rest.strip_prefix('.') {
            return (!joint.is_empty()).then(|| JointField::Name(array, joint.to_owned()));
        }
        let index = rest.strip_prefix('[')?.strip_suffix(']')?.parse().ok()?;
        Some(JointField::Index(array, index))
    })
}

impl JsonPlan {
    fn slot(&mut self, path: String) -> usize {
        let next = self.paths.len();
        *self.paths.entry(path).or_insert(next)
    }

    fn add(&mut self, name: &str) -> JsonField {
        let slot = self.slot(name.to_owned());
        let stamp = ["sec", "nanosec", "nsec"].map(|m| self.slot(format!("{name}.{m}")));
        let joint = match joint_field(name) {
            Some(JointField::Name(array, joint)) => {
                self.names = true;
                self.arrays[array as usize] = true;
                Some((array, joint))
            }
            _ => None,
        };
        JsonField { slot, stamp, joint }
    }
}

/// Decodes `message` (routed by `route`) into `values`, the values of its topic's fields.
fn decode(
    route: &Route,
    scratch: &mut Scratch,
    message: &Message<'_>,
    values: &mut [f64],
) -> Result<(), DecodeError> {
    let data: &[u8] = &message.data;
    match &route.kind {
        Kind::Json(plan) => scratch.capture(plan, data)?,
        Kind::JointState => scratch
            .joint
            .decode(data)
            .map_err(|e| DecodeError::Message(e.to_string()))?,
        Kind::Float64 => {
            scratch.float =
                cdr::decode_float64(data).map_err(|e| DecodeError::Message(e.to_string()))?;
        }
        Kind::Opaque => {}
    }
    for (i, (field, value)) in route.fields.iter().zip(values.iter_mut()).enumerate() {
        *value = scratch
            .value(field, message)
            .map_err(|why| DecodeError::Field(i, why))?;
    }
    Ok(())
}

impl Scratch {
    /// Walks a JSON message, capturing the leaves at the plan's paths.
    fn capture(&mut self, plan: &JsonPlan, data: &[u8]) -> Result<(), DecodeError> {
        let text = std::str::from_utf8(data)
            .map_err(|e| DecodeError::Message(format!("JSON message is not UTF-8: {e}")))?;
        self.captures.clear();
        self.captures.resize(plan.paths.len(), Capture::Absent);
        self.names.clear();
        for array in &mut self.arrays {
            array.clear();
        }
        let mut path = String::new();
        let (captures, names, arrays) = (&mut self.captures, &mut self.names, &mut self.arrays);
        let mut visit = |path: &str, leaf: json::Leaf<'_>| {
            if let Some(&slot) = plan.paths.get(path) {
                captures[slot] = Capture::of(&leaf);
            }
            if plan.names {
                if let (Some(k), json::Leaf::Text(name)) = (element("name", path), &leaf) {
                    names.push((k, name.to_string()));
                }
            }
            for array in Array::ALL {
                if !plan.arrays[array as usize] {
                    continue;
                }
                if let Some(k) = element(array.name(), path) {
                    arrays[array as usize].push((k, Capture::of(&leaf)));
                }
            }
        };
        json::walk(text, &mut path, &mut visit)
            .map_err(|e| DecodeError::Message(format!("malformed JSON message: {e}")))
    }

    /// The value of `field` in the message just decoded.
    fn value(&self, field: &Field, message: &Message<'_>) -> Result<f64, String> {
        match field {
            Field::LogTime => Ok(seconds(message.log_time)),
            Field::PublishTime => Ok(seconds(message.publish_time)),
            Field::Data => Ok(self.float),
            Field::Joint(f) => joint_value(&self.joint, f),
            Field::Json(f) => self.json_value(f),
        }
    }

    fn json_value(&self, field: &JsonField) -> Result<f64, String> {
        let at = |slot: usize| self.captures.get(slot).cloned().unwrap_or(Capture::Absent);
        match at(field.slot) {
            Capture::Number(x) => return Ok(x),
            Capture::Null => return Err("missing (null)".into()),
            Capture::Text(t) => return Err(format!("`{t}` is not a number")),
            Capture::Absent => {}
        }
        let [sec, nanosec, nsec] = field.stamp.map(at);
        let ns = match (nanosec, nsec) {
            (Capture::Number(ns), _) | (_, Capture::Number(ns)) => Some(ns),
            _ => None,
        };
        if let (Capture::Number(s), Some(ns)) = (sec, ns) {
            return Ok(s + ns / 1e9);
        }
        match &field.joint {
            Some((array, joint)) => self.json_joint(*array, joint),
            None => Err("missing (no such numeric field)".into()),
        }
    }

    /// `<array>.<joint>` of a JSON JointState.
    fn json_joint(&self, array: Array, joint: &str) -> Result<f64, String> {
        let Some(&(k, _)) = self.names.iter().find(|(_, n)| n == joint) else {
            return Err(no_joint(joint, self.names.iter().map(|(_, n)| n.as_str())));
        };
        let value = self.arrays[array as usize]
            .iter()
            .find(|(i, _)| *i == k)
            .map(|(_, c)| c.clone());
        match value {
            Some(Capture::Number(x)) => Ok(x),
            Some(Capture::Null) => Err("missing (null)".into()),
            Some(Capture::Text(t)) => Err(format!("`{t}` is not a number")),
            Some(Capture::Absent) | None => Err(format!(
                "missing (`{joint}` is joint {k} of `name`, `{}` has no element {k})",
                array.name()
            )),
        }
    }
}

fn no_joint<'a>(joint: &str, names: impl Iterator<Item = &'a str>) -> String {
    format!("missing (no joint `{joint}` in `name`: {})", listed(names))
}

/// The index `k` of a path `<array>[k]`.
fn element(array: &str, path: &str) -> Option<usize> {
    path.strip_prefix(array)?
        .strip_prefix('[')?
        .strip_suffix(']')?
        .parse()
        .ok()
}

fn joint_value(js: &JointState, field: &JointField) -> Result<f64, String> {
    let (array, k) = match field {
        JointField::Stamp => return Ok(f64::from(js.sec) + f64::from(js.nanosec) / 1e9),
        JointField::Sec => return Ok(f64::from(js.sec)),
        JointField::Nanosec => return Ok(f64::from(js.nanosec)),
        JointField::Index(array, k) => (*array, *k),
        JointField::Name(array, joint) => {
            let k = js
                .name
                .iter()
                .position(|n| n == joint)
                .ok_or_else(|| no_joint(joint, js.name.iter().map(String::as_str)))?;
            (*array, k)
        }
    };
    let values = array.of(js);
    values.get(k).copied().ok_or_else(|| {
        format!(
            "missing (`{}` has {} values, no element {k})",
            array.name(),
            values.len()
        )
    })
}

impl Capture {
    fn of(leaf: &json::Leaf<'_>) -> Capture {
        match leaf {
            json::Leaf::Number(text) => match text.parse::<f64>() {
                Ok(x) => Capture::Number(x),
                Err(_) => Capture::Text(short(text)),
            },
            json::Leaf::Bool(b) => Capture::Number(f64::from(u8::from(*b))),
            json::Leaf::Null => Capture::Null,
            json::Leaf::Text(text) => Capture::Text(short(text)),
        }
    }
}

/// A value's text for an error message: its first 40 characters.
fn short(text: &str) -> String {
    let mut out: String = text.chars().take(40).collect();
    if out.len() < text.len() {
        out.push('…');
    }
    out
}

/// A JSON walker that hands every leaf to a visitor with its path (`a.b[2].c`), decoding
/// nothing it is not asked for: numbers stay text until the visitor parses them (exactly,
/// with [`str::parse`]), which `serde_json` without `float_roundtrip` would not do.
mod json {
    use super::*;

    /// Deeper documents are refused (the walk is recursive).
    const MAX_DEPTH: usize = 128;

    /// A leaf of a JSON document.
    pub(super) enum Leaf<'a> {
        Number(&'a str),
        Bool(bool),
        Null,
        Text(Cow<'a, str>),
    }

    /// Where and why a document is malformed.
    #[derive(Debug)]
    pub(super) struct Error {
        at: usize,
        what: &'static str,
    }

    impl std::fmt::Display for Error {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "{} at byte {}", self.what, self.at)
        }
    }

    /// Walks `text`, calling `visit(path, leaf)` on every leaf; `path` is a scratch buffer.
    pub(super) fn walk(
        text: &str,
        path: &mut String,
        visit: &mut dyn FnMut(&str, Leaf<'_>),
    ) -> Result<(), Error> {
        path.clear();
        let mut walker = Walker { text, at: 0 };
        walker.value(path, visit, 0)?;
        walker.space();
        if walker.at != text.len() {
            return Err(walker.error("text after the document"));
        }
        Ok(())
    }

    struct Walker<'a> {
        text: &'a str,
        at: usize,
    }

    impl<'a> Walker<'a> {
        fn error(&self, what: &'static str) -> Error {
            Error { at: self.at, what }
        }

        fn peek(&self) -> Option<u8> {
            self.text.as_bytes().get(self.at).copied()
        }

        fn space(&mut self) {
            while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
                self.at += 1;
            }
        }

        fn expect(&mut self, byte: u8, what: &'static str) -> Result<(), Error> {
            self.space();
            if self.peek() != Some(byte) {
                return Err(self.error(what));
            }
            self.at += 1;
            Ok(())
        }

        fn value(
            &mut self,
            path: &mut String,
            visit: &mut dyn FnMut(&str, Leaf<'_>),
            depth: usize,
        ) -> Result<(), Error> {
            self.space();
            let leaf = match self.peek() {
                Some(b'{') => return self.object(path, visit, depth + 1),
                Some(b'[') => return self.array(path, visit, depth + 1),
                Some(b'"') => Leaf::Text(self.string()?),
                Some(b't') => self.literal("true", Leaf::Bool(true))?,
                Some(b'f') => self.literal("false", Leaf::Bool(false))?,
                Some(b'n') => self.literal("null", Leaf::Null)?,
                Some(b'-' | b'0'..=b'9') => Leaf::Number(self.number()),
                _ => return Err(self.error("expected a value")),
            };
            visit(path, leaf);
            Ok(())
        }

        fn literal(&mut self, word: &'static str, leaf: Leaf<'a>) -> Result<Leaf<'a>, Error> {
            if !self.text[self.at..].starts_with(word) {
                return Err(self.error("expected a value"));
            }
            self.at += word.len();
            Ok(leaf)
        }

        fn number(&mut self) -> &'a str {
            let start = self.at;
            while matches!(
                self.peek(),
                Some(b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E')
            ) {
                self.at += 1;
            }
            &self.text[start..self.at]
        }

        fn object(
            &mut self,
            path: &mut String,
            visit: &mut dyn FnMut(&str, Leaf<'_>),
            depth: usize,
        ) -> Result<(), Error> {
            if depth > MAX_DEPTH {
                return Err(self.error("document nested too deep"));
            }
            self.at += 1;
            self.space();
            if self.peek() == Some(b'}') {
                self.at += 1;
                return Ok(());
            }
            loop {
                self.space();
                if self.peek() != Some(b'"') {
                    return Err(self.error("expected a key"));
                }
                let key = self.string()?;
                self.expect(b':', "expected `:`")?;
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(&key);
                self.value(path, visit, depth)?;
                path.truncate(len);
                if self.close(b'}')? {
                    return Ok(());
                }
            }
        }

        fn array(
            &mut self,
            path: &mut String,
            visit: &mut dyn FnMut(&str, Leaf<'_>),
            depth: usize,
        ) -> Result<(), Error> {
            if depth > MAX_DEPTH {
                return Err(self.error("document nested too deep"));
            }
            self.at += 1;
            self.space();
            if self.peek() == Some(b']') {
                self.at += 1;
                return Ok(());
            }
            for index in 0usize.. {
                let len = path.len();
                let _ = write!(path, "[{index}]");
                self.value(path, visit, depth)?;
                path.truncate(len);
                if self.close(b']')? {
                    break;
                }
            }
            Ok(())
        }

        /// After a member: `true` at the closing `end`, `false` after a `,`.
        fn close(&mut self, end: u8) -> Result<bool, Error> {
            self.space();
            match self.peek() {
                Some(b',') => {
                    self.at += 1;
                    Ok(false)
                }
                Some(b) if b == end => {
                    self.at += 1;
                    Ok(true)
                }
                _ => Err(self.error("expected `,` or the end of an object or array")),
            }
        }

        /// A string (at its opening quote), unescaped.
        fn string(&mut self) -> Result<Cow<'a, str>, Error> {
            self.at += 1;
            let start = self.at;
            loop {
                match self.peek() {
                    None => return Err(self.error("unterminated string")),
                    Some(b'"') => {
                        self.at += 1;
                        return Ok(Cow::Borrowed(&self.text[start..self.at - 1]));
                    }
                    Some(b'\\') => return self.escaped(start).map(Cow::Owned),
                    Some(_) => self.at += 1,
                }
            }
        }

        /// The rest of a string with escapes, from `start` (its first character).
        fn escaped(&mut self, start: usize) -> Result<String, Error> {
            let mut out = self.text[start..self.at].to_owned();
            loop {
                let rest = &self.text[self.at..];
                let mut chars = rest.chars();
                let c = chars
                    .next()
                    .ok_or_else(|| self.error("unterminated string"))?;
                self.at += c.len_utf8();
                match c {
                    '"' => return Ok(out),
                    '\\' => out.push(self.escape()?),
                    c => out.push(c),
                }
            }
        }

        /// One escape, after its backslash.
        fn escape(&mut self) -> Result<char, Error> {
            let c = self
                .peek()
                .ok_or_else(|| self.error("unterminated string"))?;
            self.at += 1;
            Ok(match c {
                b'"' => '"',
                b'\\' => '\\',
                b'/' => '/',
                b'b' => '\u{8}',
                b'f' => '\u{c}',
                b'n' => '\n',
                b'r' => '\r',
                b't' => '\t',
                b'u' => return self.unicode(),
                _ => return Err(self.error("bad escape")),
            })
        }

        fn hex4(&mut self) -> Result<u32, Error> {
            let digits = self
                .text
                .get(self.at..self.at + 4)
                .ok_or_else(|| self.error("bad \\u escape"))?;
            let code = u32::from_str_radix(digits, 16).map_err(|_| self.error("bad \\u escape"))?;
            self.at += 4;
            Ok(code)
        }

        /// A `\u` escape (a surrogate pair as one character; a lone surrogate as U+FFFD).
        fn unicode(&mut self) -> Result<char, Error> {
            let high = self.hex4()?;
            if !(0xD800..0xDC00).contains(&high) {
                return Ok(char::from_u32(high).unwrap_or('\u{FFFD}'));
            }
            if !self.text[self.at..].starts_with("\\u") {
                return Ok('\u{FFFD}');
            }
            self.at += 2;
            let low = self.hex4()?;
            let code = 0x10000 + ((high - 0xD800) << 10) + (low.wrapping_sub(0xDC00) & 0x3FF);
            Ok(char::from_u32(code).unwrap_or('\u{FFFD}'))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leaves(text: &str) -> Result<Vec<(String, String)>, String> {
        let mut out = Vec::new();
        let mut path = String::new();
        let mut visit = |p: &str, leaf: json::Leaf<'_>| {
            let v = match leaf {
                json::Leaf::Number(t) => format!("n:{t}"),
                json::Leaf::Bool(b) => format!("b:{b}"),
                json::Leaf::Null => "null".into(),
                json::Leaf::Text(t) => format!("s:{t}"),
            };
            out.push((p.to_owned(), v));
        };
        json::walk(text, &mut path, &mut visit).map_err(|e| e.to_string())?;
        Ok(out)
    }

    #[test]
    fn json_paths() {
        let got = leaves(
            r#" {"a": {"b": [1, {"c": -2.5e-3}], "t": true}, "s": "x\"\u00e9\ud83d\ude00", "n": null, "e": {}, "l": []} "#,
        );
        let want = [
            ("a.b[0]", "n:1"),
            ("a.b[1].c", "n:-2.5e-3"),
            ("a.t", "b:true"),
            ("s", "s:x\"é😀"),
            ("n", "null"),
        ];
        let want: Vec<(String, String)> = want
            .iter()
            .map(|(p, v)| ((*p).to_owned(), (*v).to_owned()))
            .collect();
        assert_eq!(got, Ok(want));
    }

    #[test]
    fn json_malformed() {
        for text in [
            "",
            "{",
            "{\"a\" 1}",
            "{\"a\":}",
            "[1,]",
            "[1 2]",
            "{\"a\":1}x",
            "\"abc",
            "tru",
            "{\"a\":\"\\q\"}",
            "{1:2}",
        ] {
            assert!(leaves(text).is_err(), "{text:?}");
        }
        let deep = "[".repeat(10_000);
        assert!(leaves(&deep).is_err());
    }

    #[test]
    fn json_random_bytes_never_panic() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let alphabet: Vec<char> = "{}[]\":,.-+eE0123456789 tnfalsrue\\u\u{e9}\u{1f600}"
            .chars()
            .collect();
        let mut parsed = 0;
        for _ in 0..20_000 {
            let len = (next() % 40) as usize;
            let text: String = (0..len)
                .map(|_| alphabet[(next() % alphabet.len() as u64) as usize])
                .collect();
            parsed += usize::from(leaves(&text).is_ok());
        }
        // Mostly malformed, some documents (numbers, literals…).
        assert!(parsed > 0);
    }

    #[test]
    fn columns_split() {
        assert_eq!(split_column("/servo.a_g", None), Some(("/servo", "a_g")));
        assert_eq!(
            split_column("/js.position.arm.j1", None),
            Some(("/js", "position.arm.j1"))
        );
        assert_eq!(
            split_column("/a.b.c", Some(&["/a", "/a.b"])),
            Some(("/a.b", "c"))
        );
        assert_eq!(split_column("/servo", None), None);
        assert_eq!(split_column("/servo.", None), None);
    }

    #[test]
    fn joint_fields() {
        assert_eq!(joint_field("header.stamp"), Some(JointField::Stamp));
        assert_eq!(
            joint_field("effort[2]"),
            Some(JointField::Index(Array::Effort, 2))
        );
        assert_eq!(
            joint_field("position.arm.j1"),
            Some(JointField::Name(Array::Position, "arm.j1".into()))
        );
        assert_eq!(joint_field("positions.x"), None);
        assert_eq!(joint_field("name[0]"), None);
    }

    #[test]
    fn seconds_split() {
        assert_eq!(seconds(1_500_000_000), 1.5);
        assert_eq!(seconds(0), 0.0);
        assert_eq!(seconds(u64::MAX), 18_446_744_073.0 + 709_551_615.0 / 1e9);
        assert_eq!(seconds(3_000_000), 0.003);
        assert_eq!(seconds_text(3_000_000), "0.003");
        assert_eq!(seconds_text(12_000_000_000), "12.0");
        assert_eq!(seconds_text(1_000_000_001), "1.000000001");
    }
}
