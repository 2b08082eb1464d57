//! The robots' [`Transport`] over zenoh: each robot publishes its messages
//! on `s7/prediction/<id>` and subscribes to `s7/prediction/*`. The
//! simulator's session is the router every robot connects to.

use generated_examples::scenarios::s7::message::Message;
use generated_examples::scenarios::s7::transport::{Transport, TransportError};
use std::collections::HashMap;
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::{Session, Wait};

/// Nanoseconds since the Unix epoch: one clock for every process on the machine.
pub fn wall_nanos() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// A zenoh configuration on loopback only: `router` listens on `endpoint`,
/// a client connects to it; no multicast scouting.
pub fn config(router: bool, endpoint: &str) -> Result<zenoh::Config, TransportError> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| TransportError(format!("zenoh config {key}: {e}")))
    };
    set(&mut c, "mode", if router { "\"router\"" } else { "\"client\"" }.into())?;
    let side = if router { "listen/endpoints" } else { "connect/endpoints" };
    set(&mut c, side, format!("[\"{endpoint}\"]"))?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    Ok(c)
}

/// A zenoh error as the transport's.
pub fn zenoh_error(e: zenoh::Error) -> TransportError {
    TransportError(format!("zenoh: {e}"))
}

/// Opens a session or says why not.
pub fn open(config: zenoh::Config) -> Result<Session, TransportError> {
    zenoh::open(config).wait().map_err(|e| TransportError(format!("zenoh open: {e}")))
}

/// A message as it arrived, and when.
struct Arrival {
    message: Message,
    received_nanos: u64,
}

/// The latest message published by a sender: its incarnation and number.
pub type Mark = (u32, u32);

/// One robot's end of the network.
pub struct ZenohTransport {
    id: usize,
    publisher: Publisher<'static>,
    _subscriber: Subscriber<()>,
    arrivals: Receiver<Result<Arrival, String>>,
    /// Arrived and not yet handed to the robot.
    pending: Vec<Message>,
    /// The latest message received from each sender.
    latest: HashMap<u8, Mark>,
    /// `(from, epoch, seq, latency in ns)` of every message received since
    /// the last [`ZenohTransport::take_receipts`].
    receipts: Vec<(u8, u32, u32, u64)>,
    /// The latest message this robot put on the wire.
    pub last_published: Option<Mark>,
    /// Messages and payload bytes put on the wire.
    pub published: (usize, usize),
    buffer: Vec<u8>,
}

impl ZenohTransport {
    /// Robot `id`'s publisher and subscriber on `session`.
    pub fn new(session: &Session, id: usize) -> Result<Self, TransportError> {
        let publisher = session.declare_publisher(format!("s7/prediction/{id}")).wait().map_err(zenoh_error)?;
        let (tx, arrivals) = channel();
        let subscriber = session
            .declare_subscriber("s7/prediction/*")
            .callback(move |sample| {
                let received_nanos = wall_nanos();
                let decoded = Message::decode(&sample.payload().to_bytes()).map_err(|e| e.to_string());
                let _ = tx.send(decoded.map(|message| Arrival { message, received_nanos }));
            })
            .wait()
            .map_err(zenoh_error)?;
        Ok(ZenohTransport {
            id,
            publisher,
            _subscriber: subscriber,
            arrivals,
            pending: Vec::new(),
            latest: HashMap::new(),
            receipts: Vec::new(),
            last_published: None,
            published: (0, 0),
            buffer: Vec::new(),
        })
    }

    fn take(&mut self, a: Arrival) {
        let m = a.message;
        if usize::from(m.from) == self.id {
            return;
        }
        self.receipts.push((m.from, m.epoch, m.seq, a.received_nanos.saturating_sub(m.sent_nanos)));
        self.latest.insert(m.from, (m.epoch, m.seq));
        self.pending.push(m);
    }

    /// Takes in everything that has arrived, without waiting.
    fn drain(&mut self) -> Result<(), TransportError> {
        while let Ok(a) = self.arrivals.try_recv() {
            self.take(a.map_err(TransportError)?);
        }
        Ok(())
    }

    /// Waits until, from every sender in `expected`, the message it names
    /// (or a later one) has arrived, or `timeout` has passed; returns the
    /// senders still missing. The simulator names the messages put on the
    /// wire before this robot's turn, so that every run is reproducible.
    pub fn wait_for(&mut self, expected: &[(u8, Mark)], timeout: Duration) -> Result<Vec<u8>, TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            self.drain()?;
            let missing: Vec<u8> =
                expected.iter().filter(|(from, mark)| self.latest.get(from).is_none_or(|got| got < mark)).map(|&(from, _)| from).collect();
            let left = deadline.saturating_duration_since(Instant::now());
            if missing.is_empty() || left.is_zero() {
                return Ok(missing);
            }
            match self.arrivals.recv_timeout(left) {
                Ok(a) => self.take(a.map_err(TransportError)?),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Err(TransportError("the subscriber closed".into())),
            }
        }
    }

    /// `(from, epoch, seq, latency in ns)` of the messages received since the last call.
    pub fn take_receipts(&mut self) -> Vec<(u8, u32, u32, u64)> {
        std::mem::take(&mut self.receipts)
    }
}

impl Transport for ZenohTransport {
    fn publish(&mut self, message: &Message) -> Result<(), TransportError> {
        let mut m = message.clone();
        m.sent_nanos = wall_nanos();
        self.buffer.clear();
        m.encode(&mut self.buffer);
        self.publisher.put(self.buffer.clone()).wait().map_err(|e| TransportError(format!("zenoh put: {e}")))?;
        self.published.0 += 1;
        self.published.1 += self.buffer.len();
        self.last_published = Some((m.epoch, m.seq));
        Ok(())
    }

    fn receive(&mut self, to: usize, into: &mut Vec<Message>) -> Result<(), TransportError> {
        if to != self.id {
            return Err(TransportError(format!("robot {}'s transport asked for robot {to}'s messages", self.id)));
        }
        self.drain()?;
        into.append(&mut self.pending);
        Ok(())
    }
}
