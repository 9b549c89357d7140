//! `gestus serve` as a process (127.0.0.1, ports chosen by the OS): a shutdown ends every
//! running block and is not delayed past its grace period by a client that never
//! reads; the client limit follows the open-file limit, which the server raises, and
//! every client past it is told why; and the server's resident memory stays under its
//! memory budget plus its own. Linux only where /proc or prlimit are needed (the tests
//! print `skipped: …` elsewhere).

use std::collections::HashMap;
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use gestus::server::protocol;

#[path = "support/client.rs"]
mod client;
use client::{nod, Client, Served};

/// What shutdown may take beyond its grace period (joining threads, exiting); a writer
/// that waited for a never-reading client took 5 s or more.
const EXIT_SLACK: Duration = Duration::from_millis(2500);

#[cfg(target_os = "linux")]
#[test]
fn shutdown_ends_running_blocks_and_a_client_that_never_reads_does_not_delay_it() {
    // Ten times real time: 250 frames a second per character.
    let args = [
        "--grace",
        "1",
        "--frame-queue",
        "8192",
        "--time-scale",
        "10",
    ];
    let mut served = Served::start(&args);
    let addr = served.addr();
    // A client with a small receive window that subscribes to the frames of 32
    // characters and never reads: the server's send buffer (4 MiB at most) fills
    // within a second, and its writer blocks.
    let mut stuck = Client::connect_small_window(addr, 4096);
    for i in 0..32 {
        stuck.send(json!({"op": "subscribe", "character": format!("s{i}"), "frames": "bap"}));
    }
    let mut reader = Client::connect(addr);
    reader.send(json!({"op": "hello", "feedback": "json"}));
    for name in ["r1", "r2", "r3"] {
        let xml = nod(&format!("{name}-long"), "MERGE", 60.0);
        reader.send(json!({"op": "bml", "xml": xml, "character": name}));
    }
    let later = nod("later", "APPEND", 1.0);
    reader.send(json!({"op": "bml", "xml": later, "character": "r1"}));
    // The characters' starts may come in any order (each is reported once its clip
    // plays, and the three are planned apart).
    let mut waiting = vec!["r1-long:start", "r2-long:start", "r3-long:start"];
    reader.until(|kind, payload| {
        if kind == protocol::TYPE_FEEDBACK {
            let v: Value = serde_json::from_slice(payload).expect("JSON feedback");
            waiting.retain(|id| v["id"] != *id);
        }
        waiting.is_empty()
    });
    // Wait until the server's send queue to the stuck client stops growing while frames
    // keep coming: its send buffer is full and its writer blocked.
    let (server_port, stuck_port) = (addr.port(), stuck.stream.local_addr().unwrap().port());
    let mut readings = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while !(readings.len() >= 4
        && readings[readings.len() - 4..]
            .windows(2)
            .all(|w| w[0] == w[1]))
    {
        assert!(
            Instant::now() < deadline,
            "the send queue kept growing: {readings:?}"
        );
        std::thread::sleep(Duration::from_millis(150));
        readings.push(send_queue(server_port, stuck_port).expect("the server's socket"));
    }
    assert!(readings.last().unwrap() > &(64 << 10), "{readings:?}");
    let stop = Instant::now();
    // SAFETY: kill only sends a signal to the child.
    assert_eq!(
        unsafe { libc::kill(served.child.id() as i32, libc::SIGTERM) },
        0
    );
    let rest = reader.drain();
    let status = served.child.wait().unwrap();
    let took = stop.elapsed();
    assert!(status.success(), "{status}");
    println!("exit {took:?} after SIGTERM (grace 1 s)");
    assert!(
        took < Duration::from_secs(1) + EXIT_SLACK,
        "exit took {took:?} after SIGTERM (grace 1 s)"
    );
    // The grace period ran out: the never-reading client's writer was blocked, as meant.
    assert!(took >= Duration::from_millis(900), "{took:?}");
    let ids: Vec<&str> = rest.iter().filter_map(|(_, v)| v["id"].as_str()).collect();
    for name in ["r1", "r2", "r3"] {
        let end = format!("{name}-long:end");
        assert_eq!(ids.iter().filter(|&&i| i == end).count(), 1, "{ids:?}");
    }
    let warning = rest
        .iter()
        .find(|(_, v)| v["id"] == "later" && v["kind"] == "warning")
        .map(|(_, v)| v.clone())
        .expect("a warning for the block that had not started");
    assert!(warning["text"].as_str().unwrap().contains("will not start"));
    assert!(!ids.contains(&"later:start"));
    drop(stuck);
}

/// Bytes queued to send on the loopback socket from `local` to `remote` (ports), from
/// /proc/net/tcp.
#[cfg(target_os = "linux")]
fn send_queue(local: u16, remote: u16) -> Option<u64> {
    let table = std::fs::read_to_string("/proc/net/tcp").ok()?;
    let (local, remote) = (
        format!("0100007F:{local:04X}"),
        format!("0100007F:{remote:04X}"),
    );
    table.lines().skip(1).find_map(|line| {
        let f: Vec<&str> = line.split_whitespace().collect();
        let (tx, _) = f.get(4)?.split_once(':')?;
        (f.get(1) == Some(&local.as_str()) && f.get(2) == Some(&remote.as_str()))
            .then(|| u64::from_str_radix(tx, 16).ok())?
    })
}

fn prlimit(soft: u64, hard: u64) -> Option<Command> {
    let found = Command::new("prlimit").arg("--version").output().is_ok();
    found.then(|| {
        let mut c = Command::new("prlimit");
        c.arg(format!("--nofile={soft}:{hard}"))
            .arg(env!("CARGO_BIN_EXE_gestus"));
        c
    })
}

#[test]
fn the_client_limit_follows_the_open_file_limit_and_clients_past_it_are_told_why() {
    let Some(raised) = prlimit(200, 400) else {
        println!("skipped: prlimit not found");
        return;
    };
    // The soft limit is raised to the hard one, and 128 descriptors are kept.
    let served = Served::start_with(raised, &[]);
    assert_eq!(served.line["openFiles"], 400, "{}", served.line);
    assert_eq!(served.line["maxClients"], 272, "{}", served.line);
    drop(served);

    let served = Served::start_with(prlimit(160, 160).unwrap(), &[]);
    assert_eq!(served.line["maxClients"], 32, "{}", served.line);
    let mut kept = Vec::new();
    let mut refusals = Vec::new();
    for _ in 0..40 {
        let mut c = Client::raw(served.addr());
        let (kind, payload) = c.recv().expect("every client gets an answer");
        let text = String::from_utf8(payload).unwrap();
        match kind {
            protocol::TYPE_INFO => kept.push(c),
            _ => {
                assert!(c.recv().is_none(), "closed after the warning");
                refusals.push(text);
            }
        }
    }
    assert_eq!((kept.len(), refusals.len()), (32, 8));
    for r in &refusals {
        assert!(
            r.contains("warningFeedback") && r.contains("at most 32 clients"),
            "{r}"
        );
    }
    // A place is free again once a client leaves.
    kept.pop();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let mut c = Client::raw(served.addr());
        if c.recv()
            .is_some_and(|(kind, _)| kind == protocol::TYPE_INFO)
        {
            break;
        }
        assert!(Instant::now() < deadline, "the freed place was not given");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Memory the server's own workings may take beyond its idle size and the budget: the
/// allocator's retained pages, the clip builder's one plan, threads' stacks.
const OVERHEAD: u64 = 48 << 20;

#[test]
fn resident_memory_stays_under_the_budget_plus_the_servers_own() {
    let budget_mib = 64u64;
    let served = Served::start(&["--memory-mib", &budget_mib.to_string()]);
    let Some(idle) = served.rss() else {
        println!("skipped: no /proc/PID/status");
        return;
    };
    let addr = served.addr();
    // Eight clients, two characters each, send documents of 300 APPENDed blocks (about
    // 40 KB of BML, parsed and queued) until the budget refuses them.
    let flood = |i: usize| {
        move || {
            let mut c = Client::connect(addr);
            c.send(json!({"op": "hello", "feedback": "json"}));
            let mut counts: HashMap<String, usize> = HashMap::new();
            for d in 0..40 {
                let blocks: String = (0..300)
                    .map(|b| nod(&format!("d{d}b{b}"), "APPEND", 2.0))
                    .collect();
                let character = format!("m{i}-{}", d % 2);
                c.send(
                    json!({"op": "bml", "xml": format!("<x>{blocks}</x>"), "character": character}),
                );
                c.send(json!({"op": "ping", "token": d}));
                let mut full = false;
                c.until(|kind, payload| {
                    let v: Value = serde_json::from_slice(payload).unwrap();
                    let kind_name = v["kind"].as_str().unwrap_or_default().to_owned();
                    if v["text"]
                        .as_str()
                        .is_some_and(|t| t.contains("memory budget"))
                    {
                        full = true;
                    }
                    *counts.entry(kind_name).or_default() += 1;
                    kind == protocol::TYPE_INFO && v["token"] == d
                });
                if full {
                    break;
                }
            }
            (c, counts)
        }
    };
    let workers: Vec<_> = (0..8).map(|i| std::thread::spawn(flood(i))).collect();
    let mut peak = idle;
    while !workers.iter().all(|w| w.is_finished()) {
        peak = peak.max(served.rss().unwrap_or(0));
        std::thread::sleep(Duration::from_millis(20));
    }
    let results: Vec<_> = workers.into_iter().map(|w| w.join().unwrap()).collect();
    for _ in 0..50 {
        peak = peak.max(served.rss().unwrap_or(0));
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut c = Client::connect(addr);
    let stats = c.stats();
    let used = stats["memory"]["used"].as_u64().unwrap();
    let refused: usize = results
        .iter()
        .map(|(_, counts)| counts.get("warning").copied().unwrap_or(0))
        .sum();
    let cap = budget_mib << 20;
    println!(
        "idle RSS {} MiB, peak {} MiB, budget {budget_mib} MiB (used {} MiB after), {refused} refusals",
        idle >> 20,
        peak >> 20,
        used >> 20
    );
    assert!(refused > 0, "the budget never refused anything");
    assert!(used <= cap + (4 << 20), "{stats}");
    assert!(
        peak <= idle + cap + OVERHEAD,
        "peak RSS {} MiB over idle {} + budget {budget_mib} + {} MiB",
        peak >> 20,
        idle >> 20,
        OVERHEAD >> 20
    );
}
