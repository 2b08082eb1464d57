//! Faults of the network between robots, injected at the sender so that a
//! run in one process and a run over a real transport suffer the same ones:
//! a seeded fraction of messages dropped, others held back for samples.

use super::message::Message;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::collections::VecDeque;

/// What the network does to the robots' messages.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Faults {
    /// Fraction of messages lost, in `[0, 1]`.
    pub loss: f64,
    /// Fraction of the messages not lost that arrive late, in `[0, 1]`.
    pub delay_probability: f64,
    /// Samples by which a late message is late.
    pub delay: u32,
    /// Seed of the draws (each robot and incarnation draws its own).
    pub seed: u64,
}

impl Faults {
    /// A perfect network.
    pub const NONE: Faults = Faults { loss: 0.0, delay_probability: 0.0, delay: 0, seed: 0 };

    /// Whether the fractions are fractions.
    pub fn check(&self) -> Result<(), String> {
        let fraction = |v: f64| (0.0..=1.0).contains(&v);
        if !fraction(self.loss) || !fraction(self.delay_probability) {
            return Err(format!("loss {} and delay probability {} must lie in [0, 1]", self.loss, self.delay_probability));
        }
        Ok(())
    }
}

impl Default for Faults {
    fn default() -> Self {
        Faults::NONE
    }
}

/// A robot's outgoing queue: decides each message's fate and hands the
/// transport the messages that are due, in the order they were made (a
/// late message holds back the ones behind it, as on one connection).
#[derive(Clone, Debug)]
pub struct Outbox {
    faults: Faults,
    rng: StdRng,
    queue: VecDeque<(u32, Message)>,
    /// Messages dropped so far.
    pub dropped: usize,
    /// Messages sent late so far.
    pub delayed: usize,
}

impl Outbox {
    /// The outbox of robot `robot` in its incarnation `epoch`.
    pub fn new(faults: Faults, robot: usize, epoch: u32) -> Self {
        let seed = faults.seed ^ ((robot as u64) << 48) ^ ((epoch as u64) << 32);
        Outbox { faults, rng: StdRng::seed_from_u64(seed), queue: VecDeque::new(), dropped: 0, delayed: 0 }
    }

    /// Queues a message made at sample `now`: dropped, due now, or due
    /// `delay` samples later.
    pub fn push(&mut self, now: u32, m: Message) {
        if self.faults.loss > 0.0 && self.rng.gen_bool(self.faults.loss) {
            self.dropped += 1;
            return;
        }
        let mut due = now;
        if self.faults.delay_probability > 0.0 && self.rng.gen_bool(self.faults.delay_probability) {
            due += self.faults.delay;
            self.delayed += 1;
        }
        let due = self.queue.back().map_or(due, |&(d, _)| d.max(due));
        self.queue.push_back((due, m));
    }

    /// The next message due at sample `now`, if any.
    pub fn pop_due(&mut self, now: u32) -> Option<Message> {
        match self.queue.front() {
            Some(&(due, _)) if due <= now => self.queue.pop_front().map(|(_, m)| m),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::message::Kind;
    use super::*;

    fn message(seq: u32) -> Message {
        Message { from: 0, epoch: 0, seq, stamp: seq, kind: Kind::Full, need_full: 0, sent_nanos: 0, tuples: vec![] }
    }

    #[test]
    fn without_faults_every_message_leaves_at_once() {
        let mut out = Outbox::new(Faults::NONE, 0, 0);
        out.push(3, message(0));
        assert_eq!(out.pop_due(3), Some(message(0)));
        assert_eq!(out.pop_due(3), None);
    }

    #[test]
    fn losses_and_delays_come_in_their_fractions_and_keep_the_order() {
        let faults = Faults { loss: 0.2, delay_probability: 0.5, delay: 1, seed: 7 };
        let mut out = Outbox::new(faults, 2, 0);
        let mut left = Vec::new();
        for n in 0..1000 {
            out.push(n, message(n));
            while let Some(m) = out.pop_due(n) {
                assert!(m.stamp + 1 >= n, "at most one sample late");
                left.push(m.seq);
            }
        }
        assert!((150..250).contains(&out.dropped), "{} dropped", out.dropped);
        assert!((330..470).contains(&out.delayed), "{} delayed", out.delayed);
        assert!(left.windows(2).all(|w| w[0] < w[1]), "no message overtakes another");
        assert_eq!(left.len() + out.dropped + out.queue.len(), 1000);
        assert!(Faults { loss: 1.5, ..faults }.check().is_err());
    }
}
