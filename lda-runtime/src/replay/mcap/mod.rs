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
//! - A corrupt structure: a record, chunk or string claiming more bytes than are left of
//!   the file or chunk (walked at open, before anything is allocated for it); a
//!   chunk whose CRC does not match its records (checked before any of them is read) or a
//!   data section whose CRC does not match: [`SourceError::Format`] naming the chunk's (or
//!   record's) byte offset. A panic inside the `mcap` crate is such an error too
//!   ([`guarded`]).
//!
//! [`Source::fraction`] is the bytes read over the file's size. Memory: the reader holds at
//! most one chunk's records (writers default to 1 MiB chunks) and one message, whatever the
//! file's size; no record larger than the largest that fits the file (or one chunk) is read,
//! nor one over 1 GiB.

mod cdr;
mod columns;
mod decode;
mod joints;
mod json;
mod scan;
mod summary;

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use mcap::sans_io::LinearReaderOptions;
use mcap::{McapError, Message};

use super::source::{catch, guarded, listed, open_log, panicked, Source, SourceError};
use columns::{plan_topics, seconds_text, Slots, Topic};
use decode::{decode, route, DecodeError, Route, RouteError, Scratch};
use scan::{scan, Layout};
use summary::{check_magic, summary_channels, ChannelInfo};

/// An MCAP file read as a table (see the [module docs](self)).
pub struct McapSource {
    path: PathBuf,
    columns: Vec<String>,
    messages: mcap::io::MessageReader<Counted>,
    /// The file's records, walked at open.
    layout: Layout,
    /// Bytes the reader has taken from the file so far (its position), and its size.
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

/// The file, counting the bytes the reader takes from it: outside the buffer, so that the
/// count is the reader's position (for errors naming an offset, and [`Source::fraction`]).
struct Counted {
    file: BufReader<File>,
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
        let (file, size) = open_log(path)?;
        guarded(path, "MCAP", || McapSource::start(path, wanted, file, size))
    }

    fn start(
        path: &Path,
        wanted: &[String],
        mut file: File,
        size: u64,
    ) -> Result<McapSource, SourceError> {
        let io = |source| SourceError::Io {
            path: path.to_path_buf(),
            source,
        };
        check_magic(path, &mut file)?;
        let layout = scan(&file, size).map_err(|message| SourceError::Format {
            path: path.to_path_buf(),
            message,
        })?;
        let summary = summary_channels(&mut file, size);
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        let known: Option<Vec<&str>> = summary
            .as_ref()
            .map(|s| s.iter().map(|c| c.topic.as_str()).collect());
        let (topics, slots) = plan_topics(path, wanted, known.as_deref())?;
        let read = Arc::new(AtomicU64::new(0));
        let counted = Counted {
            file: BufReader::with_capacity(1 << 16, file),
            read: Arc::clone(&read),
        };
        let options = LinearReaderOptions::default()
            .with_record_length_limit(layout.limit)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true);
        let mut source = McapSource {
            path: path.to_path_buf(),
            columns: wanted.to_vec(),
            messages: mcap::io::MessageReader::new_with_options(counted, options),
            layout,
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
            McapError::RecordTooLarge { len, .. } => self.too_large(len, at),
            McapError::BadChunkCrc { saved, calculated } => format!(
                "the chunk at byte {} is corrupt: the CRC of its records is {calculated:#010x}, \
                 the chunk says {saved:#010x}",
                self.layout.chunk_at(at).unwrap_or(at)
            ),
            McapError::BadDataCrc { saved, calculated } => format!(
                "the data section is corrupt: its CRC is {calculated:#010x}, the file says \
                 {saved:#010x} (before byte {at})"
            ),
            e => format!("not a readable MCAP file: {e} (before byte {at})"),
        };
        SourceError::Format {
            path: self.path.clone(),
            message,
        }
    }

    /// A record at `at` claims `len` bytes, more than the reader's limit.
    fn too_large(&self, len: u64, at: u64) -> String {
        let (left, at) = (self.size.saturating_sub(at), at.saturating_sub(9));
        if len > left {
            return format!(
                "the file ends in the middle of a record, at byte {at}: the record claims {len} \
                 bytes, {left} are left (a recording cut short? `mcap recover` rewrites what it \
                 holds as a whole file)"
            );
        }
        format!(
            "a record at byte {at} claims {len} bytes, more than any record or chunk of the \
             file holds"
        )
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
        catch(|| self.read_row(row)).unwrap_or_else(|why| Err(panicked(&self.path, "MCAP", &why)))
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

impl McapSource {
    fn read_row(&mut self, row: &mut [f64]) -> Result<bool, SourceError> {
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
}
