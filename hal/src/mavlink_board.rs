//! The real board (or the emulated microcontroller) over a MAVLink transport.

use std::time::{Duration, Instant};

use link::{FrameReader, FrameStats, FrameWriter, Transport};

use crate::dialect::MavMessage;
use crate::wire::{self, AUTOPILOT_COMPONENT, SYSTEM_ID};
use crate::{Board, BoardError, MotorCommand, SensorFrame};

/// A board reached over serial or UDP in the HAL dialect.
pub struct MavlinkBoard {
    transport: Box<dyn Transport>,
    reader: FrameReader<MavMessage>,
    writer: FrameWriter,
    timeout: Duration,
    last_heartbeat: Option<Instant>,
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
        }
    }

    /// Opens the board at an address (`serial:PATH:BAUD`, `udp:HOST:PORT`).
    ///
    /// # Errors
    /// A [`link::LinkError`] naming the device or address.
    pub fn open(address: &link::Address, timeout: Duration) -> Result<Self, BoardError> {
        Ok(Self::new(link::open(address)?, timeout))
    }

    /// What the reader has counted, bad frames included.
    pub fn stats(&self) -> FrameStats {
        self.reader.stats()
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
                if let MavMessage::BALLBOT_SENSOR(data) = received.message {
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
        Some(self.reader.stats())
    }
}
