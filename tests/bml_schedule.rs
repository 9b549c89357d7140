//! The BML front end seen from outside: parsing, dialects, the sync solver, warnings and
//! the schedule JSON.

use gestus::bml::{
    parse, schedule, BehaviourKind, BlockStatus, Composition, DefaultTiming, FeedbackKind,
    HandMode, Schedule, ScheduleConfig, WarningType,
};

const NS: &str = "xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\"";

fn run(text: &str) -> Schedule {
    run_at(text, ScheduleConfig::default())
}

fn run_at(text: &str, cfg: ScheduleConfig) -> Schedule {
    let doc = parse(text, "test").unwrap_or_else(|e| panic!("{e}"));
    schedule(&doc, &DefaultTiming, &cfg)
}

fn bml(body: &str) -> String {
    format!("<bml {NS} id=\"bml1\">\n{body}\n</bml>")
}

fn t(s: &Schedule, beh: &str, sync: &str) -> f64 {
    s.behaviours
        .iter()
        .find(|b| b.id == beh)
        .unwrap_or_else(|| panic!("{beh} not scheduled: {:?}", s.feedback))
        .sync(sync)
        .unwrap_or_else(|| panic!("{beh} has no {sync}"))
}

fn warnings(s: &Schedule, ty: WarningType) -> Vec<&gestus::bml::Feedback> {
    s.feedback
        .iter()
        .filter(|f| f.warning == Some(ty))
        .collect()
}

#[test]
fn core_elements_parse_into_typed_behaviours() {
    let text = bml(
        r#"<gesture id="g" lexeme="BEAT" mode="LEFT_HAND" repetition="2" target="box"/>
<pointing id="p" target="box" mode="BOTH_HANDS"/>
<head id="h" lexeme="NOD" amount="0.7" repetition="3"/>
<headDirectionShift id="hd" target="person"/>
<gaze id="gz" target="box" influence="WAIST" offsetAngle="10" offsetDirection="LEFT"/>
<gazeShift id="gs" target="box" influence="EYES"/>
<posture id="po"><stance type="STANDING"/><pose part="LEFT_ARM" lexeme="ARMS_CROSSED"/></posture>
<postureShift id="ps"><stance type="SITTING"/></postureShift>
<locomotion id="lo" target="door" manner="WALK"/>
<faceLexeme id="fl" lexeme="SMILE" amount="0.5"/>
<faceFacs id="ff" au="12" side="LEFT"/>
<faceShift id="fs" lexeme="FROWN"/>
<speech id="s"><text>Hello <sync id="m1"/> world</text></speech>
<wait id="w"/>"#,
    );
    let doc = parse(&text, "t").unwrap();
    let b = &doc.blocks[0];
    let names: Vec<_> = b.behaviours.iter().map(|b| b.kind.element_name()).collect();
    assert_eq!(
        names,
        [
            "gesture",
            "pointing",
            "head",
            "headDirectionShift",
            "gaze",
            "gazeShift",
            "posture",
            "postureShift",
            "locomotion",
            "faceLexeme",
            "faceFacs",
            "faceShift",
            "speech",
            "wait"
        ]
    );
    match &b.behaviours[0].kind {
        BehaviourKind::Gesture(g) => {
            assert_eq!(
                (g.lexeme.as_str(), g.mode, g.repetition),
                ("BEAT", Some(HandMode::LeftHand), 2)
            );
            assert_eq!(g.target.as_deref(), Some("box"));
        }
        k => panic!("{k:?}"),
    }
    match &b.behaviours[2].kind {
        BehaviourKind::Head(h) => assert_eq!((h.amount, h.repetition), (0.7, 3.0)),
        k => panic!("{k:?}"),
    }
    match &b.behaviours[6].kind {
        BehaviourKind::Posture(p) => assert_eq!(
            p.poses,
            [("LEFT_ARM".to_string(), "ARMS_CROSSED".to_string())]
        ),
        k => panic!("{k:?}"),
    }
    match &b.behaviours[12].kind {
        BehaviourKind::Speech(s) => {
            assert_eq!(s.text, "Hello world");
            assert_eq!(s.markers[0].id, "m1");
        }
        k => panic!("{k:?}"),
    }
    // Every kind is scheduled; whether it moves the body is the planner's to say
    // (tests/behaviours.rs), not the parser's.
    assert_eq!(
        b.warnings
            .iter()
            .filter(|w| w.warning == Some(WarningType::BehaviorTypeNotSupported))
            .count(),
        0
    );
    let s = schedule(&doc, &DefaultTiming, &ScheduleConfig::default());
    assert_eq!(s.behaviours.len(), 14);
    for beh in &s.behaviours {
        let kind = &b.behaviours.iter().find(|x| x.id == beh.id).unwrap().kind;
        let names: Vec<_> = beh.syncs().map(|(n, _)| n).collect();
        if !matches!(kind, BehaviourKind::Speech(_)) {
            assert_eq!(names, kind.sync_names(), "{}", beh.id);
        }
    }
    assert_eq!(t(&s, "s", "start"), 0.0);
    assert!(t(&s, "s", "m1") > 0.0 && t(&s, "s", "m1") < t(&s, "s", "end"));
}

#[test]
fn unknown_attributes_and_elements_warn_with_their_position() {
    let text = format!(
        "<bml {NS} xmlns:x=\"urn:x\" id=\"bml1\">\n  <head id=\"h\" lexeme=\"NOD\" x:speed=\"2\"/>\n  <x:dance id=\"d\"/>\n  <frobnicate id=\"f\"/>\n</bml>"
    );
    let s = run(&text);
    let attr = &warnings(&s, WarningType::CustomAttributeNotSupported)[0];
    assert_eq!(
        (attr.id.as_str(), attr.line, attr.column),
        ("bml1:h", Some(2), Some(29))
    );
    let custom = &warnings(&s, WarningType::CustomBehaviourNotSupported)[0];
    assert_eq!((custom.line, custom.column), (Some(3), Some(3)));
    assert_eq!(warnings(&s, WarningType::ParsingFailure)[0].line, Some(4));
    assert_eq!(s.behaviours.len(), 1);
}

#[test]
fn references_resolve_in_any_order_with_offsets() {
    let s = run(&bml(r#"<head id="a" lexeme="NOD" start="b:end+0.5"/>
<head id="b" lexeme="NOD" start="c:start-1"/>
<head id="c" lexeme="NOD" start="3"/>"#));
    assert!((t(&s, "b", "start") - 2.0).abs() < 1e-9);
    assert!((t(&s, "a", "start") - (t(&s, "b", "end") + 0.5)).abs() < 1e-9);
}

#[test]
fn a_sync_id_with_a_minus_is_not_read_as_another_with_an_offset() {
    let speech =
        r#"<speech id="s1"><text>one <sync id="w"/> two <sync id="w-1"/> three</text></speech>"#;
    let s = run(&bml(&format!(
        r#"{speech}<gesture id="g1" lexeme="BEAT" stroke="s1:w-1"/>
<head id="h1" lexeme="NOD" start="g1:stroke+1e-1"/>
<head id="h2" lexeme="NOD" start=" g1:stroke + 0.5 "/>"#
    )));
    // Both readings exist: the marker named in full wins, and the user hears of it.
    assert!((t(&s, "g1", "stroke") - t(&s, "s1", "w-1")).abs() < 1e-9);
    let read = warnings(&s, WarningType::ParsingFailure);
    assert!(
        read.len() == 1 && read[0].id == "bml1:g1" && read[0].line == Some(2),
        "{read:?}"
    );
    // An offset is a trailing signed number, exponents and spaces around the sign too.
    assert!((t(&s, "h1", "start") - (t(&s, "g1", "stroke") + 0.1)).abs() < 1e-9);
    assert!((t(&s, "h2", "start") - (t(&s, "g1", "stroke") + 0.5)).abs() < 1e-9);
    assert_eq!(s.behaviours.len(), 4, "{:?}", s.feedback);
    // Without a marker `w-1`, `w-1` is `w` minus 1 s, as BML 1.0 reads it, silently.
    let s = run(&bml(
        r#"<speech id="s1"><text>one two three <sync id="w"/> four</text></speech>
<gesture id="g1" lexeme="BEAT" stroke="s1:w-1"/>"#,
    ));
    assert!((t(&s, "g1", "stroke") - (t(&s, "s1", "w") - 1.0)).abs() < 1e-9);
    assert!(warnings(&s, WarningType::ParsingFailure).is_empty());
}

#[test]
fn stretching_between_two_fixed_points_keeps_phase_order_and_proportions() {
    let s = run(&bml(r#"<gesture id="g" lexeme="BEAT" start="1" end="5"/>"#));
    let b = &s.behaviours[0];
    assert_eq!((b.start(), b.end()), (1.0, 5.0));
    assert!(b.times.windows(2).all(|w| w[0] <= w[1]));
    // An unconstrained gesture takes its Fitts' law duration; stretching scales every phase.
    let free = run(&bml(r#"<gesture id="g" lexeme="BEAT"/>"#));
    let f = &free.behaviours[0];
    let scale = 4.0 / f.end();
    for (x, y) in b.times.iter().zip(&f.times) {
        assert!((x - (1.0 + y * scale)).abs() < 1e-9);
    }
}

#[test]
fn contradictory_cycles_drop_a_behaviour_consistent_cycles_play() {
    let s = run(&bml(r#"<head id="a" lexeme="NOD" start="b:start+1"/>
<head id="b" lexeme="NOD" start="a:start+1"/>
<head id="c" lexeme="NOD"/>"#));
    // b closes a contradictory cycle; a then hangs on a dropped behaviour. c still plays.
    let ids: Vec<_> = s.behaviours.iter().map(|b| b.id.as_str()).collect();
    assert_eq!(ids, ["c"]);
    let warned: Vec<_> = warnings(&s, WarningType::ImpossibleToSchedule)
        .iter()
        .map(|w| w.id.clone())
        .collect();
    assert_eq!(warned, ["bml1:b", "bml1:a"]);
    let s = run(&bml(r#"<head id="a" lexeme="NOD" start="b:start"/>
<head id="b" lexeme="NOD" start="a:start"/>"#));
    assert_eq!(s.behaviours.len(), 2);
    assert_eq!(t(&s, "a", "start"), t(&s, "b", "start"));
}

#[test]
fn missing_targets_and_bad_numbers_warn_and_drop_only_that_behaviour() {
    let s = run(&bml(r#"<head id="a" lexeme="NOD" start="ghost:end"/>
<head id="b" lexeme="NOD" start="NaN"/>
<head id="c" lexeme="NOD" start="1e999"/>
<head id="d" lexeme="NOD" start="c:nosuch"/>
<head id="e" lexeme="NOD"/>"#));
    let ids: Vec<_> = s.behaviours.iter().map(|b| b.id.as_str()).collect();
    assert_eq!(ids, ["e"]);
    let missing = warnings(&s, WarningType::NoSuchTarget);
    assert!(missing
        .iter()
        .any(|w| w.id == "bml1:a" && w.line == Some(2)));
    // d refers to c, which could not be created.
    assert!(s.feedback.iter().any(|w| w.id == "bml1:d"));
    assert_eq!(warnings(&s, WarningType::ParsingFailure).len(), 2);
}

#[test]
fn negative_times_are_clamped_with_a_warning_and_what_ends_before_its_block_is_dropped() {
    let s = run(&bml(
        r#"<gesture id="g1" lexeme="BEAT" start="-1" end="-0.5"/>
<gesture id="g2" lexeme="BEAT" start="-1" end="0"/>
<head id="h1" lexeme="NOD" start="-1" end="2"/>
<head id="h2" lexeme="NOD"/>"#,
    ));
    // Nothing of g1 or g2 lies after block start: dropped, not played as nothing.
    let ids: Vec<_> = s.behaviours.iter().map(|b| b.id.as_str()).collect();
    assert_eq!(ids, ["h1", "h2"]);
    let late = warnings(&s, WarningType::ImpossibleToSchedule);
    let about = |id: &str| late.iter().find(|w| w.id == id).copied();
    for id in ["bml1:g1", "bml1:g2"] {
        let w = about(id).unwrap_or_else(|| panic!("{id}: {late:?}"));
        assert!(w.text.as_deref().unwrap().contains("dropped"), "{w:?}");
    }
    // h1 keeps what lies in its block, and says where its start went.
    assert_eq!((t(&s, "h1", "start"), t(&s, "h1", "end")), (0.0, 2.0));
    let h1 = about("bml1:h1").unwrap_or_else(|| panic!("{late:?}"));
    assert!(h1.text.as_deref().unwrap().contains("clamped"), "{h1:?}");
    assert_eq!((h1.line, h1.column), (Some(4), Some(28)));
}

#[test]
fn required_failure_fails_the_block_optional_failure_does_not() {
    let s = run(&bml(
        r#"<required><head id="a" lexeme="NOD" start="2" end="1"/></required>
<head id="b" lexeme="NOD"/>"#,
    ));
    assert_eq!(s.blocks[0].status, BlockStatus::Failed);
    assert!(s.behaviours.is_empty());
    assert!(!s
        .feedback
        .iter()
        .any(|f| f.kind == FeedbackKind::BlockProgress));
    let s = run(&bml(r#"<head id="a" lexeme="NOD" start="2" end="1"/>
<head id="b" lexeme="NOD"/>"#));
    assert_eq!(s.blocks[0].status, BlockStatus::Ok);
    assert_eq!(s.behaviours.len(), 1);
    // A required constraint that cannot hold fails the block too.
    let s = run(&bml(
        r#"<head id="a" lexeme="NOD" start="1"/><head id="b" lexeme="NOD" start="2"/>
<required><constraint><synchronize><sync ref="a:start"/><sync ref="b:start"/></synchronize></constraint></required>"#,
    ));
    assert_eq!(s.blocks[0].status, BlockStatus::Failed);
}

#[test]
fn before_and_after_are_inequalities() {
    // Already satisfied: nothing moves.
    let s = run(&bml(
        r#"<head id="a" lexeme="NOD" start="5"/><head id="b" lexeme="NOD" start="1"/>
<constraint><before ref="a:start"><sync ref="b:end"/></before></constraint>"#,
    ));
    assert_eq!(t(&s, "b", "start"), 1.0);
    // Violated: tightened to equality.
    let s = run(&bml(
        r#"<head id="a" lexeme="NOD" start="5"/><head id="b" lexeme="NOD"/>
<constraint><after ref="a:end"><sync ref="b:start"/></after></constraint>"#,
    ));
    assert!(t(&s, "b", "start") >= t(&s, "a", "end") - 1e-9);
    // Impossible: both ends fixed.
    let s = run(&bml(
        r#"<head id="a" lexeme="NOD" start="5"/><head id="b" lexeme="NOD" start="1"/>
<constraint><after ref="a:start"><sync ref="b:start"/></after></constraint>"#,
    ));
    assert_eq!(s.behaviours.len(), 1);
    assert_eq!(warnings(&s, WarningType::ImpossibleToSchedule).len(), 1);
}

#[test]
fn speech_rate_sets_speech_timing_and_explicit_marker_times_win() {
    let text = bml(
        r#"<speech id="s"><text>one two three <sync id="m"/> four five six</text></speech>
<gesture id="g" lexeme="BEAT" stroke="s:m"/>"#,
    );
    let slow = run_at(
        &text,
        ScheduleConfig {
            speech_words_per_minute: 100.0,
            ..ScheduleConfig::default()
        },
    );
    let fast = run_at(
        &text,
        ScheduleConfig {
            speech_words_per_minute: 200.0,
            ..ScheduleConfig::default()
        },
    );
    let (ms, mf) = (
        t(&slow, "s", "m") - t(&slow, "s", "start"),
        t(&fast, "s", "m") - t(&fast, "s", "start"),
    );
    assert!((ms - 2.0 * mf).abs() < 1e-9 && ms > 0.0);
    assert!((t(&slow, "g", "stroke") - t(&slow, "s", "m")).abs() < 1e-9);
    let timed = run(&bml(
        r#"<speech id="s"><text>one two <sync id="m" time="3"/> three</text></speech>"#,
    ));
    assert_eq!(t(&timed, "s", "m") - t(&timed, "s", "start"), 3.0);
    // Feedback carries marker times for a host TTS.
    assert!(timed
        .feedback
        .iter()
        .any(|f| f.id == "bml1:s:m" && f.time == Some(t(&timed, "s", "m"))));
}

#[test]
fn greta_dialect_markers_blend_and_torso() {
    let text = r#"<bml xmlns="http://www.mindmakers.org/projects/BML" id="g1" composition="blend" character="Greta">
<speech xmlns="" id="s1" start="0.5"><tm id="tm1"/> Hello there <tm id="tm2"/> friend</speech>
<gesture id="b" lexeme="Beat_Pos_B_Social" stroke="s1:tm2">
 <description priority="1" type="gretabml"><reference>beat=Beat_Pos_B_Social</reference><intensity>0.8</intensity>
 <SPC.value>0.4</SPC.value><TMP.value>-0.7</TMP.value><PWR.value>2.5</PWR.value></description></gesture>
<greta:torso xmlns:greta="VIBNameSpace" id="t" lexeme="Lean" start="1" end="2"/>
</bml>"#;
    let doc = parse(text, "g").unwrap();
    let b = &doc.blocks[0];
    assert_eq!(
        (b.composition, b.character.as_deref()),
        (Composition::Merge, Some("Greta"))
    );
    let g = &b.behaviours[1];
    assert_eq!(
        (g.expressivity.spc, g.expressivity.tmp, g.expressivity.pwr),
        (0.4, -0.7, 1.0)
    );
    assert_eq!(
        (g.intensity, g.reference.as_deref()),
        (0.8, Some("beat=Beat_Pos_B_Social"))
    );
    assert!(b
        .warnings
        .iter()
        .any(|w| w.text.as_deref().unwrap_or("").contains("clamped")));
    assert!(matches!(b.behaviours[2].kind, BehaviourKind::Torso(_)));
    let s = schedule(&doc, &DefaultTiming, &ScheduleConfig::default());
    assert_eq!(t(&s, "s1", "tm1"), 0.5);
    assert!((t(&s, "b", "stroke") - t(&s, "s1", "tm2")).abs() < 1e-9);
    assert_eq!(s.behaviours[2].kind.element_name(), "torso");
}

#[test]
fn smartbody_act_type_stroke_start_and_ssml_marks() {
    let text = r#"<act><bml id="sb"><speech id="sp"><text>Hi <mark name="T0"/> there <mark name="T1"/> you</text></speech>
<head id="h" type="NOD" stroke_start="sp:T1"/>
<gesture id="g" lexeme="BEAT" stroke="sp:T0"/></bml></act>"#;
    let s = run(text);
    assert!((t(&s, "h", "strokeStart") - t(&s, "sp", "T1")).abs() < 1e-9);
    assert!((t(&s, "g", "stroke") - t(&s, "sp", "T0")).abs() < 1e-9);
    assert!(t(&s, "sp", "T1") > t(&s, "sp", "T0"));
}

#[test]
fn blocks_of_a_file_play_in_sequence() {
    let text = format!(
        "<wrapper><bml {NS} id=\"a\"><head id=\"h\" lexeme=\"NOD\" start=\"1\"/></bml>\
         <bml {NS} id=\"b\" composition=\"MERGE\"><head id=\"h\" lexeme=\"NOD\"/></bml></wrapper>"
    );
    let s = run(&text);
    let (a, b) = (s.block("a").unwrap(), s.block("b").unwrap());
    assert_eq!(a.start, 0.0);
    assert_eq!(b.start, a.end);
    assert_eq!(s.behaviour("b", "h").unwrap().start(), b.start);
}

#[test]
fn feedback_reports_every_sync_point_once_in_time_order() {
    let s = run(&bml(
        r#"<speech id="s"><text>a b <sync id="m"/> c</text></speech><head id="h" lexeme="NOD" start="s:m"/>
<head id="bad" lexeme="NOD" start="2" end="1"/>"#,
    ));
    let progress: Vec<_> = s
        .feedback
        .iter()
        .filter(|f| f.kind == FeedbackKind::SyncPointProgress)
        .collect();
    let expected: usize = s.behaviours.iter().map(|b| b.times.len()).sum();
    assert_eq!(progress.len(), expected);
    let mut ids: Vec<_> = progress.iter().map(|f| f.id.clone()).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), expected);
    let times: Vec<f64> = s
        .feedback
        .iter()
        .filter(|f| f.kind != FeedbackKind::Warning && f.kind != FeedbackKind::Prediction)
        .filter_map(|f| f.time)
        .collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]));
    let starts = s.feedback.iter().filter(|f| f.id == "bml1:start").count();
    let ends = s.feedback.iter().filter(|f| f.id == "bml1:end").count();
    assert_eq!((starts, ends), (1, 1));
    assert_eq!(
        s.feedback
            .iter()
            .filter(|f| f.kind == FeedbackKind::Prediction)
            .count(),
        1
    );
}

#[test]
fn schedule_json_matches_the_interface() {
    let s = run(&bml(
        r#"<head id="h1" lexeme="NOD" start="4"/><speech id="sp"><text>x <sync id="s1"/> y</text></speech>"#,
    ));
    let v = serde_json::to_value(&s).unwrap();
    let block = &v["blocks"][0];
    assert_eq!(
        (block["id"].as_str(), block["status"].as_str()),
        (Some("bml1"), Some("ok"))
    );
    assert!(block["start"].is_f64() && block["end"].is_f64());
    let h = &v["behaviours"][0];
    assert_eq!(
        (h["block"].as_str(), h["id"].as_str(), h["type"].as_str()),
        (Some("bml1"), Some("h1"), Some("head"))
    );
    let keys: Vec<_> = h["syncs"].as_object().unwrap().keys().cloned().collect();
    let mut sorted = keys.clone();
    sorted.sort();
    assert_eq!(
        sorted,
        [
            "end",
            "ready",
            "relax",
            "start",
            "stroke",
            "strokeEnd",
            "strokeStart"
        ]
    );
    assert_eq!(h["syncs"]["start"], 4.0);
    assert!(v["behaviours"][1]["syncs"]["s1"].is_f64());
    for f in v["feedback"].as_array().unwrap() {
        assert!(f["kind"].is_string() && f["id"].is_string());
        if f["kind"] == "syncPointProgress" || f["kind"] == "blockProgress" {
            assert!(f["time"].is_f64());
        }
    }
}

#[test]
fn scheduled_behaviours_carry_where_they_were_written_but_json_does_not() {
    let text = format!(
        "<bml {NS} id=\"a\">\n  <head id=\"h1\" lexeme=\"NOD\"/>\n    <gaze id=\"z1\" target=\"x\"/>\n</bml>\n<bml {NS} id=\"b\"><wait id=\"w\" end=\"1\"/></bml>"
    );
    let s = run(&text);
    let at = |block: &str, id: &str| {
        let p = s.behaviour(block, id).unwrap().pos;
        (p.line, p.column)
    };
    assert_eq!(at("a", "h1"), (2, 3));
    assert_eq!(at("a", "z1"), (3, 5));
    assert_eq!(at("b", "w").0, 5);
    assert_eq!(s.behaviour("a", "z1").unwrap().pos.to_string(), "3:5");
    let v = serde_json::to_value(&s).unwrap();
    for b in v["behaviours"].as_array().unwrap() {
        assert!(b.get("pos").is_none() && b.get("line").is_none(), "{b}");
    }
}

#[test]
fn later_blocks_of_a_document_may_sync_to_the_end_of_earlier_ones() {
    let s = run(&format!(
        r#"<bml {NS} id="one"><head id="h" lexeme="NOD" start="0" end="1"/></bml>
           <bml {NS} id="two">
             <head id="k" lexeme="SHAKE" start="one:h:end+0.4"/>
             <head id="early" lexeme="NOD" start="one:h:start"/>
           </bml>"#
    ));
    let two = s.block("two").unwrap();
    assert!((two.start - 1.0).abs() < 1e-9);
    assert!((s.behaviour("two", "k").unwrap().start() - 1.4).abs() < 1e-9);
    // one:h:start passed before block two began.
    assert!(s.behaviour("two", "early").is_none());
    let w = warnings(&s, WarningType::ImpossibleToSchedule);
    assert!(w.iter().any(|f| f.id == "two:early"), "{w:?}");
}
