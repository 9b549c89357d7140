//! Greta lexicons as Greta reads them, on a small character written for these tests
//! (`tests/fixtures/greta_character`, in Greta's formats) and on Greta's own files when
//! `../shared` has them: gestures keyed `category=id`, touch positions on the body,
//! intermediate phases, two-handed gestures whose hands differ, and a character `.ini`
//! naming its files for `realize`, `serve` and `crowd`.

#[path = "support/cli.rs"]
mod cli;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use gestus::bml::{self, ScheduledBehaviour};
use gestus::body::{self, Side, Skeleton};
use gestus::lexicon::greta::{import, Character, GretaSources};
use gestus::lexicon::{GestureSpace, Hands};
use gestus::realize::{realize, Assets, Realization};
use glam::Vec3;

#[path = "support/shared_data.rs"]
mod shared_data;
use shared_data::shared;

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/greta_character")
        .join(rel)
}

/// The tiny character's assets on `skel`.
fn tiny(skel: Skeleton) -> Assets {
    let c = Character::load(&fixture("characters/Tiny.ini")).unwrap();
    let imported = import(&c.sources, &skel).unwrap();
    let mut assets = Assets::builtin();
    assets.skeleton = Arc::new(skel);
    assets.lexicon = imported.lexicon;
    assets.torso.extend(imported.torso);
    assets
}

fn play(text: &str, assets: &Assets) -> Realization {
    let doc = bml::parse(text, "test").unwrap();
    let r = realize(&doc, assets, 25.0).unwrap();
    assert!(r.plan_warnings.is_empty(), "{:#?}", r.plan_warnings);
    r
}

fn behaviour<'a>(r: &'a Realization, id: &str) -> &'a ScheduledBehaviour {
    r.schedule
        .behaviours
        .iter()
        .find(|b| b.id == id)
        .unwrap_or_else(|| panic!("{id} not scheduled"))
}

fn sync(r: &Realization, id: &str, name: &str) -> f32 {
    behaviour(r, id).sync(name).unwrap() as f32
}

/// World position of `joint` at time `t` (nearest frame).
fn at(r: &Realization, assets: &Assets, joint: &str, t: f32) -> Vec3 {
    let j = assets.skeleton.joint(joint).unwrap();
    let rec = &r.recording;
    let f = ((t * rec.fps()).round() as usize).min(rec.frames() - 1);
    rec.world_at(f)[j]
}

/// Largest distance `joint` moves from where it is at `from`, up to `to`.
fn travel(r: &Realization, assets: &Assets, joint: &str, from: f32, to: f32) -> f32 {
    let start = at(r, assets, joint, from);
    let rec = &r.recording;
    (0..rec.frames())
        .filter(|&f| (from..=to).contains(&rec.time(f)))
        .map(|f| at(r, assets, joint, rec.time(f)).distance(start))
        .fold(0.0, f32::max)
}

/// One gesture of the tiny character, optionally with a Greta description.
fn gesture(lexeme: &str, description: &str) -> String {
    format!(
        r#"<bml id="b" composition="blend"><gesture id="g" lexeme="{lexeme}" start="0">{description}</gesture></bml>"#
    )
}

#[test]
fn category_keys_choose_the_gesture_and_its_hand() {
    let assets = tiny(Skeleton::default_body());
    let lex = &assets.lexicon;
    assert_eq!(lex.gesture("deictic=there_Ges").unwrap().hands, Hands::Left);
    assert_eq!(lex.gesture("ICONIC=THERE_GES").unwrap().hands, Hands::Right);
    // A bare id in two categories plays the first in the file, and the import says so.
    assert_eq!(lex.gesture("there_Ges").unwrap().hands, Hands::Left);
    let c = Character::load(&fixture("characters/Tiny.ini")).unwrap();
    let notes = import(&c.sources, &assets.skeleton).unwrap().notes;
    assert!(
        notes
            .iter()
            .any(|n| n.text.contains("THERE_GES") && n.text.contains("2 categories")),
        "{notes:#?}"
    );
    // The companion files the .ini names are read: HandShape_tiny.xml's shapes (every
    // gesture's shape found) and RestPoseTiny.xml's pose, a rest gesture of both hands.
    assert!(
        lex.shapes.contains_key("index_out"),
        "{:?}",
        lex.shapes.keys()
    );
    assert!(
        !notes.iter().any(|n| n.text.contains("is not in HandShape")),
        "{notes:#?}"
    );
    assert_eq!(
        lex.gesture("rest=Folded").map(|g| g.hands),
        Some(Hands::Both)
    );
    // A category this lexicon lacks is not another's gesture.
    assert!(lex.gesture("adaptor=there_Ges").is_none());

    // The description's reference picks the hand that moves.
    let r = play(
        &std::fs::read_to_string(fixture("there.xml")).unwrap(),
        &assets,
    );
    let (a0, a1) = (sync(&r, "g1", "start"), sync(&r, "g1", "end"));
    let (b0, b1) = (sync(&r, "g2", "start"), sync(&r, "g2", "end"));
    assert!(
        travel(&r, &assets, "l_wrist", a0, a1) > 0.15,
        "deictic=there_Ges: the left"
    );
    let still = [
        travel(&r, &assets, "r_wrist", a0, a1),
        travel(&r, &assets, "l_wrist", b0, b1),
    ];
    assert!(
        travel(&r, &assets, "r_wrist", b0, b1) > 0.1,
        "iconic=there_Ges: the right"
    );
    // The other hand moves only as the torso leans toward the gesturing one.
    assert!(still.iter().all(|&d| d < 0.05), "{still:?}");
}

#[test]
fn greta_gestuary_ids_in_two_categories_play_the_gesture_referenced() {
    let Some(path) = shared("greta/gestuary_camille.xml") else {
        return;
    };
    let skel = Skeleton::default_body();
    let imported = import(&GretaSources::from_dir_of(&path).unwrap(), &skel).unwrap();
    let mut assets = Assets::builtin();
    assets.lexicon = imported.lexicon;
    let lex = &assets.lexicon;
    // greet_Ges_R is an iconic gesture of two phases and a performative one of four.
    let iconic = lex.gesture("iconic=greet_Ges_R").unwrap();
    let performative = lex.gesture("performative=greet_Ges_R").unwrap();
    assert_eq!((iconic.via.len(), performative.via.len()), (0, 2));
    let space = GestureSpace::of(&assets.skeleton).unwrap();
    for (reference, g) in [
        ("iconic=greet_Ges_R", iconic),
        ("performative=greet_Ges_R", performative),
    ] {
        let description = format!(
            r#"<description priority="1" type="gretabml"><reference>{reference}</reference></description>"#
        );
        let r = play(&gesture("greet_Ges_R", &description), &assets);
        // The right hand ends the stroke at that gesture's stroke end; the left rests.
        let end = space.world(Side::Right, g.stroke_end.arm_lengths());
        let wrist = at(&r, &assets, "r_wrist", sync(&r, "g", "strokeEnd"));
        assert!(wrist.distance(end) < 0.06, "{reference}: {wrist} vs {end}");
        let (s, e) = (sync(&r, "g", "start"), sync(&r, "g", "end"));
        assert!(
            travel(&r, &assets, "l_wrist", s, e) < 0.05,
            "{reference}: left hand"
        );
    }
    // Without a reference, the bare id plays the first category in the file.
    assert_eq!(lex.gesture("greet_Ges_R"), Some(iconic));
}

#[test]
fn touch_positions_put_the_wrist_on_the_body_of_each_skeleton() {
    let mut skeletons = vec![Skeleton::default_body()];
    if let Some(p) = shared("greta/greta_skeleton.xml") {
        let text = std::fs::read_to_string(&p).unwrap();
        skeletons.push(body::from_greta_xml(&text, "greta_skeleton.xml").unwrap());
    }
    for skel in skeletons {
        let name = skel.name().to_owned();
        let assets = tiny(skel);
        let rest = assets.skeleton.rest_positions();
        let vl3 = rest[assets.skeleton.joint("vl3").unwrap()];
        let r = play(&gesture("adaptor=belly_Ges_R", ""), &assets);
        let wrist = at(&r, &assets, "r_wrist", sync(&r, "g", "stroke"));
        // On the belly: at the lumbar spine's height, on the midline, in front of it.
        assert!((wrist.y - vl3.y).abs() < 0.08, "{name}: {wrist} vs {vl3}");
        assert!(wrist.x.abs() < 0.08, "{name}: {wrist}");
        let forward = wrist.z - vl3.z;
        assert!((0.08..0.3).contains(&forward), "{name}: {forward} in front");
        // Spatial extent moves a sector position, not a point on the body.
        let wide =
            r#"<description priority="1" type="gretabml"><SPC.value>1.0</SPC.value></description>"#;
        let spread = play(&gesture("adaptor=belly_Ges_R", wide), &assets);
        let moved = at(&spread, &assets, "r_wrist", sync(&spread, "g", "stroke"));
        assert!(moved.distance(wrist) < 0.01, "{name}: {moved} vs {wrist}");
        let there = |d: &str| {
            let r = play(&gesture("iconic=there_Ges", d), &assets);
            at(&r, &assets, "r_wrist", sync(&r, "g", "stroke"))
        };
        assert!(there(wide).distance(there("")) > 0.05);
        // A gesture's target turns its gesture space, not a point on the body.
        let mut scene = gestus::scene::Scene::default();
        scene
            .objects
            .insert("lamp".into(), Vec3::new(0.9, 1.3, 1.07));
        let mut aimed = assets.clone();
        aimed.set_scene(scene);
        let toward = |lexeme: &str, target: &str| {
            let text = format!(
                r#"<bml id="b" composition="blend"><gesture id="g" lexeme="{lexeme}" start="0"{target}/></bml>"#
            );
            let r = play(&text, &aimed);
            at(&r, &aimed, "r_wrist", sync(&r, "g", "stroke"))
        };
        let (on_body, plain) = (
            toward("adaptor=belly_Ges_R", r#" target="lamp""#),
            toward("adaptor=belly_Ges_R", ""),
        );
        assert!(
            on_body.distance(plain) < 0.01,
            "{name}: {on_body} vs {plain}"
        );
        let (turned, plain) = (
            toward("iconic=there_Ges", r#" target="lamp""#),
            toward("iconic=there_Ges", ""),
        );
        assert!(turned.distance(plain) > 0.05, "{name}: {turned} vs {plain}");
    }
    // A touch named as text (`<touchPosition>chin</touchPosition>`) reaches the face.
    let assets = tiny(Skeleton::default_body());
    let r = play(&gesture("emotion=think_Ges_R", ""), &assets);
    let wrist = at(&r, &assets, "r_wrist", sync(&r, "g", "stroke"));
    let rest = assets.skeleton.rest_positions();
    let skull = rest[assets.skeleton.joint("skullbase").unwrap()];
    assert!(
        wrist.distance(skull) < 0.25 && wrist.z > skull.z,
        "{wrist} vs {skull}"
    );
}

#[test]
fn intermediate_phases_are_passed_through_in_order() {
    let assets = tiny(Skeleton::default_body());
    let g = assets.lexicon.gesture("iconic=wave_Ges_R").unwrap();
    assert_eq!(g.via.len(), 2);
    let space = GestureSpace::of(&assets.skeleton).unwrap();
    let world = |k: &gestus::lexicon::HandKey| space.world(Side::Right, k.arm_lengths());
    let (p0, p1) = (world(&g.stroke_start), world(&g.via[0]));
    assert!(p0.distance(p1) > 0.15);
    let r = play(&gesture("iconic=wave_Ges_R", ""), &assets);
    let path = r.paths[1].as_ref().expect("the right arm moves");
    let (s0, s1) = (sync(&r, "g", "strokeStart"), sync(&r, "g", "stroke"));
    // Out to the first phase, back to the start (the second), out again (the last):
    // a stroke straight from start to end would never come back.
    let samples: Vec<(f32, Vec3)> = (0..=200)
        .map(|i| s0 + (s1 - s0) * i as f32 / 200.0)
        .map(|t| (t, path.at(t)))
        .collect();
    let near = |p: Vec3, after: f32| {
        samples
            .iter()
            .find(|(t, w)| *t > after && w.distance(p) < 0.01)
            .map(|(t, _)| *t)
    };
    let out = near(p1, s0).expect("reaches the first intermediate phase");
    let back = near(p0, out + 0.01).expect("comes back for the second");
    assert!(back < s1);
    // The body follows the path: the recorded wrist comes back too.
    let recorded = at(&r, &assets, "r_wrist", back);
    assert!(recorded.distance(p0) < 0.05, "{recorded} vs {p0}");
}

#[test]
fn two_handed_gestures_keep_each_hand_its_own_keys() {
    let assets = tiny(Skeleton::default_body());
    let g = assets
        .lexicon
        .gesture("deictic=hold_and_point_Ges_B")
        .unwrap();
    assert_eq!(g.hands, Hands::Both);
    assert!(g.other_hand.is_some(), "the left does not mirror the right");
    let r = play(&gesture("deictic=hold_and_point_Ges_B", ""), &assets);
    let (s0, s1) = (sync(&r, "g", "strokeStart"), sync(&r, "g", "stroke"));
    // The right hand strokes out; the left holds its place at the chest.
    assert!(travel(&r, &assets, "r_wrist", s0, s1) > 0.15);
    assert!(travel(&r, &assets, "l_wrist", s0, s1) < 0.03);
    let (left, right) = (
        at(&r, &assets, "l_wrist", s1),
        at(&r, &assets, "r_wrist", s1),
    );
    let mirrored_right = Vec3::new(-right.x, right.y, right.z);
    assert!(left.distance(mirrored_right) > 0.2, "{left} vs {right}");
}

#[test]
fn a_character_ini_drives_realize_crowd_and_serve() {
    let ini = fixture("characters/Tiny.ini");
    let ini = ini.to_str().unwrap();
    let bml = fixture("there.xml");
    let out = cli::gestus_ok(&[
        "realize",
        bml.to_str().unwrap(),
        "--character",
        ini,
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["warnings"].as_array().map(Vec::len), Some(0), "{v}");
    assert!(v["frames"].as_u64().unwrap() > 100);
    // A crowd of the character plays its gestures (the built-in ones are not its own).
    let out = cli::gestus_ok(&[
        "crowd",
        "--agents",
        "16",
        "--seconds",
        "2",
        "--character",
        ini,
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["blocks_planned"].as_u64().unwrap() > 0, "{v}");
    assert!(
        v["ik_arms_per_frame"].as_f64().unwrap() > 0.0,
        "arms move: {v}"
    );
    let out = cli::gestus_ok(&[
        "serve",
        "--listen",
        "127.0.0.1:0",
        "--seconds",
        "0.2",
        "--character",
        ini,
        "--json",
    ]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("listening"));
    // A character naming a file that is not there is an error at its line.
    let dir = cli::temp_dir("bad-ini");
    let bad = dir.join("Bad.ini");
    std::fs::write(&bad, "ASPECT = bad\nGESTUARY = ./nowhere.xml\n").unwrap();
    let out = cli::gestus(&[
        "realize",
        bml.to_str().unwrap(),
        "--character",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        cli::stderr(&out).contains("Bad.ini:2:"),
        "{}",
        cli::stderr(&out)
    );
}
