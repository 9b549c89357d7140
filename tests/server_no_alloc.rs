//! Streaming frames allocates nothing: with one client subscribed and nothing to
//! schedule, a counting global allocator sees no allocation in any thread of the server
//! (engine loop, writer, reader, acceptor) while a hundred frames go out, over TCP or
//! over WebSocket, nor while a speech plays with its audio chunks; nor does publishing a
//! crowd's frames to a viewer. The WebSocket
//! clients here read frames by hand into one buffer, so that they allocate nothing either.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use glam::Vec3;

use gestus::realize::Assets;
use gestus::server::protocol;
use gestus::server::{CrowdStream, Limits, Server, ServerConfig, Three};

#[path = "support/ramp_voice.rs"]
mod ramp_voice;
use ramp_voice::Ramp;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// The count is process-wide: the tests take turns.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Reads one message into `buf` (grown only while warming up); returns its type.
fn recv(stream: &mut TcpStream, buf: &mut Vec<u8>) -> u8 {
    let mut prefix = [0u8; 4];
    stream.read_exact(&mut prefix).unwrap();
    let len = u32::from_be_bytes(prefix) as usize;
    buf.resize(len, 0);
    stream.read_exact(buf).unwrap();
    buf[0]
}

#[test]
fn streaming_frames_allocates_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let cfg = ServerConfig {
        time_scale: 20.0,
        threads: 1,
        limits: Limits {
            frame_queue: 8,
            ..Limits::default()
        },
        ..ServerConfig::default()
    };
    let server = Server::start("127.0.0.1:0", cfg, Assets::builtin()).unwrap();
    let mut stream = TcpStream::connect(server.local_addr()).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let request = br#"{"op":"subscribe","character":"default","frames":"binary"}"#;
    stream
        .write_all(&protocol::message(protocol::TYPE_REQUEST, request))
        .unwrap();
    let mut buf = Vec::with_capacity(1 << 16);
    let mut frames = 0;
    // Warm up: the pool's buffers reach their size, threads their first park.
    while frames < 50 {
        frames += usize::from(recv(&mut stream, &mut buf) == protocol::TYPE_BINARY);
    }
    let before = allocations();
    for _ in 0..100 {
        assert_eq!(recv(&mut stream, &mut buf), protocol::TYPE_BINARY);
    }
    let during = allocations() - before;
    server.shutdown();
    assert_eq!(during, 0, "100 streamed frames allocated {during} times");
}

#[test]
fn streaming_a_speech_with_its_audio_allocates_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let cfg = ServerConfig {
        time_scale: 20.0,
        threads: 1,
        limits: Limits {
            frame_queue: 16,
            ..Limits::default()
        },
        ..ServerConfig::default()
    };
    let mut assets = Assets::builtin();
    assets.schedule.voice = Some(Arc::new(Ramp::default()));
    let server = Server::start("127.0.0.1:0", cfg, assets).unwrap();
    let mut stream = TcpStream::connect(server.local_addr()).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let subscribe = br#"{"op":"subscribe","character":"default","frames":"binary","audio":true}"#;
    // 60 words: 24 s of speech, 480 frames; the measure ends within its first 8 s (the
    // clip's planning window is 20 s, so nothing is planned again meanwhile).
    let words = "word ".repeat(60);
    let bml = format!(
        r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="t"><speech id="s"><text>{words}</text></speech></bml>"#
    );
    let request = serde_json::json!({"op": "bml", "xml": bml}).to_string();
    for r in [&subscribe[..], request.as_bytes()] {
        stream
            .write_all(&protocol::message(protocol::TYPE_REQUEST, r))
            .unwrap();
    }
    let mut buf = Vec::with_capacity(1 << 16);
    let mut chunks = 0;
    // Warm up: the speech has begun, the pool's buffers reach their size.
    while chunks < 50 {
        chunks += usize::from(recv(&mut stream, &mut buf) == protocol::TYPE_AUDIO);
    }
    let before = allocations();
    let (mut frames, mut audio) = (0, 0);
    while frames < 100 {
        match recv(&mut stream, &mut buf) {
            protocol::TYPE_BINARY => frames += 1,
            protocol::TYPE_AUDIO => audio += 1,
            _ => {}
        }
    }
    let during = allocations() - before;
    server.shutdown();
    assert!(audio >= 95, "{audio} audio chunks with 100 frames");
    assert_eq!(
        during, 0,
        "100 frames with their audio allocated {during} times"
    );
}

/// A WebSocket client by hand: the upgrade, then frames read into one buffer.
fn websocket(addr: SocketAddr) -> TcpStream {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        s,
        "GET /ws HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
    )
    .unwrap();
    let mut head = Vec::new();
    while !head.ends_with(b"\r\n\r\n") {
        let mut b = [0u8; 1];
        s.read_exact(&mut b).unwrap();
        head.push(b[0]);
    }
    assert!(head.starts_with(b"HTTP/1.1 101 "));
    s
}

/// Sends `text` as one masked text frame (a zero mask: the payload goes as it is).
fn send_text(s: &mut TcpStream, text: &[u8]) {
    assert!(text.len() < 126);
    s.write_all(&[0x81, 0x80 | text.len() as u8, 0, 0, 0, 0])
        .unwrap();
    s.write_all(text).unwrap();
}

/// Reads one server frame's payload into `buf`; returns the protocol message type.
fn recv_ws(s: &mut TcpStream, buf: &mut Vec<u8>) -> u8 {
    let mut head = [0u8; 2];
    s.read_exact(&mut head).unwrap();
    assert_eq!(head[0], 0x82, "a final binary frame");
    let len = match head[1] {
        126 => {
            let mut l = [0u8; 2];
            s.read_exact(&mut l).unwrap();
            u16::from_be_bytes(l) as usize
        }
        127 => {
            let mut l = [0u8; 8];
            s.read_exact(&mut l).unwrap();
            u64::from_be_bytes(l) as usize
        }
        n => n as usize,
    };
    buf.resize(len, 0);
    s.read_exact(buf).unwrap();
    buf[0]
}

#[test]
fn streaming_frames_over_websocket_allocates_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let cfg = ServerConfig {
        time_scale: 20.0,
        threads: 1,
        limits: Limits {
            frame_queue: 8,
            ..Limits::default()
        },
        ..ServerConfig::default()
    };
    let server = Server::start_with_viewer(
        None,
        "127.0.0.1:0",
        Three::default(),
        cfg,
        Assets::builtin(),
    )
    .unwrap();
    let mut stream = websocket(server.http_addr().unwrap());
    send_text(
        &mut stream,
        br#"{"op":"subscribe","character":"default","frames":"binary"}"#,
    );
    let mut buf = Vec::with_capacity(1 << 16);
    let mut frames = 0;
    while frames < 50 {
        frames += usize::from(recv_ws(&mut stream, &mut buf) == protocol::TYPE_BINARY);
    }
    let before = allocations();
    for _ in 0..100 {
        assert_eq!(recv_ws(&mut stream, &mut buf), protocol::TYPE_BINARY);
    }
    let during = allocations() - before;
    server.shutdown();
    assert_eq!(
        during, 0,
        "100 frames over WebSocket allocated {during} times"
    );
}

#[test]
fn publishing_a_crowd_allocates_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let skel = Assets::builtin().skeleton;
    let agents = 500;
    let mut crowd =
        CrowdStream::start("127.0.0.1:0", Three::default(), &skel, agents, 30.0, 30.0).unwrap();
    let mut stream = websocket(crowd.local_addr());
    let mut buf = Vec::with_capacity(1 << 20);
    assert_eq!(recv_ws(&mut stream, &mut buf), protocol::TYPE_INFO);
    let output = vec![Vec3::ONE; agents * skel.len()];
    let mut frame = 0;
    while crowd.viewers() == 0 {
        crowd.publish(&output, frame, 0.0);
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(recv_ws(&mut stream, &mut buf), protocol::TYPE_CROWD);
    let mut publish_and_read = |frame: u64| {
        crowd.publish(&output, frame, frame as f32 / 30.0);
        assert_eq!(recv_ws(&mut stream, &mut buf), protocol::TYPE_CROWD);
    };
    for _ in 0..20 {
        frame += 1;
        publish_and_read(frame);
    }
    let before = allocations();
    for _ in 0..100 {
        frame += 1;
        publish_and_read(frame);
    }
    let during = allocations() - before;
    crowd.shutdown();
    assert_eq!(
        during, 0,
        "100 published crowd frames allocated {during} times"
    );
}
