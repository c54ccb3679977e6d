//! The live view (`--live [ADDRESS]`): the log's channels served over the Foxglove WebSocket
//! protocol (the `foxglove` crate's server, subprotocol `foxglove.sdk.v1`), so Foxglove shows
//! the robot while it runs. It is a hub client like any other: its queue drops when it is slow,
//! and the control tick never waits on it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};

use super::LogError;
use super::channels::Topic;
use super::recorder::QUEUE;
use super::worker::{Sink, Worker};
use crate::Core;
use crate::hub::{Hub, HubClient};

/// Where the live view listens unless told.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";

/// A running live view.
pub struct LiveView {
    address: String,
    port: u16,
    server: WebSocketServerHandle,
    stop: Arc<AtomicBool>,
    client: HubClient,
    handle: JoinHandle<Option<Result<(), LogError>>>,
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView")
            .field("address", &self.address)
            .finish()
    }
}

/// The server's channels, one per topic.
struct LiveSink {
    channels: Vec<Arc<RawChannel>>,
    /// The channels live as long as their context.
    _context: Arc<Context>,
}

impl Sink for LiveSink {
    fn put(&mut self, topic: Topic, time_us: u64, json: &[u8]) -> Result<(), LogError> {
        let index = Topic::ALL.iter().position(|t| *t == topic).unwrap_or(0);
        self.channels[index].log_with_meta(
            json,
            PartialMetadata {
                log_time: Some(time_us.saturating_mul(1000)),
            },
        );
        Ok(())
    }
}

fn failed(address: &str, what: String) -> LogError {
    LogError::Format {
        path: format!("--live {address}").into(),
        what,
    }
}

impl LiveView {
    /// Starts the server on `address` (`HOST:PORT`; port 0 picks a free one) and its hub client.
    ///
    /// # Errors
    /// [`LogError`] naming the address when it does not parse or cannot be bound.
    pub fn start(hub: &mut Hub, address: &str, core: &Core) -> Result<Self, LogError> {
        let (host, port) = address
            .rsplit_once(':')
            .and_then(|(h, p)| Some((h.trim_matches(['[', ']']), p.parse::<u16>().ok()?)))
            .ok_or_else(|| failed(address, "not HOST:PORT (e.g. 127.0.0.1:8765)".into()))?;
        let context = Context::new();
        let mut channels = Vec::with_capacity(Topic::ALL.len());
        for topic in Topic::ALL {
            let schema = serde_json::to_vec(&topic.schema()).unwrap_or_default();
            let channel = context
                .channel_builder(topic.name())
                .message_encoding("json")
                .schema(Schema::new(topic.schema_name(), "jsonschema", schema))
                .build_raw()
                .map_err(|e| failed(address, format!("channel {}: {e}", topic.name())))?;
            channels.push(channel);
        }
        let server = context
            .websocket_server()
            .name("ballbot")
            .bind(host, port)
            .start_blocking()
            .map_err(|e| failed(address, format!("cannot serve: {e}")))?;
        let port = server.port();
        let client = hub.connect(QUEUE);
        let stop = Arc::new(AtomicBool::new(false));
        let worker = Worker::new(
            LiveSink {
                channels,
                _context: context,
            },
            core,
        );
        let (samples, flag) = (client.clone(), stop.clone());
        let watch = hub.watch().clone();
        let handle = hub
            .watch()
            .spawn("live-view", None, move || {
                let served = worker.run(&samples, &flag).map(|_| ());
                if let Err(e) = &served {
                    watch.report("live-view", format!("the live view stopped: {e}"));
                }
                served
            })
            .map_err(|e| failed(address, e.to_string()))?;
        Ok(Self {
            address: format!("{host}:{port}"),
            port,
            server,
            stop,
            client,
            handle,
        })
    }

    /// The address it serves on (with the port it got).
    pub fn address(&self) -> &str {
        &self.address
    }

    /// The port it serves on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Stops the server; the samples its queue dropped.
    pub fn finish(self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.handle.join();
        self.server.stop().wait_blocking();
        self.client.dropped()
    }
}
