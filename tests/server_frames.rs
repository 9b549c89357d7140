//! A heavy submission delays only itself: while five 1 000-block documents are
//! scheduled (in real time, 25 fps), the frame thread's own work per frame stays small
//! (it schedules and plans nothing), and its frame intervals stay near the period; and
//! other clients are answered while a document is scheduled. The intervals are printed
//! (p50, p99, max); what is asserted is the frame thread's CPU time per frame, which the
//! machine's load does not inflate, against the period.

use serde_json::{json, Value};

use gestus::realize::Assets;
use gestus::server::{Server, ServerConfig};

#[path = "support/client.rs"]
mod client;
use client::{nod, Client};

#[test]
fn five_thousand_block_documents_do_not_stretch_the_frames() {
    let server = Server::start("127.0.0.1:0", ServerConfig::default(), Assets::builtin())
        .expect("server starts");
    let addr = server.local_addr();
    let mut watcher = Client::connect(addr);
    // A quiet second first, for comparison.
    let quiet = watcher.ping(0)["frame"].as_u64().unwrap();
    std::thread::sleep(std::time::Duration::from_secs(1));
    watcher.send(json!({"op": "stats", "since": quiet}));
    println!("frame thread at rest: {}", watcher.info_until("stats"));
    let from = watcher.ping(1)["frame"].as_u64().unwrap();
    let submitters: Vec<_> = (0..5)
        .map(|i| {
            std::thread::spawn(move || {
                let mut c = Client::connect(addr);
                c.send(json!({"op": "hello", "feedback": "json"}));
                let blocks: String = (0..1000)
                    .map(|b| nod(&format!("b{b}"), "APPEND", 0.4))
                    .collect();
                let xml = format!("<x>{blocks}</x>");
                c.send(json!({"op": "bml", "xml": xml, "character": format!("c{i}")}));
                let mut predicted = 0;
                c.until(|_, payload| {
                    let v: Value = serde_json::from_slice(payload).unwrap();
                    assert_ne!(v["kind"], "warning", "{v}");
                    predicted += usize::from(v["kind"] == "prediction");
                    predicted == 1000
                });
                c
            })
        })
        .collect();
    let clients: Vec<Client> = submitters.into_iter().map(|t| t.join().unwrap()).collect();
    // A second more of frames, with every character playing.
    std::thread::sleep(std::time::Duration::from_secs(1));
    watcher.send(json!({"op": "stats", "since": from}));
    let stats = watcher.info_until("stats");
    println!("frame thread during the submissions: {stats}");
    let period = stats["periodMs"].as_f64().unwrap();
    assert_eq!(period, 40.0);
    assert!(stats["frames"].as_u64().unwrap() >= 25, "{stats}");
    assert_eq!(stats["characters"], 5);
    let cpu_max = stats["cpuMs"]["max"].as_f64().unwrap();
    if cfg!(unix) {
        assert!(cpu_max > 0.0, "no CPU times: {stats}");
    }
    // Scheduling one such document on the frame thread took ~40 ms (release build)
    // to ~400 ms (debug build) of it.
    assert!(
        cpu_max < period / 2.0,
        "a frame took {cpu_max} ms of the frame thread's CPU: {stats}"
    );
    drop(clients);
    server.shutdown();
}

#[test]
fn a_heavy_document_delays_only_its_own_client() {
    let server = Server::start("127.0.0.1:0", ServerConfig::default(), Assets::builtin())
        .expect("server starts");
    let addr = server.local_addr();
    let mut heavy = Client::connect(addr);
    let mut other = Client::connect(addr);
    heavy.send(json!({"op": "hello", "feedback": "json"}));
    let blocks: String = (0..1000)
        .map(|b| nod(&format!("b{b}"), "APPEND", 0.4))
        .collect();
    heavy.send(json!({"op": "bml", "xml": format!("<x>{blocks}</x>"), "character": "h"}));
    heavy.send(json!({"op": "ping", "token": "after"}));
    // Once its document is being scheduled, another client is answered at once: its
    // interrupt of the document's last block finds that block not scheduled yet...
    heavy.feedback_until("b0");
    other.send(json!({"op": "hello", "feedback": "json"}));
    other.send(json!({"op": "interrupt", "block": "b999", "character": "h"}));
    let w = other.feedback_until("b999").pop().unwrap();
    assert_eq!(w["type"], "NO_SUCH_TARGET", "{w}");
    // ...while the heavy client's own ping waits behind its document: every prediction
    // comes first.
    let mut predicted = 1;
    let mut pong_after = None;
    heavy.until(|kind, payload| {
        let v: Value = serde_json::from_slice(payload).unwrap();
        predicted += usize::from(v["kind"] == "prediction");
        if kind == gestus::server::protocol::TYPE_INFO && v["token"] == "after" {
            pong_after = Some(predicted);
        }
        pong_after.is_some()
    });
    assert_eq!(pong_after, Some(1000));
    server.shutdown();
}
