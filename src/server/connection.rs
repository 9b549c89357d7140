//! Sockets: the acceptor, and per client a reader thread (messages → engine commands)
//! and a writer thread (outbox → socket).
//!
//! The engine never blocks on a client. Each client has one bounded queue of outgoing
//! messages and a fixed pool of frame buffers: a frame is sent only if a pooled buffer
//! is free (the writer returns each after writing it), so a client that reads slowly
//! loses frames (newest dropped) but never feedback; if even its feedback queue fills
//! up, the server disconnects it. Readers block on the engine's bounded command queue,
//! which slows down only the client that sends too fast (TCP backpressure).

use std::io::{BufReader, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use super::protocol::{self, Incoming, Request};
use super::stage::Command;
use crate::bml::{self, Feedback, SourcePos, WarningType};

/// A connection's number, unique for the server's lifetime.
pub type ClientId = u64;

/// Most clients connected at once; more are refused with a warning.
pub const MAX_CLIENTS: usize = 1024;
/// Outgoing messages (feedback, info) queued per client beyond its frame pool.
pub const MESSAGE_QUEUE: usize = 4096;
/// How long a writer waits for a client that does not read before giving up on it.
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);
/// How often the acceptor looks at the stop flag.
const ACCEPT_POLL: Duration = Duration::from_millis(5);

/// One message for a client's writer.
pub enum Outgoing {
    /// A pooled frame buffer, returned to the pool once written.
    Frame(Vec<u8>),
    Message(Vec<u8>),
}

/// The engine's side of one client: its queue, its frame pool, and its socket (only to
/// shut it down).
pub struct Outbox {
    queue: SyncSender<Outgoing>,
    free: Receiver<Vec<u8>>,
    recycle: SyncSender<Vec<u8>>,
    stream: TcpStream,
}

impl Outbox {
    /// A pooled frame buffer, if the client has consumed enough of its frames.
    pub fn free_buffer(&self) -> Option<Vec<u8>> {
        self.free.try_recv().ok()
    }

    /// Queues `out` without blocking; false if the client is gone or hopelessly behind
    /// (its queue is full of messages), and it should be dropped.
    pub fn send(&self, out: Outgoing) -> bool {
        match self.queue.try_send(out) {
            Ok(()) => true,
            Err(TrySendError::Full(Outgoing::Frame(buf))) => {
                let _ = self.recycle.try_send(buf);
                true
            }
            Err(_) => false,
        }
    }

    /// Ends the connection: the writer drains what is queued, then closes; the reader
    /// wakes up and ends.
    pub fn close(self) {
        let _ = self.stream.shutdown(Shutdown::Read);
    }
}

/// Accepts clients until `stop`; each gets a reader and a writer thread. Joins them all
/// before returning (the engine closes their sockets when it stops).
pub fn accept(
    listener: TcpListener,
    commands: SyncSender<Command>,
    frame_queue: usize,
    stop: Arc<AtomicBool>,
) {
    let mut threads: Vec<JoinHandle<()>> = Vec::new();
    let mut next: ClientId = 0;
    while !stop.load(Ordering::Relaxed) {
        let stream = match listener.accept() {
            Ok((stream, _)) => stream,
            // Nothing pending, or a passing failure (e.g. out of file descriptors).
            Err(_) => {
                std::thread::sleep(ACCEPT_POLL);
                continue;
            }
        };
        threads.retain(|t| !t.is_finished());
        if threads.len() >= 2 * MAX_CLIENTS {
            refuse(stream);
            continue;
        }
        next += 1;
        if let Some(pair) = open(stream, next, &commands, frame_queue) {
            threads.extend(pair);
        }
    }
    for t in threads {
        let _ = t.join();
    }
}

/// Tells a client over the limit why, and closes.
fn refuse(mut stream: TcpStream) {
    let fb = Feedback::warning(
        WarningType::CannotCreateBehavior,
        "connection",
        format!("at most {MAX_CLIENTS} clients"),
        SourcePos::default(),
    );
    let xml = bml::feedback_xml(&fb);
    let _ = stream.set_write_timeout(Some(WRITE_TIMEOUT));
    let _ = stream.write_all(&protocol::message(protocol::TYPE_FEEDBACK, xml.as_bytes()));
    let _ = stream.shutdown(Shutdown::Both);
}

/// Registers a client with the engine and starts its threads.
fn open(
    stream: TcpStream,
    client: ClientId,
    commands: &SyncSender<Command>,
    frame_queue: usize,
) -> Option<[JoinHandle<()>; 2]> {
    let setup = stream
        .set_nonblocking(false)
        .and_then(|()| stream.set_nodelay(true))
        .and_then(|()| stream.set_write_timeout(Some(WRITE_TIMEOUT)));
    let (read_half, write_half, engine_half) =
        match setup.and_then(|()| Ok((stream.try_clone()?, stream.try_clone()?, stream))) {
            Ok(halves) => halves,
            Err(_) => return None,
        };
    let (queue, outgoing) = mpsc::sync_channel(frame_queue + MESSAGE_QUEUE);
    let (recycle, free) = mpsc::sync_channel(frame_queue);
    for _ in 0..frame_queue {
        let _ = recycle.try_send(Vec::new());
    }
    let outbox = Outbox {
        queue,
        free,
        recycle: recycle.clone(),
        stream: engine_half,
    };
    if commands.send(Command::Connect { client, outbox }).is_err() {
        let _ = read_half.shutdown(Shutdown::Both);
        return None;
    }
    let commands = commands.clone();
    let reader = std::thread::Builder::new()
        .name(format!("gestus-read-{client}"))
        .spawn(move || read(read_half, client, commands))
        .ok()?;
    let writer = std::thread::Builder::new()
        .name(format!("gestus-write-{client}"))
        .spawn(move || write(write_half, outgoing, recycle))
        .ok()?;
    Some([reader, writer])
}

/// Turns a client's messages into commands until it closes or the server stops.
fn read(stream: TcpStream, client: ClientId, commands: SyncSender<Command>) {
    let mut input = BufReader::new(stream);
    loop {
        let command = match protocol::read_message(&mut input) {
            Ok(Incoming::Closed) | Err(_) => break,
            Ok(Incoming::Refused { length }) => warn(
                client,
                format!(
                    "message of {length} bytes refused (1..={} allowed); skipped",
                    protocol::MAX_MESSAGE_BYTES
                ),
            ),
            Ok(Incoming::Message { kind, payload }) => decode(client, kind, &payload),
        };
        if commands.send(command).is_err() {
            return;
        }
    }
    let _ = commands.send(Command::Disconnect { client });
}

/// The command for one message: a request, a parsed BML document, or a warning.
fn decode(client: ClientId, kind: u8, payload: &[u8]) -> Command {
    if kind != protocol::TYPE_REQUEST {
        return warn(
            client,
            format!("unknown message type {kind:#04x}; expected 'J'"),
        );
    }
    let request = match serde_json::from_slice::<Request>(payload) {
        Ok(r) => r,
        Err(e) => return warn(client, format!("bad request: {e}")),
    };
    match request {
        Request::Bml { xml, character } => match bml::parse(&xml, "request") {
            Ok(doc) => Command::Bml {
                client,
                character,
                doc,
            },
            Err(e) => Command::Warn {
                client,
                feedback: Feedback::warning(WarningType::ParsingFailure, "bml", e.message, e.pos),
            },
        },
        request => Command::Request { client, request },
    }
}

fn warn(client: ClientId, text: String) -> Command {
    Command::Warn {
        client,
        feedback: Feedback::warning(
            WarningType::ParsingFailure,
            "request",
            text,
            SourcePos::default(),
        ),
    }
}

/// Writes queued messages until the engine drops the client, then closes the socket.
fn write(mut stream: TcpStream, outgoing: Receiver<Outgoing>, recycle: SyncSender<Vec<u8>>) {
    for out in outgoing {
        let (bytes, frame) = match out {
            Outgoing::Frame(buf) => (buf, true),
            Outgoing::Message(buf) => (buf, false),
        };
        if stream.write_all(&bytes).is_err() {
            break;
        }
        if frame {
            let _ = recycle.try_send(bytes);
        }
    }
    let _ = stream.flush();
    let _ = stream.shutdown(Shutdown::Both);
}
