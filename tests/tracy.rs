//! With `--features profile`, the Tracy client answers the profiler handshake on
//! 127.0.0.1:8086 (ecosystem.md): `TracyPrf` + protocol version (u32 LE) → byte 1.
#![cfg(feature = "profile")]

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// Tracy 0.15's protocol number, shipped by tracy-client 0.19.
const PROTOCOL: u32 = 83;

#[test]
fn tracy_client_answers_the_handshake_on_loopback() {
    assert!(gestus::profile::start());
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut stream = loop {
        match TcpStream::connect_timeout(
            &"127.0.0.1:8086".parse().unwrap(),
            Duration::from_millis(500),
        ) {
            Ok(s) => break s,
            Err(e) if Instant::now() < deadline => {
                eprintln!("waiting for the Tracy listener: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
            Err(e) => panic!("Tracy listener not reachable: {e}"),
        }
    };
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut hello = b"TracyPrf".to_vec();
    hello.extend_from_slice(&PROTOCOL.to_le_bytes());
    stream.write_all(&hello).unwrap();
    let mut answer = [0u8; 1];
    stream.read_exact(&mut answer).unwrap();
    assert_eq!(answer[0], 1, "handshake refused (status {})", answer[0]);
}
