//! The runtime's hub: the two interfaces every client of a run (ground stations, missions, the
//! flight recorder) shares.
//!
//! - **Commands in.** A client sends a [`Request`]: a core [`Command`] and, if it wants to know,
//!   a reply channel. The run feeds requests to the core at the next tick and answers each with
//!   its [`Outcome`] (accepted, denied and why, not now and why), so a ground station can answer
//!   COMMAND_ACK with the real result.
//! - **Telemetry and events out.** Each subscriber has its own bounded queue of [`Sample`]s: one
//!   per tick and one per event. The control tick never blocks and never allocates on them: a
//!   full queue drops the sample and counts it for that subscriber.
//!
//! Clients are connected before the run starts ([`Hub::connect`], [`Hub::commander`]); the run
//! borrows the hub.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use hal::{MotorCommand, SensorFrame, SensorStatus};

use crate::core::MpcStep;
use crate::mode::{Command, Event, Outcome};
use crate::{Mode, Telemetry};

/// Requests the run takes per tick at most (the rest wait for the next tick): a parameter file
/// of 80 values goes in within 10 ticks, and a tick's events always have room.
pub const REQUESTS_PER_TICK: usize = 8;

/// How long a request may wait for the run: one older than this is refused, not carried out
/// (an arm done seconds after it was sent would surprise whoever sent it).
pub const REQUEST_LIFETIME: Duration = Duration::from_secs(2);

/// A command from a client, with where to send its outcome.
#[derive(Debug, Clone)]
pub struct Request {
    /// The command.
    pub command: Command,
    /// Where the outcome goes (a bounded channel of room one is enough).
    pub reply: Option<Sender<Outcome>>,
    /// Refused, not carried out, if the run takes it after this.
    pub expires: Instant,
}

impl Request {
    /// Answers it with a refusal, not carrying it out (never blocks).
    pub fn refuse(self, why: &'static str) {
        if let Some(reply) = self.reply {
            let _ = reply.try_send(Outcome::NotNow(why));
        }
    }
}

/// Counters of the board link, as the run sees them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BoardLink {
    /// Frames received.
    pub frames: u64,
    /// Frames lost to corruption.
    pub bad_frames: u64,
    /// Frames that did not arrive in time.
    pub timeouts: u64,
}

/// One tick as the clients see it.
#[derive(Debug, Clone, Copy)]
pub struct TickSample {
    /// The core's telemetry.
    pub telemetry: Telemetry,
    /// The sensor frame's status flags.
    pub sensors: SensorStatus,
    /// How long the tick took, us.
    pub tick_us: f32,
    /// The tick's budget (the loop period), us.
    pub budget_us: f32,
    /// The board link.
    pub board: BoardLink,
    /// The sensor frame as it was received (the flight log's `/sensors`).
    pub frame: SensorFrame,
    /// The motor command sent for it.
    pub motor: MotorCommand,
    /// Each plane's MPC solve, on the ticks that solved one.
    pub mpc: [Option<MpcStep>; 2],
}

/// What the run reports besides ticks.
#[derive(Debug, Clone)]
// A core event (a command carries its waypoint path inline) is copied by value into each
// queue, as a tick sample is: boxing it would allocate for every event.
#[allow(clippy::large_enum_variant)]
pub enum RunEvent {
    /// The core reported an event at vehicle time `t_us`.
    Core {
        /// Vehicle time, us.
        t_us: u64,
        /// The event.
        event: Event,
    },
    /// An identification finished (one entry per plane).
    Identified(Arc<[crate::runtime::IdentifyOutcome]>),
    /// The identification worker failed (it panicked): nothing was identified.
    IdentificationFailed(Arc<str>),
    /// A mission's message (its `log`, or why it was aborted).
    MissionLog(Arc<str>),
    /// A mission's call that changed the vehicle, as its journal holds it, seen at vehicle
    /// time `t_us`.
    MissionStep {
        /// Vehicle time, us.
        t_us: u64,
        /// The step.
        step: Arc<missions::Step>,
    },
    /// The mission ended at vehicle time `t_us`: `completed`, `failed: ...` or `aborted: ...`.
    MissionEnded {
        /// Vehicle time, us.
        t_us: u64,
        /// How.
        end: Arc<str>,
    },
    /// A helper thread (the recorder, a ground-station link, ...) failed; the run goes on.
    ThreadFailed(Arc<crate::watch::ThreadFailure>),
    /// The run ended, in this mode.
    Ended(Mode),
}

/// What a subscriber receives.
#[derive(Debug, Clone)]
// A tick sample is copied by value into each queue: boxing it would allocate in the tick.
#[allow(clippy::large_enum_variant)]
pub enum Sample {
    /// One control tick.
    Tick(TickSample),
    /// Something happened.
    Event(RunEvent),
}

#[derive(Debug)]
struct Subscriber {
    queue: Sender<Sample>,
    dropped: Arc<AtomicU64>,
    /// Waits for room instead of dropping (lockstep SITL's recorder: the log is complete).
    lossless: bool,
}

/// The hub of a run.
#[derive(Debug)]
pub struct Hub {
    requests: Sender<Request>,
    incoming: Receiver<Request>,
    subscribers: Vec<Subscriber>,
    watch: crate::watch::ThreadWatch,
}

impl Default for Hub {
    fn default() -> Self {
        Self::new(256)
    }
}

/// A client's end: send commands, receive samples.
#[derive(Debug, Clone)]
pub struct HubClient {
    /// Commands in.
    pub commander: Commander,
    /// Telemetry and events out.
    pub samples: Receiver<Sample>,
    dropped: Arc<AtomicU64>,
}

impl HubClient {
    /// Samples dropped because this client's queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The counter of [`HubClient::dropped`], to read after the client itself has gone (a
    /// lossless client's queue must go with its thread, or the run would wait on it forever).
    pub fn dropped_counter(&self) -> Arc<AtomicU64> {
        self.dropped.clone()
    }
}

/// Sends commands into a run.
#[derive(Debug, Clone)]
pub struct Commander {
    requests: Sender<Request>,
}

/// Why a command could not be sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SendError {
    /// The command queue is full (the run is not keeping up, or it is paused).
    #[error("the command queue is full")]
    Full,
    /// The run has ended.
    #[error("the run has ended")]
    Ended,
}

impl Commander {
    /// Sends a command; `Some(receiver)` gets its outcome after the tick that carried it out.
    ///
    /// # Errors
    /// [`SendError`] when the queue is full or the run has ended.
    pub fn send(&self, command: Command) -> Result<Receiver<Outcome>, SendError> {
        let (tx, rx) = bounded(1);
        self.try_send(Request {
            command,
            reply: Some(tx),
            expires: Instant::now() + REQUEST_LIFETIME,
        })?;
        Ok(rx)
    }

    /// Sends a command without asking for its outcome.
    ///
    /// # Errors
    /// As [`Commander::send`].
    pub fn notify(&self, command: Command) -> Result<(), SendError> {
        self.try_send(Request {
            command,
            reply: None,
            expires: Instant::now() + REQUEST_LIFETIME,
        })
    }

    fn try_send(&self, request: Request) -> Result<(), SendError> {
        self.requests.try_send(request).map_err(|e| match e {
            TrySendError::Full(_) => SendError::Full,
            TrySendError::Disconnected(_) => SendError::Ended,
        })
    }
}

impl Hub {
    /// A hub whose command queue holds `capacity` requests.
    pub fn new(capacity: usize) -> Self {
        let (requests, incoming) = bounded(capacity);
        Self {
            requests,
            incoming,
            subscribers: Vec::new(),
            watch: crate::watch::ThreadWatch::default(),
        }
    }

    /// A client with a queue of `capacity` samples (a second of ticks is 200).
    pub fn connect(&mut self, capacity: usize) -> HubClient {
        self.subscribe(capacity, false)
    }

    /// A client whose queue the run waits on when it is full, so it misses nothing: for SITL
    /// at `--speed max`, where vehicle time stands still while the run waits (never on a robot,
    /// whose tick must not block).
    pub fn connect_lossless(&mut self, capacity: usize) -> HubClient {
        self.subscribe(capacity, true)
    }

    fn subscribe(&mut self, capacity: usize, lossless: bool) -> HubClient {
        let (queue, samples) = bounded(capacity);
        let dropped = Arc::new(AtomicU64::new(0));
        self.subscribers.push(Subscriber {
            queue,
            dropped: dropped.clone(),
            lossless,
        });
        HubClient {
            commander: self.commander(),
            samples,
            dropped,
        }
    }

    /// Where the clients' threads report that they failed (the run reports it on).
    pub fn watch(&self) -> &crate::watch::ThreadWatch {
        &self.watch
    }

    /// A sender of commands only.
    pub fn commander(&self) -> Commander {
        Commander {
            requests: self.requests.clone(),
        }
    }

    /// The next waiting request, if any (never blocks).
    pub fn next_request(&self) -> Option<Request> {
        self.incoming.try_recv().ok()
    }

    /// Offers a sample to every subscriber; a full queue drops it and counts (never blocks),
    /// except a lossless subscriber's, which is waited on.
    pub fn publish(&self, sample: &Sample) {
        for s in &self.subscribers {
            if s.lossless {
                // A gone subscriber (a recorder that stopped) is not waited on.
                let _ = s.queue.send(sample.clone());
                continue;
            }
            match s.queue.try_send(sample.clone()) {
                Ok(()) | Err(TrySendError::Disconnected(_)) => {}
                Err(TrySendError::Full(_)) => {
                    s.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }

    /// Samples dropped so far, summed over subscribers.
    pub fn dropped(&self) -> u64 {
        self.subscribers
            .iter()
            .map(|s| s.dropped.load(Ordering::Relaxed))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_queue_drops_and_counts_without_blocking() {
        let mut hub = Hub::new(4);
        let client = hub.connect(2);
        for _ in 0..5 {
            hub.publish(&Sample::Event(RunEvent::Ended(Mode::Idle)));
        }
        assert_eq!(client.samples.len(), 2);
        assert_eq!(client.dropped(), 3);
        assert_eq!(hub.dropped(), 3);
    }

    #[test]
    fn commands_carry_their_reply() {
        let hub = Hub::new(2);
        let commander = hub.commander();
        let reply = commander.send(Command::Arm).unwrap();
        commander.notify(Command::Disarm).unwrap();
        assert_eq!(commander.notify(Command::Disarm), Err(SendError::Full));
        let first = hub.next_request().unwrap();
        assert_eq!(first.command, Command::Arm);
        first.reply.unwrap().send(Outcome::Accepted).unwrap();
        assert_eq!(reply.recv().unwrap(), Outcome::Accepted);
        assert!(hub.next_request().unwrap().reply.is_none());
        assert!(hub.next_request().is_none());
    }

    #[test]
    fn a_lossless_subscriber_is_waited_on() {
        let mut hub = Hub::new(2);
        let client = hub.connect_lossless(1);
        let reader = std::thread::spawn(move || {
            let mut n = 0;
            while client.samples.recv().is_ok() {
                n += 1;
            }
            (n, client.dropped())
        });
        for _ in 0..50 {
            hub.publish(&Sample::Event(RunEvent::Ended(Mode::Idle)));
        }
        drop(hub);
        assert_eq!(reader.join().unwrap(), (50, 0));
    }

    #[test]
    fn a_gone_subscriber_is_not_counted_as_slow() {
        let mut hub = Hub::new(2);
        drop(hub.connect(1));
        hub.publish(&Sample::Event(RunEvent::Ended(Mode::Idle)));
        hub.publish(&Sample::Event(RunEvent::Ended(Mode::Idle)));
        assert_eq!(hub.dropped(), 0);
    }
}
