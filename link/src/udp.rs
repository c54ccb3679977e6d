use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use crate::transport::{Transport, is_timeout};
use crate::{Address, LinkError, UdpMode};

/// A UDP endpoint. `udpin` binds its address and replies to the last sender (as MAVLink tools
/// do); `udpout` sends to its address from an ephemeral port.
pub struct UdpTransport {
    socket: UdpSocket,
    peer: Option<SocketAddr>,
    mode: UdpMode,
    timeout: Option<Duration>,
}

impl UdpTransport {
    /// Opens the endpoint a UDP address names.
    ///
    /// # Errors
    /// [`LinkError::UdpOpen`] when the host does not resolve or the port cannot be bound, and
    /// [`LinkError::BadAddress`] for a serial address.
    pub fn open(address: &Address) -> Result<Self, LinkError> {
        let Address::Udp { mode, host, port } = address else {
            return Err(LinkError::BadAddress {
                address: address.to_string(),
                reason: "not a UDP address".into(),
            });
        };
        let failed = |source: io::Error| LinkError::UdpOpen {
            address: address.to_string(),
            source,
        };
        let target = crate::transport::resolve(host, *port).map_err(failed)?;
        let (socket, peer) = match mode {
            UdpMode::In => (UdpSocket::bind(target).map_err(failed)?, None),
            UdpMode::Out => {
                // Toward this machine, listen on the loopback interface only: another host
                // must not reach a link that only a local ground station should speak on.
                let any: SocketAddr = match (target.is_ipv4(), target.ip().is_loopback()) {
                    (true, true) => "127.0.0.1:0",
                    (true, false) => "0.0.0.0:0",
                    (false, true) => "[::1]:0",
                    (false, false) => "[::]:0",
                }
                .parse()
                .expect("literal address");
                (UdpSocket::bind(any).map_err(failed)?, Some(target))
            }
        };
        Ok(Self {
            socket,
            peer,
            mode: *mode,
            timeout: None,
        })
    }

    /// The local address the socket is bound to.
    ///
    /// # Errors
    /// The socket's error.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The peer datagrams go to, once known.
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }
}

impl Transport for UdpTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self.peer {
            Some(peer) => self.socket.send_to(bytes, peer).map(|_| ()),
            // No one has spoken to a `udpin` endpoint yet: there is nobody to send to.
            None => Ok(()),
        }
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let timeout = Some(timeout.max(Duration::from_micros(100)));
        if timeout != self.timeout {
            self.socket.set_read_timeout(timeout)?;
            self.timeout = timeout;
        }
        match self.socket.recv_from(buf) {
            Ok((n, from)) => {
                if self.mode == UdpMode::In {
                    self.peer = Some(from);
                }
                Ok(n)
            }
            Err(err) if is_timeout(&err) => Ok(0),
            Err(err) => Err(err),
        }
    }
}
