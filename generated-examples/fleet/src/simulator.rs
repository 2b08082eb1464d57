//! The simulator process: owns the plant and the sample clock, starts one
//! process per robot, and runs the synchronous scheme the thesis assumes:
//! each sample it gives the robots their turns in the priority order and
//! waits for each one's answer (a barrier per robot and sample). It also
//! kills and restarts a robot when the run asks for it.

use crate::protocol::{Command, Reply};
use crate::zenoh_net::{config, open, zenoh_error, Mark};
use generated_examples::scenarios::s7::closed_loop::ClosedLoop;
use generated_examples::scenarios::s7::robot::RobotStep;
use generated_examples::scenarios::s7::{S7Config, S7Result, ROBOTS, STARTS};
use std::error::Error;
use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command as Process, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::Duration;
use zenoh::pubsub::Publisher;
use zenoh::Wait;

/// How long the simulator waits for a robot's answer (a solve takes
/// milliseconds; a debug build on a loaded machine, seconds).
const ANSWER_TIMEOUT: Duration = Duration::from_secs(120);

/// What a run over processes measured besides the closed loop.
#[derive(Clone, Debug, Default)]
pub struct FleetResult {
    /// The closed loop, as [`generated_examples::scenarios::s7::run`] records it.
    pub result: S7Result,
    /// Per sample: messages and payload bytes the robots put on the wire.
    pub wire_per_step: Vec<(usize, usize)>,
    /// Messages and payload bytes of the line-1 broadcasts.
    pub wire_initial: (usize, usize),
    /// Per message: nanoseconds from its publication to its receipt by the
    /// last robot that received it.
    pub latencies: Vec<u64>,
    /// Over every robot process: bytes written to its socket, and the
    /// payload bytes and messages (predictions, hellos and answers) among
    /// them; the rest is zenoh's framing, handshakes and keep-alives.
    pub socket: (u64, usize, usize),
    /// Robot processes started (one more per restart).
    pub processes_started: usize,
    /// Robot-samples that solved without a message the simulator had seen
    /// published (it did not arrive within the deadline).
    pub missing: usize,
}

/// The robot processes; killed when dropped, so that no run leaves one behind.
struct Fleet {
    exe: PathBuf,
    endpoint: String,
    config: S7Config,
    children: Vec<Option<Child>>,
    started: usize,
}

impl Fleet {
    fn spawn(&mut self, id: usize, epoch: u32) -> Result<(), Box<dyn Error>> {
        let c = &self.config;
        let mut p = Process::new(&self.exe);
        p.arg("robot").args(["--id", &id.to_string(), "--epoch", &epoch.to_string(), "--endpoint", &self.endpoint]);
        p.args(["--cell", &c.cell.to_string(), "--horizon", &c.horizon.to_string(), "--max-iterations", &c.max_iterations.to_string()]);
        p.args(["--loss", &c.faults.loss.to_string(), "--delay-probability", &c.faults.delay_probability.to_string()]);
        p.args(["--delay", &c.faults.delay.to_string(), "--seed", &c.faults.seed.to_string()]);
        if !c.differential {
            p.arg("--full");
        }
        let child = p.stdin(Stdio::null()).stdout(Stdio::null()).spawn()?;
        self.started += 1;
        self.children[id] = Some(child);
        Ok(())
    }

    fn kill(&mut self, id: usize) {
        if let Some(mut child) = self.children[id].take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        for id in 0..self.children.len() {
            self.kill(id);
        }
    }
}

/// A loopback port nobody listens on now.
fn free_port() -> Result<u16, Box<dyn Error>> {
    Ok(TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// The simulator's side of the conversation.
struct Channel {
    commands: Vec<Publisher<'static>>,
    replies: Receiver<String>,
}

impl Channel {
    fn send(&self, id: usize, c: &Command) -> Result<(), Box<dyn Error>> {
        Ok(self.commands[id].put(c.encode()).wait().map_err(zenoh_error)?)
    }

    /// Waits for the hello of every robot in `ids`, in any order.
    fn expect_hellos(&self, ids: &[usize]) -> Result<(), Box<dyn Error>> {
        let mut waiting = ids.to_vec();
        while !waiting.is_empty() {
            let line = self.replies.recv_timeout(ANSWER_TIMEOUT).map_err(|_| format!("robots {waiting:?} did not start"))?;
            match line.split_whitespace().nth(1).map(str::parse::<usize>) {
                Some(Ok(got)) if line.starts_with("hello") && waiting.contains(&got) => waiting.retain(|&w| w != got),
                _ => return Err(format!("expected a hello of robots {waiting:?}, got {line:?}").into()),
            }
        }
        Ok(())
    }

    /// Robot `id`'s answer for sample `n`, and its length on the wire.
    fn answer(&self, id: usize, n: u32) -> Result<(Reply, usize), Box<dyn Error>> {
        let line = self.replies.recv_timeout(ANSWER_TIMEOUT).map_err(|_| format!("robot {id} did not answer at sample {n}"))?;
        let reply = Reply::decode(&line)?;
        if reply.id != id || reply.n != n {
            return Err(format!("expected robot {id} at sample {n}, got robot {} at {}", reply.id, reply.n).into());
        }
        Ok((reply, line.len()))
    }
}

/// Per robot: the process's counters at its last answer.
#[derive(Clone, Copy, Default)]
struct Counters {
    published: (usize, usize),
    faults: (usize, usize, usize),
    /// Bytes written at the last answer.
    written: u64,
    /// Payload bytes and messages of the hello and the answers before the last.
    spoken: (usize, usize),
    last_answer: usize,
}

impl Counters {
    /// A new process's, after its hello.
    fn after_hello(id: usize, epoch: u32) -> Self {
        Counters { spoken: (format!("hello {id} {epoch}").len(), 1), ..Counters::default() }
    }

    /// Adds this process's socket counts to `socket`.
    fn close(&self, socket: &mut (u64, usize, usize)) {
        socket.0 += self.written;
        socket.1 += self.published.1 + self.spoken.0;
        socket.2 += self.published.0 + self.spoken.1;
    }
}

/// Runs `c` with every robot in a process of its own (started from the
/// executable `exe` with its `robot` subcommand) and returns the record.
pub fn run_fleet(exe: PathBuf, c: &S7Config) -> Result<FleetResult, Box<dyn Error>> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let session = open(config(true, &endpoint)?)?;
    let (tx, replies) = channel();
    let _replies = session
        .declare_subscriber("s7/reply/*")
        .callback(move |s| {
            let _ = tx.send(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned());
        })
        .wait()
        .map_err(zenoh_error)?;
    let commands =
        (0..ROBOTS).map(|i| session.declare_publisher(format!("s7/command/{i}")).wait().map_err(zenoh_error)).collect::<Result<_, _>>()?;
    let link = Channel { commands, replies };
    let mut fleet = Fleet { exe, endpoint, config: c.clone(), children: (0..ROBOTS).map(|_| None).collect(), started: 0 };
    for id in 0..ROBOTS {
        fleet.spawn(id, 0)?;
    }
    link.expect_hellos(&(0..ROBOTS).collect::<Vec<_>>())?;
    let mut out = FleetResult::default();
    let mut record = ClosedLoop::new(c);
    // The latest message each robot put on the wire, and the turn it did
    // so in; the turn each robot's process joined the network.
    let mut published: [Option<(Mark, usize)>; ROBOTS] = [None; ROBOTS];
    let mut joined = [0usize; ROBOTS];
    let mut turn = 0;
    let mut counters: [Counters; ROBOTS] = std::array::from_fn(|id| Counters::after_hello(id, 0));
    // Faults of the processes that have ended (killed for a restart or stopped).
    let mut faults = (0, 0, 0);
    let mut latencies = std::collections::HashMap::<(u8, u32, u32), u64>::new();
    let mut take = |(reply, length): &(Reply, usize), counters: &mut Counters, turn: usize, published: &mut Option<(Mark, usize)>| {
        let sent = (reply.published.0 - counters.published.0, reply.published.1 - counters.published.1);
        counters.published = reply.published;
        counters.faults = reply.faults;
        counters.written = reply.written;
        if counters.last_answer > 0 {
            counters.spoken = (counters.spoken.0 + counters.last_answer, counters.spoken.1 + 1);
        }
        counters.last_answer = *length;
        if let Some(mark) = reply.last_published {
            if published.is_none_or(|(m, _)| m != mark) {
                *published = Some((mark, turn));
            }
        }
        for &(from, epoch, seq, ns) in &reply.receipts {
            let worst = latencies.entry((from, epoch, seq)).or_default();
            *worst = (*worst).max(ns);
        }
        sent
    };
    for id in 0..ROBOTS {
        link.send(id, &Command::Start { n: 0, x: STARTS[id], rejoin: false })?;
        let reply = link.answer(id, 0)?;
        turn += 1;
        let sent = take(&reply, &mut counters[id], turn, &mut published[id]);
        out.wire_initial = (out.wire_initial.0 + sent.0, out.wire_initial.1 + sent.1);
        record.record_start(reply.0.step.tuples);
    }
    while record.running() {
        let n = record.sample();
        let x = record.states();
        let mut steps: [RobotStep; ROBOTS] = Default::default();
        let mut wire = (0, 0);
        for id in 0..ROBOTS {
            let rejoin = c.restart.is_some_and(|(r, at)| r == id && at == n);
            let command = if rejoin {
                fleet.kill(id);
                faults = add(faults, counters[id].faults);
                counters[id].close(&mut out.socket);
                counters[id] = Counters::after_hello(id, 1);
                fleet.spawn(id, 1)?;
                link.expect_hellos(&[id])?;
                joined[id] = turn;
                Command::Start { n, x: x[id], rejoin: true }
            } else {
                let expected = (0..ROBOTS)
                    .filter(|&j| j != id)
                    .filter_map(|j| published[j].filter(|&(_, at)| at > joined[id]).map(|(mark, _)| (j as u8, mark)))
                    .collect();
                Command::Step { n, x: x[id], expected }
            };
            link.send(id, &command)?;
            let reply = link.answer(id, n)?;
            turn += 1;
            out.missing += reply.0.missing;
            let sent = take(&reply, &mut counters[id], turn, &mut published[id]);
            wire = (wire.0 + sent.0, wire.1 + sent.1);
            steps[id] = reply.0.step;
        }
        out.wire_per_step.push(wire);
        record.record(&steps)?;
    }
    for id in 0..ROBOTS {
        link.send(id, &Command::Stop)?;
    }
    for (id, child) in fleet.children.iter_mut().enumerate() {
        if let Some(child) = child {
            let status = child.wait()?;
            if !status.success() {
                return Err(format!("robot {id} exited with {status}").into());
            }
        }
        faults = add(faults, counters[id].faults);
        counters[id].close(&mut out.socket);
    }
    fleet.children.iter_mut().for_each(|c| *c = None);
    out.processes_started = fleet.started;
    out.result = record.finish();
    (out.result.messages_dropped, out.result.messages_delayed, out.result.gaps_noticed) = faults;
    out.latencies = latencies.into_values().collect();
    out.latencies.sort_unstable();
    Ok(out)
}

fn add(a: (usize, usize, usize), b: (usize, usize, usize)) -> (usize, usize, usize) {
    (a.0 + b.0, a.1 + b.1, a.2 + b.2)
}
