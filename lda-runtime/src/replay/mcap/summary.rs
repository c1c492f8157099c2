//! What an MCAP file tells before its messages: its start magic, and the channels its summary
//! section lists (so that a missing topic or field is refused at open).

use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::replay::source::SourceError;

/// The largest record read (a corrupt length must not allocate without bound).
pub(super) const RECORD_LIMIT: usize = 1 << 30;

/// A channel: from the summary, or from the first message on it.
pub(super) struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    /// Its message encoding (`json`, `cdr`…).
    pub encoding: String,
    /// Its schema's name.
    pub schema: Option<String>,
}

impl ChannelInfo {
    pub(super) fn of(channel: &mcap::Channel<'_>) -> ChannelInfo {
        ChannelInfo {
            id: channel.id,
            topic: channel.topic.clone(),
            encoding: channel.message_encoding.clone(),
            schema: channel.schema.as_ref().map(|s| s.name.clone()),
        }
    }

    /// `<topic>.* (<encoding> <schema>)`, for the list of a file's topics.
    pub(super) fn describe(&self) -> String {
        match &self.schema {
            Some(s) if !s.is_empty() => format!("{}.* ({} {s})", self.topic, self.encoding),
            _ => format!("{}.* ({})", self.topic, self.encoding),
        }
    }
}

/// Refuses a file that does not start with the MCAP magic.
pub(super) fn check_magic(path: &Path, file: &mut File) -> Result<(), SourceError> {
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
pub(super) fn summary_channels(file: &mut File, size: u64) -> Option<Vec<ChannelInfo>> {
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
