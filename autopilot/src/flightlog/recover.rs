//! `ballbot log recover`: a log that was never finished (the process was killed, the power
//! went) rewritten as a finished MCAP with a summary section: every message of every whole
//! chunk, the channels and schemas they use, and the metadata records before the damage.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use super::recorder::{CHUNK_US, LIBRARY};
use super::{FlightLog, LogError};

/// What a recovery kept.
#[derive(Debug, Clone, PartialEq)]
pub struct Recovered {
    /// The file written.
    pub path: PathBuf,
    /// Messages kept.
    pub messages: usize,
    /// Vehicle time kept, from and to, s.
    pub span: (f64, f64),
    /// Why the input stopped where it did (none: it was whole).
    pub torn: Option<String>,
}

/// Where `recover` writes when not told: `NAME.recovered.mcap` beside the input.
pub fn default_output(input: &Path) -> PathBuf {
    let stem = input
        .file_stem()
        .map_or_else(|| "log".into(), |s| s.to_string_lossy().into_owned());
    input.with_file_name(format!("{stem}.recovered.mcap"))
}

/// Rewrites `input` into `output`.
///
/// # Errors
/// [`LogError`] naming the file: the input is unreadable, not MCAP or has no whole message;
/// the output is the input or cannot be written.
pub fn recover(input: &Path, output: &Path) -> Result<Recovered, LogError> {
    if output == input {
        return Err(LogError::Format {
            path: output.to_path_buf(),
            what: "recovering a file onto itself: give another --out".into(),
        });
    }
    let log = FlightLog::open_any(input)?;
    if log.messages.is_empty() {
        return Err(LogError::Format {
            path: input.to_path_buf(),
            what: format!(
                "no whole chunk with a message in it: nothing to recover{}",
                log.torn
                    .as_ref()
                    .map_or(String::new(), |t| format!(" ({t})"))
            ),
        });
    }
    let io = |error| LogError::Io {
        path: output.to_path_buf(),
        error,
    };
    let mcap_error = |error| LogError::Mcap {
        path: output.to_path_buf(),
        error,
    };
    let file = File::create(output).map_err(io)?;
    let mut writer = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .profile("")
        .library(LIBRARY)
        .chunk_size(Some(64 * 1024 * 1024))
        .compression_threads(0)
        .create(BufWriter::new(file))
        .map_err(mcap_error)?;
    for (name, metadata) in &log.metadata {
        writer
            .write_metadata(&Metadata {
                name: name.clone(),
                metadata: metadata.clone(),
            })
            .map_err(mcap_error)?;
    }
    let mut ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut chunk_start = None;
    for m in &log.messages {
        let channel = &m.channel;
        let id = match ids.get(&channel.id) {
            Some(id) => *id,
            None => {
                let schema_id = match &channel.schema {
                    Some(s) => writer
                        .add_schema(&s.name, &s.encoding, &s.data)
                        .map_err(mcap_error)?,
                    None => 0,
                };
                let id = writer
                    .add_channel(
                        schema_id,
                        &channel.topic,
                        &channel.message_encoding,
                        &channel.metadata,
                    )
                    .map_err(mcap_error)?;
                ids.insert(channel.id, id);
                id
            }
        };
        let start = *chunk_start.get_or_insert(m.log_time);
        if m.log_time.saturating_sub(start) >= CHUNK_US * 1000 {
            writer.flush().map_err(mcap_error)?;
            chunk_start = Some(m.log_time);
        }
        let header = MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        writer
            .write_to_known_channel(&header, &m.data)
            .map_err(mcap_error)?;
    }
    writer.finish().map_err(mcap_error)?;
    Ok(Recovered {
        path: output.to_path_buf(),
        messages: log.messages.len(),
        span: log.span().unwrap_or((0.0, 0.0)),
        torn: log.torn.clone(),
    })
}
