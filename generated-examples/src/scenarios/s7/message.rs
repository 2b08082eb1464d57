//! The message a robot broadcasts each sample (Algorithms 5.1-5.3), and its
//! bytes on a wire.
//!
//! Besides the tuples, a message carries what a lossy network needs: the
//! sender's incarnation (a restarted robot starts a new one) and a sequence
//! number, so that a receiver notices a lost differential update, and the
//! set of robots whose predictions the sender lacks, which those answer
//! with a full prediction.

use super::comm::Tuple;
use std::fmt;

/// Whether a message carries a whole prediction or the changes to the last.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A whole occupancy grid prediction (5.3).
    Full,
    /// The tuples that changed since the sender's last message (Algorithm 5.2).
    Differential,
}

/// One broadcast of one robot.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    /// The sending robot's number (from 0).
    pub from: u8,
    /// The sender's incarnation: a restarted robot counts on from its last.
    pub epoch: u32,
    /// Messages the sender made in this incarnation before this one.
    pub seq: u32,
    /// The sample `n` at which the prediction was made.
    pub stamp: u32,
    /// Full or differential.
    pub kind: Kind,
    /// Bit `j` set: the sender lacks robot `j`'s prediction (it missed a
    /// message, or it has just started) and asks for it in full.
    pub need_full: u8,
    /// Wall-clock time of publication in nanoseconds since the Unix epoch,
    /// written by a transport that measures latency (0 otherwise).
    pub sent_nanos: u64,
    /// The tuples.
    pub tuples: Vec<Tuple>,
}

/// Bytes before the tuples: from, kind, need_full, a spare byte, epoch,
/// seq, stamp, sent_nanos and the tuple count.
const HEADER: usize = 4 + 4 + 4 + 4 + 8 + 4;
/// Bytes of one tuple: its time stamp and the two cell indices.
const TUPLE: usize = 4 + 2 + 2;

/// A byte string that is not a [`Message`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DecodeError(pub String);

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "not an S7 message: {}", self.0)
    }
}

impl std::error::Error for DecodeError {}

impl Message {
    /// Bytes of [`Message::encode`]'s output.
    pub fn encoded_len(&self) -> usize {
        HEADER + TUPLE * self.tuples.len()
    }

    /// Appends the message to `out`, little-endian, fixed layout.
    pub fn encode(&self, out: &mut Vec<u8>) {
        let kind = match self.kind {
            Kind::Full => 0u8,
            Kind::Differential => 1,
        };
        out.extend_from_slice(&[self.from, kind, self.need_full, 0]);
        for word in [self.epoch, self.seq, self.stamp] {
            out.extend_from_slice(&word.to_le_bytes());
        }
        out.extend_from_slice(&self.sent_nanos.to_le_bytes());
        out.extend_from_slice(&(self.tuples.len() as u32).to_le_bytes());
        for t in &self.tuples {
            out.extend_from_slice(&t.time.to_le_bytes());
            out.extend_from_slice(&t.cell.0.to_le_bytes());
            out.extend_from_slice(&t.cell.1.to_le_bytes());
        }
    }

    /// Reads a message that [`Message::encode`] wrote.
    pub fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
        if bytes.len() < HEADER {
            return Err(DecodeError(format!("{} bytes, shorter than the {HEADER}-byte header", bytes.len())));
        }
        let word = |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
        let kind = match bytes[1] {
            0 => Kind::Full,
            1 => Kind::Differential,
            k => return Err(DecodeError(format!("unknown kind {k}"))),
        };
        let mut nanos = [0u8; 8];
        nanos.copy_from_slice(&bytes[16..24]);
        let count = word(24) as usize;
        if bytes.len() != HEADER + TUPLE * count {
            return Err(DecodeError(format!("{} bytes for {count} tuples", bytes.len())));
        }
        let tuples = bytes[HEADER..]
            .chunks_exact(TUPLE)
            .map(|t| Tuple {
                time: u32::from_le_bytes([t[0], t[1], t[2], t[3]]),
                cell: (u16::from_le_bytes([t[4], t[5]]), u16::from_le_bytes([t[6], t[7]])),
            })
            .collect();
        Ok(Message {
            from: bytes[0],
            kind,
            need_full: bytes[2],
            epoch: word(4),
            seq: word(8),
            stamp: word(12),
            sent_nanos: u64::from_le_bytes(nanos),
            tuples,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_survives_its_bytes() {
        let m = Message {
            from: 3,
            epoch: 2,
            seq: 41,
            stamp: 17,
            kind: Kind::Differential,
            need_full: 0b0101,
            sent_nanos: 1_700_000_000_123_456_789,
            tuples: vec![Tuple { time: 17, cell: (4, 5) }, Tuple { time: 26, cell: (0, 23) }],
        };
        let mut bytes = Vec::new();
        m.encode(&mut bytes);
        assert_eq!(bytes.len(), m.encoded_len());
        assert_eq!(Message::decode(&bytes), Ok(m));
        assert!(Message::decode(&bytes[..bytes.len() - 1]).is_err());
        assert!(Message::decode(&bytes[..10]).is_err());
        bytes[1] = 7;
        assert!(Message::decode(&bytes).is_err());
    }
}
