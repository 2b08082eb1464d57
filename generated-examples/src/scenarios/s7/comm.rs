//! Differential communication (Section 5.5): what a robot remembers of
//! what it sent and assembles from what it received.

use super::grid::Cell;

/// One entry of an occupancy grid prediction (5.3): a time stamp and the
/// cell predicted for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tuple {
    /// Time step `n + k`.
    pub time: u32,
    /// The occupied cell.
    pub cell: Cell,
}

/// The sending side of Algorithm 5.2: remembers what it last sent.
#[derive(Clone, Debug, Default)]
pub struct Sender {
    /// `I_i^-`: the last full prediction, without its first entry.
    last: Vec<Tuple>,
}

impl Sender {
    /// Records a prediction as sent in full (the initialization of
    /// Algorithm 5.1), keeping all of it: the next broadcast has the same
    /// first time stamp.
    pub fn remember(&mut self, full: &[Tuple]) {
        self.last.clear();
        self.last.extend_from_slice(full);
    }

    /// Steps 4-10: the entries of `full` not in `I_i^-` go to `update`;
    /// then `I_i^-` becomes `full` without its first entry.
    pub fn differential(&mut self, full: &[Tuple], update: &mut Vec<Tuple>) {
        update.clear();
        update.extend(full.iter().filter(|t| !self.last.contains(t)));
        self.last.clear();
        self.last.extend_from_slice(full.get(1..).unwrap_or(&[]));
    }
}

/// The receiving side of Algorithm 5.3 for one sender: the assembled
/// prediction, updated by each (differential or full) message.
#[derive(Clone, Debug, Default)]
pub struct Receiver {
    /// `I_i^-`, sorted by time stamp.
    known: Vec<Tuple>,
}

impl Receiver {
    /// Steps 4-11: an entry with a known time stamp replaces it, a new one
    /// is added.
    pub fn receive(&mut self, update: &[Tuple]) {
        for t in update {
            match self.known.iter_mut().find(|k| k.time == t.time) {
                Some(k) => k.cell = t.cell,
                None => self.known.push(*t),
            }
        }
        self.known.sort_by_key(|t| t.time);
    }

    /// Step 12: entries before `time` are no longer used.
    pub fn discard_before(&mut self, time: u32) {
        self.known.retain(|t| t.time >= time);
    }

    /// The cell the sender predicted for `time`; past the end of its
    /// prediction, its last predicted cell (it is assumed to stay there);
    /// `None` before anything was received.
    pub fn cell_at(&self, time: u32) -> Option<Cell> {
        self.known.iter().rev().find(|t| t.time <= time).or(self.known.first()).map(|t| t.cell)
    }

    /// The assembled prediction.
    pub fn assembled(&self) -> &[Tuple] {
        &self.known
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prediction(start: u32, cells: &[Cell]) -> Vec<Tuple> {
        cells.iter().enumerate().map(|(k, &cell)| Tuple { time: start + k as u32, cell }).collect()
    }

    #[test]
    fn differential_updates_assemble_the_full_prediction() {
        let mut rng_state = 12345u64;
        let mut next = || {
            rng_state = rng_state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((rng_state >> 33) % 3) as u16
        };
        let (mut sender, mut receiver) = (Sender::default(), Receiver::default());
        let mut cells: Vec<Cell> = (0..10).map(|_| (next(), next())).collect();
        let init = prediction(0, &cells);
        sender.remember(&init);
        receiver.receive(&init);
        let (mut sent, mut full_sent) = (0, 0);
        let mut update = Vec::new();
        for n in 0..200u32 {
            if n > 0 {
                // The horizon moves on: drop the first cell, predict a new last one.
                cells.remove(0);
                cells.push((next(), next()));
            }
            // Change one cell now and then, as a new solution would.
            if n % 3 == 0 {
                let k = (next() as usize * 3) % cells.len();
                cells[k] = (next(), next());
            }
            let full = prediction(n, &cells);
            sender.differential(&full, &mut update);
            receiver.discard_before(n);
            receiver.receive(&update);
            assert_eq!(receiver.assembled(), &full[..], "step {n}");
            sent += update.len();
            full_sent += full.len();
        }
        assert!(sent < full_sent / 2, "{sent} of {full_sent}");
    }

    #[test]
    fn beyond_the_prediction_the_last_cell_holds() {
        let mut r = Receiver::default();
        assert_eq!(r.cell_at(0), None);
        r.receive(&prediction(3, &[(1, 1), (2, 2)]));
        assert_eq!(r.cell_at(4), Some((2, 2)));
        assert_eq!(r.cell_at(9), Some((2, 2)));
        assert_eq!(r.cell_at(0), Some((1, 1)));
    }
}
