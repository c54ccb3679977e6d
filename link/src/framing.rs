//! MAVLink 2 framing with counters: a resynchronising reader and a sequencing writer.
//!
//! The reader scans a byte stream for frames, checks each one's CRC against the dialect, and on
//! a bad frame discards only its first byte, so that a frame starting inside the garbage is not
//! lost. Every discarded byte and frame is counted: a link that loses frames must say so. A false
//! start that declares more bytes than have come (a 0xFD in noise) does not hold back a whole
//! frame already received behind it: on a lockstep link, where the board sends its next frame
//! only once this one is answered, waiting would stall the link until its timeout.
//!
//! Both ends can sign (see [`crate::signing`]): a reader with a key checks every signature and
//! passes on only valid frames and unsigned HEARTBEAT and RADIO_STATUS; a writer with a key
//! signs every frame.

use std::marker::PhantomData;

use mavlink_core::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, calculate_crc};

use crate::signing::{SIGNATURE_LEN, SignatureCheck, Signer, SigningKey, Verifier};
use crate::wire_tap::WireTap;
use crate::{accept_with_key, signing};

const STX_V2: u8 = 0xFD;
const HEADER_LEN: usize = 10; // STX, len, incompat, compat, seq, sysid, compid, msgid[3]
const CRC_LEN: usize = 2;
const FLAG_SIGNED: u8 = 0x01;
const MAX_FRAME: usize = HEADER_LEN + 255 + CRC_LEN + SIGNATURE_LEN;
const BUFFER_LEN: usize = 8 * MAX_FRAME;

/// What a reader has seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Frames that passed the CRC and parsed.
    pub frames: u64,
    /// Candidate frames whose CRC did not match (corrupted, or of another dialect).
    pub bad_crc: u64,
    /// Frames with a good CRC whose payload did not parse (unknown id, bad enum value).
    pub bad_payload: u64,
    /// Frames with incompatibility flags we do not support.
    pub unsupported: u64,
    /// Bytes skipped while looking for the start of a frame.
    pub skipped_bytes: u64,
    /// Unsigned frames dropped because a key is set (all but HEARTBEAT and RADIO_STATUS).
    pub unsigned_dropped: u64,
    /// Signed frames dropped for a wrong signature or a replayed or too old timestamp.
    /// because no key was set... (never: without a key signed frames pass as unchecked).
    pub bad_signature: u64,
    /// Good frames from a sender its reader's user does not take them from (counted by that
    /// user: the reader knows no ids).
    pub foreign: u64,
}

impl FrameStats {
    /// Frames lost to corruption of any kind.
    pub fn bad_frames(&self) -> u64 {
        self.bad_crc + self.bad_payload + self.unsupported
    }
}

/// One received message with its header.
#[derive(Debug, Clone)]
pub struct Received<M> {
    /// Sender, component and sequence.
    pub header: MavHeader,
    /// The parsed message.
    pub message: M,
    /// What the signature check said (a reader without a key leaves signed frames unchecked).
    pub signature: SignatureCheck,
}

impl<M: Message> Received<M> {
    /// Whether the frame carried a signature.
    pub fn is_signed(&self) -> bool {
        self.signature != SignatureCheck::Unsigned
    }

    /// Whether a reader holding a key would pass this frame on (see [`accept_with_key`]).
    pub fn accepted_with_key(&self) -> bool {
        accept_with_key(self.signature, self.message.message_id())
    }
}

/// Incremental MAVLink 2 reader for dialect `M`. It allocates its buffer once.
pub struct FrameReader<M> {
    buf: Box<[u8]>,
    start: usize,
    end: usize,
    stats: FrameStats,
    verifier: Option<Verifier>,
    unparsed: [Option<Unparsed>; UNPARSED_KEPT],
    tap: Option<WireTap>,
    /// Where the frame [`FrameReader::next_message`] last returned lies in `buf`.
    last: Option<(usize, usize)>,
    _dialect: PhantomData<fn() -> M>,
}

/// How many frames that passed the CRC but not the parse a reader keeps for its owner.
const UNPARSED_KEPT: usize = 4;

/// A frame whose CRC matched but whose payload the dialect could not parse (a value outside an
/// enum, such as a command id the dialect does not know). Kept so that its sender can still be
/// answered, for instance a COMMAND_LONG with MAV_RESULT_UNSUPPORTED.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unparsed {
    /// The sender.
    pub header: MavHeader,
    /// The message id.
    pub message_id: u32,
    payload: [u8; 255],
    len: u8,
}

impl Unparsed {
    /// The payload as it came (MAVLink 2 drops trailing zero bytes).
    pub fn payload(&self) -> &[u8] {
        &self.payload[..usize::from(self.len)]
    }

    /// The payload's byte at `offset`, 0 past its end (as MAVLink 2 truncation means).
    pub fn byte(&self, offset: usize) -> u8 {
        self.payload().get(offset).copied().unwrap_or(0)
    }
}

impl<M: Message> Default for FrameReader<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: Message> FrameReader<M> {
    /// An empty reader.
    pub fn new() -> Self {
        Self {
            buf: vec![0; BUFFER_LEN].into_boxed_slice(),
            start: 0,
            end: 0,
            stats: FrameStats::default(),
            verifier: None,
            unparsed: [None; UNPARSED_KEPT],
            tap: None,
            last: None,
            _dialect: PhantomData,
        }
    }

    /// Copies every frame accepted from now on (its CRC and signature passed, parsed or not)
    /// into `tap`, or stops.
    pub fn set_tap(&mut self, tap: Option<WireTap>) {
        self.tap = tap;
    }

    /// Sets the key received frames are checked with, or none to pass every frame on unchecked.
    /// With a key, only validly signed frames and unsigned HEARTBEAT and RADIO_STATUS are
    /// returned; the rest is dropped and counted. Replay protection starts from the system
    /// clock, so a stream whose first timestamp is more than a minute old is refused.
    pub fn set_signing(&mut self, key: Option<SigningKey>) {
        self.verifier = key.map(|key| Verifier::new(key, signing::timestamp_now()));
    }

    /// The oldest kept frame that passed the CRC but did not parse (see [`Unparsed`]); at most
    /// the last few are kept. They are counted in [`FrameStats::bad_payload`] all the same.
    pub fn take_unparsed(&mut self) -> Option<Unparsed> {
        let first = self.unparsed.iter().position(Option::is_some)?;
        let taken = self.unparsed[first].take();
        self.unparsed[first..].rotate_left(1);
        taken
    }

    /// The counters so far.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// Room left for [`FrameReader::fill`].
    pub fn space(&mut self) -> &mut [u8] {
        self.compact();
        &mut self.buf[self.end..]
    }

    /// Marks `n` bytes written into [`FrameReader::space`] as received.
    pub fn fill(&mut self, n: usize) {
        self.end = (self.end + n).min(self.buf.len());
    }

    /// Appends received bytes. When the buffer is full the oldest bytes are dropped and counted.
    pub fn push(&mut self, mut bytes: &[u8]) {
        while !bytes.is_empty() {
            if self.space().is_empty() {
                // Nothing in a full buffer parsed: drop the oldest half.
                let drop = self.buf.len() / 2;
                self.stats.skipped_bytes += drop as u64;
                self.start += drop;
                continue;
            }
            let space = self.space();
            let n = space.len().min(bytes.len());
            space[..n].copy_from_slice(&bytes[..n]);
            self.fill(n);
            bytes = &bytes[n..];
        }
    }

    /// Where the first whole frame with a good CRC starts at or after `from`, if one has come.
    fn whole_frame_after(&self, from: usize) -> Option<usize> {
        let mut at = from;
        while let Some(offset) = self.buf[at..self.end].iter().position(|b| *b == STX_V2) {
            at += offset;
            let frame = &self.buf[at..self.end];
            if frame.len() >= HEADER_LEN && frame[2] & !FLAG_SIGNED == 0 {
                let payload_len = usize::from(frame[1]);
                let signature = if frame[2] & FLAG_SIGNED != 0 {
                    SIGNATURE_LEN
                } else {
                    0
                };
                let crc_at = HEADER_LEN + payload_len;
                if frame.len() >= crc_at + CRC_LEN + signature {
                    let msgid = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
                    let expected = u16::from_le_bytes([frame[crc_at], frame[crc_at + 1]]);
                    if calculate_crc(&frame[1..crc_at], M::extra_crc(msgid)) == expected {
                        return Some(at);
                    }
                }
            }
            at += 1;
        }
        None
    }

    /// The bytes of the frame [`FrameReader::next_message`] last returned, until more bytes
    /// are given to the reader.
    pub fn last_frame(&self) -> Option<&[u8]> {
        self.last.map(|(from, to)| &self.buf[from..to])
    }

    fn compact(&mut self) {
        self.last = None;
        if self.start == self.end {
            self.start = 0;
            self.end = 0;
        } else if self.start > 0 && self.end == self.buf.len() {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
    }

    /// The next whole message in the buffer, if any.
    pub fn next_message(&mut self) -> Option<Received<M>> {
        loop {
            let pending = &self.buf[self.start..self.end];
            let Some(stx) = pending.iter().position(|b| *b == STX_V2) else {
                self.stats.skipped_bytes += pending.len() as u64;
                self.start = self.end;
                return None;
            };
            self.stats.skipped_bytes += stx as u64;
            self.start += stx;
            let frame = &self.buf[self.start..self.end];
            if frame.len() < HEADER_LEN {
                return None;
            }
            let payload_len = usize::from(frame[1]);
            let incompat = frame[2];
            if incompat & !FLAG_SIGNED != 0 {
                self.stats.unsupported += 1;
                self.start += 1;
                continue;
            }
            let signed = incompat & FLAG_SIGNED != 0;
            let total = HEADER_LEN + payload_len + CRC_LEN + if signed { SIGNATURE_LEN } else { 0 };
            if frame.len() < total {
                if let Some(next) = self.whole_frame_after(self.start + 1) {
                    // A false start: the whole frame behind it is taken now.
                    self.stats.bad_crc += 1;
                    self.stats.skipped_bytes += (next - self.start - 1) as u64;
                    self.start = next;
                    continue;
                }
                return None;
            }
            let msgid = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
            let crc_at = HEADER_LEN + payload_len;
            let expected = u16::from_le_bytes([frame[crc_at], frame[crc_at + 1]]);
            let actual = calculate_crc(&frame[1..crc_at], M::extra_crc(msgid));
            if actual != expected {
                self.stats.bad_crc += 1;
                self.start += 1;
                continue;
            }
            let header = MavHeader {
                sequence: frame[4],
                system_id: u32::from(frame[5]),
                component_id: frame[6],
            };
            let check = match (&mut self.verifier, signed) {
                (_, false) => SignatureCheck::Unsigned,
                (None, true) => SignatureCheck::Unchecked,
                (Some(verifier), true) => verifier.check(&frame[..total]),
            };
            if self.verifier.is_some() && !accept_with_key(check, msgid) {
                match check {
                    SignatureCheck::Unsigned => self.stats.unsigned_dropped += 1,
                    _ => self.stats.bad_signature += 1,
                }
                self.start += total;
                continue;
            }
            if let Some(tap) = &self.tap {
                tap.frame(&frame[..total]);
            }
            let parsed = M::parse(MavlinkVersion::V2, msgid, &frame[HEADER_LEN..crc_at]);
            self.start += total;
            match parsed {
                Ok(message) => {
                    self.stats.frames += 1;
                    self.last = Some((self.start - total, self.start));
                    return Some(Received {
                        header,
                        message,
                        signature: check,
                    });
                }
                Err(_) => {
                    self.stats.bad_payload += 1;
                    let payload = &self.buf[self.start - total + HEADER_LEN..][..payload_len];
                    let mut kept = Unparsed {
                        header,
                        message_id: msgid,
                        payload: [0; 255],
                        len: payload_len as u8,
                    };
                    kept.payload[..payload_len].copy_from_slice(payload);
                    match self.unparsed.iter_mut().find(|slot| slot.is_none()) {
                        Some(slot) => *slot = Some(kept),
                        None => {
                            // Full: the oldest goes.
                            self.unparsed.rotate_left(1);
                            self.unparsed[UNPARSED_KEPT - 1] = Some(kept);
                        }
                    }
                }
            }
        }
    }
}

/// Encodes messages as MAVLink 2 frames from one system and component, numbering them, and
/// signing them when given a key.
pub struct FrameWriter {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    raw: MAVLinkV2MessageRaw,
    signer: Option<Signer>,
    tap: Option<WireTap>,
}

impl FrameWriter {
    /// A writer for `system_id`/`component_id`.
    pub fn new(system_id: u8, component_id: u8) -> Self {
        Self {
            system_id,
            component_id,
            sequence: 0,
            raw: MAVLinkV2MessageRaw::new(),
            signer: None,
            tap: None,
        }
    }

    /// Copies every frame encoded from now on into `tap`, or stops.
    pub fn set_tap(&mut self, tap: Option<WireTap>) {
        self.tap = tap;
    }

    /// Signs every frame from now on with `key` as link `link_id`, or stops signing.
    pub fn set_signing(&mut self, key: Option<SigningKey>, link_id: u8) {
        self.signer = key.map(|key| Signer::new(key, link_id));
    }

    /// Encodes one message; the returned bytes are valid until the next call.
    pub fn encode<M: Message>(&mut self, message: &M) -> &[u8] {
        self.serialize(message);
        let bytes = self.raw.raw_bytes();
        if let Some(tap) = &self.tap {
            tap.frame(bytes);
        }
        bytes
    }

    fn serialize<M: Message>(&mut self, message: &M) {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.raw = MAVLinkV2MessageRaw::new();
        let Some(signer) = &mut self.signer else {
            self.raw.serialize_message(header, message);
            return;
        };
        // Sets the signed flag before the CRC is computed over the header.
        self.raw.serialize_message_for_signing(header, message);
        *self.raw.signature_link_id_mut() = signer.link_id;
        let timestamp = signer.next_timestamp().to_le_bytes();
        self.raw
            .signature_timestamp_bytes_mut()
            .copy_from_slice(&timestamp[..6]);
        let len = self.raw.raw_bytes().len();
        let value = signing::signature(&signer.key, &self.raw.raw_bytes()[..len - 6]);
        self.raw.signature_value_mut().copy_from_slice(&value);
        debug_assert_eq!(len, self.raw.raw_bytes().len());
        debug_assert!(len >= SIGNATURE_LEN);
    }
}

#[cfg(test)]
mod tests;
