//! The per-frame look-at pass allocates nothing: on its own over many calls, and in the
//! server while a character's gaze follows a target that moved after its clip was planned
//! (a counting global allocator sees every thread).

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use gestus::body::{Pose, Skeleton};
use gestus::pose::LookAt;
use gestus::realize::Assets;
use gestus::server::protocol;
use gestus::server::{Limits, Server, ServerConfig};
use gestus::targeting::{BodyPart, Influence, Tracking};
use glam::{Quat, Vec3};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// The count is process-wide, and the test harness allocates when a test ends: both
/// checks run in one test, one after the other.
#[test]
fn the_look_at_pass_allocates_nothing() {
    the_pass_alone_allocates_nothing();
    frames_that_follow_a_moved_target_allocate_nothing();
}

fn the_pass_alone_allocates_nothing() {
    let skel = Skeleton::default_body();
    let mut look = LookAt::new(&skel).unwrap();
    let mut pose = Pose::rest(&skel);
    let track = Tracking {
        part: BodyPart::Gaze,
        name: "ball".into(),
        point: Vec3::new(0.3, 1.6, 1.5),
        influence: Influence::Shoulder,
        start: 0.0,
        end: f32::INFINITY,
        weights: (1.0, 1.0),
    };
    let before = allocations();
    for i in 0..1000 {
        let now = Vec3::new((i as f32 * 0.01).sin(), 1.6, 1.5);
        look.apply(&skel, &mut pose.local, pose.root, &track, now, 0.7);
        pose.local[0] = Quat::IDENTITY;
    }
    assert_eq!(allocations() - before, 0);
}

/// Sends one JSON request.
fn send(stream: &mut TcpStream, request: &str) {
    stream
        .write_all(&protocol::message(
            protocol::TYPE_REQUEST,
            request.as_bytes(),
        ))
        .unwrap();
}

/// Reads one message into `buf`; returns its type.
fn recv(stream: &mut TcpStream, buf: &mut Vec<u8>) -> u8 {
    let mut prefix = [0u8; 4];
    stream.read_exact(&mut prefix).unwrap();
    let len = u32::from_be_bytes(prefix) as usize;
    buf.resize(len, 0);
    stream.read_exact(buf).unwrap();
    buf[0]
}

fn frames_that_follow_a_moved_target_allocate_nothing() {
    let cfg = ServerConfig {
        time_scale: 20.0,
        limits: Limits {
            frame_queue: 8,
            ..Limits::default()
        },
        threads: 1,
        ..ServerConfig::default()
    };
    let server = Server::start("127.0.0.1:0", cfg, Assets::builtin()).unwrap();
    let mut stream = TcpStream::connect(server.local_addr()).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut buf = Vec::with_capacity(1 << 16);
    send(&mut stream, r#"{"op":"hello","feedback":"json"}"#);
    send(
        &mut stream,
        r#"{"op":"target","name":"ball","position":[0.8,1.6,1.5]}"#,
    );
    send(
        &mut stream,
        r#"{"op":"bml","character":"anna","xml":"<bml xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\" id=\"b\"><gazeShift id=\"g\" target=\"ball\" influence=\"SHOULDER\"/></bml>"}"#,
    );
    // The block plays and ends; then the ball moves: the gaze follows it every frame.
    loop {
        if recv(&mut stream, &mut buf) == protocol::TYPE_FEEDBACK
            && std::str::from_utf8(&buf[1..])
                .unwrap()
                .contains(r#""id":"b:end""#)
        {
            break;
        }
    }
    send(
        &mut stream,
        r#"{"op":"target","name":"ball","position":[-0.6,1.4,1.2]}"#,
    );
    send(
        &mut stream,
        r#"{"op":"subscribe","character":"anna","frames":"binary"}"#,
    );
    let mut frames = 0;
    while frames < 50 {
        frames += usize::from(recv(&mut stream, &mut buf) == protocol::TYPE_BINARY);
    }
    let before = allocations();
    for _ in 0..100 {
        assert_eq!(recv(&mut stream, &mut buf), protocol::TYPE_BINARY);
    }
    let during = allocations() - before;
    server.shutdown();
    assert_eq!(
        during, 0,
        "100 frames following the ball allocated {during} times"
    );
}
