//! What the simulator and a robot process say to each other, as one line
//! of text each: the simulator owns the plant and the sample clock, a
//! robot reports what its sample did. Numbers are written with Rust's
//! shortest round-trip formatting, so a state crosses exactly.

use crate::zenoh_net::Mark;
use generated_examples::models::grid_robot::OTHERS;
use generated_examples::scenarios::s7::robot::RobotStep;
use std::str::FromStr;

/// The simulator to robot `i`.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Line 1 of Algorithm 5.1 at sample `n` (a rejoin if `rejoin`).
    Start { n: u32, x: [f64; 3], rejoin: bool },
    /// Sample `n` from `x`, once the messages named in `expected` are in.
    Step { n: u32, x: [f64; 3], expected: Vec<(u8, Mark)> },
    /// The run is over.
    Stop,
}

/// A robot's answer to a [`Command::Start`] or [`Command::Step`].
#[derive(Clone, Debug, PartialEq)]
pub struct Reply {
    /// Which robot.
    pub id: usize,
    /// The sample answered.
    pub n: u32,
    /// What the sample did.
    pub step: RobotStep,
    /// The latest message the robot put on the wire.
    pub last_published: Option<Mark>,
    /// Messages and payload bytes put on the wire, since the process started.
    pub published: (usize, usize),
    /// Messages dropped and delayed by the robot's outbox, and messages it
    /// found missing, since the process started.
    pub faults: (usize, usize, usize),
    /// Senders whose expected message had not arrived by the deadline.
    pub missing: usize,
    /// Bytes the process's TCP sockets had sent before this reply (0 where
    /// the system does not say).
    pub written: u64,
    /// `(from, epoch, seq, ns from publish to receipt)` since the last reply.
    pub receipts: Vec<(u8, u32, u32, u64)>,
}

/// A line that is not a message of this protocol.
#[derive(Debug)]
pub struct ParseError(pub String);

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "protocol: {}", self.0)
    }
}

impl std::error::Error for ParseError {}

/// Reads whitespace-separated fields one at a time.
struct Fields<'a>(std::str::SplitWhitespace<'a>);

impl Fields<'_> {
    fn next<T: FromStr>(&mut self, what: &str) -> Result<T, ParseError> {
        let field = self.0.next().ok_or_else(|| ParseError(format!("{what} missing")))?;
        field.parse().map_err(|_| ParseError(format!("{what}: {field:?}")))
    }

    fn point<const K: usize>(&mut self, what: &str) -> Result<[f64; K], ParseError> {
        let mut p = [0.0; K];
        for v in &mut p {
            *v = self.next(what)?;
        }
        Ok(p)
    }

    fn end(mut self) -> Result<(), ParseError> {
        match self.0.next() {
            None => Ok(()),
            Some(extra) => Err(ParseError(format!("unexpected {extra:?}"))),
        }
    }
}

fn point(p: &[f64]) -> String {
    p.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" ")
}

impl Command {
    /// The line on the wire.
    pub fn encode(&self) -> String {
        match self {
            Command::Start { n, x, rejoin } => format!("start {n} {} {}", point(x), *rejoin as u8),
            Command::Step { n, x, expected } => {
                let e: String = expected.iter().map(|(from, (epoch, seq))| format!(" {from} {epoch} {seq}")).collect();
                format!("step {n} {} {}{e}", point(x), expected.len())
            }
            Command::Stop => "stop".into(),
        }
    }

    /// Reads [`Command::encode`]'s line.
    pub fn decode(line: &str) -> Result<Command, ParseError> {
        let mut f = Fields(line.split_whitespace());
        let verb: String = f.next("verb")?;
        let command = match verb.as_str() {
            "start" => Command::Start { n: f.next("n")?, x: f.point("x")?, rejoin: f.next::<u8>("rejoin")? != 0 },
            "step" => {
                let (n, x) = (f.next("n")?, f.point("x")?);
                let count: usize = f.next("expected count")?;
                let expected =
                    (0..count).map(|_| Ok((f.next("from")?, (f.next("epoch")?, f.next("seq")?)))).collect::<Result<_, ParseError>>()?;
                Command::Step { n, x, expected }
            }
            "stop" => Command::Stop,
            other => return Err(ParseError(format!("unknown command {other:?}"))),
        };
        f.end()?;
        Ok(command)
    }
}

impl Reply {
    /// The line on the wire.
    pub fn encode(&self) -> String {
        let s = &self.step;
        let flags = [s.relaxed, s.infeasible, s.detoured, s.converged].map(|b| (b as u8).to_string()).join(" ");
        let prediction: String = s.prediction.iter().map(|p| format!(" {}", point(p))).collect();
        let centres: String = s.first_centres.iter().map(|c| format!(" {}", point(c))).collect();
        let (epoch, seq) = self.last_published.map_or((-1, -1), |(e, q)| (e as i64, q as i64));
        let receipts: String = self.receipts.iter().map(|(f, e, q, ns)| format!(" {f} {e} {q} {ns}")).collect();
        format!(
            "done {} {} {} {flags} {}{prediction}{centres} {} {} {} {epoch} {seq} {} {} {} {} {} {} {} {}{receipts}",
            self.id,
            self.n,
            point(&s.control),
            s.prediction.len(),
            s.tuples,
            s.stale,
            s.max_age,
            self.published.0,
            self.published.1,
            self.faults.0,
            self.faults.1,
            self.faults.2,
            self.missing,
            self.written,
            self.receipts.len(),
        )
    }

    /// Reads [`Reply::encode`]'s line.
    pub fn decode(line: &str) -> Result<Reply, ParseError> {
        let mut f = Fields(line.split_whitespace());
        if f.next::<String>("verb")? != "done" {
            return Err(ParseError(format!("not a reply: {line:?}")));
        }
        let (id, n) = (f.next("id")?, f.next("n")?);
        let control = f.point("control")?;
        let flag = |f: &mut Fields, what| f.next::<u8>(what).map(|b| b != 0);
        let (relaxed, infeasible) = (flag(&mut f, "relaxed")?, flag(&mut f, "infeasible")?);
        let (detoured, converged) = (flag(&mut f, "detoured")?, flag(&mut f, "converged")?);
        let stages: usize = f.next("stages")?;
        let prediction = (0..stages).map(|_| f.point("prediction")).collect::<Result<_, _>>()?;
        let mut first_centres = [[0.0; 2]; OTHERS];
        for c in &mut first_centres {
            *c = f.point("centre")?;
        }
        let (tuples, stale, max_age) = (f.next("tuples")?, f.next("stale")?, f.next("age")?);
        let (epoch, seq): (i64, i64) = (f.next("epoch")?, f.next("seq")?);
        let last_published = (epoch >= 0).then_some((epoch as u32, seq as u32));
        let published = (f.next("messages")?, f.next("bytes")?);
        let faults = (f.next("dropped")?, f.next("delayed")?, f.next("gaps")?);
        let (missing, written) = (f.next("missing")?, f.next("written")?);
        let count: usize = f.next("receipts")?;
        let receipts = (0..count)
            .map(|_| Ok((f.next("from")?, f.next("epoch")?, f.next("seq")?, f.next("ns")?)))
            .collect::<Result<_, ParseError>>()?;
        f.end()?;
        let step = RobotStep { control, relaxed, infeasible, detoured, converged, prediction, first_centres, tuples, stale, max_age };
        Ok(Reply { id, n, step, last_published, published, faults, missing, written, receipts })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_and_replies_cross_exactly() {
        let x = [0.1 + 0.2, -4.5, std::f64::consts::PI];
        for c in [
            Command::Start { n: 0, x, rejoin: false },
            Command::Start { n: 20, x, rejoin: true },
            Command::Step { n: 7, x, expected: vec![(0, (0, 7)), (3, (1, 2))] },
            Command::Step { n: 7, x, expected: vec![] },
            Command::Stop,
        ] {
            assert_eq!(Command::decode(&c.encode()).unwrap(), c);
        }
        let step = RobotStep {
            control: [1.0 / 3.0, -1e-300],
            relaxed: true,
            infeasible: false,
            detoured: true,
            converged: true,
            prediction: vec![[1.0, 2.0], [3.5, f64::MIN_POSITIVE]],
            first_centres: [[f64::NAN; 2]; OTHERS],
            tuples: 4,
            stale: 1,
            max_age: 2,
        };
        let r = Reply {
            id: 2,
            n: 9,
            step,
            last_published: Some((1, 40)),
            published: (41, 2000),
            faults: (3, 4, 5),
            missing: 0,
            written: 123_456,
            receipts: vec![(0, 0, 9, 120_000)],
        };
        let back = Reply::decode(&r.encode()).unwrap();
        assert_eq!(back.encode(), r.encode(), "NaN != NaN, so compare the lines");
        assert_eq!(back.step.control, r.step.control);
        assert_eq!(back.receipts, r.receipts);
        assert!(Command::decode("step 1 2").is_err());
        assert!(Command::decode("stop now").is_err());
        assert!(Reply::decode("done x").is_err());
    }
}
