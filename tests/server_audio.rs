//! Speech audio over the realizer server (127.0.0.1, ports chosen by the OS, 20× real
//! time): `A` chunks frame by frame, the `visemes` info, an interrupt's cut, and where the
//! speech is synthesized. No test asserts on durations.

use std::sync::Arc;
use std::time::Duration;

use serde_json::{json, Value};

use gestus::realize::Assets;
use gestus::server::protocol;
use gestus::server::Server;
use gestus::voice::Voice;

#[path = "support/espeak.rs"]
mod espeak;
use espeak::espeak;
#[path = "support/client.rs"]
mod client;
use client::{fast_config, Client, NS};
#[path = "support/ramp_voice.rs"]
mod ramp_voice;
use ramp_voice::{ramp, Ramp, RAMP_RATE};

#[test]
fn speech_is_synthesized_in_the_readers_and_streamed_sample_exact() {
    let voice = Arc::new(Ramp::default());
    let mut assets = Assets::builtin();
    assets.schedule.voice = Some(Arc::clone(&voice) as Arc<dyn Voice>);
    let server = Server::start("127.0.0.1:0", fast_config(), assets).expect("server starts");
    let mut c = Client::connect(server.local_addr());
    let fps = c.welcome["fps"].as_f64().unwrap();
    c.send(json!({"op": "hello", "feedback": "json"}));
    c.send(json!({"op": "subscribe", "character": "a", "frames": "binary", "audio": true}));
    let talk = format!(
        r#"<bml xmlns="{NS}" id="t" characterId="a"><speech id="s"><text>One two three four five six.</text></speech></bml>"#
    );
    c.send(json!({"op": "bml", "xml": talk}));
    let (mut chunks, mut span) = (Vec::new(), [None; 2]);
    c.until(|kind, payload| match kind {
        protocol::TYPE_AUDIO => {
            chunks.push(audio_chunk(payload));
            false
        }
        protocol::TYPE_FEEDBACK => {
            let v: Value = serde_json::from_slice(payload).unwrap();
            if v["id"] == "t:s:start" {
                span[0] = v["time"].as_f64();
            }
            if v["id"] == "t:s:end" {
                span[1] = v["time"].as_f64();
            }
            v["id"] == "t:end"
        }
        _ => false,
    });
    c.ping(1);
    // Synthesized once, by the client's reader: never on the frame or control thread.
    let threads = voice.threads.lock().unwrap().clone();
    assert_eq!(threads.len(), 1, "{threads:?}");
    assert!(threads[0].starts_with("gestus-read-"), "{threads:?}");
    // Every sample of the speech, in order, exactly once, at its place on the timeline;
    // silence around it (a sample of slack at its end, where its length is rounded).
    let [first, last] =
        span.map(|t| (t.expect("speech progress") * f64::from(RAMP_RATE)).round() as u32);
    assert!(last - first > RAMP_RATE, "over a second of speech");
    let mut next = first;
    for (h, samples) in &chunks {
        assert_eq!(h.sample_rate, RAMP_RATE);
        let t = f64::from(h.frame) / fps;
        assert_eq!(h.first_sample, (t * f64::from(RAMP_RATE)).round() as u32);
        for (k, &s) in samples.iter().enumerate() {
            let i = h.first_sample + k as u32;
            if i < first || i > last {
                assert_eq!(s, 0, "silence at sample {i}, outside {first}..{last}");
            } else if i + 1 < last {
                assert_eq!(i, next, "no gap or overlap");
                assert_eq!(s, ramp((i - first) as usize), "sample {i}");
                next += 1;
            }
        }
    }
    assert_eq!(next + 1, last, "the speech heard to its end");
    server.shutdown();
}

/// An `A` chunk: header and samples.
fn audio_chunk(payload: &[u8]) -> (protocol::AudioHeader, Vec<i16>) {
    let (head, rest) = payload.split_at(std::mem::size_of::<protocol::AudioHeader>());
    let h: protocol::AudioHeader = bytemuck::pod_read_unaligned(head);
    let samples = rest
        .chunks_exact(2)
        .map(|b| i16::from_le_bytes([b[0], b[1]]))
        .collect::<Vec<_>>();
    assert_eq!(samples.len(), h.samples as usize);
    (h, samples)
}

#[test]
fn audio_streams_the_speech_frame_by_frame_and_an_interrupt_stops_it() {
    let mut assets = Assets::builtin();
    let Some(voice) = espeak() else { return };
    assets.schedule.voice = Some(voice);
    let server = Server::start("127.0.0.1:0", fast_config(), assets).expect("server starts");
    let mut c = Client::connect(server.local_addr());
    let fps = c.welcome["fps"].as_f64().unwrap();
    c.send(json!({"op": "hello", "feedback": "json"}));
    c.send(json!({"op": "subscribe", "character": "a", "audio": true}));
    c.until(|kind, payload| {
        let v: Value = serde_json::from_slice(payload).unwrap();
        kind == protocol::TYPE_INFO && v["kind"] == "subscribed" && v["audio"] == true
    });
    let talk = format!(
        r#"<bml xmlns="{NS}" id="t" characterId="a"><speech id="s"><text>Hello there, this is the voice.</text></speech></bml>"#
    );
    c.send(json!({"op": "bml", "xml": talk}));
    let (mut chunks, mut visemes, mut span) = (Vec::new(), None, (0.0, 0.0));
    c.until(|kind, payload| match kind {
        protocol::TYPE_AUDIO => {
            chunks.push(audio_chunk(payload));
            false
        }
        protocol::TYPE_INFO => {
            let v: Value = serde_json::from_slice(payload).unwrap();
            if v["kind"] == "visemes" {
                visemes = Some(v);
            }
            false
        }
        protocol::TYPE_FEEDBACK => {
            let v: Value = serde_json::from_slice(payload).unwrap();
            if v["id"] == "t:s:start" {
                span.0 = v["time"].as_f64().unwrap();
            }
            if v["id"] == "t:s:end" {
                span.1 = v["time"].as_f64().unwrap();
            }
            v["id"] == "t:end"
        }
        _ => false,
    });
    c.ping(1); // the end frame's chunk comes before the pong
               // Every frame of the speech, in order, its samples joined without gap or overlap.
    let rate = f64::from(chunks[0].0.sample_rate);
    for w in chunks.windows(2) {
        assert_eq!(w[1].0.frame, w[0].0.frame + 1);
        assert_eq!(w[1].0.first_sample, w[0].0.first_sample + w[0].0.samples);
    }
    for (h, _) in &chunks {
        let t = f64::from(h.frame) / fps;
        assert_eq!(h.first_sample, (t * rate).round() as u32);
    }
    let first = f64::from(chunks[0].0.frame) / fps;
    let last = f64::from(chunks.last().unwrap().0.frame + 1) / fps;
    assert!((first - span.0).abs() <= 1.0 / fps, "{first} vs {span:?}");
    assert!((last - span.1).abs() <= 1.0 / fps, "{last} vs {span:?}");
    assert!(chunks
        .iter()
        .any(|(_, s)| s.iter().any(|&x| x.abs() > 1000)));
    let visemes = visemes.expect("a visemes info");
    let track = visemes["visemes"].as_array().unwrap();
    assert!(track.len() > 5 && track.iter().all(|v| v["viseme"].as_u64().unwrap() <= 14));
    let t0 = track[0]["start"].as_f64().unwrap();
    assert!(t0 >= span.0 - 1e-9 && t0 < span.1);

    // A long speech, interrupted: no audio after the interrupt's frame.
    let long = format!(
        r#"<bml xmlns="{NS}" id="u" characterId="a"><speech id="s"><text>{}</text></speech></bml>"#,
        "This speech goes on and on for a good while. ".repeat(8)
    );
    c.send(json!({"op": "bml", "xml": long}));
    let (mut heard, mut end) = (0, 0.0);
    c.until(|kind, payload| {
        if kind == protocol::TYPE_FEEDBACK {
            let v: Value = serde_json::from_slice(payload).unwrap();
            if v["kind"] == "prediction" && v["id"] == "u" {
                end = v["end"].as_f64().unwrap();
            }
        }
        heard += usize::from(kind == protocol::TYPE_AUDIO);
        heard == 10
    });
    // The interrupt takes effect a planning lead ahead, at the time `u:end` reports; no
    // chunk may start at or after it, however long the server runs on.
    c.send(json!({"op": "interrupt", "block": "u", "character": "a"}));
    let (mut after, mut cut) = (Vec::new(), None);
    c.until(|kind, payload| match kind {
        protocol::TYPE_AUDIO => {
            after.push(audio_chunk(payload).0.frame);
            false
        }
        protocol::TYPE_FEEDBACK => {
            let v: Value = serde_json::from_slice(payload).unwrap();
            if v["id"] == "u:end" {
                cut = v["time"].as_f64();
            }
            cut.is_some()
        }
        _ => false,
    });
    std::thread::sleep(Duration::from_millis(300)); // 6 s of server time
    c.send(json!({"op": "ping", "token": 3}));
    c.until(|kind, payload| {
        if kind == protocol::TYPE_AUDIO {
            after.push(audio_chunk(payload).0.frame);
        }
        kind == protocol::TYPE_INFO
            && serde_json::from_slice::<Value>(payload).unwrap()["kind"] == "pong"
    });
    let cut = cut.expect("u:end");
    assert!(cut < end - 2.0, "interrupted mid-speech: {cut} vs {end}");
    let late: Vec<_> = after
        .iter()
        .filter(|&&f| f64::from(f) / fps >= cut - 1e-9)
        .collect();
    assert!(
        late.is_empty(),
        "audio of frames {late:?} after the cut at {cut}"
    );
    server.shutdown();
}
