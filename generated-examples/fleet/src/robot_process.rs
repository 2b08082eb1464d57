//! A robot as a process: its own solvers and state, nothing shared with
//! the others but the zenoh network. It answers the simulator's commands
//! until told to stop, or until the simulator has been silent too long.

use crate::protocol::{Command, Reply};
use crate::zenoh_net::{config, open, zenoh_error, ZenohTransport};
use generated_examples::scenarios::s7::robot::Robot;
use generated_examples::scenarios::s7::S7Config;
use std::error::Error;
use std::sync::mpsc::channel;
use std::time::Duration;
use zenoh::Wait;

/// How long a robot waits for the messages the simulator names before it
/// solves with what it has (they are on loopback: only a broken network
/// takes this long).
const MESSAGE_DEADLINE: Duration = Duration::from_secs(10);
/// A robot whose simulator is silent this long exits.
const ORPHAN_TIMEOUT: Duration = Duration::from_secs(60);

/// Runs robot `id` in incarnation `epoch` until the simulator stops it.
pub fn serve(id: usize, epoch: u32, endpoint: &str, c: &S7Config) -> Result<(), Box<dyn Error>> {
    let session = open(config(false, endpoint)?)?;
    let mut net = ZenohTransport::new(&session, id)?;
    let (tx, commands) = channel();
    let _commands = session
        .declare_subscriber(format!("s7/command/{id}"))
        .callback(move |sample| {
            let _ = tx.send(String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned());
        })
        .wait()
        .map_err(zenoh_error)?;
    let replies = session.declare_publisher(format!("s7/reply/{id}")).wait().map_err(zenoh_error)?;
    let mut robot = Robot::new(id, c, epoch)?;
    // Subscriptions are declared before this line reaches the router, so
    // nothing published after the simulator hears it is missed.
    replies.put(format!("hello {id} {epoch}")).wait().map_err(zenoh_error)?;
    loop {
        let line = match commands.recv_timeout(ORPHAN_TIMEOUT) {
            Ok(line) => line,
            Err(_) => return Err(format!("robot {id}: no command for {ORPHAN_TIMEOUT:?}").into()),
        };
        let (n, step, missing) = match Command::decode(&line)? {
            Command::Start { n, x, rejoin } => (n, robot.start(n, &x, rejoin, &mut net)?, 0),
            Command::Step { n, x, expected } => {
                let missing = net.wait_for(&expected, MESSAGE_DEADLINE)?.len();
                (n, robot.step(n, &x, &mut net)?, missing)
            }
            Command::Stop => return Ok(()),
        };
        let (dropped, delayed) = robot.faults_suffered();
        let reply = Reply {
            id,
            n,
            step,
            last_published: net.last_published,
            published: net.published,
            faults: (dropped, delayed, robot.gaps()),
            missing,
            written: tcp_bytes_sent(),
            receipts: net.take_receipts(),
        };
        replies.put(reply.encode()).wait().map_err(zenoh_error)?;
    }
}

/// Bytes this process's TCP sockets have sent (TCP payload: zenoh's
/// frames), summed over its open descriptors; 0 where the system does not say.
fn tcp_bytes_sent() -> u64 {
    let Ok(fds) = std::fs::read_dir("/proc/self/fd") else { return 0 };
    let mut sent = 0;
    for fd in fds.flatten().filter_map(|e| e.file_name().to_str()?.parse::<libc::c_int>().ok()) {
        // SAFETY: `info` is a plain C struct of the size passed in `len`;
        // getsockopt writes at most `len` bytes into it and fails (returning
        // -1, leaving it alone) on a descriptor that is not a TCP socket.
        let (ok, info) = unsafe {
            let mut info: libc::tcp_info = std::mem::zeroed();
            let mut len = std::mem::size_of::<libc::tcp_info>() as libc::socklen_t;
            let ok = libc::getsockopt(fd, libc::IPPROTO_TCP, libc::TCP_INFO, (&mut info as *mut libc::tcp_info).cast(), &mut len);
            (ok == 0, info)
        };
        if ok {
            sent += info.tcpi_bytes_sent;
        }
    }
    sent
}
