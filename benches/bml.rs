//! Parse + schedule speed of a typical 10-behaviour block, of the same block in Greta's
//! dialect (element names compared without case), and of a ~20 KB stress block.

use criterion::{criterion_group, criterion_main, Criterion};

#[path = "support/bench.rs"]
mod bench;
#[path = "support/tail.rs"]
mod tail;
use bench::timed;
use gestus::bml::{parse, schedule, DefaultTiming, ScheduleConfig};
use std::hint::black_box;

const NS: &str = "xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\"";

/// A co-speech block: one speech with markers, gestures and heads on them, gaze, a constraint.
fn small_block() -> String {
    format!(
        r#"<bml {NS} id="bml1">
  <speech id="s1"><text>Hello <sync id="m1"/> and welcome to <sync id="m2"/> our little <sync id="m3"/> demo.</text></speech>
  <gesture id="g1" lexeme="BEAT" mode="RIGHT_HAND" stroke="s1:m1"/>
  <gesture id="g2" lexeme="DEICTIC" mode="LEFT_HAND" stroke="s1:m2"/>
  <gesture id="g3" lexeme="BEAT" start="g2:end" repetition="2"/>
  <head id="h1" lexeme="NOD" stroke="s1:m1"/>
  <head id="h2" lexeme="SHAKE" start="s1:m3+0.2"/>
  <gaze id="z1" target="listener" influence="HEAD" start="0" end="s1:end"/>
  <faceLexeme id="f1" lexeme="SMILE" start="s1:m2" end="s1:end"/>
  <posture id="p1" start="0"><stance type="STANDING"/></posture>
  <wait id="w1" start="s1:end" end="s1:end+0.5"/>
  <constraint><after ref="g1:end"><sync ref="g2:start"/></after></constraint>
</bml>"#
    )
}

/// The co-speech block as a Greta file writes it: no namespace, names in any case.
fn greta_block() -> String {
    small_block()
        .replace(&format!("<bml {NS} "), "<bml composition=\"blend\" ")
        .replace("<gesture ", "<Gesture ")
        .replace("<head ", "<HEAD ")
        .replace("<speech ", "<Speech ")
        .replace("</speech>", "</Speech>")
        .replace("</gesture>", "</Gesture>")
        .replace("</head>", "</HEAD>")
}

/// A long monologue: 210 markers in one speech and 210 behaviours timed on them, with
/// chains and constraints between them (about 20 KB).
fn stress_block() -> String {
    let markers = 210;
    let mut text = String::new();
    for i in 0..markers {
        text.push_str(&format!("and then word{i} goes on <sync id=\"m{i}\"/> "));
    }
    let mut body = format!("<speech id=\"s1\"><text>{text}</text></speech>\n");
    for i in 0..markers {
        let el = match i % 4 {
            0 => format!("<gesture id=\"b{i}\" lexeme=\"BEAT\" stroke=\"s1:m{i}\"/>"),
            1 => format!("<head id=\"b{i}\" lexeme=\"NOD\" stroke=\"s1:m{i}\"/>"),
            2 => format!("<gaze id=\"b{i}\" target=\"t\" start=\"b{}:end\"/>", i - 1),
            _ => format!("<faceLexeme id=\"b{i}\" lexeme=\"SMILE\" start=\"s1:m{i}\"/>"),
        };
        body.push_str(&el);
        body.push('\n');
        if i % 10 == 5 {
            body.push_str(&format!("<constraint><before ref=\"s1:m{}\"><sync ref=\"b{i}:end\"/></before></constraint>\n", i + 3));
        }
    }
    let block = format!("<bml {NS} id=\"bml1\">\n{body}</bml>");
    assert!(
        block.len() >= 20_000,
        "stress block is {} bytes",
        block.len()
    );
    block
}

fn bench(c: &mut Criterion) {
    let cfg = ScheduleConfig::default();
    let mut group = c.benchmark_group("bml_parse_schedule");
    for (name, text, behaviours) in [
        ("small_block", small_block(), 10),
        ("greta_block", greta_block(), 10),
        ("stress_block", stress_block(), 211),
    ] {
        let doc = parse(&text, name).unwrap();
        let s = schedule(&doc, &DefaultTiming, &cfg);
        assert_eq!(s.behaviours.len(), behaviours, "{name}: {:?}", s.feedback);
        timed(&mut group, "bml_parse_schedule", name, || {
            let doc = parse(black_box(&text), name).unwrap();
            schedule(&doc, &DefaultTiming, &cfg)
        });
    }
    group.finish();
}

/// The binary's allocator, so that what allocates is timed as `gestus` runs it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, bench);
criterion_main!(benches);
