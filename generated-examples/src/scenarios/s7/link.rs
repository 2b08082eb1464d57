//! What one robot knows of another's prediction when messages can be lost,
//! late or from a restarted sender: the assembled prediction (Algorithm
//! 5.3), whether it can be trusted, and how old it is.

use super::comm::Receiver;
use super::grid::Cell;
use super::message::{Kind, Message};

/// The receiving side for one sender.
#[derive(Clone, Debug, Default)]
pub struct Link {
    receiver: Receiver,
    /// The sender's incarnation whose messages are being assembled.
    epoch: Option<u32>,
    /// The sequence number the next message should carry.
    next_seq: u32,
    /// The sample at which the last applied message was made.
    last_stamp: Option<u32>,
    /// No message of this incarnation was missed since the last full one:
    /// the assembled prediction is the sender's.
    consistent: bool,
    /// Messages found missing (by a jump of the sequence number).
    pub gaps: usize,
}

impl Link {
    /// Applies one message. A new incarnation of the sender replaces what
    /// was known of the old one; a message older than one already applied
    /// is ignored; a jump in the sequence number means a lost message, and
    /// the prediction stays unreliable until a full one arrives.
    pub fn accept(&mut self, m: &Message) {
        if self.epoch != Some(m.epoch) {
            if self.epoch.is_some_and(|e| m.epoch < e) {
                return;
            }
            *self = Link { gaps: self.gaps, epoch: Some(m.epoch), next_seq: m.seq, ..Link::default() };
        }
        if m.seq < self.next_seq {
            return;
        }
        if m.seq > self.next_seq {
            self.gaps += 1;
            self.consistent = false;
        }
        if m.kind == Kind::Full {
            self.consistent = true;
        }
        self.receiver.receive(&m.tuples);
        self.next_seq = m.seq + 1;
        self.last_stamp = Some(m.stamp);
    }

    /// Step 12 of Algorithm 5.3: entries before `time` are no longer used.
    pub fn discard_before(&mut self, time: u32) {
        self.receiver.discard_before(time);
    }

    /// The cell the sender predicted for `time` (see [`Receiver::cell_at`]).
    pub fn cell_at(&self, time: u32) -> Option<Cell> {
        self.receiver.cell_at(time)
    }

    /// Whether the assembled prediction is the sender's last one sent in
    /// full or assembled without a missing message.
    pub fn consistent(&self) -> bool {
        self.consistent
    }

    /// Samples by which the last applied message is older than `expected`
    /// (the sample of the message the scheme relies on); `None` if nothing
    /// arrived.
    pub fn age(&self, expected: u32) -> Option<u32> {
        self.last_stamp.map(|s| expected.saturating_sub(s))
    }
}

#[cfg(test)]
mod tests {
    use super::super::comm::Tuple;
    use super::*;

    fn message(epoch: u32, seq: u32, kind: Kind, cells: &[(u32, Cell)]) -> Message {
        let tuples = cells.iter().map(|&(time, cell)| Tuple { time, cell }).collect();
        Message { from: 1, epoch, seq, stamp: seq, kind, need_full: 0, sent_nanos: 0, tuples }
    }

    #[test]
    fn a_lost_update_is_noticed_until_a_full_prediction_repairs_it() {
        let mut link = Link::default();
        assert!(!link.consistent());
        assert_eq!(link.age(3), None);
        link.accept(&message(0, 0, Kind::Full, &[(0, (1, 1)), (1, (1, 1))]));
        assert!(link.consistent());
        // seq 1 is lost; seq 2 arrives.
        link.accept(&message(0, 2, Kind::Differential, &[(1, (2, 2))]));
        assert!(!link.consistent());
        assert_eq!(link.gaps, 1);
        assert_eq!(link.cell_at(1), Some((2, 2)), "what arrived is still used");
        assert_eq!(link.age(4), Some(2));
        // A late copy of an older message changes nothing.
        link.accept(&message(0, 1, Kind::Differential, &[(1, (9, 9))]));
        assert_eq!(link.cell_at(1), Some((2, 2)));
        link.accept(&message(0, 3, Kind::Full, &[(3, (3, 3))]));
        assert!(link.consistent());
    }

    #[test]
    fn a_restarted_sender_replaces_its_old_prediction() {
        let mut link = Link::default();
        link.accept(&message(0, 0, Kind::Full, &[(0, (1, 1)), (5, (1, 1))]));
        link.accept(&message(1, 0, Kind::Full, &[(3, (4, 4))]));
        assert_eq!(link.cell_at(5), Some((4, 4)));
        assert!(link.consistent());
        // A straggler of the old incarnation is ignored.
        link.accept(&message(0, 1, Kind::Full, &[(5, (7, 7))]));
        assert_eq!(link.cell_at(5), Some((4, 4)));
    }
}
