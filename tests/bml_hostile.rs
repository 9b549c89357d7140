//! Hostile input: malformed, huge, deep, cyclic or nonsensical BML gives an error or a
//! warning, never a panic or a hang; and properties over random blocks.

use gestus::bml::{
    input_limits, parse, schedule, DefaultTiming, FeedbackKind, Schedule, ScheduleConfig, TimeRef,
};
use proptest::prelude::*;

const NS: &str = "xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\"";

fn try_schedule(text: &str) -> Option<Schedule> {
    parse(text, "hostile")
        .ok()
        .map(|d| schedule(&d, &DefaultTiming, &ScheduleConfig::default()))
}

/// Invariants of any schedule: finite, ordered, non-negative sync times; one start and
/// one end per played block; no duplicate progress.
fn check(s: &Schedule) {
    for b in &s.behaviours {
        assert!(
            b.times.iter().all(|t| t.is_finite() && *t >= 0.0),
            "{:?}",
            b.times
        );
        assert!(
            b.times.windows(2).all(|w| w[0] <= w[1]),
            "{} out of order: {:?}",
            b.id,
            b.times
        );
    }
    let progress: Vec<_> = s
        .feedback
        .iter()
        .filter(|f| {
            matches!(
                f.kind,
                FeedbackKind::BlockProgress | FeedbackKind::SyncPointProgress
            )
        })
        .collect();
    let mut ids: Vec<_> = progress.iter().map(|f| f.id.as_str()).collect();
    ids.sort_unstable();
    let n = ids.len();
    ids.dedup();
    assert_eq!(ids.len(), n, "duplicate progress feedback");
    for b in s
        .blocks
        .iter()
        .filter(|b| b.status == gestus::bml::BlockStatus::Ok)
    {
        for sync in ["start", "end"] {
            let id = format!("{}:{sync}", b.id);
            assert_eq!(progress.iter().filter(|f| f.id == id).count(), 1, "{id}");
        }
    }
}

#[test]
fn malformed_documents_are_errors_with_positions() {
    for text in [
        "",
        "   ",
        "<",
        "<bml",
        "<bml id='a'>",
        "<bml id='a'></bml",
        "\u{0}\u{1}",
        "<bml id='a'><head id='h' lexeme='NOD'></bml>",
        "<?xml version='1.0'?><?xml version='1.0'?><bml id='a'/>",
        "<bml id='a' id='b'/>",
        "&amp;",
    ] {
        let e = parse(text, "x.bml").unwrap_err();
        assert!(e.pos.line >= 1 && e.pos.column >= 1, "{text:?}: {e}");
        assert!(e.to_string().starts_with("x.bml:"));
    }
}

#[test]
fn billion_laughs_and_external_entities_are_rejected() {
    let laughs = format!(
        "<?xml version=\"1.0\"?><!DOCTYPE lolz [<!ENTITY lol \"lol\">{}]><bml id=\"a\">&lol9;</bml>",
        (1..10).map(|i| format!("<!ENTITY lol{i} \"{}\">", format!("&lol{};", i - 1).repeat(10))).collect::<String>()
    );
    assert!(parse(&laughs, "x").unwrap_err().message.contains("DTD"));
    let external = "<!DOCTYPE bml SYSTEM \"file:///etc/passwd\"><bml id=\"a\"/>";
    assert!(parse(external, "x").is_err());
}

#[test]
fn long_reference_chains_are_cut_at_the_limit() {
    let n = input_limits::MAX_REFERENCE_CHAIN + 20;
    let mut body = String::from("<head id=\"h0\" lexeme=\"NOD\" start=\"0\"/>");
    for i in 1..n {
        body.push_str(&format!(
            "<head id=\"h{i}\" lexeme=\"NOD\" start=\"h{}:end\"/>",
            i - 1
        ));
    }
    let s = try_schedule(&format!("<bml {NS} id=\"a\">{body}</bml>")).unwrap();
    check(&s);
    assert!(s.behaviours.len() > input_limits::MAX_REFERENCE_CHAIN - 5 && s.behaviours.len() < n);
    assert!(s
        .feedback
        .iter()
        .any(|f| f.text.as_deref().unwrap_or("").contains("chain")));
}

#[test]
fn too_many_behaviours_are_cut_with_a_warning() {
    let body = "<wait id=\"w\"/>".repeat(input_limits::MAX_BEHAVIOURS_PER_BLOCK + 5);
    let doc = parse(&format!("<bml {NS} id=\"a\">{body}</bml>"), "x").unwrap();
    assert_eq!(
        doc.blocks[0].behaviours.len(),
        input_limits::MAX_BEHAVIOURS_PER_BLOCK
    );
    assert!(doc.blocks[0].warnings.iter().any(|w| w
        .text
        .as_deref()
        .unwrap_or("")
        .contains("behaviours")));
}

#[test]
fn huge_and_non_finite_numbers_are_warnings() {
    let s = try_schedule(&format!(
        "<bml {NS} id=\"a\"><head id=\"a\" lexeme=\"NOD\" start=\"1e308\"/><head id=\"b\" lexeme=\"NOD\" repetition=\"1e9\"/>\
         <head id=\"c\" lexeme=\"NOD\" amount=\"inf\"/><head id=\"d\" lexeme=\"NOD\" start=\"999999\"/>\
         <speech id=\"s\"><text>a <sync id=\"m\" time=\"-1\"/> b <sync id=\"m2\" time=\"NaN\"/></text></speech></bml>"
    ))
    .unwrap();
    check(&s);
    let ids: Vec<_> = s.behaviours.iter().map(|b| b.id.as_str()).collect();
    assert_eq!(ids, ["b", "c", "d", "s"]);
    assert!(s.behaviours[0].end() < 1e4, "repetition not limited");
}

#[test]
fn wide_speech_and_many_constraints_stay_fast_enough_to_finish() {
    let words: String = (0..input_limits::MAX_SPEECH_MARKERS)
        .map(|i| format!("w{i} <sync id=\"m{i}\"/> "))
        .collect();
    let mut body = format!("<speech id=\"s\"><text>{words}</text></speech>");
    for i in 0..200 {
        body.push_str(&format!("<head id=\"h{i}\" lexeme=\"NOD\"/><constraint><after ref=\"s:m{}\"><sync ref=\"h{i}:stroke\"/></after></constraint>", i * 7));
    }
    let s = try_schedule(&format!("<bml {NS} id=\"a\">{body}</bml>")).unwrap();
    check(&s);
    assert_eq!(s.behaviours.len(), 201);
}

/// A random time value: absolute, relative to a random behaviour/sync, or garbage.
fn time_value(n: usize) -> impl Strategy<Value = String> {
    let syncs = prop::sample::select(vec![
        "start",
        "ready",
        "stroke",
        "strokeEnd",
        "relax",
        "end",
        "m1",
        "bogus",
    ]);
    prop_oneof![
        (0.0f64..10.0).prop_map(|t| format!("{t:.2}")),
        (-5.0f64..5.0).prop_map(|t| format!("{t:.2}")),
        // A reference may name its own block.
        (0..n + 1, syncs, -3.0f64..3.0, any::<bool>()).prop_map(|(b, s, o, own)| {
            let block = if own { "bml1:" } else { "" };
            format!("{block}b{b}:{s}{o:+.2}")
        }),
        prop::sample::select(vec!["NaN", "inf", "", "x:y:z", "1e400", "b0:"])
            .prop_map(str::to_string),
    ]
}

fn element(i: usize, n: usize) -> impl Strategy<Value = String> {
    let kinds = prop::sample::select(vec![
        ("head", "lexeme=\"NOD\"", ""),
        ("gesture", "lexeme=\"BEAT\"", ""),
        ("gaze", "target=\"x\"", ""),
        ("gazeShift", "target=\"x\"", ""),
        ("faceLexeme", "lexeme=\"SMILE\"", ""),
        ("speech", "", "<text>one two <sync id=\"m1\"/> three</text>"),
        ("wait", "", ""),
    ]);
    let attrs = prop::collection::vec(
        (
            prop::sample::select(vec!["start", "ready", "stroke", "relax", "end"]),
            time_value(n),
        ),
        0..3,
    );
    (kinds, attrs, any::<bool>()).prop_map(move |((name, extra, inner), attrs, required)| {
        let mut seen = Vec::new();
        let timing: String = attrs
            .into_iter()
            .filter(|(a, _)| {
                let fresh = !seen.contains(a);
                seen.push(*a);
                fresh
            })
            .map(|(a, v)| format!(" {a}=\"{v}\""))
            .collect();
        let el = format!("<{name} id=\"b{i}\" {extra}{timing}>{inner}</{name}>");
        if required {
            format!("<required>{el}</required>")
        } else {
            el
        }
    })
}

fn block_text() -> impl Strategy<Value = String> {
    (1usize..8).prop_flat_map(|n| {
        let elements: Vec<_> = (0..n).map(|i| element(i, n)).collect();
        let constraints = prop::collection::vec(
            (prop::sample::select(vec!["synchronize", "before", "after"]), time_value(n), time_value(n)),
            0..3,
        );
        (elements, constraints).prop_map(|(els, cs)| {
            let cs: String = cs
                .into_iter()
                .map(|(k, a, b)| {
                    let r = if k == "synchronize" { String::new() } else { format!(" ref=\"{a}\"") };
                    format!("<constraint><{k}{r}><sync ref=\"{a}\"/><sync ref=\"{b}\"/></{k}></constraint>")
                })
                .collect();
            format!("<bml {NS} id=\"bml1\">{}{cs}</bml>", els.concat())
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Any accepted block schedules with finite, ordered, non-negative sync points and
    /// consistent feedback.
    #[test]
    fn any_accepted_block_schedules_with_ordered_sync_points(text in block_text()) {
        let doc = parse(&text, "prop").expect("generated XML is well-formed");
        let s = schedule(&doc, &DefaultTiming, &ScheduleConfig::default());
        check(&s);
        // Every behaviour is either scheduled or named in a warning (or its block failed).
        let failed = s.blocks.iter().any(|b| b.status == gestus::bml::BlockStatus::Failed);
        for b in &doc.blocks[0].behaviours {
            let scheduled = s.behaviour("bml1", &b.id).is_some();
            let warned = s.feedback.iter().any(|f| f.id == format!("bml1:{}", b.id));
            prop_assert!(scheduled || warned || failed, "{} vanished silently", b.id);
        }
        // Every before/after between scheduled behaviours holds.
        let time_of = |t: &TimeRef| match t {
            TimeRef::Absolute(v) => Some(v.max(0.0)),
            TimeRef::Sync(r) => s.behaviour("bml1", &r.behaviour).and_then(|b| b.sync(&r.sync)).map(|v| v + r.offset),
        };
        if !failed {
            for c in doc.blocks[0].constraints.iter().filter(|c| c.kind != gestus::bml::ConstraintKind::Synchronize) {
                let Some(r) = c.reference.as_ref().and_then(time_of) else { continue };
                for (t, _) in &c.syncs {
                    // Two fixed times are not the schedule's to change (warned, ignored).
                    let fixed = t.behaviour().is_none() && c.reference.as_ref().and_then(TimeRef::behaviour).is_none();
                    let Some(x) = time_of(t).filter(|_| !fixed) else { continue };
                    let ok = if c.kind == gestus::bml::ConstraintKind::Before { x <= r + 1e-6 } else { x >= r - 1e-6 };
                    prop_assert!(ok, "{:?} {t:?} {x} vs ref {r}\n{text}", c.kind);
                }
            }
        }
        // Equalities between scheduled behaviours hold when no offset is negative (a time
        // before block start is clamped to it).
        let clean = doc.blocks[0].behaviours.iter().flat_map(|b| &b.syncs).all(|x| match &x.time {
            TimeRef::Absolute(_) => true,
            TimeRef::Sync(r) => r.offset >= 0.0,
        });
        for b in doc.blocks[0].behaviours.iter().filter(|_| clean) {
            let Some(sb) = s.behaviour("bml1", &b.id) else { continue };
            for spec in &b.syncs {
                let want = match &spec.time {
                    TimeRef::Absolute(t) => Some(t.max(0.0)),
                    TimeRef::Sync(r) if r.offset >= 0.0 => s.behaviour("bml1", &r.behaviour).and_then(|o| o.sync(&r.sync)).map(|t| t + r.offset),
                    _ => None,
                };
                // A behaviour clamped to block start (warned) no longer meets what
                // referred to it.
                let warned = |id: &str| s.feedback.iter().any(|f| f.id == format!("bml1:{id}"));
                let clamped = warned(&b.id) || spec.time.behaviour().is_some_and(warned);
                if let Some(want) = want.filter(|_| !clamped) {
                    let got = sb.sync(&spec.sync).unwrap();
                    prop_assert!((got - want).abs() < 1e-6 || doc.blocks[0].constraints.iter().any(|c| c.kind != gestus::bml::ConstraintKind::Synchronize),
                        "{}:{} = {got}, wanted {want}\n{text}", b.id, spec.sync);
                }
            }
        }
    }

    /// Arbitrary bytes never panic the parser or scheduler.
    #[test]
    fn arbitrary_text_never_panics(text in ".{0,300}") {
        if let Some(s) = try_schedule(&text) { check(&s); }
    }

    /// Mutated valid blocks never panic.
    #[test]
    fn mutated_blocks_never_panic(text in block_text(), cut in 0usize..2000, insert in "[<>/=\":a-z0-9 ]{0,8}") {
        let mut t = text;
        let at = (0..=cut.min(t.len())).rev().find(|&i| t.is_char_boundary(i)).unwrap_or(0);
        t.insert_str(at, &insert);
        if let Some(s) = try_schedule(&t) { check(&s); }
    }

    /// Time references parse or fail, never panic, and accepted ones are finite.
    #[test]
    fn time_refs_are_finite(text in "[-+0-9a-z:.eE]{0,16}") {
        match TimeRef::parse(&text) {
            Ok(TimeRef::Absolute(t)) => prop_assert!(t.is_finite()),
            Ok(TimeRef::Sync(r)) => prop_assert!(r.offset.is_finite()),
            Err(_) => {}
        }
    }
}
