//! What no client can do to the server (in-process, 127.0.0.1, ports chosen by the OS):
//! desynchronise it with a bad length, hold it idle, fill its characters for good,
//! queue blocks or connect past the limits and the memory budget, or drive it without
//! the token. Each refusal comes with a warning that says why. Waits are bounded by
//! read timeouts; the timeouts under test are short, and no assertion is on a duration.

use std::collections::HashSet;
use std::io::Write;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use gestus::realize::Assets;
use gestus::server::protocol::{self, MAX_MESSAGE_BYTES};
use gestus::server::{Limits, Server, ServerConfig, Token};

#[path = "support/client.rs"]
mod client;
use client::{nod, Client, NS};

fn server(limits: Limits, token: Option<&str>) -> Server {
    let cfg = ServerConfig {
        time_scale: 20.0,
        limits,
        token: token.map(|t| Token::new(t).unwrap()),
        ..ServerConfig::default()
    };
    Server::start("127.0.0.1:0", cfg, Assets::builtin()).expect("server starts")
}

/// The warnings in `all` (JSON or XML), as text.
fn warnings(all: &[(u8, Value)]) -> Vec<String> {
    all.iter()
        .filter(|(kind, _)| *kind == protocol::TYPE_FEEDBACK)
        .map(|(_, v)| v.to_string())
        .filter(|t| t.contains("warning"))
        .collect()
}

#[test]
fn an_oversized_length_closes_the_connection_with_a_warning() {
    let server = server(Limits::default(), None);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    c.stream
        .write_all(&((MAX_MESSAGE_BYTES + 1) as u32).to_be_bytes())
        .unwrap();
    // What follows would be read as the message's body if the server skipped it.
    c.send(json!({"op": "ping", "token": 1}));
    let all = c.drain();
    let w = warnings(&all);
    assert_eq!(w.len(), 1, "{all:?}");
    assert!(w[0].contains("over the maximum"), "{}", w[0]);
    assert!(all.iter().all(|(_, v)| v["kind"] != "pong"), "{all:?}");
    // Others are served still.
    Client::connect(server.local_addr()).ping(2);
    server.shutdown();
}

#[test]
fn idle_clients_are_closed_but_not_those_subscribed_or_waiting_for_a_block() {
    let limits = Limits {
        idle_client_s: 0.5,
        ..Limits::default()
    };
    let server = server(limits, None);
    let mut idle = Client::connect(server.local_addr());
    let mut subscribed = Client::connect(server.local_addr());
    subscribed.send(json!({"op": "subscribe", "character": "s"}));
    subscribed.info_until("subscribed");
    let mut waiting = Client::connect(server.local_addr());
    waiting.send(json!({"op": "hello", "feedback": "json"}));
    // 40 simulated seconds: 2 s of wall time, four idle timeouts.
    waiting.send(json!({"op": "bml", "xml": nod("long", "MERGE", 40.0)}));
    let started = Instant::now();
    let all = idle.drain();
    assert!(started.elapsed() < Duration::from_secs(20));
    let w = warnings(&all);
    assert_eq!(w.len(), 1, "{all:?}");
    assert!(w[0].contains("idle"), "{}", w[0]);
    // The block plays to its end, its client still connected; then it is idle too.
    let seen = waiting.feedback_until("long:end");
    assert!(seen.iter().all(|v| v["kind"] != "warning"), "{seen:?}");
    assert!(started.elapsed() >= Duration::from_secs(1));
    assert!(warnings(&waiting.drain())[0].contains("idle"));
    subscribed.ping(3);
    server.shutdown();
}

#[test]
fn characters_without_clients_are_released_and_their_names_can_be_used_again() {
    let limits = Limits {
        max_characters: 2,
        idle_character_s: 0.2,
        ..Limits::default()
    };
    let server = server(limits, None);
    let mut first = Client::connect(server.local_addr());
    first.send(json!({"op": "hello", "feedback": "json"}));
    for name in ["a", "b"] {
        first.send(json!({"op": "subscribe", "character": name}));
        first.info_until("subscribed");
    }
    first.send(json!({"op": "subscribe", "character": "c"}));
    let refused = first.feedback_until("c").pop().unwrap();
    assert_eq!(refused["type"], "CANNOT_CREATE_BEHAVIOR");
    assert!(refused["text"].as_str().unwrap().contains("max_characters"));
    drop(first);
    // Once `a` and `b` have had no client for a while, `c` gets a place.
    let mut second = Client::connect(server.local_addr());
    second.send(json!({"op": "hello", "feedback": "json"}));
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        second.send(json!({"op": "subscribe", "character": "c"}));
        let mut subscribed = false;
        second.until(|kind, payload| {
            let v: Value = serde_json::from_slice(payload).unwrap();
            subscribed = kind == protocol::TYPE_INFO && v["kind"] == "subscribed";
            subscribed || v["id"] == "c"
        });
        if subscribed {
            break;
        }
        assert!(Instant::now() < deadline, "`c` never got a place");
        std::thread::sleep(Duration::from_millis(100));
    }
    server.shutdown();
}

#[test]
fn blocks_past_the_per_character_and_per_client_limits_are_refused_with_warnings() {
    let limits = Limits {
        blocks_per_character: 5,
        blocks_per_client: 6,
        ..Limits::default()
    };
    let server = server(limits, None);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    let doc = |prefix: &str, n: usize| {
        let blocks: String = (0..n)
            .map(|i| nod(&format!("{prefix}{i}"), "MERGE", 20.0))
            .collect();
        format!("<x>{blocks}</x>")
    };
    c.send(json!({"op": "bml", "xml": doc("a", 8), "character": "anna"}));
    c.send(json!({"op": "bml", "xml": doc("b", 3), "character": "bob"}));
    let o = outcomes(&mut c);
    assert_eq!(o.predicted, ["a0", "a1", "a2", "a3", "a4", "b0"]);
    let ids: Vec<&str> = o
        .refused
        .iter()
        .map(|w| w["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["a5", "a6", "a7", "b1", "b2"]);
    for (w, limit) in o.refused.iter().zip([
        "blocks_per_character",
        "blocks_per_character",
        "blocks_per_character",
        "blocks_per_client",
        "blocks_per_client",
    ]) {
        assert_eq!(w["type"], "IMPOSSIBLE_TO_SCHEDULE");
        assert!(w["text"].as_str().unwrap().contains(limit), "{w}");
    }
    // Once they have ended, there is room again.
    wait_for_ends(&mut c, &o);
    c.send(json!({"op": "bml", "xml": doc("c", 5), "character": "anna"}));
    let o = outcomes(&mut c);
    assert_eq!(
        (o.predicted.len(), o.refused.len()),
        (5, 0),
        "{:?}",
        o.refused
    );
    server.shutdown();
}

/// What the requests sent before gave, in order: the blocks predicted, the warnings,
/// and the blocks that have ended already.
struct Outcomes {
    predicted: Vec<String>,
    refused: Vec<Value>,
    ended: HashSet<String>,
}

fn outcomes(c: &mut Client) -> Outcomes {
    let mut o = Outcomes {
        predicted: Vec::new(),
        refused: Vec::new(),
        ended: HashSet::new(),
    };
    c.send(json!({"op": "ping", "token": "outcomes"}));
    c.until(|kind, payload| {
        let v: Value = serde_json::from_slice(payload).unwrap();
        let done = kind == protocol::TYPE_INFO && v["token"] == "outcomes";
        let id = v["id"].as_str().unwrap_or_default().to_owned();
        let says = |part: &str| v["text"].as_str().is_some_and(|t| t.contains(part));
        match v["kind"].as_str() {
            Some("prediction") => o.predicted.push(id),
            // Merged blocks' nods take the head from each other (told, not refused).
            Some("warning") if says("cut short") => {}
            Some("warning") => o.refused.push(v),
            Some("blockProgress") if id.ends_with(":end") => {
                o.ended.insert(id.trim_end_matches(":end").to_owned());
            }
            _ => {}
        }
        done
    });
    o
}

/// Reads until every block predicted in `o` has ended.
fn wait_for_ends(c: &mut Client, o: &Outcomes) {
    let mut left: HashSet<String> = o
        .predicted
        .iter()
        .filter(|b| !o.ended.contains(*b))
        .map(|b| format!("{b}:end"))
        .collect();
    while !left.is_empty() {
        c.until(|_, payload| {
            let v: Value = serde_json::from_slice(payload).unwrap();
            left.remove(v["id"].as_str().unwrap_or_default());
            true
        });
    }
}

#[test]
fn the_memory_budget_refuses_clients_and_blocks_past_it_and_frees_what_ends() {
    // 4 MiB: room for about four clients' queues, or one client and some blocks.
    let limits = Limits {
        memory_mib: 4,
        ..Limits::default()
    };
    let server = server(limits, None);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    let mut others: Vec<Client> = Vec::new();
    let refused = loop {
        let mut d = Client::raw(server.local_addr());
        let (kind, payload) = d.recv().expect("a first message");
        if kind == protocol::TYPE_FEEDBACK {
            break String::from_utf8(payload).unwrap();
        }
        others.push(d);
        assert!(others.len() < 10, "no client refused");
    };
    assert!(refused.contains("memory budget"), "{refused}");
    assert!(refused.contains("warningFeedback"), "{refused}");
    drop(others);
    // Their room is given back once their connections have closed.
    while c.stats()["clients"] != 1 {
        std::thread::sleep(Duration::from_millis(20));
    }
    // Blocks until the budget refuses one; every block is either predicted or refused.
    let blocks: String = (0..400)
        .map(|i| nod(&format!("b{i}"), "MERGE", 20.0))
        .collect();
    c.send(json!({"op": "bml", "xml": format!("<x>{blocks}</x>"), "character": "m"}));
    let o = outcomes(&mut c);
    let (predicted, refused) = (o.predicted.len(), o.refused.len());
    assert!(
        predicted > 0 && refused > 0,
        "{predicted} predicted, {refused} refused"
    );
    assert_eq!(predicted + refused, 400);
    for w in &o.refused {
        assert_eq!(w["type"], "IMPOSSIBLE_TO_SCHEDULE", "{w}");
        assert!(w["text"].as_str().unwrap().contains("memory budget"), "{w}");
    }
    // The scheduled ones play and end; once ended, their room is given back.
    wait_for_ends(&mut c, &o);
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        c.send(json!({"op": "bml", "xml": nod("again", "MERGE", 0.2), "character": "m"}));
        let seen = c.feedback_until("again");
        if seen.last().unwrap()["kind"] == "prediction" {
            break;
        }
        assert!(Instant::now() < deadline, "the budget never freed");
        std::thread::sleep(Duration::from_millis(100));
    }
    server.shutdown();
}

#[test]
fn the_token_must_come_first_in_hello_and_be_exact() {
    let limits = Limits {
        hello_timeout_s: 0.5,
        ..Limits::default()
    };
    let server = server(limits, Some("t0ken"));
    let addr = server.local_addr();
    let refused = |first: Value| {
        let mut c = Client::connect(addr);
        assert_eq!(c.welcome["token"], true);
        c.send(first);
        c.send(json!({"op": "ping", "token": 1}));
        let all = c.drain();
        assert!(all.iter().all(|(_, v)| v["kind"] != "pong"), "{all:?}");
        let w = warnings(&all);
        assert_eq!(w.len(), 1, "{all:?}");
        w[0].clone()
    };
    assert!(refused(json!({"op": "ping", "token": 0})).contains("first request must be hello"));
    assert!(refused(json!({"op": "hello"})).contains("wrong token"));
    assert!(refused(json!({"op": "hello", "token": "t0ke"})).contains("wrong token"));
    assert!(refused(json!({"op": "hello", "token": "t0ken!"})).contains("wrong token"));
    // Saying nothing is closed after the hello timeout.
    let mut silent = Client::connect(addr);
    assert!(warnings(&silent.drain())[0].contains("no hello"));
    // The token opens everything.
    let mut c = Client::connect(addr);
    c.send(json!({"op": "hello", "feedback": "json", "token": "t0ken"}));
    c.send(json!({"op": "bml", "xml": nod("ok", "MERGE", 0.3)}));
    let seen = c.feedback_until("ok:end");
    assert!(seen.iter().all(|v| v["kind"] != "warning"), "{seen:?}");
    server.shutdown();
}

#[test]
fn a_refused_connection_ends_without_a_reset() {
    let server = server(Limits::default(), Some("t0ken"));
    let mut c = Client::connect(server.local_addr());
    let sent = Instant::now();
    c.send(json!({"op": "hello", "token": "guess"}));
    let (kind, why) = c.recv().expect("the refusal");
    assert_eq!(kind, protocol::TYPE_FEEDBACK);
    assert!(String::from_utf8_lossy(&why).contains("wrong token"));
    // A client that sends on before it reads the refusal: the server, closing, still
    // takes what it sends for a while instead of answering with a reset, so neither
    // these sends fail nor what was sent before them is lost.
    let ping = protocol::message(protocol::TYPE_REQUEST, br#"{"op":"ping","token":1}"#);
    let first = c.stream.write_all(&ping);
    std::thread::sleep(Duration::from_millis(20)); // a reset would be back by now
    let second = c.stream.write_all(&ping);
    // The server's linger (250 ms) starts after the hello arrives.
    if sent.elapsed() < Duration::from_millis(200) {
        assert!(first.is_ok() && second.is_ok(), "{first:?} {second:?}");
    } else {
        println!("inconclusive: the test thread waited past the server's linger");
    }
    assert!(c.drain().is_empty(), "nothing after the refusal");
    server.shutdown();
}

#[test]
fn a_refused_client_that_sends_after_the_end_of_stream_is_not_reset() {
    let server = server(Limits::default(), Some("t0ken"));
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "token": "guess"}));
    let (kind, _) = c.recv().expect("the refusal");
    assert_eq!(kind, protocol::TYPE_FEEDBACK);
    // The end of the stream: the server has sent everything and now lingers, reading
    // and dropping what the client still sends, so these sends are not answered with a
    // reset (which would fail the second).
    assert!(c.drain().is_empty(), "nothing after the refusal");
    let lingering = Instant::now();
    let ping = protocol::message(protocol::TYPE_REQUEST, br#"{"op":"ping","token":1}"#);
    let first = c.stream.write_all(&ping);
    std::thread::sleep(Duration::from_millis(20)); // a reset would be back by now
    let second = c.stream.write_all(&ping);
    if lingering.elapsed() < Duration::from_millis(150) {
        assert!(first.is_ok() && second.is_ok(), "{first:?} {second:?}");
    } else {
        println!("inconclusive: the test thread waited past the server's linger");
    }
    server.shutdown();
}

#[test]
fn a_client_may_drive_only_so_many_characters() {
    let limits = Limits {
        characters_per_client: 2,
        ..Limits::default()
    };
    let server = server(limits, None);
    let mut c = Client::connect(server.local_addr());
    c.send(json!({"op": "hello", "feedback": "json"}));
    for name in ["a", "b", "a"] {
        c.send(json!({"op": "subscribe", "character": name}));
        c.info_until("subscribed");
    }
    let xml = format!(
        r#"<bml xmlns="{NS}" id="x" characterId="c"><head id="h" lexeme="NOD" start="0" end="0.2"/></bml>"#
    );
    c.send(json!({"op": "bml", "xml": xml}));
    let w = c.feedback_until("c").pop().unwrap();
    assert!(
        w["text"]
            .as_str()
            .unwrap()
            .contains("characters_per_client"),
        "{w}"
    );
    // Another client may use a third one.
    let mut d = Client::connect(server.local_addr());
    d.send(json!({"op": "subscribe", "character": "c"}));
    d.info_until("subscribed");
    server.shutdown();
}
