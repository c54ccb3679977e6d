//! A copy of a link's traffic, frame by frame, for a flight log: every frame a
//! [`FrameReader`](crate::FrameReader) accepts (its CRC and signature passed, parsed or not)
//! and every frame a [`FrameWriter`](crate::FrameWriter) encodes, as the bytes on the wire.
//!
//! The tap never blocks and never allocates: a frame is copied into a fixed [`TappedFrame`]
//! and offered to a bounded queue; when the queue is full it is dropped and counted. The time
//! a frame is stamped with is the owner's: it sets the link's [`WireClock`] (the vehicle time of
//! the last sensor frame, for instance), since a link knows nothing of vehicle time.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crossbeam_channel::{Sender, TrySendError};

/// The longest MAVLink 2 frame: header 10, payload 255, CRC 2, signature 13.
pub const MAX_FRAME_LEN: usize = 280;

/// One frame as it was on the wire.
#[derive(Clone, Copy)]
pub struct TappedFrame {
    /// The owner's time when the frame passed, us.
    pub time_us: u64,
    /// Which channel of the tap's owner (one per link and direction).
    pub channel: u16,
    len: u16,
    bytes: [u8; MAX_FRAME_LEN],
}

impl TappedFrame {
    /// The frame's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }
}

impl std::fmt::Debug for TappedFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TappedFrame")
            .field("time_us", &self.time_us)
            .field("channel", &self.channel)
            .field("len", &self.len)
            .finish_non_exhaustive()
    }
}

/// The time a link's frames are stamped with, set by the link's owner.
#[derive(Debug, Clone, Default)]
pub struct WireClock(Arc<AtomicU64>);

impl WireClock {
    /// Sets the time, us.
    pub fn set(&self, time_us: u64) {
        self.0.store(time_us, Ordering::Relaxed);
    }

    fn now(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

/// One direction of one link: where its frames go.
#[derive(Debug, Clone)]
pub struct WireTap {
    queue: Sender<TappedFrame>,
    channel: u16,
    clock: WireClock,
    dropped: Arc<AtomicU64>,
}

impl WireTap {
    /// A tap of `channel` into `queue`, stamped by `clock`, counting drops in `dropped`.
    pub fn new(
        queue: Sender<TappedFrame>,
        channel: u16,
        clock: WireClock,
        dropped: Arc<AtomicU64>,
    ) -> Self {
        Self {
            queue,
            channel,
            clock,
            dropped,
        }
    }

    /// The clock this tap stamps with.
    pub fn clock(&self) -> &WireClock {
        &self.clock
    }

    /// Offers one frame (longer ones than a MAVLink 2 frame are cut, which cannot happen for
    /// what the reader and writer pass).
    pub fn frame(&self, bytes: &[u8]) {
        let len = bytes.len().min(MAX_FRAME_LEN);
        let mut frame = TappedFrame {
            time_us: self.clock.now(),
            channel: self.channel,
            len: len as u16,
            bytes: [0; MAX_FRAME_LEN],
        };
        frame.bytes[..len].copy_from_slice(&bytes[..len]);
        match self.queue.try_send(frame) {
            Ok(()) | Err(TrySendError::Disconnected(_)) => {}
            Err(TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

/// Both directions of one link, on one clock.
#[derive(Debug, Clone)]
pub struct LinkTaps {
    /// The frames received.
    pub received: WireTap,
    /// The frames sent.
    pub sent: WireTap,
}

impl LinkTaps {
    /// Taps of channels `received` and `sent` into `queue`, counting drops in `dropped`.
    pub fn new(
        queue: Sender<TappedFrame>,
        received: u16,
        sent: u16,
        dropped: Arc<AtomicU64>,
    ) -> Self {
        let clock = WireClock::default();
        Self {
            received: WireTap::new(queue.clone(), received, clock.clone(), dropped.clone()),
            sent: WireTap::new(queue, sent, clock, dropped),
        }
    }

    /// The clock both directions are stamped with.
    pub fn clock(&self) -> &WireClock {
        &self.sent.clock
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_is_stamped_by_its_clock_and_a_full_queue_counts() {
        let (tx, rx) = crossbeam_channel::bounded(1);
        let clock = WireClock::default();
        let dropped = Arc::new(AtomicU64::new(0));
        let tap = WireTap::new(tx, 3, clock.clone(), dropped.clone());
        clock.set(42);
        tap.frame(&[0xFD, 1, 2]);
        tap.frame(&[0xFD, 4]);
        let frame = rx.try_recv().unwrap();
        assert_eq!(
            (frame.time_us, frame.channel, frame.bytes()),
            (42, 3, &[0xFD, 1, 2][..])
        );
        assert!(rx.try_recv().is_err());
        assert_eq!(dropped.load(Ordering::Relaxed), 1);
    }
}
