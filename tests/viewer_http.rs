//! The viewer's transport over 127.0.0.1 (ports chosen by the OS): the page, its modules,
//! the body GLB and a local three.js are served; bad HTTP requests get their status; the
//! WebSocket handshake works; hello/bml/subscribe over WebSocket give the same feedback
//! and frames as over TCP; bad WebSocket input gets warnings; a crowd streams every
//! agent's joints. Every read has a timeout, so a broken server fails instead of hanging.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use glam::Vec3;
use serde_json::{json, Value};
use tungstenite::protocol::Message;
use tungstenite::WebSocket;

use gestus::realize::Assets;
use gestus::server::http::DEFAULT_THREE_URL;
use gestus::server::protocol::{self, CrowdHeader, FrameHeader};
use gestus::server::{CrowdStream, Limits, Server, ServerConfig, Three, CROWD_JOINTS};

#[path = "support/cli.rs"]
mod cli;

#[path = "support/client.rs"]
mod client;
use client::{fast_config, NS, READ_TIMEOUT};

fn viewer(tcp: bool, three: Three) -> Server {
    let tcp = tcp.then_some("127.0.0.1:0");
    Server::start_with_viewer(tcp, "127.0.0.1:0", three, fast_config(), Assets::builtin())
        .expect("server starts")
}

/// One raw HTTP exchange: the status code, the headers (lower-cased names) and the body.
fn http(addr: SocketAddr, request: &str) -> (u16, Vec<(String, String)>, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a response head");
    let head = std::str::from_utf8(&raw[..split]).unwrap();
    let mut lines = head.split("\r\n");
    let status = lines
        .next()
        .unwrap()
        .split(' ')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let headers = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.to_ascii_lowercase(), v.trim().to_owned()))
        .collect();
    (status, headers, raw[split + 4..].to_vec())
}

fn get(addr: SocketAddr, path: &str) -> (u16, Vec<(String, String)>, Vec<u8>) {
    http(
        addr,
        &format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n"),
    )
}

fn header<'a>(headers: &'a [(String, String)], name: &str) -> Option<&'a str> {
    headers
        .iter()
        .find(|(k, _)| k == name)
        .map(|(_, v)| v.as_str())
}

#[test]
fn the_page_its_modules_and_the_body_are_served() {
    let server = viewer(false, Three::default());
    let addr = server.http_addr().unwrap();
    let (status, headers, body) = get(addr, "/?characters=anna&token=x");
    assert_eq!(status, 200);
    assert!(header(&headers, "content-type")
        .unwrap()
        .starts_with("text/html"));
    let page = String::from_utf8(body).unwrap();
    let three = format!(r#""three":"{DEFAULT_THREE_URL}/build/three.module.js""#);
    assert!(page.contains(&three), "import map: {page}");
    assert!(!page.contains("__IMPORT_MAP__"));
    // Every module the page loads is served, as JavaScript.
    let mut modules = vec!["/viewer/main.js".to_owned()];
    let mut seen = 0;
    while seen < modules.len() {
        let (status, headers, body) = get(addr, &modules[seen]);
        assert_eq!(status, 200, "{}", modules[seen]);
        assert!(header(&headers, "content-type")
            .unwrap()
            .starts_with("text/javascript"));
        let text = String::from_utf8(body).unwrap();
        for import in text.split("from './").skip(1) {
            let name = format!("/viewer/{}", &import[..import.find('\'').unwrap()]);
            if !modules.contains(&name) {
                modules.push(name);
            }
        }
        seen += 1;
    }
    assert!(modules.len() >= 5, "{modules:?}");
    assert_eq!(get(addr, "/viewer/style.css").0, 200);

    // The body: the server's skeleton in its rest pose, skinned, as glTF binary.
    let (status, headers, glb) = get(addr, "/body.glb");
    assert_eq!(status, 200);
    assert_eq!(header(&headers, "content-type"), Some("model/gltf-binary"));
    assert_eq!(
        header(&headers, "content-length"),
        Some(glb.len().to_string().as_str())
    );
    let doc = gltf::Gltf::from_slice(&glb).expect("a valid GLB");
    let skel = Assets::builtin().skeleton;
    let skin = doc.skins().next().expect("a skin");
    assert_eq!(skin.joints().count(), skel.len());
    for (node, name) in skin.joints().zip(skel.names()) {
        assert_eq!(node.name(), Some(name.as_str()));
    }
    assert!(doc.meshes().next().is_some());
    server.shutdown();
}

#[test]
fn bad_requests_get_their_status() {
    // The served folder inside the test's own, beside a file it must not serve.
    let root = cli::temp_dir("viewer-three");
    let dir = root.join("three");
    std::fs::create_dir_all(dir.join("build")).unwrap();
    std::fs::write(
        dir.join("build/three.module.js"),
        "export const REVISION = 'x';",
    )
    .unwrap();
    std::fs::write(root.join("secret.txt"), "no").unwrap();
    let server = viewer(false, Three::Dir(dir));
    let addr = server.http_addr().unwrap();

    let (status, headers, body) = get(addr, "/three/build/three.module.js");
    assert_eq!(
        (status, &body[..]),
        (200, &b"export const REVISION = 'x';"[..])
    );
    assert!(header(&headers, "content-type")
        .unwrap()
        .starts_with("text/javascript"));
    let (_, _, page) = get(addr, "/");
    assert!(String::from_utf8(page)
        .unwrap()
        .contains(r#""three":"/three/build/three.module.js""#));
    assert_eq!(get(addr, "/three/../secret.txt").0, 404);
    assert_eq!(get(addr, "/three/build").0, 404);
    assert_eq!(get(addr, "/nothing-here").0, 404);
    let post = format!("POST / HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 0\r\n\r\n");
    let (status, headers, _) = http(addr, &post);
    assert_eq!((status, header(&headers, "allow")), (405, Some("GET")));
    assert_eq!(http(addr, "NOT HTTP AT ALL\r\n\r\n").0, 400);
    let huge = format!("GET / HTTP/1.1\r\nX: {}\r\n\r\n", "a".repeat(20_000));
    assert_eq!(http(addr, &huge).0, 431);

    // WebSocket upgrades that are not right.
    let ws = |extra: &str| {
        http(
            addr,
            &format!("GET /ws HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n{extra}\r\n"),
        )
        .0
    };
    let key = "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
    assert_eq!(ws("Sec-WebSocket-Version: 13\r\n"), 400, "no key");
    assert_eq!(ws(&format!("{key}Sec-WebSocket-Version: 8\r\n")), 426);
    let foreign = format!("{key}Sec-WebSocket-Version: 13\r\nOrigin: http://evil.test\r\n");
    assert_eq!(ws(&foreign), 403, "a page of another site");
    assert_eq!(get(addr, "/ws").0, 400, "a plain GET");
    // A right one, by hand: 101 with the RFC 6455 example's accept key.
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
    let origin = format!("Origin: http://{addr}\r\n");
    write!(s, "GET /ws HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: keep-alive, Upgrade\r\n{key}Sec-WebSocket-Version: 13\r\n{origin}\r\n").unwrap();
    let mut head = Vec::new();
    while !head.ends_with(b"\r\n\r\n") {
        let mut b = [0u8; 1];
        s.read_exact(&mut b).unwrap();
        head.push(b[0]);
    }
    let head = String::from_utf8(head).unwrap();
    assert!(head.starts_with("HTTP/1.1 101 "), "{head}");
    assert!(head.contains("Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo=\r\n"));
    drop(s);
    server.shutdown();
}

/// A protocol client over either transport.
enum Client {
    Tcp(TcpStream),
    Ws(Box<WebSocket<TcpStream>>),
}

impl Client {
    fn tcp(addr: SocketAddr) -> Client {
        let s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
        Client::Tcp(s)
    }

    fn ws(addr: SocketAddr) -> Client {
        let s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
        let (ws, response) = tungstenite::client(format!("ws://{addr}/ws"), s).expect("handshake");
        assert_eq!(response.status(), 101);
        Client::Ws(Box::new(ws))
    }

    fn send(&mut self, request: Value) {
        match self {
            Client::Tcp(s) => {
                let m = protocol::message(protocol::TYPE_REQUEST, request.to_string().as_bytes());
                s.write_all(&m).unwrap();
            }
            Client::Ws(ws) => ws.send(Message::text(request.to_string())).unwrap(),
        }
    }

    /// The next message (type, payload), or `None` once the server closed.
    fn recv(&mut self) -> Option<(u8, Vec<u8>)> {
        match self {
            Client::Tcp(s) => {
                let mut prefix = [0u8; 4];
                s.read_exact(&mut prefix).ok()?;
                let mut body = vec![0u8; u32::from_be_bytes(prefix) as usize];
                s.read_exact(&mut body).unwrap();
                Some((body[0], body[1..].to_vec()))
            }
            Client::Ws(ws) => loop {
                match ws.read() {
                    Ok(Message::Binary(b)) => return Some((b[0], b[1..].to_vec())),
                    Ok(Message::Close(_)) | Err(_) => return None,
                    Ok(m) => assert!(m.is_ping() || m.is_pong(), "unexpected {m:?}"),
                }
            },
        }
    }

    fn info_until(&mut self, kind: &str) -> Value {
        loop {
            let (t, payload) = self.recv().expect("open");
            if t == protocol::TYPE_INFO {
                let v: Value = serde_json::from_slice(&payload).unwrap();
                if v["kind"] == kind {
                    return v;
                }
            }
        }
    }

    /// JSON feedback until one with `id`, that one last.
    fn feedback_until(&mut self, id: &str) -> Vec<Value> {
        let mut seen = Vec::new();
        loop {
            let (t, payload) = self.recv().expect("open");
            if t == protocol::TYPE_FEEDBACK {
                let v: Value = serde_json::from_slice(&payload).unwrap();
                let hit = v["id"] == id;
                seen.push(v);
                if hit {
                    return seen;
                }
            }
        }
    }
}

#[test]
fn websocket_and_tcp_clients_get_the_same_feedback_and_frames() {
    let server = viewer(true, Three::default());
    let mut clients = [
        Client::tcp(server.local_addr()),
        Client::ws(server.http_addr().unwrap()),
    ];
    for c in &mut clients {
        let welcome = c.info_until("welcome");
        assert_eq!(welcome["fps"], 25.0);
        c.send(json!({"op": "hello", "feedback": "json"}));
        c.send(json!({"op": "subscribe", "character": "anna", "frames": "binary"}));
        let sub = c.info_until("subscribed");
        assert_eq!(
            sub["joints"].as_array().unwrap().len(),
            Assets::builtin().skeleton.len()
        );
    }
    // Both are subscribed from here on: each sees every message the other does.
    let sync = "sync";
    let ping = json!({"op": "ping", "token": sync});
    clients[1].send(ping.clone());
    clients[1].info_until("pong");
    let xml = format!(
        r#"<bml xmlns="{NS}" id="b1"><gesture id="g1" lexeme="BEAT" start="0.2"/><head id="h1" lexeme="NOD" start="g1:stroke"/></bml>"#
    );
    clients[1].send(json!({"op": "bml", "xml": xml, "character": "anna"}));
    /// Feedback, and frames by number, as one client saw them.
    type Seen = (Vec<Value>, Vec<(u32, Vec<u8>)>);
    let mut seen: Vec<Seen> = Vec::new();
    for c in &mut clients {
        let (mut feedback, mut frames) = (Vec::new(), Vec::new());
        loop {
            let (t, payload) = c.recv().expect("open");
            match t {
                protocol::TYPE_BINARY => {
                    let h: FrameHeader = bytemuck::pod_read_unaligned(&payload[..16]);
                    frames.push((h.frame, payload));
                }
                protocol::TYPE_FEEDBACK => {
                    let v: Value = serde_json::from_slice(&payload).unwrap();
                    let end = v["id"] == "b1:end";
                    feedback.push(v);
                    if end {
                        break;
                    }
                }
                _ => {}
            }
        }
        seen.push((feedback, frames));
    }
    let (tcp, ws) = (&seen[0], &seen[1]);
    assert_eq!(tcp.0, ws.0, "feedback differs");
    let ids: Vec<&str> = ws.0.iter().filter_map(|v| v["id"].as_str()).collect();
    for id in ["b1", "b1:start", "b1:g1:stroke", "b1:h1:start", "b1:end"] {
        assert!(ids.contains(&id), "{id} missing from {ids:?}");
    }
    assert!(ws.0.iter().all(|v| v["kind"] != "warning"), "{:?}", ws.0);
    // The frames both got are the same bytes, and the body moved during them.
    let common: Vec<_> =
        ws.1.iter()
            .filter_map(|(f, bytes)| tcp.1.iter().find(|(g, _)| g == f).map(|(_, b)| (b, bytes)))
            .collect();
    assert!(common.len() >= 20, "only {} frames in common", common.len());
    assert!(common.iter().all(|(a, b)| a == b), "a frame differs");
    assert!(
        common.windows(2).any(|w| w[0].0[16..] != w[1].0[16..]),
        "no motion"
    );

    // A request as a binary `J` message works as well as text.
    if let Client::Ws(ws) = &mut clients[1] {
        let mut m = vec![protocol::TYPE_REQUEST];
        m.extend_from_slice(json!({"op": "ping", "token": 7}).to_string().as_bytes());
        ws.send(Message::binary(m)).unwrap();
    }
    assert_eq!(clients[1].info_until("pong")["token"], 7);
    server.shutdown();
}

#[test]
fn bad_websocket_input_gets_warnings_and_the_connection_lives_on() {
    let server = viewer(false, Three::default());
    let mut c = Client::ws(server.http_addr().unwrap());
    c.info_until("welcome");
    c.send(json!({"op": "hello", "feedback": "json"}));
    let Client::Ws(ws) = &mut c else {
        unreachable!()
    };
    ws.send(Message::binary(b"X{}".to_vec())).unwrap();
    ws.send(Message::binary(Vec::new())).unwrap();
    ws.send(Message::text("{not json")).unwrap();
    ws.send(Message::text(r#"{"op":"fly"}"#)).unwrap();
    let bad = json!({"op": "bml", "xml": "<bml id=\"x\"><gesture"});
    ws.send(Message::text(bad.to_string())).unwrap();
    c.send(json!({"op": "ping", "token": 1}));
    let mut warnings = Vec::new();
    loop {
        let (t, payload) = c.recv().expect("open");
        let v: Value = serde_json::from_slice(&payload).unwrap();
        if t == protocol::TYPE_INFO && v["kind"] == "pong" {
            break;
        }
        if t == protocol::TYPE_FEEDBACK {
            assert_eq!(v["kind"], "warning");
            assert_eq!(v["type"], "PARSING_FAILURE");
            warnings.push(v);
        }
    }
    assert_eq!(warnings.len(), 5, "{warnings:?}");
    assert!(warnings[0]["text"]
        .as_str()
        .unwrap()
        .contains("unknown message type"));
    assert!(warnings[1]["text"].as_str().unwrap().contains("empty"));
    assert_eq!(warnings[4]["id"], "bml");

    // A message over the limit cannot be skipped in step: a warning, then the close.
    let Client::Ws(ws) = &mut c else {
        unreachable!()
    };
    let huge = "x".repeat(protocol::MAX_MESSAGE_BYTES + 1);
    ws.send(Message::text(huge)).unwrap();
    let warning = c.feedback_until("request").pop().unwrap();
    assert!(
        warning["text"].as_str().unwrap().contains("refused"),
        "{warning}"
    );
    assert!(c.recv().is_none(), "closed after an oversized message");
    // The server serves others still.
    let mut d = Client::ws(server.http_addr().unwrap());
    d.info_until("welcome");
    server.shutdown();
}

#[test]
fn a_crowd_streams_every_agents_joints_at_its_stream_rate() {
    let skel = Assets::builtin().skeleton;
    let agents = 5;
    let mut stream =
        CrowdStream::start("127.0.0.1:0", Three::default(), &skel, agents, 30.0, 10.0).unwrap();
    let mut c = Client::ws(stream.local_addr());
    let info = c.info_until("crowd");
    assert_eq!(info["agents"], agents);
    assert_eq!(info["streamFps"], 10.0);
    let names: Vec<&str> = info["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(
        names, CROWD_JOINTS,
        "the default body has every streamed joint"
    );
    let parents = info["parents"].as_array().unwrap();
    assert_eq!(parents[0], -1);
    let parent = |name: &str| {
        names[parents[names.iter().position(|n| *n == name).unwrap()]
            .as_u64()
            .unwrap() as usize]
    };
    assert_eq!(parent("l_elbow"), "l_shoulder");
    assert_eq!(parent("l_shoulder"), "vt1", "the nearest streamed ancestor");
    assert_eq!(parent("l_hip"), "HumanoidRoot");

    // A recognisable output: agent a's joint j at (a, j, frame).
    let output = |frame: u64| -> Vec<Vec3> {
        (0..agents * skel.len())
            .map(|i| {
                Vec3::new(
                    (i / skel.len()) as f32,
                    (i % skel.len()) as f32,
                    frame as f32,
                )
            })
            .collect()
    };
    // The publish that finds the viewer sends it frame 0.
    while stream.viewers() == 0 {
        stream.publish(&output(0), 0, 0.0);
        std::thread::sleep(Duration::from_millis(5));
    }
    let ids: Vec<usize> = CROWD_JOINTS
        .iter()
        .map(|n| skel.joint(n).unwrap())
        .collect();
    let next = |c: &mut Client| -> u32 {
        let (t, payload) = c.recv().expect("open");
        assert_eq!(t, protocol::TYPE_CROWD);
        let h: CrowdHeader = bytemuck::pod_read_unaligned(&payload[..16]);
        assert_eq!((h.agents as usize, h.joints as usize), (agents, ids.len()));
        assert_eq!(payload.len(), 16 + agents * ids.len() * 12);
        let at = |a: usize, j: usize| -> [f32; 3] {
            bytemuck::pod_read_unaligned(&payload[16 + (a * ids.len() + j) * 12..][..12])
        };
        for a in 0..agents {
            for (k, &j) in ids.iter().enumerate() {
                assert_eq!(at(a, k), [a as f32, j as f32, h.frame as f32]);
            }
        }
        h.frame
    };
    assert_eq!(next(&mut c), 0);
    // One frame in three is streamed (30 fps at 10): the next message is the next third.
    for frame in 1..=9 {
        stream.publish(&output(frame), frame, frame as f32 / 30.0);
        if frame % 3 == 0 {
            assert_eq!(next(&mut c), frame as u32);
        }
    }
    stream.shutdown();
}

#[test]
fn serve_and_crowd_print_the_viewer_address() {
    for args in [
        &["serve", "--http", "127.0.0.1:0", "--seconds", "0.3"][..],
        &[
            "crowd",
            "--agents",
            "8",
            "--http",
            "127.0.0.1:0",
            "--seconds",
            "0.3",
            "--json",
        ][..],
    ] {
        let out = cli::gestus_ok(args);
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(text.contains("http://127.0.0.1:"), "{args:?}: {text}");
    }
    let out = cli::gestus(&["serve"]);
    assert_eq!(out.status.code(), Some(2), "neither --listen nor --http");
    let out = cli::gestus(&[
        "serve",
        "--http",
        "127.0.0.1:0",
        "--three-dir",
        "/nonexistent",
        "--seconds",
        "0",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        cli::stderr(&out).contains("three.module.js"),
        "{}",
        cli::stderr(&out)
    );
}

#[test]
fn the_page_the_ci_and_the_readme_name_the_same_three_release() {
    let release = DEFAULT_THREE_URL.rsplit('@').next().unwrap();
    assert!(
        release.split('.').all(|n| n.parse::<u32>().is_ok()),
        "{release}"
    );
    let read =
        |f: &str| std::fs::read_to_string(format!("{}/{f}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    assert!(
        read(".ci/run").contains(&format!("three@{release}")),
        ".ci/run installs another three"
    );
    assert!(read("README.md").contains(&format!("npm install three@{release}")));
    assert!(read("README.md").contains(DEFAULT_THREE_URL));
}

#[test]
fn websocket_clients_meet_the_same_token_and_idle_rules() {
    let cfg = ServerConfig {
        token: Some(gestus::server::Token::new("s3cret").unwrap()),
        limits: Limits {
            idle_client_s: 0.5,
            ..Limits::default()
        },
        ..fast_config()
    };
    let server = Server::start_with_viewer(
        None,
        "127.0.0.1:0",
        Three::default(),
        cfg,
        Assets::builtin(),
    )
    .expect("server starts");
    let addr = server.http_addr().unwrap();
    // Without the token: one warning, then the close.
    let mut c = Client::ws(addr);
    assert_eq!(c.info_until("welcome")["token"], true);
    c.send(json!({"op": "subscribe", "character": "anna", "frames": "binary"}));
    let (t, payload) = c.recv().expect("a warning");
    assert_eq!(t, protocol::TYPE_FEEDBACK);
    assert!(String::from_utf8(payload)
        .unwrap()
        .contains("hello with the token"));
    assert!(c.recv().is_none(), "closed");
    // With it, as the page sends it: served; then, idle, closed with a warning.
    let mut c = Client::ws(addr);
    c.info_until("welcome");
    c.send(json!({"op": "hello", "feedback": "json", "token": "s3cret"}));
    c.send(json!({"op": "ping", "token": 1}));
    assert_eq!(c.info_until("pong")["token"], 1);
    let w = c.feedback_until("connection").pop().unwrap();
    assert!(w["text"].as_str().unwrap().contains("idle"), "{w}");
    assert!(c.recv().is_none(), "closed");
    server.shutdown();
}
