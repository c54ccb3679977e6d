use std::io;
use std::time::Duration;

use crate::{Address, LinkError, SerialTransport, TcpTransport, UdpTransport};

/// A byte transport carrying MAVLink frames. Serial and TCP links are streams, UDP links carry whole
/// datagrams; the framing layer above treats both as a stream of bytes.
pub trait Transport: Send {
    /// Sends bytes (one or more whole frames).
    ///
    /// # Errors
    /// The underlying I/O error.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;

    /// Receives what is available into `buf`, waiting at most `timeout`; `Ok(0)` on timeout.
    ///
    /// # Errors
    /// The underlying I/O error (never a timeout).
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
}

/// Opens the transport an address names.
///
/// # Errors
/// [`LinkError::SerialOpen`] naming the device, or [`LinkError::UdpOpen`] or
/// [`LinkError::TcpOpen`] naming the address.
pub fn open(address: &Address) -> Result<Box<dyn Transport>, LinkError> {
    Ok(match address {
        Address::Serial { path, baud } => Box::new(SerialTransport::open(path, *baud)?),
        Address::Udp { .. } => Box::new(UdpTransport::open(address)?),
        Address::TcpIn { .. } => Box::new(TcpTransport::open(address)?),
    })
}

pub(crate) fn is_timeout(err: &io::Error) -> bool {
    matches!(
        err.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
    )
}

/// The first socket address `host:port` resolves to.
pub(crate) fn resolve(host: &str, port: u16) -> io::Result<std::net::SocketAddr> {
    use std::net::ToSocketAddrs;
    (host, port)
        .to_socket_addrs()?
        .next()
        .ok_or_else(|| io::Error::other("host did not resolve"))
}
