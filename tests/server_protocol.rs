//! The realizer server over 127.0.0.1 (ports chosen by the OS), at 20× real time so
//! that frames stream faster than real time: feedback and frames of the demo, many
//! clients at once, malformed messages, slow clients, interruption and shutdown (the
//! limits are in `server_limits.rs`). Every read has a timeout, so a broken server
//! fails a test instead of hanging it; no test asserts on durations.

use std::io::Write;
use std::net::TcpStream;

use serde_json::{json, Value};

use gestus::realize::Assets;
use gestus::server::protocol::{self, FrameHeader};
use gestus::server::{Limits, Server, ServerConfig};

#[path = "support/client.rs"]
mod client;
use client::{nod, Client, NS, READ_TIMEOUT};

fn server(frame_queue: usize) -> Server {
    let cfg = ServerConfig {
        time_scale: 20.0,
        limits: Limits {
            frame_queue,
            ..Limits::default()
        },
        ..ServerConfig::default()
    };
    Server::start("127.0.0.1:0", cfg, Assets::builtin()).expect("server starts")
}

fn demo_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/bml/demo.xml")).unwrap()
}

#[test]
fn demo_gives_start_end_feedback_and_every_frame_between() {
    let server = server(8192);
    let mut c = Client::connect(server.local_addr());
    let fps = c.welcome["fps"].as_f64().unwrap();
    c.send(json!({"op": "hello", "feedback": "json"}));
    c.send(json!({"op": "subscribe", "character": "agent", "frames": "binary"}));
    let mut handle = None;
    c.until(|kind, payload| {
        let v: Value = serde_json::from_slice(payload).unwrap();
        handle = v["handle"].as_u64();
        kind == protocol::TYPE_INFO && v["kind"] == "subscribed"
    });
    let handle = handle.unwrap() as u32;
    c.send(json!({"op": "bml", "xml": demo_text()}));
    let demo = gestus::bml::parse(&demo_text(), "demo").unwrap();
    let last_end = format!("{}:end", demo.blocks.last().unwrap().id);

    let joints = Assets::builtin().skeleton.len();
    let mut frames: Vec<(FrameHeader, Vec<[f32; 4]>)> = Vec::new();
    let mut feedback = Vec::new();
    let mut end_time = None;
    c.until(|kind, payload| {
        match kind {
            protocol::TYPE_BINARY => {
                let (head, rest) = payload.split_at(16);
                let h: FrameHeader = bytemuck::pod_read_unaligned(head);
                assert_eq!((h.handle, h.joints as usize), (handle, joints));
                assert_eq!(rest.len(), joints * 16 + 12);
                let rot = (0..joints)
                    .map(|j| bytemuck::pod_read_unaligned(&rest[j * 16..j * 16 + 16]))
                    .collect();
                frames.push((h, rot));
            }
            protocol::TYPE_FEEDBACK => {
                let v: Value = serde_json::from_slice(payload).unwrap();
                assert_ne!(v["kind"], "warning", "{v}");
                if v["id"] == last_end.as_str() {
                    end_time = v["time"].as_f64();
                }
                feedback.push(v);
            }
            _ => {}
        }
        // The frame of the end's tick follows its feedback.
        matches!((end_time, frames.last()), (Some(e), Some(f)) if f64::from(f.0.time) >= e - 1e-4)
    });
    let times = |id: &str| -> Vec<f64> {
        feedback
            .iter()
            .filter(|v| v["id"] == id)
            .map(|v| v["time"].as_f64().unwrap())
            .collect()
    };
    for id in ["intro:start", "intro:end", "explain:start", "explain:end"] {
        assert_eq!(times(id).len(), 1, "{id} reported {:?}", times(id));
    }
    assert!(feedback
        .iter()
        .any(|v| v["kind"] == "prediction" && v["id"] == "explain"));
    assert!(feedback.iter().any(|v| v["id"] == "explain:b2:stroke"));
    let (start, end) = (times("intro:start")[0], times(&last_end)[0]);
    assert!(
        times("explain:start")[0] >= times("intro:end")[0] - 1e-9,
        "APPEND"
    );

    // The same schedule as `realize`: the demo lasts as long as offline.
    let offline = gestus::realize::realize(&demo, &Assets::builtin(), fps as f32).unwrap();
    assert!(
        ((end - start) - f64::from(offline.duration())).abs() <= 1.0 / fps + 1e-6,
        "server {} vs offline {}",
        end - start,
        offline.duration()
    );

    // Every frame from the subscription on, none skipped, and the right count in the block.
    assert!(
        frames.windows(2).all(|w| w[1].0.frame == w[0].0.frame + 1),
        "a frame was dropped"
    );
    let eps = 1e-4;
    let inside = frames
        .iter()
        .filter(|f| (start - eps..=end + eps).contains(&f64::from(f.0.time)))
        .count();
    let expected = ((end * fps + eps).floor() - (start * fps - eps).ceil()) as usize + 1;
    assert_eq!(inside, expected);
    // The body moves: the right shoulder's rotation changes during the block.
    let shoulder = Assets::builtin().skeleton.joint("r_shoulder").unwrap();
    let first = frames
        .iter()
        .find(|f| f64::from(f.0.time) >= start)
        .unwrap()
        .1[shoulder];
    let moved = frames
        .iter()
        .map(|f| glam::Quat::from_array(f.1[shoulder]).angle_between(glam::Quat::from_array(first)))
        .fold(0.0f32, f32::max);
    assert!(moved > 0.3, "right shoulder moved {moved} rad");
    server.shutdown();
}

#[test]
fn bap_frames_are_bap_lines_and_xml_feedback_is_bml() {
    let server = server(1024);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "subscribe", "character": "ann", "frames": "bap"}));
    c.send(json!({"op": "bml", "character": "ann", "xml": nod("b1", "MERGE", 0.5)}));
    let mut bap_frames = 0;
    let mut ended = false;
    c.until(|kind, payload| {
        let text = std::str::from_utf8(payload).unwrap();
        match kind {
            protocol::TYPE_BAP => {
                let lines: Vec<&str> = text.lines().collect();
                assert_eq!(lines.len(), 3, "{text}");
                let mask: Vec<&str> = lines[1].split(' ').collect();
                assert_eq!(mask.len(), gestus::export::bap::BAP_COUNT);
                let ones = mask.iter().filter(|m| **m == "1").count();
                let values: Vec<i64> = lines[2].split(' ').map(|v| v.parse().unwrap()).collect();
                assert_eq!(values.len(), ones + 1);
                assert_eq!(
                    lines[0].split(' ').nth(1),
                    Some(values[0].to_string().as_str())
                );
                bap_frames += 1;
            }
            protocol::TYPE_FEEDBACK => {
                let doc = roxmltree::Document::parse(text).expect("well-formed XML");
                let root = doc.root_element();
                assert_eq!(root.tag_name().namespace(), Some(NS));
                if root.tag_name().name() == "blockProgress"
                    && root.attribute("id") == Some("b1:end")
                {
                    assert_eq!(root.attribute("characterId"), Some("ann"));
                    ended = true;
                }
            }
            _ => {}
        }
        ended
    });
    assert!(bap_frames > 5, "{bap_frames} BAP frames");
}

#[test]
fn hundred_clients_ten_blocks_each_lose_nothing() {
    const CLIENTS: usize = 100;
    const BLOCKS: usize = 10;
    let server = server(64);
    let addr = server.local_addr();
    let workers: Vec<_> = (0..CLIENTS)
        .map(|i| {
            std::thread::spawn(move || {
                let stream = TcpStream::connect(addr).unwrap();
                stream.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
                let mut c = Client {
                    stream,
                    welcome: Value::Null,
                };
                c.recv().unwrap();
                c.send(json!({"op": "hello", "feedback": "json"}));
                let character = format!("c{i}");
                for b in 0..BLOCKS {
                    let composition = if b % 2 == 0 { "MERGE" } else { "APPEND" };
                    let xml = nod(&format!("b{b}"), composition, 0.2);
                    c.send(json!({"op": "bml", "xml": xml, "character": character}));
                }
                let mut ends = std::collections::HashSet::new();
                let mut all = Vec::new();
                while ends.len() < BLOCKS {
                    let (kind, payload) = c.recv().expect("open");
                    if kind != protocol::TYPE_FEEDBACK {
                        continue;
                    }
                    let v: Value = serde_json::from_slice(&payload).unwrap();
                    assert_eq!(v["characterId"], character.as_str(), "{v}");
                    // Merged nods take the head from each other: told, and counted apart.
                    if v["kind"] == "warning"
                        && v["text"].as_str().is_some_and(|t| t.contains("cut short"))
                    {
                        continue;
                    }
                    if v["kind"] == "blockProgress" && v["id"].as_str().unwrap().ends_with(":end") {
                        assert!(
                            ends.insert(v["id"].as_str().unwrap().to_owned()),
                            "twice: {v}"
                        );
                    }
                    all.push(v);
                }
                all
            })
        })
        .collect();
    for w in workers {
        let all = w.join().expect("client thread");
        assert!(all.iter().all(|v| v["kind"] != "warning"), "{all:?}");
        // Per block: a prediction, start, the seven sync points of the nod, end.
        assert_eq!(all.len(), BLOCKS * 10, "{all:?}");
        for b in 0..BLOCKS {
            let id = format!("b{b}:start");
            assert_eq!(all.iter().filter(|v| v["id"] == id.as_str()).count(), 1);
        }
    }
    server.shutdown();
}

#[test]
fn malformed_messages_get_warnings_and_the_connection_stays_usable() {
    let server = server(64);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    let expect_warning = |c: &mut Client, bytes: &[u8], needle: &str| {
        c.stream.write_all(bytes).unwrap();
        let seen = c.feedback_until("request");
        let w = seen.last().unwrap();
        assert_eq!(w["kind"], "warning");
        assert_eq!(w["type"], "PARSING_FAILURE");
        assert!(w["text"].as_str().unwrap().contains(needle), "{w}");
    };
    expect_warning(
        &mut c,
        &protocol::message(b'J', b"{not json"),
        "bad request",
    );
    expect_warning(
        &mut c,
        &protocol::message(b'J', br#"{"op":"fly"}"#),
        "bad request",
    );
    expect_warning(
        &mut c,
        &protocol::message(b'J', br#"{"op":"bml","xml":7}"#),
        "bad request",
    );
    expect_warning(
        &mut c,
        &protocol::message(b'Q', b"{}"),
        "unknown message type",
    );
    expect_warning(&mut c, &0u32.to_be_bytes(), "refused");

    // Bad BML: a parse error with its position, then hostile times.
    c.send(json!({"op": "bml", "xml": "<bml id=\"x\">\n  <head lexeme=\"NOD\"</bml>"}));
    let seen = c.feedback_until("bml");
    let w = seen.last().unwrap();
    assert_eq!(
        (w["kind"].as_str(), w["line"].as_u64()),
        (Some("warning"), Some(2))
    );
    let nan = format!(
        r#"<bml xmlns="{NS}" id="n"><head id="h" lexeme="NOD" start="NaN" end="inf"/></bml>"#
    );
    c.send(json!({"op": "bml", "xml": nan}));
    c.ping(1);
    // A character name over the limit is refused, not created.
    let long = "x".repeat(1000);
    c.send(json!({"op": "bml", "xml": nod("b", "MERGE", 0.2), "character": long}));
    let seen = c.feedback_until(&long[..32]);
    assert_eq!(seen.last().unwrap()["type"], "CANNOT_CREATE_BEHAVIOR");
    // Still usable: a good block plays to its end.
    c.send(json!({"op": "bml", "xml": nod("ok", "MERGE", 0.3)}));
    c.feedback_until("ok:end");
    server.shutdown();
}

#[test]
fn a_client_that_does_not_read_does_not_stall_the_others() {
    let server = server(4);
    let mut slow = Client::connect(server.local_addr());
    slow.send(json!({"op": "subscribe", "character": "default", "frames": "binary"}));
    let mut fast = Client::connect(server.local_addr());
    fast.send(json!({"op": "hello", "feedback": "json"}));
    for b in 0..3 {
        fast.send(json!({"op": "bml", "xml": nod(&format!("f{b}"), "APPEND", 0.5)}));
    }
    fast.feedback_until("f2:end");
    // The slow client's frames came through its small pool in order, and it still
    // gets answers.
    let mut last = None;
    slow.until(|kind, payload| {
        if kind == protocol::TYPE_BINARY {
            let h: FrameHeader = bytemuck::pod_read_unaligned(&payload[..16]);
            assert!(last.is_none_or(|l| h.frame > l));
            last = Some(h.frame);
        }
        kind == protocol::TYPE_FEEDBACK && std::str::from_utf8(payload).unwrap().contains("f2:end")
    });
    slow.ping(7);
    server.shutdown();
}

#[test]
fn interrupt_ends_a_block_early_and_unknown_blocks_are_warned() {
    let server = server(64);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    c.send(json!({"op": "bml", "xml": nod("long", "MERGE", 30.0)}));
    let seen = c.feedback_until("long:start");
    let predicted = seen
        .iter()
        .find(|v| v["kind"] == "prediction")
        .map(|v| v["end"].as_f64().unwrap())
        .unwrap();
    c.send(json!({"op": "interrupt", "block": "long"}));
    let end = c.feedback_until("long:end");
    let t = end.last().unwrap()["time"].as_f64().unwrap();
    assert!(t < predicted - 1.0, "ended at {t}, predicted {predicted}");
    c.send(json!({"op": "interrupt", "block": "nothing"}));
    let w = c.feedback_until("nothing");
    assert_eq!(w.last().unwrap()["type"], "NO_SUCH_TARGET");
    server.shutdown();
}

#[test]
fn a_block_stopped_before_it_starts_still_ends() {
    let server = server(64);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    let beat = |id: &str, composition: &str| {
        format!(
            r#"<bml xmlns="{NS}" id="{id}" composition="{composition}"><gesture id="g" lexeme="BEAT" start="0" end="6"/></bml>"#
        )
    };
    for (id, composition) in [("long", "MERGE"), ("next", "APPEND")] {
        c.send(json!({"op": "bml", "xml": beat(id, composition), "character": "pend"}));
    }
    c.send(json!({"op": "interrupt", "block": "next", "character": "pend"}));
    let mut seen = c.feedback_until("next:end");
    // A REPLACE stops a pending block as well as the one playing.
    c.send(json!({"op": "bml", "xml": beat("more", "APPEND"), "character": "pend"}));
    c.send(json!({"op": "bml", "xml": beat("r", "REPLACE"), "character": "pend"}));
    seen.extend(c.feedback_until("r:end"));
    let ids = |block: &str| -> Vec<&str> {
        let prefix = format!("{block}:");
        let of = seen.iter().filter(|v| v["kind"] != "prediction");
        of.filter_map(|v| v["id"].as_str().filter(|id| id.starts_with(&prefix)))
            .collect()
    };
    assert_eq!(ids("next"), ["next:end"], "{seen:?}");
    assert_eq!(ids("more"), ["more:end"], "{seen:?}");
    assert_eq!(ids("long").last(), Some(&"long:end"));
    let times: Vec<f64> = seen.iter().filter_map(|v| v["time"].as_f64()).collect();
    assert!(times.is_sorted(), "in time order: {times:?}");
    server.shutdown();
}

#[test]
fn shutdown_closes_connections_and_returns() {
    let server = server(64);
    let mut clients: Vec<Client> = (0..5)
        .map(|_| Client::connect(server.local_addr()))
        .collect();
    for c in &mut clients {
        c.send(json!({"op": "subscribe", "character": "x", "frames": "bap"}));
        // The pong proves the subscription was taken before the shutdown.
        let pong = c.ping(0);
        assert_eq!(pong["kind"], "pong", "{pong}");
        assert!(pong["frame"].is_u64(), "{pong}");
    }
    server.shutdown();
    for mut c in clients {
        // Whatever was queued still arrives, then the connection ends.
        let mut n = 0;
        while c.recv().is_some() {
            n += 1;
            assert!(n < 100_000, "the stream does not end");
        }
    }
}

#[test]
fn an_unknown_lexeme_is_warned_once_even_when_replanned() {
    let server = server(64);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    let xml = format!(
        r#"<bml xmlns="{NS}" id="u"><gesture id="g" lexeme="NO_SUCH_LEXEME" start="0"/><head id="h" lexeme="NOD" start="0" end="1"/></bml>"#
    );
    c.send(json!({"op": "bml", "xml": xml, "character": "ann"}));
    // The warning comes from planning; a second block, while `u` plays, plans it again.
    let mut seen = c.feedback_until("u:g");
    // A gaze: it takes no part from `u` (a nod would cut `u:h` short, warned).
    let gaze = format!(
        r#"<bml xmlns="{NS}" id="v" composition="MERGE"><gaze id="z" target="user" start="0" end="1.5"/></bml>"#
    );
    c.send(json!({"op": "bml", "xml": gaze, "character": "ann"}));
    seen.extend(c.feedback_until("v:end"));
    let warnings: Vec<_> = seen.iter().filter(|v| v["kind"] == "warning").collect();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert_eq!(warnings[0]["id"], "u:g");
    assert_eq!(warnings[0]["type"], "CANNOT_CREATE_BEHAVIOR");
    assert_eq!(warnings[0]["characterId"], "ann");
    server.shutdown();
}

/// Largest joint rotation between consecutive frames, degrees.
fn largest_step(frames: &[Vec<glam::Quat>]) -> f32 {
    frames
        .windows(2)
        .flat_map(|w| {
            w[0].iter()
                .zip(&w[1])
                .map(|(a, b)| a.angle_between(*b).to_degrees())
        })
        .fold(0.0, f32::max)
}

#[test]
fn interrupting_retracts_smoothly_and_characters_are_routed_apart() {
    let server = server(8192);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    let mut names = std::collections::HashMap::new();
    for name in ["a", "b"] {
        c.send(json!({"op": "subscribe", "character": name, "frames": "binary"}));
        c.until(|kind, payload| {
            if kind != protocol::TYPE_INFO {
                return false;
            }
            let v: Value = serde_json::from_slice(payload).unwrap();
            let hit = v["kind"] == "subscribed";
            if hit {
                names.insert(v["handle"].as_u64().unwrap() as u32, name);
            }
            hit
        });
    }
    let wave = format!(
        r#"<bml xmlns="{NS}" id="w" characterId="a"><gesture id="g" lexeme="WAVE" start="0" repetition="6"/></bml>"#
    );
    c.send(json!({"op": "bml", "xml": wave}));
    let mut frames: std::collections::HashMap<&str, Vec<Vec<glam::Quat>>> = Default::default();
    let (mut interrupted_at, mut ended_at, mut after_end) = (None, None, 0);
    // Until one second (25 frames) after the block's end: the retraction must be done.
    while after_end < 25 {
        let (kind, payload) = c.recv().expect("connection open");
        match kind {
            protocol::TYPE_BINARY => {
                let (head, rest) = payload.split_at(16);
                let h: FrameHeader = bytemuck::pod_read_unaligned(head);
                let rot = (0..h.joints as usize)
                    .map(|j| {
                        glam::Quat::from_array(bytemuck::pod_read_unaligned(
                            &rest[j * 16..j * 16 + 16],
                        ))
                    })
                    .collect();
                let name = names[&h.handle];
                frames.entry(name).or_default().push(rot);
                if name == "a" && ended_at.is_some() {
                    after_end += 1;
                }
            }
            protocol::TYPE_FEEDBACK => {
                let v: Value = serde_json::from_slice(&payload).unwrap();
                assert_ne!(v["kind"], "warning", "{v}");
                // Mid-gesture, arm raised: interrupt.
                if v["id"] == "w:g:stroke" && interrupted_at.is_none() {
                    interrupted_at = Some(frames.get("a").map_or(0, Vec::len));
                    c.send(json!({"op": "interrupt", "block": "w", "character": "a"}));
                }
                if v["id"] == "w:end" {
                    ended_at = Some(frames["a"].len());
                }
            }
            _ => {}
        }
    }
    let a = &frames["a"];
    let (cut, end) = (interrupted_at.unwrap(), ended_at.unwrap());
    let skel = Assets::builtin().skeleton;
    let shoulder = skel.joint("r_shoulder").unwrap();
    assert!(
        a[cut][shoulder]
            .angle_between(glam::Quat::IDENTITY)
            .to_degrees()
            > 30.0,
        "arm raised when interrupted"
    );
    // No pose jump at any frame around the interruption, and back at rest after it.
    let playing = largest_step(&a[..cut]);
    let retracting = largest_step(&a[cut.saturating_sub(1)..]);
    assert!(
        retracting < 15.0,
        "a joint turned {retracting}° in one frame (playing: {playing}°)"
    );
    let last = a.last().unwrap();
    assert!(
        last[shoulder]
            .angle_between(glam::Quat::IDENTITY)
            .to_degrees()
            < 2.0,
        "not back at rest"
    );
    assert!(end > cut, "the block ended after the interruption");
    // Character b got no BML: it stood at rest in every frame.
    let b = &frames["b"];
    assert!(b.len() > 10);
    assert!(b
        .iter()
        .all(|f| f[shoulder].angle_between(glam::Quat::IDENTITY) < 1e-4));
    server.shutdown();
}
