use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::thread;
use std::time::{Duration, Instant};

use crate::transport::{Transport, is_timeout};
use crate::{Address, LinkError};

/// How long `recv` sleeps between two looks for a client.
const ACCEPT_POLL: Duration = Duration::from_millis(5);

/// A TCP server (`tcpin`) serving one client at a time, as ground stations connect to an
/// autopilot's TCP port. While no client is connected, [`Transport::recv`] polls for one and
/// [`Transport::send`] drops what it is given; when the client goes, it accepts the next.
pub struct TcpTransport {
    listener: TcpListener,
    client: Option<Client>,
}

struct Client {
    stream: TcpStream,
    peer: SocketAddr,
    timeout: Option<Duration>,
}

impl TcpTransport {
    /// Listens on the address a `tcpin` address names.
    ///
    /// # Errors
    /// [`LinkError::TcpOpen`] when the host does not resolve or the port cannot be listened on,
    /// and [`LinkError::BadAddress`] for any other kind of address.
    pub fn open(address: &Address) -> Result<Self, LinkError> {
        let Address::TcpIn { host, port } = address else {
            return Err(LinkError::BadAddress {
                address: address.to_string(),
                reason: "not a TCP address".into(),
            });
        };
        let failed = |source: io::Error| LinkError::TcpOpen {
            address: address.to_string(),
            source,
        };
        let target = crate::transport::resolve(host, *port).map_err(failed)?;
        let listener = TcpListener::bind(target).map_err(failed)?;
        listener.set_nonblocking(true).map_err(failed)?;
        Ok(Self {
            listener,
            client: None,
        })
    }

    /// The local address the server listens on.
    ///
    /// # Errors
    /// The socket's error.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// The connected client, if any.
    pub fn peer(&self) -> Option<SocketAddr> {
        self.client.as_ref().map(|c| c.peer)
    }

    /// Accepts a waiting client, if there is one.
    fn try_accept(&mut self) -> io::Result<bool> {
        match self.listener.accept() {
            Ok((stream, peer)) => {
                // Whether an accepted socket inherits non-blocking mode depends on the platform.
                stream.set_nonblocking(false)?;
                stream.set_nodelay(true)?;
                // A client that stops reading must not stall the link: a write that cannot
                // go out within this is a disconnect.
                stream.set_write_timeout(Some(Duration::from_millis(100)))?;
                self.client = Some(Client {
                    stream,
                    peer,
                    timeout: None,
                });
                Ok(true)
            }
            Err(err) if is_timeout(&err) => Ok(false),
            Err(err) => Err(err),
        }
    }
}

/// Errors after which the client is gone and the next one should be accepted.
fn is_disconnect(err: &io::Error) -> bool {
    matches!(
        err.kind(),
        io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
            | io::ErrorKind::BrokenPipe
            | io::ErrorKind::NotConnected
            | io::ErrorKind::UnexpectedEof
    )
}

impl Transport for TcpTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        let Some(client) = &mut self.client else {
            // Nobody is connected: there is nobody to send to.
            return Ok(());
        };
        match client.stream.write_all(bytes) {
            Ok(()) => Ok(()),
            Err(err) if is_disconnect(&err) || is_timeout(&err) => {
                self.client = None;
                Ok(())
            }
            Err(err) => Err(err),
        }
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if self.client.is_none() {
            let deadline = Instant::now() + timeout;
            while !self.try_accept()? {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return Ok(0);
                }
                thread::sleep(left.min(ACCEPT_POLL));
            }
        }
        let Some(client) = &mut self.client else {
            return Ok(0);
        };
        let timeout = Some(timeout.max(Duration::from_micros(100)));
        if timeout != client.timeout {
            client.stream.set_read_timeout(timeout)?;
            client.timeout = timeout;
        }
        match client.stream.read(buf) {
            // End of stream: the client closed its side.
            Ok(0) => {
                self.client = None;
                Ok(0)
            }
            Ok(n) => Ok(n),
            Err(err) if is_timeout(&err) => Ok(0),
            Err(err) if is_disconnect(&err) => {
                self.client = None;
                Ok(0)
            }
            Err(err) => Err(err),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn server() -> TcpTransport {
        TcpTransport::open(&"tcpin:127.0.0.1:0".parse().unwrap()).unwrap()
    }

    fn recv_all(server: &mut TcpTransport, want: usize) -> Vec<u8> {
        let mut got = Vec::new();
        let mut buf = [0u8; 64];
        let deadline = Instant::now() + Duration::from_secs(5);
        while got.len() < want && Instant::now() < deadline {
            let n = server.recv(&mut buf, Duration::from_millis(20)).unwrap();
            got.extend_from_slice(&buf[..n]);
        }
        got
    }

    #[test]
    fn send_without_client_is_dropped_and_recv_times_out() {
        let mut server = server();
        server.send(b"nobody").unwrap();
        let mut buf = [0u8; 8];
        assert_eq!(server.recv(&mut buf, Duration::from_millis(10)).unwrap(), 0);
        assert!(server.peer().is_none());
    }

    #[test]
    fn serves_a_client_then_the_next_after_it_leaves() {
        let mut server = server();
        let addr = server.local_addr().unwrap();
        for round in 0..2u8 {
            let mut client = TcpStream::connect(addr).unwrap();
            client.write_all(&[round, 1, 2]).unwrap();
            assert_eq!(recv_all(&mut server, 3), vec![round, 1, 2]);
            assert!(server.peer().is_some());
            server.send(b"ok").unwrap();
            let mut answer = [0u8; 2];
            client.read_exact(&mut answer).unwrap();
            assert_eq!(&answer, b"ok");
            drop(client);
            // The server notices the end of the stream and drops the client.
            let deadline = Instant::now() + Duration::from_secs(5);
            while server.peer().is_some() && Instant::now() < deadline {
                let mut buf = [0u8; 8];
                server.recv(&mut buf, Duration::from_millis(10)).unwrap();
            }
            assert!(server.peer().is_none(), "round {round}");
        }
    }

    #[test]
    fn open_refuses_other_addresses() {
        let err = TcpTransport::open(&"udpin:127.0.0.1:0".parse().unwrap())
            .err()
            .unwrap();
        assert!(err.to_string().contains("not a TCP address"), "{err}");
    }
}
