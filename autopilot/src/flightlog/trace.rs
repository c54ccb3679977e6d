//! The tracing events of the process, for the log's `/log` channel: a `tracing` layer hands
//! each event (warnings and worse by default) to every recorder and live view that listens,
//! through a bounded queue of its own (full: the event is dropped for that listener, never
//! waited on). The worker writes them at the vehicle time of the last tick it saw.

use std::fmt::Write;
use std::sync::{Mutex, OnceLock};

use crossbeam_channel::{Receiver, Sender, bounded};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer};

use super::channels::level;

/// A tracing event as `/log` carries it.
#[derive(Debug, Clone)]
pub struct TraceRecord {
    /// `foxglove.LogLevel`.
    pub level: u8,
    /// The message and its fields.
    pub message: String,
    /// Source file.
    pub file: String,
    /// Source line.
    pub line: u32,
}

fn listeners() -> &'static Mutex<Vec<Sender<TraceRecord>>> {
    static LISTENERS: OnceLock<Mutex<Vec<Sender<TraceRecord>>>> = OnceLock::new();
    LISTENERS.get_or_init(|| Mutex::new(Vec::new()))
}

/// A new listener's queue.
pub fn listen() -> Receiver<TraceRecord> {
    let (tx, rx) = bounded(256);
    if let Ok(mut list) = listeners().lock() {
        list.push(tx);
    }
    rx
}

/// The layer that feeds the listeners events of `max_level` and worse.
#[derive(Debug, Clone, Copy)]
pub struct LogLayer {
    /// The most verbose level passed on.
    pub max_level: Level,
}

struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }
}

impl<S: Subscriber> Layer<S> for LogLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        if *meta.level() > self.max_level {
            return;
        }
        let Ok(mut list) = listeners().lock() else {
            return;
        };
        if list.is_empty() {
            return;
        }
        let mut message = Message(String::new());
        event.record(&mut message);
        let record = TraceRecord {
            level: match *meta.level() {
                Level::ERROR => level::ERROR,
                Level::WARN => level::WARNING,
                Level::INFO => level::INFO,
                _ => level::DEBUG,
            },
            message: format!("{}: {}", meta.target(), message.0.trim()),
            file: meta.file().unwrap_or_default().to_string(),
            line: meta.line().unwrap_or(0),
        };
        // A listener that is gone is forgotten; a full one misses this event.
        list.retain(|tx| {
            !matches!(
                tx.try_send(record.clone()),
                Err(crossbeam_channel::TrySendError::Disconnected(_))
            )
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::layer::SubscriberExt;

    #[test]
    fn warnings_reach_every_listener_and_info_does_not() {
        let subscriber = tracing_subscriber::registry().with(LogLayer {
            max_level: Level::WARN,
        });
        let (a, b) = (listen(), listen());
        tracing::subscriber::with_default(subscriber, || {
            tracing::info!("not this");
            tracing::warn!(silent_s = 1.5, "the board has stopped sending frames");
        });
        for rx in [a, b] {
            let got: Vec<_> = rx
                .try_iter()
                .filter(|r| r.message.contains("board"))
                .collect();
            assert_eq!(got.len(), 1);
            assert_eq!(got[0].level, level::WARNING);
            assert!(
                got[0].message.ends_with("frames silent_s=1.5"),
                "{}",
                got[0].message
            );
            assert!(got[0].line > 0);
        }
    }
}
