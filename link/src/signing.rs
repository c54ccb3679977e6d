//! MAVLink 2 message signing: the shared key, the signature, and replay protection.
//!
//! A signed frame carries 13 more bytes after its CRC: a link id, a 48-bit timestamp in units
//! of 10 µs since 2015-01-01 00:00:00 UTC, and the first 6 bytes of SHA-256 over the 32-byte
//! key followed by the frame from its STX through the link id and timestamp
//! (<https://mavlink.io/en/guide/message_signing.html>).

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use sha2::{Digest, Sha256};

/// Bytes of a signature block: link id, timestamp, signature.
pub(crate) const SIGNATURE_LEN: usize = 13;
const VALUE_LEN: usize = 6;
/// 2015-01-01 00:00:00 UTC in seconds since the Unix epoch.
const EPOCH_2015: u64 = 1_420_070_400;
/// One minute in signature timestamp units (10 µs).
const ONE_MINUTE: u64 = 60 * 100_000;
const TIMESTAMP_MASK: u64 = (1 << 48) - 1;

/// A 32-byte MAVLink 2 signing key. It never appears in `Debug` output or errors.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("SigningKey(<secret>)")
    }
}

/// Why a key file could not be used. The key's digits are never part of it.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// The file could not be read.
    #[error("cannot read signing key file `{}`: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file does not hold 64 hex digits.
    #[error("signing key file `{}` is not usable: {reason}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What was wrong, without the key's digits.
        reason: String,
    },
}

impl SigningKey {
    /// A key from its 32 bytes.
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    /// The key's bytes.
    pub fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }

    /// Reads a key from a file holding 64 hex digits (surrounding whitespace is ignored).
    ///
    /// # Errors
    /// [`KeyError::Read`] when the file cannot be read, [`KeyError::Malformed`] naming the file
    /// and the problem when it holds anything but 64 hex digits.
    pub fn load(path: &Path) -> Result<Self, KeyError> {
        let text = std::fs::read_to_string(path).map_err(|source| KeyError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_hex(&text).map_err(|reason| KeyError::Malformed {
            path: path.to_path_buf(),
            reason,
        })
    }

    /// Parses 64 hex digits (surrounding whitespace is ignored); the error says what was wrong
    /// without quoting the text.
    ///
    /// # Errors
    /// A description of the problem.
    pub fn from_hex(text: &str) -> Result<Self, String> {
        let digits = text.trim().as_bytes();
        if let Some(at) = digits.iter().position(|b| !b.is_ascii_hexdigit()) {
            return Err(format!(
                "character {} is not a hex digit (expected 64 hex digits)",
                at + 1
            ));
        }
        if digits.len() != 64 {
            return Err(format!("expected 64 hex digits, found {}", digits.len()));
        }
        let mut key = [0u8; 32];
        for (byte, pair) in key.iter_mut().zip(digits.chunks(2)) {
            let hex = std::str::from_utf8(pair).expect("ASCII hex digits");
            *byte = u8::from_str_radix(hex, 16).expect("checked hex digits");
        }
        Ok(Self(key))
    }
}

/// What the signature check said about a received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignatureCheck {
    /// The frame carried no signature.
    Unsigned,
    /// The frame was signed, and no key was set to check it with.
    Unchecked,
    /// The signature matched the key and the timestamp was new.
    Valid,
    /// The signature did not match, or the timestamp was replayed or too old.
    Invalid,
}

/// The 6-byte signature of `signed_part`: a frame from its STX through the link id and
/// timestamp (everything but the signature itself).
pub(crate) fn signature(key: &SigningKey, signed_part: &[u8]) -> [u8; VALUE_LEN] {
    let mut hasher = Sha256::new();
    hasher.update(key.0);
    hasher.update(signed_part);
    let digest = hasher.finalize();
    let mut value = [0u8; VALUE_LEN];
    value.copy_from_slice(&digest[..VALUE_LEN]);
    value
}

/// The signing clock now: 10 µs units since 2015-01-01 UTC (0 if the clock is before that).
pub fn timestamp_now() -> u64 {
    let micros = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map(|d| d.as_micros())
        .unwrap_or(0);
    let since_2015 = micros.saturating_sub(u128::from(EPOCH_2015) * 1_000_000) / 10;
    u64::try_from(since_2015).unwrap_or(u64::MAX) & TIMESTAMP_MASK
}

/// Checks signatures and refuses replays: per (link id, system, component) stream each
/// timestamp must be newer than the last one accepted, and a new stream's first timestamp may
/// be at most one minute older than the newest timestamp seen on any stream (or the clock it
/// was started with).
#[derive(Debug)]
pub struct Verifier {
    key: SigningKey,
    newest: u64,
    streams: Vec<((u8, u8, u8), u64)>,
}

impl Verifier {
    /// A verifier whose notion of "now" starts at `timestamp` (see [`timestamp_now`]).
    pub fn new(key: SigningKey, timestamp: u64) -> Self {
        Self {
            key,
            newest: timestamp,
            streams: Vec::new(),
        }
    }

    /// Checks one whole signed frame (STX through signature) and, when it is valid, records
    /// its timestamp.
    pub fn check(&mut self, frame: &[u8]) -> SignatureCheck {
        if frame.len() < SIGNATURE_LEN + 12 {
            return SignatureCheck::Invalid;
        }
        let block = &frame[frame.len() - SIGNATURE_LEN..];
        let link_id = block[0];
        let mut stamp = [0u8; 8];
        stamp[..6].copy_from_slice(&block[1..7]);
        let timestamp = u64::from_le_bytes(stamp);
        let stream = (link_id, frame[5], frame[6]);
        let last = self.streams.iter().position(|(s, _)| *s == stream);
        let fresh = match last {
            Some(i) => timestamp > self.streams[i].1,
            None => timestamp + ONE_MINUTE >= self.newest,
        };
        if !fresh || signature(&self.key, &frame[..frame.len() - VALUE_LEN]) != block[7..] {
            return SignatureCheck::Invalid;
        }
        match last {
            Some(i) => self.streams[i].1 = timestamp,
            None => self.streams.push((stream, timestamp)),
        }
        self.newest = self.newest.max(timestamp);
        SignatureCheck::Valid
    }
}

/// Stamps outgoing frames: link id and a timestamp from the system clock that never repeats.
#[derive(Debug)]
pub(crate) struct Signer {
    pub(crate) key: SigningKey,
    pub(crate) link_id: u8,
    last: u64,
}

impl Signer {
    pub(crate) fn new(key: SigningKey, link_id: u8) -> Self {
        Self {
            key,
            link_id,
            last: 0,
        }
    }

    /// The next timestamp: the clock, or one more than the last when the clock has not moved.
    pub(crate) fn next_timestamp(&mut self) -> u64 {
        self.last = timestamp_now().max(self.last + 1);
        self.last
    }
}

/// Whether a reader holding a key passes a frame on: signed frames must be valid, and of the
/// unsigned ones only HEARTBEAT (0) and RADIO_STATUS (109) pass, as PX4 and ArduPilot allow, so
/// that a ground station without the key still sees the vehicle and radios still report.
pub fn accept_with_key(check: SignatureCheck, message_id: u32) -> bool {
    match check {
        SignatureCheck::Valid => true,
        SignatureCheck::Unsigned => matches!(message_id, 0 | 109),
        SignatureCheck::Unchecked | SignatureCheck::Invalid => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEX: &str = "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f";

    #[test]
    fn keys_load_from_hex_files_with_whitespace() {
        let dir = std::env::temp_dir().join(format!("link-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("good.key");
        std::fs::write(&path, format!("  {HEX}\n")).unwrap();
        let key = SigningKey::load(&path).unwrap();
        assert_eq!(key.as_bytes()[31], 0x1f);
        assert_eq!(format!("{key:?}"), "SigningKey(<secret>)");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_key_files_are_refused_naming_the_file_and_not_the_key() {
        let dir = std::env::temp_dir().join(format!("link-badkey-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (name, text, needle) in [
            ("short.key", &HEX[..62], "found 62"),
            ("long.key", &format!("{HEX}00")[..], "found 66"),
            (
                "spaced.key",
                &format!("{} {}", &HEX[..32], &HEX[32..])[..],
                "character 33",
            ),
            ("text.key", &format!("{}zz", &HEX[..62])[..], "character 63"),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, text).unwrap();
            let err = SigningKey::load(&path).unwrap_err().to_string();
            assert!(err.contains(name) && err.contains(needle), "{err}");
            assert!(!err.contains(&HEX[..16]), "{err}");
        }
        let err = SigningKey::load(&dir.join("missing.key")).unwrap_err();
        assert!(matches!(err, KeyError::Read { .. }), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_clock_counts_from_2015_in_10_us() {
        // 2025-01-01 is 10 years (3653 days) after 2015-01-01.
        let ten_years = 3653 * 86_400 * 100_000u64;
        assert!(timestamp_now() > ten_years);
        let mut signer = Signer::new(SigningKey::from_bytes([0; 32]), 0);
        let a = signer.next_timestamp();
        let b = signer.next_timestamp();
        assert!(b > a);
    }

    #[test]
    fn the_policy_passes_valid_frames_and_unsigned_heartbeats_only() {
        assert!(accept_with_key(SignatureCheck::Valid, 76));
        assert!(accept_with_key(SignatureCheck::Unsigned, 0));
        assert!(accept_with_key(SignatureCheck::Unsigned, 109));
        assert!(!accept_with_key(SignatureCheck::Unsigned, 76));
        assert!(!accept_with_key(SignatureCheck::Invalid, 0));
    }
}
