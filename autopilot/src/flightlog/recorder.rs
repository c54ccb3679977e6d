//! The flight recorder: a thread that takes the hub's samples from its own bounded queue and
//! writes them into an MCAP file (zstd chunks, one JSON schema per channel). A chunk is closed
//! (written whole and flushed to the file) every vehicle second, so a killed process loses at
//! most the last second. The file holds vehicle time only and fixed header strings: two seeded
//! SITL runs give the same bytes.
//!
//! The MAVLink traffic of the board's link and of each ground-station link goes onto channels of
//! its own (`/mavlink/hal/in`, `/mavlink/gcs/0/out`, ...; message encoding `mavlink2`, no
//! schema: each message is one frame's bytes as on the wire), through a tap of the link's reader
//! and writer into a bounded queue of the recorder's, never blocking the link (drops counted).
//! A ground station's traffic follows wall-clock timers and the station itself, so a run with a
//! ground-station link is not byte-for-byte repeatable; SITL without one (`--gcs none`) is.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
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

/// Queue of the links' frames: about two seconds of a busy ground-station link and the board.
pub const WIRE_QUEUE: usize = 4096;

/// The message encoding of the raw MAVLink channels.
pub const MAVLINK_ENCODING: &str = "mavlink2";

/// A raw MAVLink channel: its topic and the link's address (the channel's metadata).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct WireChannel {
    pub(crate) topic: String,
    pub(crate) address: String,
}

/// The raw channels asked for so far (they are added to the file when their first frame comes).
pub(crate) type WireChannels = Arc<Mutex<Vec<WireChannel>>>;

/// A chunk is closed after this much vehicle time, us.
pub const CHUNK_US: u64 = 1_000_000;

/// The MCAP header's library string (no version or date: the file must not vary by build).
pub const LIBRARY: &str = "ballbot";

/// What to record and how.
#[derive(Debug, Clone)]
pub struct RecorderSettings {
    /// The file to write.
    pub path: PathBuf,
    /// Wait for the recorder rather than drop (lockstep SITL at `--speed max`). Such a log must
    /// be the same for the same seed, so it also leaves out the wall-clock figures (the tick's
    /// duration on `/mpc`).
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
    /// MAVLink frames of the links written to the raw channels.
    pub wire_frames: u64,
    /// MAVLink frames the links' queue dropped (the recorder was too slow).
    pub wire_dropped: u64,
}

/// A running recorder.
#[derive(Debug)]
pub struct Recorder {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    /// The samples the recorder's queue dropped (the queue itself lives in the thread only: a
    /// thread that failed must not leave a lossless queue for the run to wait on).
    dropped: Arc<AtomicU64>,
    handle: JoinHandle<Option<Result<RecorderReport, LogError>>>,
    wire: crossbeam_channel::Sender<link::TappedFrame>,
    wire_channels: WireChannels,
    wire_dropped: Arc<AtomicU64>,
}

impl Recorder {
    /// Creates the file and starts the recorder on its own hub client; the core's parameters
    /// and installed models at the start are written first.
    ///
    /// # Errors
    /// [`LogError`] when the file cannot be created.
    pub fn start(hub: &mut Hub, settings: RecorderSettings, core: &Core) -> Result<Self, LogError> {
        let writer = LogWriter::create(&settings.path, &settings.metadata)?;
        let watch = hub.watch().clone();
        let client = if settings.lossless {
            hub.connect_lossless(QUEUE)
        } else {
            hub.connect(QUEUE)
        };
        let stop = Arc::new(AtomicBool::new(false));
        let (wire, wire_frames) = crossbeam_channel::bounded(WIRE_QUEUE);
        let wire_channels = WireChannels::default();
        let worker = Worker::new(writer, core)
            .with_wire(wire_frames, wire_channels.clone())
            .with_wall_times(!settings.lossless);
        let dropped = client.dropped_counter();
        let samples = client;
        let flag = stop.clone();
        let reports = watch.clone();
        let handle = watch
            .spawn("recorder", None, move || {
                let written = record(worker, &samples, &flag);
                if let Err(e) = &written {
                    // The run goes on without its log; it hears of it at its next tick.
                    reports.report("recorder", format!("the flight log stopped: {e}"));
                }
                written
            })
            .map_err(|e| LogError::Io {
                path: settings.path.clone(),
                error: e,
            })?;
        Ok(Self {
            path: settings.path,
            stop,
            dropped,
            handle,
            wire,
            wire_channels,
            wire_dropped: Arc::new(AtomicU64::new(0)),
        })
    }

    /// Taps for a copy of one link's traffic, on the channels `{prefix}/in` and `{prefix}/out`
    /// (`prefix` such as `/mavlink/hal`), with the link's `address` in their metadata.
    pub fn link_taps(&self, prefix: &str, address: &str) -> link::LinkTaps {
        let mut channels = self
            .wire_channels
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let first = channels.len() as u16;
        for direction in ["in", "out"] {
            channels.push(WireChannel {
                topic: format!("{prefix}/{direction}"),
                address: address.to_string(),
            });
        }
        link::LinkTaps::new(
            self.wire.clone(),
            first,
            first + 1,
            self.wire_dropped.clone(),
        )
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
            Ok(Some(result)) => result?,
            Ok(None) | Err(_) => {
                return Err(LogError::Format {
                    path: self.path,
                    what: "the recorder thread panicked (the run's thread_failures say why)".into(),
                });
            }
        };
        report.dropped = self.dropped.load(Ordering::Relaxed);
        report.wire_dropped = self.wire_dropped.load(Ordering::Relaxed);
        Ok(report)
    }
}

/// The recorder thread: the samples into the file until the run ends, then the file finished.
fn record(
    worker: Worker<LogWriter>,
    samples: &HubClient,
    stop: &AtomicBool,
) -> Result<RecorderReport, LogError> {
    let done = worker.run(samples, stop)?;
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
        wire_frames: done.wire_frames,
        wire_dropped: 0,
    })
}

/// The MCAP writer with our channels.
struct LogWriter {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: [u16; Topic::ALL.len()],
    /// The MCAP channel of each raw channel index, once added.
    wire_ids: Vec<Option<u16>>,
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
            wire_ids: Vec::new(),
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

    /// One message on channel `channel_id` at vehicle time `time_us` (log and publish time).
    fn write(&mut self, channel_id: u16, time_us: u64, data: &[u8]) -> Result<(), LogError> {
        self.sequence = self.sequence.wrapping_add(1);
        let ns = time_us.saturating_mul(1000);
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.mcap
            .write_to_known_channel(&header, data)
            .map_err(|e| self.error(e))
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
        self.write(self.channels[index], time_us, json)
    }

    fn put_wire(
        &mut self,
        index: u16,
        channel: &WireChannel,
        time_us: u64,
        bytes: &[u8],
    ) -> Result<(), LogError> {
        let index = usize::from(index);
        if self.wire_ids.len() <= index {
            self.wire_ids.resize(index + 1, None);
        }
        let id = match self.wire_ids[index] {
            Some(id) => id,
            None => {
                let metadata = BTreeMap::from([("address".to_string(), channel.address.clone())]);
                let id = self
                    .mcap
                    .add_channel(0, &channel.topic, MAVLINK_ENCODING, &metadata)
                    .map_err(|e| self.error(e))?;
                self.wire_ids[index] = Some(id);
                id
            }
        };
        self.write(id, time_us, bytes)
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
