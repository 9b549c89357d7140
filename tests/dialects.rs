//! BML as other realizers' authors write it (fixtures in `tests/fixtures/dialects`, written
//! for these tests in the style of each): each is recognised as its dialect, parses,
//! schedules, and moves the body as its authors meant; what gestus cannot do is warned by
//! name.

use gestus::bml::{
    parse, BehaviourKind, Dialect, Document, Feedback, ScheduledBehaviour, WarningType,
};
use gestus::realize::{realize, Assets, Realization};

fn fixture(name: &str) -> String {
    let path = format!(
        "{}/tests/fixtures/dialects/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn doc(text: &str) -> Document {
    parse(text, "fixture").unwrap_or_else(|e| panic!("{e}"))
}

fn run(text: &str) -> Realization {
    realize(&doc(text), &Assets::builtin(), 25.0).unwrap()
}

fn warnings(r: &Realization, ty: WarningType) -> Vec<Feedback> {
    r.feedback()
        .into_iter()
        .filter(|f| f.warning == Some(ty))
        .collect()
}

fn behaviour<'a>(r: &'a Realization, id: &str) -> &'a ScheduledBehaviour {
    r.schedule
        .behaviours
        .iter()
        .find(|b| b.id == id)
        .unwrap_or_else(|| panic!("{id} not scheduled: {:#?}", r.feedback()))
}

fn sync(r: &Realization, id: &str, name: &str) -> f64 {
    behaviour(r, id)
        .sync(name)
        .unwrap_or_else(|| panic!("{id} has no {name}"))
}

/// Largest distance (metres) joint `joint` moves from its first-frame position between
/// times `from` and `to`.
fn excursion(r: &Realization, joint: &str, from: f64, to: f64) -> f32 {
    let j = Assets::builtin().skeleton.joint(joint).unwrap();
    let rec = &r.recording;
    let rest = rec.world_at(0)[j];
    (0..rec.frames())
        .filter(|&f| (from..=to).contains(&f64::from(rec.time(f))))
        .map(|f| rec.world_at(f)[j].distance(rest))
        .fold(0.0, f32::max)
}

/// How far below its rest height joint `joint` is at time `t` (metres).
fn drop_at(r: &Realization, joint: &str, t: f64) -> f32 {
    let j = Assets::builtin().skeleton.joint(joint).unwrap();
    let rec = &r.recording;
    let f = ((t * f64::from(rec.fps())).round() as usize).min(rec.frames() - 1);
    rec.world_at(0)[j].y - rec.world_at(f)[j].y
}

/// Whether a warning's text contains `part`.
fn says(w: &Feedback, part: &str) -> bool {
    w.text.as_deref().is_some_and(|t| t.contains(part))
}

/// No element of the file went unread.
fn assert_all_elements_known(r: &Realization) {
    let unknown: Vec<_> = warnings(r, WarningType::ParsingFailure)
        .into_iter()
        .filter(|w| says(w, "unknown element"))
        .collect();
    assert!(unknown.is_empty(), "{unknown:#?}");
}

#[test]
fn greta_files_with_and_without_namespace_play_with_names_in_any_case() {
    let text = fixture("greta_namespace.xml");
    assert_eq!(doc(&text).blocks[0].dialect, Dialect::Greta);
    let r = run(&text);
    assert_all_elements_known(&r);
    // <Gesture> and <HEAD> are Greta's gesture and head, timed on the speech's markers.
    assert_eq!(sync(&r, "g1", "start"), sync(&r, "s1", "tm1"));
    assert_eq!(sync(&r, "g1", "end"), sync(&r, "s1", "tm3"));
    assert_eq!(sync(&r, "h1", "start"), sync(&r, "s1", "tm2"));
    // <fld.value> is Greta's <FLD.value>.
    let e = behaviour(&r, "g1").expressivity;
    assert_eq!((e.spc, e.fld, e.pwr), (0.4, 0.25, 0.3));
    let (g0, g1) = (sync(&r, "g1", "start"), sync(&r, "g1", "end"));
    assert!(
        excursion(&r, "r_wrist", g0, g1) > 0.08,
        "the beat moves the right hand"
    );
    let (h0, h1) = (sync(&r, "h1", "start"), sync(&r, "h1", "end"));
    assert!(
        excursion(&r, "l_eyeball_joint", h0, h1) > 0.01,
        "the nod moves the head"
    );

    let plain = fixture("greta_plain.xml");
    assert_eq!(doc(&plain).blocks[0].dialect, Dialect::Greta);
    let r = run(&plain);
    assert_all_elements_known(&r);
    assert!(matches!(behaviour(&r, "h1").kind, BehaviourKind::Head(_)));
    let (g0, g1) = (sync(&r, "g1", "start"), sync(&r, "g1", "end"));
    for wrist in ["l_wrist", "r_wrist"] {
        assert!(
            excursion(&r, wrist, g0, g1) > 0.08,
            "BIG moves both hands: {wrist}"
        );
    }
}

#[test]
fn bml_1_names_are_case_sensitive() {
    let ns = "xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\"";
    let e = parse(&format!("<BML {ns} id=\"a\"/>"), "t").unwrap_err();
    assert!(e.message.contains("case-sensitive"), "{e}");
    let d = doc(&format!(
        "<bml {ns} id=\"a\"><Gesture id=\"g\" lexeme=\"BEAT\"/><gesture id=\"g2\" lexeme=\"BEAT\"/></bml>"
    ));
    assert_eq!(d.blocks[0].behaviours.len(), 1);
    assert!(d
        .all_warnings()
        .any(|w| w.warning == Some(WarningType::ParsingFailure) && says(w, "<Gesture>")));
}

#[test]
fn embr_files_are_read_as_embr() {
    let text = fixture("embr.xml");
    let d = doc(&text);
    let block = &d.blocks[0];
    assert_eq!(block.dialect, Dialect::Embr);
    assert_eq!(block.character.as_deref(), Some("Amber"));
    let r = run(&text);
    assert_all_elements_known(&r);
    // <SPEECH><TEXT> with its <sync> markers, and the gesture's stroke_start on one.
    assert!(sync(&r, "s1", "w1") > 0.0 && sync(&r, "s1", "w2") > sync(&r, "s1", "w1"));
    assert_eq!(sync(&r, "g1", "strokeStart"), sync(&r, "s1", "w1"));
    // stroke="after(g1:stroke_end)": the nod strokes after the beat, which it would not
    // do unconstrained (it would start at 0).
    assert!(sync(&r, "h1", "stroke") >= sync(&r, "g1", "strokeEnd") - 1e-9);
    let free = run(&text.replace(r#" stroke="after(g1:stroke_end)""#, ""));
    assert!(sync(&free, "h1", "stroke") < sync(&free, "g1", "strokeEnd"));
    // <face type intensity> is an EmotionML category at an intensity: a face, which
    // gestus schedules without animating, and says so.
    match &behaviour(&r, "f1").kind {
        BehaviourKind::FaceLexeme(f) => assert_eq!((f.lexeme.as_str(), f.amount), ("happy", 0.8)),
        other => panic!("{other:?}"),
    }
    assert_eq!(sync(&r, "f1", "end"), sync(&r, "s1", "w2"));
    assert!(warnings(&r, WarningType::BehaviorTypeNotSupported)
        .iter()
        .any(|w| w.id == "embr1:f1"));
    // agent, type and intensity are EMBR's own, not custom attributes.
    assert!(warnings(&r, WarningType::CustomAttributeNotSupported).is_empty());
    let (g0, g1) = (sync(&r, "g1", "start"), sync(&r, "g1", "end"));
    assert!(excursion(&r, "r_wrist", g0, g1) > 0.08);
    // A behaviour for another agent plays on the block's, with a warning.
    let other = doc(&text.replace(
        r#"<SPEECH id="s1" agent="Amber">"#,
        r#"<SPEECH id="s1" agent="Bob">"#,
    ));
    assert!(other
        .all_warnings()
        .any(|w| w.id == "embr1:s1" && says(w, "Bob")));
}

#[test]
fn an_unclosed_embr_bound_is_a_parsing_failure_naming_it() {
    let text = fixture("embr.xml").replace(
        r#"stroke="after(g1:stroke_end)""#,
        r#"stroke="after(g1:stroke_end""#,
    );
    let d = doc(&text);
    let w: Vec<_> = d.all_warnings().filter(|w| w.id == "embr1:h1").collect();
    assert!(
        w.len() == 1
            && w[0].warning == Some(WarningType::ParsingFailure)
            && says(w[0], "'after(' is not closed"),
        "{w:?}"
    );
}

#[test]
fn smartbody_custom_behaviours_are_warned_by_name_and_half_a_nod_stays_down() {
    let text = fixture("smartbody.xml");
    assert_eq!(doc(&text).blocks[0].dialect, Dialect::SmartBody);
    let r = run(&text);
    assert_all_elements_known(&r);
    // The speech's `ref` (its voice) is SmartBody's own.
    assert!(warnings(&r, WarningType::CustomAttributeNotSupported).is_empty());
    let custom = warnings(&r, WarningType::CustomBehaviourNotSupported);
    for (id, name) in [("bml1:anim1", "<animation>"), ("bml1:ev1", "<event>")] {
        assert!(
            custom
                .iter()
                .any(|w| w.id == id && says(w, "SmartBody") && says(w, name)),
            "{id}: {custom:#?}"
        );
    }
    let ids: Vec<&str> = r
        .schedule
        .behaviours
        .iter()
        .map(|b| b.id.as_str())
        .collect();
    assert_eq!(ids, ["sp1", "nod1", "g1"]);
    assert_eq!(sync(&r, "g1", "strokeStart"), sync(&r, "sp1", "T2"));
    // Half a nod: the head goes down and stays down until it relaxes; a whole nod is
    // back up by then.
    let between = |r: &Realization| (sync(r, "nod1", "strokeEnd") + sync(r, "nod1", "relax")) / 2.0;
    let half = drop_at(&r, "l_eyeball_joint", between(&r));
    let whole = run(&text.replace(r#"repeats="0.5""#, r#"repeats="1""#));
    let full = drop_at(&whole, "l_eyeball_joint", between(&whole));
    assert!(half > 0.01, "half a nod holds the head down: {half}");
    assert!(
        full < 0.3 * half,
        "a whole nod comes back up: {full} vs {half}"
    );
    // A behaviour timed on a custom one is told why it cannot be scheduled.
    let tied = run(&text.replace(
        r#"<gesture id="g1" lexeme="POINT" stroke_start="sp1:T2" stroke="sp1:T3"/>"#,
        r#"<gesture id="g1" lexeme="POINT" start="anim1:end"/>"#,
    ));
    assert!(tied
        .feedback()
        .iter()
        .any(|w| w.id == "bml1:g1" && says(w, "anim1") && says(w, "could not be created")));
}

#[test]
fn asap_realizer_extensions_are_named_and_core_extensions_are_core() {
    let text = fixture("asap.xml");
    assert_eq!(doc(&text).blocks[0].dialect, Dialect::Bml1);
    let r = run(&text);
    assert_all_elements_known(&r);
    let custom = warnings(&r, WarningType::CustomBehaviourNotSupported);
    for (id, name) in [
        ("bml1:kf1", "<bmlt:keyframe>"),
        ("bml1:pa1", "<bmlt:procanimation>"),
    ] {
        assert!(
            custom
                .iter()
                .any(|w| w.id == id && says(w, "AsapRealizer") && says(w, name)),
            "{id}: {custom:#?}"
        );
    }
    let attrs = warnings(&r, WarningType::CustomAttributeNotSupported);
    for name in ["bmla:chunkAfter", "bmla:priority"] {
        assert!(
            attrs
                .iter()
                .any(|w| says(w, "AsapRealizer") && says(w, name)),
            "{name}: {attrs:#?}"
        );
    }
    // The core extensions' faceFacs is core: scheduled, not animated (a face), not custom.
    match &behaviour(&r, "ff1").kind {
        BehaviourKind::FaceFacs { au, amount, .. } => assert_eq!((*au, *amount), (12, 0.6)),
        other => panic!("{other:?}"),
    }
    assert!(!custom.iter().any(|w| w.id == "bml1:ff1"));
    assert!(warnings(&r, WarningType::BehaviorTypeNotSupported)
        .iter()
        .any(|w| w.id == "bml1:ff1"));
    let ids: Vec<&str> = r
        .schedule
        .behaviours
        .iter()
        .map(|b| b.id.as_str())
        .collect();
    assert_eq!(ids, ["s1", "g1", "h1", "ff1"]);
    assert_eq!(sync(&r, "g1", "stroke"), sync(&r, "s1", "s1s"));
    let (g0, g1) = (sync(&r, "g1", "start"), sync(&r, "g1", "end"));
    assert!(excursion(&r, "r_wrist", g0, g1) > 0.05);
    // An unknown name in the core extensions is an unknown core element, and their
    // attributes are core attributes.
    let ext = "xmlns:ext=\"http://www.bml-initiative.org/bml/coreextensions-1.0\"";
    let d = doc(&format!(
        "<bml xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\" {ext} id=\"b\">\
         <ext:frobnicate id=\"x\"/><head id=\"h\" lexeme=\"NOD\" ext:start=\"1.5\"/></bml>"
    ));
    let w: Vec<_> = d.all_warnings().collect();
    assert!(w
        .iter()
        .any(|w| w.warning == Some(WarningType::ParsingFailure) && says(w, "frobnicate")));
    assert!(!w.iter().any(
        |w| w.warning == Some(WarningType::CustomBehaviourNotSupported)
            || w.warning == Some(WarningType::CustomAttributeNotSupported)
    ));
    assert_eq!(d.blocks[0].behaviours[0].syncs[0].sync, "start");
}

#[test]
fn files_of_the_field_keep_their_dialect() {
    // Greta's own files are never taken for EMBR, nor the BML 1.0 reference files for
    // anything but BML 1.0.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/bml");
    if !dir.exists() {
        println!("skipped: {} is absent", dir.display());
        return;
    }
    for (sub, dialect) in [("greta", Dialect::Greta), ("openbmlparser", Dialect::Bml1)] {
        let mut checked = 0;
        for entry in std::fs::read_dir(dir.join(sub)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "xml") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let Ok(d) = parse(&text, "shared") else {
                continue;
            };
            for b in &d.blocks {
                assert_eq!(b.dialect, dialect, "{}", path.display());
            }
            checked += d.blocks.len();
        }
        assert!(checked >= 18, "{sub}: {checked} blocks");
    }
}

/// A SmartBody block of `body` in its `<act>` wrapper.
fn smartbody(body: &str) -> String {
    format!(r#"<act><bml>{body}</bml></act>"#)
}

/// A BML 1.0 block of `body` with AsapRealizer's namespaces declared.
fn bml1(body: &str) -> String {
    format!(
        r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" xmlns:bmlt="http://hmi.ewi.utwente.nl/bmlt" id="bml1">{body}</bml>"#
    )
}

/// The warnings about behaviour `id` of block `bml1`.
fn warnings_on(r: &Realization, id: &str) -> Vec<Feedback> {
    let id = format!("bml1:{id}");
    r.feedback().into_iter().filter(|w| w.id == id).collect()
}

#[test]
fn smartbody_ssml_speech_keeps_the_words_and_marks_inside_its_containers() {
    let r = run(&smartbody(
        r#"<speech id="sp1" type="application/ssml+xml"><speak>I <emphasis><mark name="T1"/>really</emphasis> <say-as interpret-as="characters">do</say-as> like <sub alias="it">IT</sub> <p><s>a lot</s></p></speak></speech><gesture id="g1" lexeme="BEAT" stroke="sp1:T1"/>"#,
    ));
    assert_all_elements_known(&r);
    let BehaviourKind::Speech(speech) = &behaviour(&r, "sp1").kind else {
        panic!("sp1 is a speech");
    };
    assert_eq!(speech.text, "I really do like it a lot");
    let t1 = sync(&r, "sp1", "T1");
    assert!(t1 > sync(&r, "sp1", "start"), "{t1}");
    assert_eq!(sync(&r, "g1", "stroke"), t1);
}

#[test]
fn smartbody_facs_faces_and_body_constraints_are_read_as_smartbody_means_them() {
    let r = run(&smartbody(
        r#"<face id="f1" type="facs" au="26" amount="1"/><head id="h1" lexeme="NOD" start="f1:end"/>"#,
    ));
    assert!(
        matches!(
            behaviour(&r, "f1").kind,
            BehaviourKind::FaceFacs { au: 26, .. }
        ),
        "{:?}",
        behaviour(&r, "f1").kind
    );
    assert_eq!(sync(&r, "h1", "start"), sync(&r, "f1", "end"));
    assert!(warnings(&r, WarningType::CannotCreateBehavior).is_empty());

    // SmartBody's `<constraint>` behaviour holds an effector at a target.
    let r = run(&smartbody(
        r#"<constraint id="c1" target="table" effector="r_wrist" start="0"/><gesture id="g1" lexeme="BEAT" start="c1:end"/>"#,
    ));
    let c1 = warnings_on(&r, "c1");
    assert!(
        c1.iter().any(
            |w| w.warning == Some(WarningType::CustomBehaviourNotSupported)
                && says(w, "<constraint>")
        ),
        "{c1:#?}"
    );
    let g1 = warnings_on(&r, "g1");
    assert!(
        g1.iter()
            .any(|w| says(w, "c1") && says(w, "could not be created")),
        "{g1:#?}"
    );
    assert!(warnings(&r, WarningType::NoSuchTarget).is_empty());
}

#[test]
fn what_a_behaviour_holds_that_gestus_does_not_read_is_warned() {
    let r = run(&bml1(
        r#"<gesture id="g1" lexeme="BEAT"><bmlt:parameter name="x" value="1"/><head id="hidden" lexeme="NOD"/></gesture> stray <constraint id="c" mode="strict"><synchronize><sync ref="g1:start"/></synchronize></constraint>"#,
    ));
    let g1 = warnings_on(&r, "g1");
    for child in ["bmlt:parameter", "<head>"] {
        assert!(g1.iter().any(|w| says(w, child)), "{child}: {g1:#?}");
    }
    let block: Vec<_> = r
        .feedback()
        .into_iter()
        .filter(|w| w.id == "bml1")
        .collect();
    for what in ["text outside any behaviour", "'mode'"] {
        assert!(block.iter().any(|w| says(w, what)), "{what}: {block:#?}");
    }
    // Greta: an expressivity parameter it does not know, and an id-less gesture's
    // warnings name the id it is given.
    let r = run(
        r#"<bml id="bml1"><gesture lexeme="BEAT" repetition="2.5"><description priority="1" type="gretabml"><SPD.value>0.9</SPD.value><FLD.value>2</FLD.value></description></gesture></bml>"#,
    );
    let g = warnings_on(&r, "gesture1");
    for what in ["SPD.value", "FLD.value", "not a whole number"] {
        assert!(g.iter().any(|w| says(w, what)), "{what}: {g:#?}");
    }
    assert!(warnings_on(&r, "gesture").is_empty());
}

#[test]
fn a_gaze_needs_a_target_or_an_offset() {
    let aimless = r#"<gaze id="gz1" start="0" end="1"/>"#;
    let r = run(&bml1(aimless));
    assert!(
        warnings_on(&r, "gz1")
            .iter()
            .any(|w| w.warning == Some(WarningType::CannotCreateBehavior) && says(w, "target")),
        "{:#?}",
        r.feedback()
    );
    assert!(r.schedule.behaviours.is_empty());
    // OpenBMLParser's and Greta's gaze aversions: an offset from straight ahead.
    let r = run(&bml1(
        r#"<gaze id="gz1" influence="HEAD" offsetAngle="20" offsetDirection="UP" start="0" end="1"/>"#,
    ));
    assert!(warnings_on(&r, "gz1").is_empty(), "{:#?}", r.feedback());
    // An angle is no time: out of range, it is clamped as an angle.
    let r = run(&bml1(
        r#"<gaze id="gz1" offsetAngle="1e308" offsetDirection="UP" start="0" end="1"/>"#,
    ));
    let gz1 = warnings_on(&r, "gz1");
    assert!(
        gz1.iter()
            .any(|w| says(w, "offsetAngle") && says(w, "clamped to 360") && !says(w, "time")),
        "{gz1:#?}"
    );
    // A dialect's aimless gaze looks ahead, warned.
    let r = run(&format!(r#"<bml id="bml1">{aimless}</bml>"#));
    behaviour(&r, "gz1");
    assert!(
        warnings_on(&r, "gz1")
            .iter()
            .any(|w| says(w, "straight ahead")),
        "{:#?}",
        r.feedback()
    );
}

#[test]
fn a_gesture_cut_short_by_another_on_its_hand_is_warned_a_retraction_is_not() {
    let cut = |second_start: &str| {
        run(&bml1(&format!(
            r#"<gesture id="g1" lexeme="WAVE" mode="RIGHT_HAND" start="0"/><gesture id="g2" lexeme="STOP" mode="RIGHT_HAND" start="{second_start}"/><head id="h1" lexeme="NOD" start="0"/><head id="h2" lexeme="SHAKE" start="0.1"/>"#
        )))
    };
    let r = cut("0");
    let g1 = warnings_on(&r, "g1");
    assert!(
        g1.iter().any(|w| says(w, "cut short") && says(w, "g2")),
        "{g1:#?}"
    );
    assert!(warnings_on(&r, "h1").iter().any(|w| says(w, "cut short")));
    assert!(warnings_on(&r, "g2").is_empty(), "{:#?}", r.feedback());
    // After g1's relax, g2 only takes over its retraction.
    let relax = sync(&r, "g1", "relax");
    let r = cut(&format!("{:.3}", relax + 0.01));
    assert!(warnings_on(&r, "g1").is_empty(), "{:#?}", r.feedback());
}

#[test]
fn a_smartbody_gaze_without_an_end_holds_until_the_next() {
    let r = run(&smartbody(
        r#"<gaze id="gz" target="user" start="0"/><head id="h" lexeme="NOD" start="3"/>"#,
    ));
    assert!(
        matches!(behaviour(&r, "gz").kind, BehaviourKind::GazeShift(_)),
        "{:?}",
        behaviour(&r, "gz").kind
    );
    assert!(warnings_on(&r, "gz").is_empty(), "{:#?}", r.feedback());
    // One that says when it ends is a gaze that ends.
    let r = run(&smartbody(
        r#"<gaze id="gz" target="user" start="0" end="2"/>"#,
    ));
    assert!(matches!(behaviour(&r, "gz").kind, BehaviourKind::Gaze(_)));
    assert_eq!(sync(&r, "gz", "end"), 2.0);
}
