use std::io::{self, Read, Write};
use std::time::Duration;

use serialport::SerialPort;

use crate::LinkError;
use crate::transport::{Transport, is_timeout};

/// A serial port (a USB CDC device, a UART, or one end of a pseudo-terminal pair).
pub struct SerialTransport {
    port: Box<dyn SerialPort>,
    timeout: Duration,
}

impl SerialTransport {
    /// Opens a serial device at a baud rate.
    ///
    /// # Errors
    /// [`LinkError::SerialOpen`] naming the device when it does not exist or cannot be opened.
    pub fn open(path: &str, baud: u32) -> Result<Self, LinkError> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|source| LinkError::SerialOpen {
                device: path.to_string(),
                source,
            })?;
        Ok(Self::from_port(port))
    }

    /// Wraps a port that is already open (e.g. one end of `TTYPort::pair`).
    pub fn from_port(port: Box<dyn SerialPort>) -> Self {
        let timeout = port.timeout();
        Self { port, timeout }
    }
}

impl Transport for SerialTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)?;
        self.port.flush()
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if timeout != self.timeout {
            self.port
                .set_timeout(timeout.max(Duration::from_micros(100)))
                .map_err(io::Error::other)?;
            self.timeout = timeout;
        }
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            Err(err) if is_timeout(&err) => Ok(0),
            Err(err) => Err(err),
        }
    }
}
