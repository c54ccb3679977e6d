//! The real board (or the emulated microcontroller) over a MAVLink transport.

use std::time::{Duration, Instant};

use link::{FrameReader, FrameStats, FrameWriter, LinkTaps, Transport, WireClock, WireTap};

use crate::dialect::MavMessage;
use crate::wire::{self, AUTOPILOT_COMPONENT, BOARD_COMPONENT, SYSTEM_ID};
use crate::{Board, BoardError, MotorCommand, SensorFrame};

/// A board reached over serial or UDP in the HAL dialect.
pub struct MavlinkBoard {
    transport: Box<dyn Transport>,
    reader: FrameReader<MavMessage>,
    writer: FrameWriter,
    timeout: Duration,
    last_heartbeat: Option<Instant>,
    foreign: u64,
    /// The received frames' tap and the clock both taps stamp with (the last sensor frame's
    /// time), when the traffic is logged.
    tap: Option<(WireTap, WireClock)>,
}

impl MavlinkBoard {
    /// A board over a transport; a frame that does not arrive within `timeout` is an error.
    pub fn new(transport: Box<dyn Transport>, timeout: Duration) -> Self {
        Self {
            transport,
            reader: FrameReader::new(),
            writer: FrameWriter::new(SYSTEM_ID, AUTOPILOT_COMPONENT),
            timeout,
            last_heartbeat: None,
            foreign: 0,
            tap: None,
        }
    }

    /// Opens the board at an address (`serial:PATH:BAUD`, `udp:HOST:PORT`).
    ///
    /// # Errors
    /// A [`link::LinkError`] naming the device or address.
    pub fn open(address: &link::Address, timeout: Duration) -> Result<Self, BoardError> {
        Ok(Self::new(link::open(address)?, timeout))
    }

    /// What the reader has counted, bad frames included, with the sensor messages ignored
    /// for their sender in [`FrameStats::foreign`].
    pub fn stats(&self) -> FrameStats {
        FrameStats {
            foreign: self.foreign,
            ..self.reader.stats()
        }
    }

    fn announce(&mut self) -> Result<(), BoardError> {
        // A UDP board learns where we are from our heartbeat; a serial one ignores it.
        let due = self
            .last_heartbeat
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
        if due {
            let bytes = self.writer.encode(&wire::heartbeat());
            self.transport.send(bytes).map_err(link::LinkError::Io)?;
            self.last_heartbeat = Some(Instant::now());
        }
        Ok(())
    }
}

impl Board for MavlinkBoard {
    fn read_frame(&mut self) -> Result<SensorFrame, BoardError> {
        let deadline = Instant::now() + self.timeout;
        loop {
            while let Some(received) = self.reader.next_message() {
                let h = received.header;
                let ours = h.system_id == u32::from(SYSTEM_ID) && h.component_id == BOARD_COMPONENT;
                if let Some((tap, clock)) = &self.tap {
                    // Our board's sensor frame sets the time its traffic is stamped with; a
                    // foreign sender's frame is on the wire too, but its clock is not ours.
                    if let (MavMessage::BALLBOT_SENSOR(data), true) = (&received.message, ours) {
                        clock.set(data.time_usec);
                    }
                    if let Some(bytes) = self.reader.last_frame() {
                        tap.frame(bytes);
                    }
                }
                if let MavMessage::BALLBOT_SENSOR(data) = received.message {
                    // Only the microcontroller's own frames steer the motors: a sensor message
                    // from another system or component (a second board on a shared radio, a
                    // tool replaying a log) is ignored and counted.
                    if !ours {
                        self.foreign += 1;
                        continue;
                    }
                    return Ok(wire::sensor_frame(&data));
                }
            }
            self.announce()?;
            let now = Instant::now();
            if now >= deadline {
                return Err(BoardError::Timeout(self.timeout));
            }
            let wait = (deadline - now).min(Duration::from_millis(100));
            let space = self.reader.space();
            let n = self
                .transport
                .recv(space, wait)
                .map_err(link::LinkError::Io)?;
            self.reader.fill(n);
        }
    }

    fn write_command(&mut self, command: &MotorCommand) -> Result<(), BoardError> {
        let bytes = self.writer.encode(&wire::motor_message(command));
        self.transport.send(bytes).map_err(link::LinkError::Io)?;
        Ok(())
    }

    fn link_stats(&self) -> Option<FrameStats> {
        Some(self.stats())
    }

    fn tap_wire(&mut self, taps: LinkTaps) -> bool {
        let clock = taps.clock().clone();
        self.writer.set_tap(Some(taps.sent));
        self.tap = Some((taps.received, clock));
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::BOARD_COMPONENT;
    use link::{Address, UdpMode, UdpTransport};

    fn udp(mode: UdpMode, port: u16) -> UdpTransport {
        UdpTransport::open(&Address::Udp {
            mode,
            host: "127.0.0.1".into(),
            port,
        })
        .expect("a UDP socket")
    }

    #[test]
    fn a_sensor_frame_from_another_system_or_component_is_ignored_and_counted() {
        let ours = udp(UdpMode::In, 0);
        let port = ours.local_addr().unwrap().port();
        let mut theirs = udp(UdpMode::Out, port);
        let mut board = MavlinkBoard::new(Box::new(ours), Duration::from_secs(5));
        // Another robot's board, our autopilot's own id, then our board.
        for (system, component, t) in [
            (2, BOARD_COMPONENT, 1),
            (SYSTEM_ID, AUTOPILOT_COMPONENT, 2),
            (SYSTEM_ID, BOARD_COMPONENT, 3),
        ] {
            let frame = SensorFrame {
                time_us: t,
                ..SensorFrame::default()
            };
            let mut writer = FrameWriter::new(system, component);
            theirs
                .send(writer.encode(&wire::sensor_message(&frame)))
                .unwrap();
        }
        // read_frame waits at most its 5 s timeout: the test cannot hang.
        let frame = board.read_frame().expect("our board's frame");
        assert_eq!(frame.time_us, 3, "the foreign frames were not taken");
        assert_eq!(board.stats().foreign, 2);
        assert_eq!(board.link_stats().unwrap().foreign, 2);
        assert_eq!(board.stats().bad_frames(), 0, "not corruption");
    }
}
