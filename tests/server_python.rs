//! The standard-library Python client (`data/clients/gestus_client.py`) against
//! `gestus serve` on 127.0.0.1 (port chosen by the OS): it submits the demo and sees
//! both blocks start and end, with frames; it reads what gestus reads (stdin, a declared
//! encoding) and says in one line what is wrong. Skipped when `python3` is absent.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Output, Stdio};

use serde_json::Value;

#[path = "support/cli.rs"]
mod cli;

#[test]
fn python_client_submits_the_demo_and_receives_feedback_and_frames() {
    if Command::new("python3").arg("--version").output().is_err() {
        println!("skipped: python3 not found");
        return;
    }
    let (mut server, port) = serve(&["--frame-queue", "8192"]);
    let root = env!("CARGO_MANIFEST_DIR");
    let mut results = Vec::new();
    for (feedback, frames) in [("xml", "bap"), ("json", "binary")] {
        let out = Command::new("python3")
            .arg(format!("{root}/data/clients/gestus_client.py"))
            .arg(format!("{root}/data/bml/demo.xml"))
            .args(["--port", &port, "--feedback", feedback, "--frames", frames])
            .output()
            .unwrap();
        results.push((feedback, out));
    }
    let _ = server.kill();
    let _ = server.wait();
    let demo = std::fs::read_to_string(format!("{root}/data/bml/demo.xml")).unwrap();
    let blocks: Vec<gestus::bml::Id> = gestus::bml::parse(&demo, "demo")
        .unwrap()
        .blocks
        .into_iter()
        .map(|b| b.id)
        .collect();
    for (feedback, out) in results {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
        for block in &blocks {
            let b = &summary["blocks"][block.as_str()];
            let (start, end) = (b["start"].as_f64(), b["end"].as_f64());
            assert!(
                matches!((start, end), (Some(s), Some(e)) if e > s + 1.0),
                "{feedback}: {b}"
            );
        }
        assert_eq!(
            summary["feedback"]["blockProgress"],
            2 * blocks.len(),
            "{feedback}: {summary}"
        );
        assert_eq!(
            summary["warnings"].as_array().unwrap().len(),
            0,
            "{summary}"
        );
        assert_eq!(summary["frame_gaps"], 0, "{summary}");
        let fps = summary["fps"].as_f64().unwrap();
        let frames = summary["frames"].as_f64().unwrap();
        assert!(
            frames >= 10.0 * fps,
            "{feedback}: {frames} frames for a 10 s demo"
        );
        assert!(summary["channels"].as_u64().unwrap() > 20, "{summary}");
    }
}

/// `gestus serve` on 127.0.0.1 with `args`; its port.
fn serve(args: &[&str]) -> (std::process::Child, String) {
    let mut server = Command::new(env!("CARGO_BIN_EXE_gestus"))
        .args([
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--time-scale",
            "20",
            "--seconds",
            "120",
        ])
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .expect("gestus serve starts");
    let mut line = String::new();
    BufReader::new(server.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port = line
        .trim()
        .strip_prefix("listening on 127.0.0.1:")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_owned();
    (server, port)
}

#[test]
fn python_client_presents_the_token_and_says_why_it_was_refused() {
    if Command::new("python3").arg("--version").output().is_err() {
        println!("skipped: python3 not found");
        return;
    }
    let (mut server, port) = serve(&["--token", "s3cret"]);
    let root = env!("CARGO_MANIFEST_DIR");
    let client = |extra: &[&str], env: Option<&str>| {
        let mut c = Command::new("python3");
        c.arg(format!("{root}/data/clients/gestus_client.py"))
            .arg(format!("{root}/data/bml/demo.xml"))
            .args(["--port", &port])
            .args(extra)
            .env_remove("GESTUS_TOKEN");
        if let Some(t) = env {
            c.env("GESTUS_TOKEN", t);
        }
        c.output().unwrap()
    };
    let ok = client(&["--token", "s3cret"], None);
    let from_env = client(&[], Some("s3cret"));
    let none = client(&[], None);
    let wrong = client(&["--token", "guess"], None);
    let _ = server.kill();
    let _ = server.wait();
    for out in [&ok, &from_env] {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
        assert_eq!(
            summary["warnings"].as_array().unwrap().len(),
            0,
            "{summary}"
        );
    }
    assert_eq!(none.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&none.stderr).contains("needs a token"));
    assert_eq!(wrong.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&wrong.stderr).contains("wrong token"),
        "{}",
        String::from_utf8_lossy(&wrong.stderr)
    );
}

#[test]
fn the_load_script_runs_a_small_bounded_load() {
    if Command::new("python3").arg("--version").output().is_err() {
        println!("skipped: python3 not found");
        return;
    }
    let root = env!("CARGO_MANIFEST_DIR");
    let out = Command::new("python3")
        .arg(format!("{root}/tests/load/server_load.py"))
        .args(["--gestus", env!("CARGO_BIN_EXE_gestus")])
        .args(["--clients", "10", "--rate", "4", "--seconds", "2"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    let blocks = summary["blocks"].as_u64().unwrap();
    assert!(blocks >= 40, "{summary}");
    assert_eq!(summary["started"], blocks, "{summary}");
    assert_eq!(summary["not_ended"], 0, "{summary}");
    assert_eq!(summary["refused"], 0, "{summary}");
    assert!(
        summary["start_latency_ms"]["p99"].as_f64().is_some(),
        "{summary}"
    );
}

#[test]
fn python_client_reads_what_gestus_reads_and_says_in_one_line_what_is_wrong() {
    if Command::new("python3").arg("--version").output().is_err() {
        println!("skipped: python3 not found");
        return;
    }
    let dir = cli::temp_dir("python-client-input");
    let latin1 = b"<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>\n<bml xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\" id=\"b1\"><speech id=\"s\"><text>tr\xe8s bien</text></speech></bml>";
    let files: [(&str, &[u8]); 3] = [
        ("latin1.xml", latin1),
        ("unclosed.xml", b"<bml id=\"x\""),
        ("not-utf8.xml", b"<bml id=\"x\">\xe8</bml>"),
    ];
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    let path = |name: &str| dir.join(name).to_string_lossy().into_owned();
    cli::gestus_ok(&["schedule", &path("latin1.xml")]);
    let (mut server, port) = serve(&[]);
    let client = |file: &str, port: &str, stdin: &[u8]| -> Output {
        let mut child = Command::new("python3")
            .arg(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/data/clients/gestus_client.py"
            ))
            .args([file, "--port", port, "--feedback", "json"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        child.stdin.take().unwrap().write_all(stdin).unwrap();
        child.wait_with_output().unwrap()
    };
    let read = [
        client(&path("latin1.xml"), &port, b""),
        client("-", &port, latin1),
    ];
    let failures = [
        (
            client(&path("unclosed.xml"), &port, b""),
            "unclosed.xml:1:12: malformed XML",
        ),
        (
            client(&path("not-utf8.xml"), &port, b""),
            "not-utf8.xml:1:13: byte 0xE8 is not valid utf-8",
        ),
        (
            client(&path("missing.xml"), &port, b""),
            "missing.xml: cannot read",
        ),
        (client("-", &port, b"<bml"), "<stdin>:1:5: malformed XML"),
        (
            client(&path("latin1.xml"), "1", b""),
            "cannot connect to 127.0.0.1:1",
        ),
    ];
    let _ = server.kill();
    let _ = server.wait();
    for out in &read {
        assert!(out.status.success(), "{}", cli::stderr(out));
        let summary: Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
        let b1 = &summary["blocks"]["b1"];
        assert!(b1["start"].is_f64() && b1["end"].is_f64(), "{summary}");
    }
    for (out, expected) in &failures {
        let err = cli::stderr(out);
        assert_eq!(out.status.code(), Some(1), "{expected}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(expected), "{expected}: {err}");
    }
}
