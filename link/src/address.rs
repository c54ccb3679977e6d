use std::fmt;
use std::str::FromStr;

use crate::LinkError;

/// How a UDP endpoint finds its peer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UdpMode {
    /// Bind the address and answer whoever sent the last datagram (`udpin:`).
    In,
    /// Send to the address from an ephemeral port (`udpout:`, or `udp:`).
    Out,
}

/// A transport address: `serial:PATH:BAUD`, `udpin:HOST:PORT`, `udpout:HOST:PORT`,
/// `udp:HOST:PORT` (the same as `udpout`) or `tcpin:HOST:PORT` (listen for one client).
///
/// `Display` prints the canonical form, which parses back to the same value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// A serial device at a baud rate.
    Serial {
        /// Device path, e.g. `/dev/ttyACM0`.
        path: String,
        /// Baud rate.
        baud: u32,
    },
    /// A UDP endpoint.
    Udp {
        /// Whether we bind or send.
        mode: UdpMode,
        /// Host name or IP address.
        host: String,
        /// Port number.
        port: u16,
    },
    /// A TCP server that serves one client at a time (`tcpin:`).
    TcpIn {
        /// Host name or IP address to listen on.
        host: String,
        /// Port number.
        port: u16,
    },
}

impl FromStr for Address {
    type Err = LinkError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| LinkError::BadAddress {
            address: text.to_string(),
            reason: reason.to_string(),
        };
        let (scheme, rest) = text.split_once(':').ok_or_else(|| {
            bad("expected SCHEME:..., e.g. serial:/dev/ttyACM0:921600 or udpin:0.0.0.0:14550")
        })?;
        let (head, tail) = rest
            .rsplit_once(':')
            .ok_or_else(|| bad("expected a final `:NUMBER` (baud rate or port)"))?;
        if head.is_empty() {
            return Err(bad("the device or host is empty"));
        }
        match scheme {
            "serial" => {
                let baud = tail
                    .parse::<u32>()
                    .ok()
                    .filter(|b| *b > 0)
                    .ok_or_else(|| bad("the baud rate must be a positive whole number"))?;
                Ok(Address::Serial {
                    path: head.to_string(),
                    baud,
                })
            }
            "udp" | "udpout" | "udpin" | "tcpin" => {
                let port = tail
                    .parse::<u16>()
                    .map_err(|_| bad("the port must be a whole number from 0 to 65535"))?;
                if scheme == "tcpin" {
                    return Ok(Address::TcpIn {
                        host: head.to_string(),
                        port,
                    });
                }
                let mode = if scheme == "udpin" {
                    UdpMode::In
                } else {
                    UdpMode::Out
                };
                Ok(Address::Udp {
                    mode,
                    host: head.to_string(),
                    port,
                })
            }
            other => Err(bad(&format!(
                "unknown transport `{other}` (known: serial, udp, udpin, udpout, tcpin)"
            ))),
        }
    }
}

impl fmt::Display for Address {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Address::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
            Address::Udp { mode, host, port } => {
                let scheme = match mode {
                    UdpMode::In => "udpin",
                    UdpMode::Out => "udpout",
                };
                write!(f, "{scheme}:{host}:{port}")
            }
            Address::TcpIn { host, port } => write!(f, "tcpin:{host}:{port}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_round_trip_through_display() {
        for text in [
            "serial:/dev/ttyACM0:921600",
            "udpin:0.0.0.0:14550",
            "udpout:127.0.0.1:14540",
            "tcpin:0.0.0.0:5760",
            "tcpin:localhost:0",
        ] {
            let address: Address = text.parse().unwrap();
            assert_eq!(address.to_string(), text);
            assert_eq!(address.to_string().parse::<Address>().unwrap(), address);
        }
    }

    #[test]
    fn udp_is_udpout() {
        let address: Address = "udp:localhost:5760".parse().unwrap();
        assert_eq!(address.to_string(), "udpout:localhost:5760");
    }

    #[test]
    fn bad_addresses_say_what_is_wrong() {
        for (text, needle) in [
            ("serial", "SCHEME"),
            ("serial:/dev/ttyACM0", "final"),
            ("serial:/dev/ttyACM0:fast", "baud"),
            ("udpin:0.0.0.0:99999", "port"),
            ("tcp:host:1", "unknown transport"),
            ("tcpin:0.0.0.0", "final"),
            ("tcpin::5760", "empty"),
            ("tcpin:0.0.0.0:port", "port"),
            ("udp::14550", "empty"),
        ] {
            let err = text.parse::<Address>().unwrap_err().to_string();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }
}
