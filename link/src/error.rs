use std::io;

/// What can go wrong on a link.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The address string does not name a transport we know.
    #[error("bad address `{address}`: {reason}")]
    BadAddress {
        /// The address as given.
        address: String,
        /// What was wrong with it.
        reason: String,
    },
    /// A serial device could not be opened.
    #[error("cannot open serial device `{device}`: {source}")]
    SerialOpen {
        /// The device path.
        device: String,
        /// The underlying error.
        #[source]
        source: serialport::Error,
    },
    /// A socket could not be bound or connected.
    #[error("cannot open UDP endpoint `{address}`: {source}")]
    UdpOpen {
        /// The address as given.
        address: String,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// A TCP port could not be listened on.
    #[error("cannot listen on TCP endpoint `{address}`: {source}")]
    TcpOpen {
        /// The address as given.
        address: String,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// Reading or writing an open transport failed.
    #[error("link I/O error: {0}")]
    Io(#[from] io::Error),
}
