//! Streaming frames allocates nothing: with one client subscribed and nothing to
//! schedule, a counting global allocator sees no allocation in any thread of the server
//! (engine loop, writer, reader, acceptor) while a hundred frames go out.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use gestus::realize::Assets;
use gestus::server::protocol;
use gestus::server::{Server, ServerConfig};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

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
    let cfg = ServerConfig {
        time_scale: 20.0,
        frame_queue: 8,
        threads: 1,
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
