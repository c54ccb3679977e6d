//! The flight recorder: a thread that takes the hub's samples from its own bounded queue and
//! writes them into an MCAP file (zstd chunks, one JSON schema per channel). A chunk is closed
//! (written whole and flushed to the file) every vehicle second, so a killed process loses at
//! most the last second. The file holds vehicle time only and fixed header strings: two seeded
//! SITL runs give the same bytes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use super::LogError;
use super::channels::Topic;
use super::worker::{Sink, Worker};
use crate::Core;
use crate::hub::{Hub, HubClient};

/// Queue of the recorder's hub client: five seconds of ticks and their events.
pub const QUEUE: usize = 2048;

/// A chunk is closed after this much vehicle time, us.
pub const CHUNK_US: u64 = 1_000_000;

/// The MCAP header's library string (no version or date: the file must not vary by build).
pub const LIBRARY: &str = "ballbot";

/// What to record and how.
#[derive(Debug, Clone)]
pub struct RecorderSettings {
    /// The file to write.
    pub path: PathBuf,
    /// Wait for the recorder rather than drop (lockstep SITL at `--speed max`).
    pub lossless: bool,
    /// Written as the file's `run` metadata (seed, mission, plant: no wall-clock time).
    pub metadata: BTreeMap<String, String>,
}

/// What the recorder did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecorderReport {
    /// The file.
    pub path: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Samples the recorder's queue dropped (it was too slow).
    pub dropped: u64,
    /// Chunks written.
    pub chunks: u64,
    /// Size of the file, bytes.
    pub bytes: u64,
    /// CPU time of the recorder's thread, s.
    pub cpu_seconds: f64,
    /// Vehicle time covered, s.
    pub vehicle_seconds: f64,
}

/// A running recorder.
#[derive(Debug)]
pub struct Recorder {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    client: HubClient,
    handle: JoinHandle<Result<RecorderReport, LogError>>,
}

impl Recorder {
    /// Creates the file and starts the recorder on its own hub client; the core's parameters
    /// and installed models at the start are written first.
    ///
    /// # Errors
    /// [`LogError`] when the file cannot be created.
    pub fn start(hub: &mut Hub, settings: RecorderSettings, core: &Core) -> Result<Self, LogError> {
        let writer = LogWriter::create(&settings.path, &settings.metadata)?;
        let client = if settings.lossless {
            hub.connect_lossless(QUEUE)
        } else {
            hub.connect(QUEUE)
        };
        let stop = Arc::new(AtomicBool::new(false));
        let worker = Worker::new(writer, core);
        let samples = client.clone();
        let flag = stop.clone();
        let handle = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                let done = worker.run(&samples, &flag)?;
                let path = done.sink.path.clone();
                let (chunks, bytes) = done.sink.finish()?;
                Ok(RecorderReport {
                    path,
                    messages: done.messages,
                    dropped: 0,
                    chunks,
                    bytes,
                    cpu_seconds: done.cpu_seconds,
                    vehicle_seconds: done.vehicle_seconds,
                })
            })
            .map_err(|e| LogError::Io {
                path: settings.path.clone(),
                error: e,
            })?;
        Ok(Self {
            path: settings.path,
            stop,
            client,
            handle,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes what is still queued, finishes the file (its summary section) and reports.
    ///
    /// # Errors
    /// [`LogError`] when writing failed.
    pub fn finish(self) -> Result<RecorderReport, LogError> {
        self.stop.store(true, Ordering::Relaxed);
        let mut report = match self.handle.join() {
            Ok(result) => result?,
            Err(_) => {
                return Err(LogError::Format {
                    path: self.path,
                    what: "the recorder thread panicked".into(),
                });
            }
        };
        report.dropped = self.client.dropped();
        Ok(report)
    }
}

/// The MCAP writer with our channels.
struct LogWriter {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: [u16; Topic::ALL.len()],
    sequence: u32,
    last_chunk_us: Option<u64>,
    chunks: u64,
}

impl LogWriter {
    fn create(path: &Path, metadata: &BTreeMap<String, String>) -> Result<Self, LogError> {
        let io = |error| LogError::Io {
            path: path.to_path_buf(),
            error,
        };
        let mcap_error = |e: mcap::McapError| LogError::Mcap {
            path: path.to_path_buf(),
            error: e,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = File::create(path).map_err(io)?;
        let options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .profile("")
            .library(LIBRARY)
            // Chunks are closed by vehicle time, not size (a size far above a second's data).
            .chunk_size(Some(64 * 1024 * 1024))
            // The chunk is built in memory and written whole: a killed process leaves whole
            // chunks and at most a torn tail, never a chunk header with a length to come.
            .disable_seeking(true)
            // One thread: the recorder is a thread of its own, and no pool varies the output.
            .compression_threads(0);
        let mut mcap = options
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(mcap_error)?;
        mcap.write_metadata(&Metadata {
            name: "run".into(),
            metadata: metadata.clone(),
        })
        .map_err(mcap_error)?;
        let mut channels = [0u16; Topic::ALL.len()];
        for (slot, topic) in channels.iter_mut().zip(Topic::ALL) {
            let schema = serde_json::to_vec(&topic.schema()).unwrap_or_default();
            let schema_id = mcap
                .add_schema(&topic.schema_name(), "jsonschema", &schema)
                .map_err(mcap_error)?;
            *slot = mcap
                .add_channel(schema_id, topic.name(), "json", &BTreeMap::new())
                .map_err(mcap_error)?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            mcap,
            channels,
            sequence: 0,
            last_chunk_us: None,
            chunks: 0,
        })
    }

    fn error(&self, e: mcap::McapError) -> LogError {
        LogError::Mcap {
            path: self.path.clone(),
            error: e,
        }
    }

    fn finish(mut self) -> Result<(u64, u64), LogError> {
        self.mcap.finish().map_err(|e| self.error(e))?;
        let bytes = std::fs::metadata(&self.path).map_or(0, |m| m.len());
        Ok((self.chunks + 1, bytes))
    }
}

impl Sink for LogWriter {
    fn put(&mut self, topic: Topic, time_us: u64, json: &[u8]) -> Result<(), LogError> {
        let index = Topic::ALL.iter().position(|t| *t == topic).unwrap_or(0);
        self.sequence = self.sequence.wrapping_add(1);
        let ns = time_us.saturating_mul(1000);
        let header = MessageHeader {
            channel_id: self.channels[index],
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.mcap
            .write_to_known_channel(&header, json)
            .map_err(|e| self.error(e))
    }

    /// Closes the chunk when a vehicle second has passed since the last one closed.
    fn tick_done(&mut self, time_us: u64) -> Result<(), LogError> {
        let last = *self.last_chunk_us.get_or_insert(time_us);
        if time_us.saturating_sub(last) >= CHUNK_US {
            self.mcap.flush().map_err(|e| self.error(e))?;
            self.chunks += 1;
            self.last_chunk_us = Some(time_us);
        }
        Ok(())
    }
}
