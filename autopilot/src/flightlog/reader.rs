//! Reading a flight log: the whole file, leniently at its end (a file whose writer was killed
//! ends in a torn chunk: every whole chunk before it is read), strictly everywhere else. Every
//! failure names the file and says what is wrong; nothing here panics on bad input.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::read::Options;
use mcap::records::Record;
use serde_json::Value;

use super::{LogError, Topic, read_file};

/// One message of the log.
#[derive(Debug, Clone)]
pub struct LoggedMessage {
    /// Its channel.
    pub channel: Arc<mcap::Channel<'static>>,
    /// Log time (vehicle time), ns.
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// Sequence number.
    pub sequence: u32,
    /// The payload (JSON on our channels).
    pub data: Vec<u8>,
}

impl LoggedMessage {
    /// The topic name.
    pub fn topic(&self) -> &str {
        &self.channel.topic
    }

    /// Vehicle time, s.
    pub fn seconds(&self) -> f64 {
        self.log_time as f64 * 1e-9
    }
}

/// A flight log read into memory.
#[derive(Debug)]
pub struct FlightLog {
    /// The file.
    pub path: PathBuf,
    /// Its size, bytes.
    pub bytes: u64,
    /// Every message, in file order.
    pub messages: Vec<LoggedMessage>,
    /// The file's metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Whether the file was finished (summary, footer and closing magic).
    pub finished: bool,
    /// Why reading stopped early (a torn last chunk), if it did.
    pub torn: Option<String>,
}

impl FlightLog {
    /// Reads a log of ours.
    ///
    /// # Errors
    /// [`LogError`] naming the file: it cannot be read, is empty, is not MCAP, is damaged
    /// before its end, has no channels of ours, or has a message that is not JSON.
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let log = Self::open_any(path)?;
        if !log.has_our_channels() {
            let mut topics: Vec<&str> = log.messages.iter().map(|m| m.topic()).collect();
            topics.sort_unstable();
            topics.dedup();
            let what = if topics.is_empty() {
                "an MCAP file with no messages: not a ballbot flight log".to_string()
            } else {
                format!(
                    "an MCAP file without ballbot's channels (it has {}): not a ballbot flight log",
                    topics.join(", ")
                )
            };
            return Err(log.format(what));
        }
        Ok(log)
    }

    /// Reads any MCAP file (for `recover`, which keeps every channel).
    ///
    /// # Errors
    /// As [`FlightLog::open`], except that the channels may be anyone's.
    pub fn open_any(path: &Path) -> Result<Self, LogError> {
        let data = read_file(path)?;
        let format = |what: String| LogError::Format {
            path: path.to_path_buf(),
            what,
        };
        if data.is_empty() {
            return Err(format(
                "the file is empty (0 bytes): not an MCAP file".into(),
            ));
        }
        if !data.starts_with(mcap::MAGIC) {
            return Err(format(format!(
                "not an MCAP file: it does not start with the MCAP magic bytes ({} bytes)",
                data.len()
            )));
        }
        let finished = data.len() >= 2 * mcap::MAGIC.len() && data.ends_with(mcap::MAGIC);
        let metadata = metadata_records(&data);
        let mut messages = Vec::new();
        let mut torn = None;
        // One channel value per channel id, shared by its messages.
        let mut channels: BTreeMap<u16, Arc<mcap::Channel<'static>>> = BTreeMap::new();
        let stream = mcap::MessageStream::new_with_options(&data, Options::IgnoreEndMagic.into())
            .map_err(|e| format(format!("not a readable MCAP file: {e}")))?;
        for message in stream {
            match message {
                Ok(m) => messages.push(LoggedMessage {
                    channel: channels
                        .entry(m.channel.id)
                        .or_insert_with(|| Arc::new(owned_channel(&m.channel)))
                        .clone(),
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                    sequence: m.sequence,
                    data: m.data.into_owned(),
                }),
                Err(e) => {
                    torn = Some(e.to_string());
                    break;
                }
            }
        }
        if let Some(why) = &torn
            && finished
        {
            return Err(format(format!(
                "the file is damaged ({why}) after {} messages, though it was finished",
                messages.len()
            )));
        }
        if let Some(why) = &torn
            && messages.is_empty()
        {
            return Err(format(format!(
                "truncated or damaged: it ends after {} bytes, before its first whole chunk of \
                 messages ({why})",
                data.len()
            )));
        }
        Ok(Self {
            path: path.to_path_buf(),
            bytes: data.len() as u64,
            messages,
            metadata,
            finished,
            torn,
        })
    }

    fn format(&self, what: String) -> LogError {
        LogError::Format {
            path: self.path.clone(),
            what,
        }
    }

    /// Whether any message is on a channel of ours.
    pub fn has_our_channels(&self) -> bool {
        self.messages
            .iter()
            .any(|m| Topic::of_name(m.topic()).is_some() && m.channel.message_encoding == "json")
    }

    /// The messages of a topic.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a LoggedMessage> + 'a {
        self.messages.iter().filter(move |m| m.topic() == topic)
    }

    /// The JSON of one of our messages.
    ///
    /// # Errors
    /// [`LogError::Format`] naming the file, the topic and the time when it is not JSON.
    pub fn json(&self, message: &LoggedMessage) -> Result<Value, LogError> {
        if message.channel.message_encoding == super::recorder::MAVLINK_ENCODING {
            return Ok(wire_json(message));
        }
        serde_json::from_slice(&message.data).map_err(|e| {
            self.format(format!(
                "a {} message at {:.3} s is not JSON: {e}",
                message.topic(),
                message.seconds()
            ))
        })
    }

    /// The JSON of every message of a topic, with its vehicle time in s.
    ///
    /// # Errors
    /// As [`FlightLog::json`].
    pub fn topic_json(&self, topic: &str) -> Result<Vec<(f64, Value)>, LogError> {
        self.topic(topic)
            .map(|m| Ok((m.seconds(), self.json(m)?)))
            .collect()
    }

    /// First and last log time, s.
    pub fn span(&self) -> Option<(f64, f64)> {
        let first = self.messages.iter().map(|m| m.log_time).min()?;
        let last = self.messages.iter().map(|m| m.log_time).max()?;
        Some((first as f64 * 1e-9, last as f64 * 1e-9))
    }
}

fn owned_channel(channel: &mcap::Channel<'_>) -> mcap::Channel<'static> {
    mcap::Channel {
        id: channel.id,
        topic: channel.topic.clone(),
        schema: channel.schema.as_ref().map(|s| {
            Arc::new(mcap::Schema {
                id: s.id,
                name: s.name.clone(),
                encoding: s.encoding.clone(),
                data: std::borrow::Cow::Owned(s.data.to_vec()),
            })
        }),
        message_encoding: channel.message_encoding.clone(),
        metadata: channel.metadata.clone(),
    }
}

/// The top-level metadata records (those before any damage).
fn metadata_records(data: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    let Ok(reader) =
        mcap::read::LinearReader::new_with_options(data, Options::IgnoreEndMagic.into())
    else {
        return out;
    };
    for record in reader {
        match record {
            Ok(Record::Metadata(m)) => {
                out.insert(m.name, m.metadata);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    out
}

/// A raw MAVLink 2 frame as JSON: its header's fields (read from the bytes, so any dialect) and
/// the whole frame in hex.
fn wire_json(message: &LoggedMessage) -> Value {
    let b = &message.data;
    let byte = |i: usize| b.get(i).copied().map(Value::from).unwrap_or(Value::Null);
    let message_id = (b.len() >= 10)
        .then(|| u32::from_le_bytes([b[7], b[8], b[9], 0]))
        .map_or(Value::Null, Value::from);
    let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
    serde_json::json!({
        "time_us": message.log_time / 1000,
        "sequence": byte(4),
        "system_id": byte(5),
        "component_id": byte(6),
        "message_id": message_id,
        "signed": b.get(2).is_some_and(|f| f & 1 != 0),
        "frame": hex,
    })
}
