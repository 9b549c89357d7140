//! A realizer-server client over TCP for integration tests. Include with
//! `#[path = "support/client.rs"] mod client;`; each test file uses only some of this.
//! Every read has a timeout, so a broken server fails a test instead of hanging it.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::{json, Value};

use gestus::server::protocol;
use gestus::server::{Limits, ServerConfig};

pub const NS: &str = "http://www.bml-initiative.org/bml/bml-1.0";
pub const READ_TIMEOUT: Duration = Duration::from_secs(30);

/// A server 20× faster than real time, with room for every frame a test block makes.
pub fn fast_config() -> ServerConfig {
    ServerConfig {
        time_scale: 20.0,
        limits: Limits {
            frame_queue: 8192,
            ..Limits::default()
        },
        ..ServerConfig::default()
    }
}

pub struct Client {
    pub stream: TcpStream,
    pub welcome: Value,
}

impl Client {
    /// Connects and reads the welcome (panics on anything else).
    pub fn connect(addr: SocketAddr) -> Client {
        let mut c = Client::raw(addr);
        let (kind, payload) = c.recv().expect("welcome");
        assert_eq!(
            kind,
            protocol::TYPE_INFO,
            "{}",
            String::from_utf8_lossy(&payload)
        );
        c.welcome = serde_json::from_slice(&payload).unwrap();
        assert_eq!(c.welcome["kind"], "welcome");
        c
    }

    /// Connects with a receive buffer of about `bytes` (Linux doubles it), set before
    /// the handshake so the window the server sees stays that small: a client that
    /// does not read then blocks the server's writes within a few frames. Reads the
    /// welcome. Linux only.
    #[cfg(target_os = "linux")]
    pub fn connect_small_window(addr: SocketAddr, bytes: i32) -> Client {
        use std::os::fd::FromRawFd;
        let SocketAddr::V4(v4) = addr else {
            panic!("IPv4 only")
        };
        // SAFETY: a fresh socket, configured and connected through plain structs; its
        // descriptor is handed to the TcpStream, which owns and closes it.
        let stream = unsafe {
            let fd = libc::socket(libc::AF_INET, libc::SOCK_STREAM, 0);
            assert!(fd >= 0, "socket");
            let size = std::ptr::from_ref(&bytes).cast();
            let len = std::mem::size_of::<i32>() as libc::socklen_t;
            assert_eq!(
                libc::setsockopt(fd, libc::SOL_SOCKET, libc::SO_RCVBUF, size, len),
                0
            );
            let sin = libc::sockaddr_in {
                sin_family: libc::AF_INET as libc::sa_family_t,
                sin_port: v4.port().to_be(),
                sin_addr: libc::in_addr {
                    s_addr: u32::from(*v4.ip()).to_be(),
                },
                sin_zero: [0; 8],
            };
            let sa = std::ptr::from_ref(&sin).cast();
            let sa_len = std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t;
            assert_eq!(libc::connect(fd, sa, sa_len), 0, "connect");
            TcpStream::from_raw_fd(fd)
        };
        stream.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
        let mut c = Client {
            stream,
            welcome: Value::Null,
        };
        let (_, payload) = c.recv().expect("welcome");
        c.welcome = serde_json::from_slice(&payload).unwrap();
        c
    }

    /// Connects without reading anything.
    pub fn raw(addr: SocketAddr) -> Client {
        let stream = TcpStream::connect(addr).unwrap();
        stream.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
        Client {
            stream,
            welcome: Value::Null,
        }
    }

    pub fn send(&mut self, request: Value) {
        let bytes = protocol::message(protocol::TYPE_REQUEST, request.to_string().as_bytes());
        self.stream.write_all(&bytes).unwrap();
    }

    /// The next message, or `None` when the server closed the connection.
    pub fn recv(&mut self) -> Option<(u8, Vec<u8>)> {
        let mut prefix = [0u8; 4];
        match self.stream.read_exact(&mut prefix) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return None,
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => return None,
            Err(e) => panic!("reading: {e}"),
        }
        let len = u32::from_be_bytes(prefix) as usize;
        assert!(len >= 1);
        let mut body = vec![0u8; len];
        self.stream.read_exact(&mut body).unwrap();
        Some((body[0], body[1..].to_vec()))
    }

    /// Messages until `done` says stop (it sees each one); panics on close.
    pub fn until(&mut self, mut done: impl FnMut(u8, &[u8]) -> bool) {
        loop {
            let (kind, payload) = self.recv().expect("connection closed early");
            if done(kind, &payload) {
                return;
            }
        }
    }

    /// JSON feedback until one with `id`; returns all feedback seen, that one last.
    pub fn feedback_until(&mut self, id: &str) -> Vec<Value> {
        let mut seen = Vec::new();
        self.until(|kind, payload| {
            if kind != protocol::TYPE_FEEDBACK {
                return false;
            }
            let v: Value = serde_json::from_slice(payload).expect("JSON feedback");
            let hit = v["id"] == id;
            seen.push(v);
            hit
        });
        seen
    }

    /// The next info of `kind` (other messages are skipped).
    pub fn info_until(&mut self, kind: &str) -> Value {
        let mut info = Value::Null;
        self.until(|t, payload| {
            if t != protocol::TYPE_INFO {
                return false;
            }
            info = serde_json::from_slice(payload).unwrap();
            info["kind"] == kind
        });
        info
    }

    pub fn ping(&mut self, token: u32) -> Value {
        self.send(json!({"op": "ping", "token": token}));
        let mut pong = Value::Null;
        self.until(|kind, payload| {
            if kind != protocol::TYPE_INFO {
                return false;
            }
            pong = serde_json::from_slice(payload).unwrap();
            pong["token"] == token
        });
        pong
    }

    /// The server's `stats` info.
    pub fn stats(&mut self) -> Value {
        self.send(json!({"op": "stats"}));
        self.info_until("stats")
    }

    /// Every message until the server closes, feedback decoded as JSON (warnings as XML
    /// before `hello` are turned into `{"xml": text}`).
    pub fn drain(&mut self) -> Vec<(u8, Value)> {
        let mut all = Vec::new();
        while let Some((kind, payload)) = self.recv() {
            let v = serde_json::from_slice(&payload)
                .unwrap_or_else(|_| json!({"xml": String::from_utf8_lossy(&payload)}));
            all.push((kind, v));
        }
        all
    }
}

/// A one-behaviour block: a nod from 0 to `end` seconds.
pub fn nod(id: &str, composition: &str, end: f32) -> String {
    format!(
        r#"<bml xmlns="{NS}" id="{id}" composition="{composition}"><head id="h" lexeme="NOD" start="0" end="{end}"/></bml>"#
    )
}

/// `gestus serve --listen 127.0.0.1:0 --json` with `args`, its stdout's first line
/// parsed (the TCP address is `["listening"]`).
pub struct Served {
    pub child: Child,
    pub line: Value,
}

impl Served {
    pub fn start(args: &[&str]) -> Served {
        Served::start_with(Command::new(env!("CARGO_BIN_EXE_gestus")), args)
    }

    /// Starts `command` (the binary, or a wrapper such as `prlimit` that runs it) with
    /// the serve arguments after `args`.
    pub fn start_with(mut command: Command, args: &[&str]) -> Served {
        let mut child = command
            .args(["serve", "--listen", "127.0.0.1:0", "--json"])
            .args(args)
            .stdout(Stdio::piped())
            .spawn()
            .expect("gestus serve starts");
        let mut line = String::new();
        BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut line)
            .unwrap();
        let line = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line:?}"));
        Served { child, line }
    }

    pub fn addr(&self) -> SocketAddr {
        self.line["listening"].as_str().unwrap().parse().unwrap()
    }

    /// The server's resident memory now, bytes (Linux: `VmRSS` of /proc/PID/status).
    pub fn rss(&self) -> Option<u64> {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).ok()?;
        let kb = status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))?
            .trim()
            .strip_suffix("kB")?
            .trim()
            .parse::<u64>()
            .ok()?;
        Some(kb * 1024)
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
