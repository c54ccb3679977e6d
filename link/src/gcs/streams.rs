//! Message intervals: which telemetry messages are streamed how often, changed by
//! MAV_CMD_SET_MESSAGE_INTERVAL and reported by MESSAGE_INTERVAL, and scheduled without drift.

use crate::common::{MESSAGE_INTERVAL_DATA, MavMessage};

/// Why an interval was not set; the owner answers the command with the matching result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum IntervalError {
    /// The message is not one we stream (answer MAV_RESULT_UNSUPPORTED or DENIED).
    #[error("message {0} is not one we stream")]
    Unknown(u32),
    /// The interval is neither -1, 0 nor a positive number of microseconds that fits 32 bits.
    #[error("interval {0} us is not -1 (off), 0 (default) or a positive number of microseconds")]
    Invalid(i64),
}

#[derive(Debug, Clone)]
struct Stream {
    id: u32,
    default_us: Option<u32>,
    interval_us: Option<u32>,
    next_us: Option<u64>,
}

/// The streamed messages, each with its default and current interval.
#[derive(Debug, Clone)]
pub struct StreamTable {
    streams: Vec<Stream>,
}

impl StreamTable {
    /// A table of `(message id, default interval in µs)`, `None` for off by default.
    pub fn new(defaults: &[(u32, Option<u32>)]) -> Self {
        Self {
            streams: defaults
                .iter()
                .map(|&(id, default_us)| Stream {
                    id,
                    default_us: default_us.filter(|us| *us > 0),
                    interval_us: default_us.filter(|us| *us > 0),
                    next_us: None,
                })
                .collect(),
        }
    }

    fn find(&mut self, id: u32) -> Result<&mut Stream, IntervalError> {
        self.streams
            .iter_mut()
            .find(|s| s.id == id)
            .ok_or(IntervalError::Unknown(id))
    }

    /// Sets a stream's interval with MAVLink's meaning: -1 off, 0 back to the default, more
    /// than 0 that many microseconds. A changed interval starts with a message at once.
    ///
    /// # Errors
    /// [`IntervalError::Unknown`] for a message we do not stream, [`IntervalError::Invalid`]
    /// for other negative values or intervals beyond 32 bits.
    pub fn set_interval(&mut self, id: u32, interval_us: i64) -> Result<(), IntervalError> {
        let stream = self.find(id)?;
        let interval = match interval_us {
            -1 => None,
            0 => stream.default_us,
            us => Some(
                u32::try_from(us)
                    .ok()
                    .filter(|us| *us > 0)
                    .ok_or(IntervalError::Invalid(us))?,
            ),
        };
        if interval != stream.interval_us {
            stream.interval_us = interval;
            stream.next_us = None;
        }
        Ok(())
    }

    /// A stream's interval as MESSAGE_INTERVAL reports it (-1 when off), `None` if unknown.
    pub fn interval(&self, id: u32) -> Option<i32> {
        let stream = self.streams.iter().find(|s| s.id == id)?;
        Some(
            stream
                .interval_us
                .map_or(-1, |us| i32::try_from(us).unwrap_or(i32::MAX)),
        )
    }

    /// The MESSAGE_INTERVAL reply for a stream, `None` if unknown.
    pub fn message_interval(&self, id: u32) -> Option<MavMessage> {
        Some(MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
            interval_us: self.interval(id)?,
            message_id: u16::try_from(id).ok()?,
        }))
    }

    /// Appends to `out` the ids of the messages due at `now_us`. Each stream is due every
    /// interval on a fixed grid (no drift from late calls); one that fell more than an
    /// interval behind starts again from now instead of sending a burst.
    pub fn due(&mut self, now_us: u64, out: &mut Vec<u32>) {
        for stream in &mut self.streams {
            let Some(interval) = stream.interval_us.map(u64::from) else {
                continue;
            };
            let next = stream.next_us.unwrap_or(now_us);
            if next > now_us {
                continue;
            }
            out.push(stream.id);
            let mut following = next + interval;
            if following + interval <= now_us {
                following = now_us + interval;
            }
            stream.next_us = Some(following);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ATTITUDE: u32 = 30;
    const STATUS: u32 = 1;
    const DEBUG: u32 = 254;

    fn table() -> StreamTable {
        StreamTable::new(&[
            (ATTITUDE, Some(20_000)),
            (STATUS, Some(1_000_000)),
            (DEBUG, None),
        ])
    }

    fn count(table: &mut StreamTable, step_us: u64, until_us: u64, id: u32) -> usize {
        let mut out = Vec::new();
        let mut t = 0;
        while t < until_us {
            table.due(t, &mut out);
            t += step_us;
        }
        out.iter().filter(|i| **i == id).count()
    }

    #[test]
    fn a_50_hz_stream_sends_50_a_second_whatever_the_loop_rate() {
        assert_eq!(count(&mut table(), 1_000, 1_000_000, ATTITUDE), 50);
        assert_eq!(count(&mut table(), 7_000, 1_000_000, ATTITUDE), 50);
        assert_eq!(count(&mut table(), 1_000, 1_000_000, STATUS), 1);
        assert_eq!(count(&mut table(), 1_000, 1_000_000, DEBUG), 0);
    }

    #[test]
    fn a_stream_far_behind_resynchronises_without_a_burst() {
        let mut table = table();
        let mut out = Vec::new();
        table.due(0, &mut out);
        out.clear();
        table.due(500_000, &mut out); // the loop stalled for half a second
        table.due(501_000, &mut out);
        table.due(519_000, &mut out);
        assert_eq!(out.iter().filter(|i| **i == ATTITUDE).count(), 1);
        table.due(520_000, &mut out);
        assert_eq!(out.iter().filter(|i| **i == ATTITUDE).count(), 2);
    }

    #[test]
    fn intervals_follow_mavlink_semantics() {
        let mut table = table();
        table.set_interval(DEBUG, 100_000).unwrap();
        assert_eq!(table.interval(DEBUG), Some(100_000));
        assert_eq!(count(&mut table, 1_000, 1_000_000, DEBUG), 10);
        table.set_interval(ATTITUDE, -1).unwrap();
        assert_eq!(table.interval(ATTITUDE), Some(-1));
        table.set_interval(ATTITUDE, 0).unwrap();
        assert_eq!(table.interval(ATTITUDE), Some(20_000));
        table.set_interval(DEBUG, 0).unwrap();
        assert_eq!(table.interval(DEBUG), Some(-1), "off by default");
        assert_eq!(table.set_interval(99, 10), Err(IntervalError::Unknown(99)));
        assert_eq!(
            table.set_interval(STATUS, -2),
            Err(IntervalError::Invalid(-2))
        );
        assert_eq!(table.interval(99), None);
        let MavMessage::MESSAGE_INTERVAL(m) = table.message_interval(STATUS).unwrap() else {
            unreachable!()
        };
        assert_eq!((m.message_id, m.interval_us), (1, 1_000_000));
    }
}
