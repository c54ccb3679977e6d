//! MAVLink transports and framing.
//!
//! This crate knows nothing of the robot: it moves MAVLink 2 frames of any dialect over a byte
//! transport (serial, UDP, TCP) named by an address string, and counts what it had to throw away.
//! The HAL link to the microcontroller and the ground-station endpoints both stand on it.
//!
//! [`signing`] signs and checks MAVLink 2 frames; [`gcs`] holds the ground-station protocol
//! services (parameters, commands, missions, message intervals, heartbeats) over the common
//! dialect, as protocol logic only: the owner moves the messages.

mod address;
mod error;
mod framing;
pub mod gcs;
mod serial;
pub mod signing;
mod tcp;
mod transport;
mod udp;
pub mod wire_tap;

pub use address::{Address, UdpMode};
pub use error::LinkError;
pub use framing::{FrameReader, FrameStats, FrameWriter, Received, Unparsed};
pub use serial::SerialTransport;
pub use signing::{KeyError, SignatureCheck, SigningKey, accept_with_key};
pub use tcp::TcpTransport;
pub use transport::{Transport, open};
pub use udp::UdpTransport;
pub use wire_tap::{LinkTaps, TappedFrame, WireClock, WireTap};

/// The MAVLink common dialect the ground-station services speak.
pub use mavlink::dialects::common;

/// The MAVLink core types this crate speaks in, re-exported so dialect crates agree on them.
pub use mavlink_core;
