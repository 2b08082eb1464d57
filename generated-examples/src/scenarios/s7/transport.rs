//! How robots' messages travel: the [`Transport`] a robot publishes on and
//! reads from, and [`InMemory`], the broadcast of a run in one process.
//! Another implementation (over zenoh, in `s7-fleet`) carries the same
//! messages between processes; a robot's code does not know which it runs on.

use super::message::Message;
use std::fmt;

/// A transport that could not carry a message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TransportError(pub String);

impl fmt::Display for TransportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "transport: {}", self.0)
    }
}

impl std::error::Error for TransportError {}

/// Broadcast between the robots of one run.
pub trait Transport {
    /// Sends `message` from robot `message.from` to every other robot.
    fn publish(&mut self, message: &Message) -> Result<(), TransportError>;

    /// Appends to `into` what robot `to` has received since it last
    /// looked, in the order each sender published it.
    fn receive(&mut self, to: usize, into: &mut Vec<Message>) -> Result<(), TransportError>;
}

/// The run in one process: a message lands at once in every other robot's
/// inbox.
#[derive(Clone, Debug)]
pub struct InMemory {
    inboxes: Vec<Vec<Message>>,
}

impl InMemory {
    /// A network of `robots` robots with empty inboxes.
    pub fn new(robots: usize) -> Self {
        InMemory { inboxes: vec![Vec::new(); robots] }
    }
}

impl Transport for InMemory {
    fn publish(&mut self, message: &Message) -> Result<(), TransportError> {
        let from = usize::from(message.from);
        if from >= self.inboxes.len() {
            return Err(TransportError(format!("no robot {from} among {}", self.inboxes.len())));
        }
        for (to, inbox) in self.inboxes.iter_mut().enumerate() {
            if to != from {
                inbox.push(message.clone());
            }
        }
        Ok(())
    }

    fn receive(&mut self, to: usize, into: &mut Vec<Message>) -> Result<(), TransportError> {
        let inbox = self.inboxes.get_mut(to).ok_or_else(|| TransportError(format!("no robot {to}")))?;
        into.append(inbox);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::comm::Tuple;
    use super::super::message::Kind;
    use super::*;

    fn message(from: u8) -> Message {
        let tuples = vec![Tuple { time: 0, cell: (0, 0) }];
        Message { from, epoch: 0, seq: 0, stamp: 0, kind: Kind::Full, need_full: 0, sent_nanos: 0, tuples }
    }

    #[test]
    fn a_robot_sees_only_its_inbox() {
        let mut net = InMemory::new(3);
        net.publish(&message(1)).unwrap();
        let mut got = Vec::new();
        net.receive(1, &mut got).unwrap();
        assert!(got.is_empty());
        net.receive(0, &mut got).unwrap();
        assert_eq!(got.len(), 1);
        net.receive(0, &mut got).unwrap();
        assert_eq!(got.len(), 1, "an inbox empties when read");
        net.receive(2, &mut got).unwrap();
        assert_eq!(got[1].from, 1);
        assert!(net.publish(&message(3)).is_err());
        assert!(net.receive(3, &mut got).is_err());
    }
}
