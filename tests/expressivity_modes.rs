//! The two realisation modes and gathering, seen from outside: per-frame IK follows the
//! TCB wrist path exactly, key postures approximate it; lazy gathering fills fewer body
//! parts than complex, and the priorities in the gathering RON decide which.

use gestus::bml;
use gestus::body::Pose;
use gestus::body::Skeleton;
use gestus::diag::RonConfig;
use gestus::expressivity::RealizationMode;
use gestus::gather::{GatherConfig, Mode};
use gestus::realize::{realize, Assets, Realization};
use gestus::targeting::{BodyPart, SectorBox};

const SCENE: &str = r#"<bml xmlns="http://www.mindmakers.org/projects/BML" id="b">
  <gesture id="g1" lexeme="WAVE" start="0.2"/>
  <gesture id="g2" lexeme="BIG" start="g1:end">
    <description priority="1" type="gretabml"><PWR.value>0.8</PWR.value><FLD.value>0.6</FLD.value></description>
  </gesture>
  <head id="h1" lexeme="NOD" start="0.5" repetition="2"/>
  <torso id="t1" lexeme="BodyLean" start="g2:start"/>
  <gaze id="z1" target="user" offsetDirection="LEFT" offsetAngle="15" start="1.0" end="2.0"/>
</bml>"#;

fn run(mode: RealizationMode, gathering: GatherConfig) -> Realization {
    run_with(
        mode,
        gathering,
        Assets::builtin().expressivity.path_keys_per_second,
    )
}

fn run_with(mode: RealizationMode, gathering: GatherConfig, path_keys: f32) -> Realization {
    let doc = bml::parse(SCENE, "scene.xml").unwrap();
    let mut assets = Assets::builtin();
    assets.expressivity.mode = mode;
    assets.expressivity.path_keys_per_second = path_keys;
    assets.gathering = gathering;
    let r = realize(&doc, &assets, 25.0).unwrap();
    assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
    r
}

/// Largest distance (m) between the right wrist and its trajectory (carried by that
/// frame's torso) over the frames where per-frame IK takes its whole solution: the span
/// but its first and last key segments, where the arm fades in from and out to its key
/// postures.
fn path_deviation(r: &Realization) -> f32 {
    let skel = Skeleton::default_body();
    let sector_box = SectorBox::new(&skel).unwrap();
    let wrist = skel.joint("r_wrist").unwrap();
    let path = r.paths[1].as_ref().unwrap();
    let (t0, t1) = path.span();
    (0..r.recording.frames())
        .filter(|&f| {
            let t = r.recording.time(f);
            (t0..=t1).contains(&t) && path.ik_weight(t) == 1.0
        })
        .map(|f| {
            let pose = Pose {
                local: r.recording.local_at(f).to_vec(),
                root: r.recording.world_at(f)[0],
            };
            let target = sector_box.carry(&skel, &pose, path.at(r.recording.time(f)));
            (r.recording.world_at(f)[wrist] - target).length()
        })
        .fold(0.0, f32::max)
}

#[test]
fn the_sector_box_follows_the_torso() {
    // The same gesture with and without a forward lean: the wrist goes forward with the
    // torso, by the rotation at vl5.
    let play = |torso: &str| {
        let text = format!(
            r#"<bml xmlns="http://www.mindmakers.org/projects/BML" id="b"><gesture id="g" lexeme="POINT_YOU" start="0.2"/>{torso}</bml>"#
        );
        let r = realize(
            &bml::parse(&text, "lean.xml").unwrap(),
            &Assets::builtin(),
            25.0,
        )
        .unwrap();
        let skel = Skeleton::default_body();
        let stroke = r
            .schedule
            .behaviour("b", "g")
            .unwrap()
            .sync("stroke")
            .unwrap() as f32;
        let f = (stroke * 25.0).round() as usize + 1;
        r.recording.world_at(f)[skel.joint("r_wrist").unwrap()]
    };
    let upright = play("");
    let leaning = play(r#"<torso id="t" lexeme="BodyLean" start="0.0" end="g:end"/>"#);
    eprintln!("wrist at the stroke: upright {upright}, leaning {leaning}");
    assert!(leaning.z > upright.z + 0.005, "{upright} {leaning}");
}

#[test]
fn per_frame_ik_follows_the_path_and_key_postures_approximate_it() {
    let exact = run(RealizationMode::PerFrameIk, GatherConfig::builtin());
    let keyed = run(RealizationMode::KeyPostures, GatherConfig::builtin());
    let (de, dk) = (path_deviation(&exact), path_deviation(&keyed));
    eprintln!(
        "wrist off the path: per-frame IK {:.2} mm ({} solves), key postures {:.2} mm ({} path keys, {} key postures)",
        de * 1e3,
        exact.follow.ik_solves,
        dk * 1e3,
        keyed.path_keys,
        keyed.postures.keys.len()
    );
    assert_eq!(exact.follow.unreached, 0);
    assert!(de < 2e-3, "per-frame IK is {de} m off its path");
    assert!(keyed.path_keys > 0 && exact.path_keys == keyed.path_keys);
    assert!(
        dk > de,
        "slerping between key postures cuts corners: {dk} vs {de}"
    );
    // Denser path keys bring the key-posture mode toward the path.
    let dense = path_deviation(&run_with(
        RealizationMode::KeyPostures,
        GatherConfig::builtin(),
        40.0,
    ));
    eprintln!(
        "key postures at 40 path keys/s: {:.2} mm off the path",
        dense * 1e3
    );
    assert!(dense < 0.75 * dk, "{dense} vs {dk}");
    assert_eq!(exact.recording.frames(), keyed.recording.frames());
}

fn filled_frames(r: &Realization, part: BodyPart) -> usize {
    r.gathered
        .frames
        .iter()
        .filter(|f| f.parts[part.index()].is_some())
        .count()
}

#[test]
fn lazy_fills_fewer_parts_than_complex_and_priorities_decide_which() {
    let lazy_cfg = GatherConfig::builtin();
    assert_eq!(lazy_cfg.mode, Mode::Lazy);
    let complex_cfg = GatherConfig {
        mode: Mode::Complex,
        ..lazy_cfg.clone()
    };
    let lazy = run(RealizationMode::KeyPostures, lazy_cfg);
    let complex = run(RealizationMode::KeyPostures, complex_cfg);
    let (l, c) = (&lazy.gathered, &complex.gathered);
    eprintln!(
        "lazy: {} keys, {} filled, {} deferred, {} IK solves; complex: {} keys, {} filled, {} deferred, {} IK solves",
        l.keys, l.filled, l.deferred, lazy.postures.ik_solves, c.keys, c.filled, c.deferred, complex.postures.ik_solves
    );
    assert_eq!(l.keys, c.keys);
    assert!(l.filled < c.filled && l.deferred > 0 && c.deferred == 0);
    // Swapping two priorities in the RON changes which part is filled between its keys.
    let text = include_str!("../data/config/gathering.ron");
    let swapped = text
        .replace("Head: 0.3", "Head: 0.9")
        .replace("Torso: 0.6", "Torso: 0.1");
    let swapped = GatherConfig::from_ron_str(&swapped, "swapped.ron").unwrap();
    let s = run(RealizationMode::KeyPostures, swapped);
    let (head, torso) = (BodyPart::Head, BodyPart::Torso);
    eprintln!(
        "frames holding head/torso: builtin {}/{}, swapped {}/{}",
        filled_frames(&lazy, head),
        filled_frames(&lazy, torso),
        filled_frames(&s, head),
        filled_frames(&s, torso)
    );
    assert!(filled_frames(&s, head) > filled_frames(&lazy, head));
    assert!(filled_frames(&s, torso) < filled_frames(&lazy, torso));
}

#[test]
fn gaze_turns_eyes_head_and_waist_as_its_influence_allows() {
    let skel = Skeleton::default_body();
    let yaw_of = |r: &Realization, joint: &str, t: f32| {
        let j = skel.joint(joint).unwrap();
        let f = (t * 25.0).round() as usize;
        let (rot, _) = gestus::body::fk::joint_world(
            &skel,
            r.recording.local_at(f),
            r.recording.world_at(f)[0],
            j,
        );
        let fwd = rot * glam::Vec3::Z;
        fwd.x.atan2(fwd.z)
    };
    let play = |influence: &str| {
        let text = format!(
            r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="b"><gazeShift id="z" target="camera" influence="{influence}" offsetDirection="LEFT" offsetAngle="140" start="0" end="1"/></bml>"#
        );
        realize(
            &bml::parse(&text, "gaze.xml").unwrap(),
            &Assets::builtin(),
            25.0,
        )
        .unwrap()
    };
    let (eyes, waist) = (play("EYES"), play("WAIST"));
    let look = |r: &Realization| {
        [
            yaw_of(r, "l_eyeball_joint", 1.0),
            yaw_of(r, "skullbase", 1.0),
            yaw_of(r, "vl1", 1.0),
        ]
    };
    let (e, w) = (look(&eyes), look(&waist));
    eprintln!("gaze 140° left, yaw of eyes/head/waist: EYES {e:?}, WAIST {w:?}");
    assert!(
        e[0] > 0.3 && e[1].abs() < 1e-3 && e[2].abs() < 1e-3,
        "{e:?}"
    );
    assert!(w[0] > 2.0 && w[1] > 1.5 && w[2] > 0.1, "{w:?}");
}

#[test]
fn a_keypoint_path_file_shapes_the_stroke() {
    // FIGURE8 strokes along data/paths/figure8.ron: the wrist leaves the straight chord by
    // the file's 0.1 arm lengths up and down, and is back on it at the stroke's ends.
    let text = r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="b"><gesture id="g" lexeme="FIGURE8" start="0.2"/></bml>"#;
    let r = realize(
        &bml::parse(text, "f8.xml").unwrap(),
        &Assets::builtin(),
        25.0,
    )
    .unwrap();
    let g = r.schedule.behaviour("b", "g").unwrap();
    let (s0, s1) = (
        g.sync("strokeStart").unwrap() as f32,
        g.sync("stroke").unwrap() as f32,
    );
    let path = r.paths[1].as_ref().unwrap();
    let (a, b) = (path.at(s0), path.at(s1));
    let (mut up, mut down) = (0.0f32, 0.0f32);
    for i in 0..=100 {
        let t = s0 + (s1 - s0) * i as f32 / 100.0;
        let chord = a + (b - a) * ((path.at(t) - a).dot(b - a) / (b - a).length_squared());
        let off = path.at(t) - chord;
        up = up.max(off.y);
        down = down.min(off.y);
    }
    let unit = gestus::lexicon::GestureSpace::of(&Skeleton::default_body())
        .unwrap()
        .unit;
    eprintln!(
        "figure eight: {:.3} m above, {:.3} m below the chord (0.1 arm lengths = {:.3} m)",
        up,
        -down,
        0.1 * unit
    );
    assert!(up > 0.05 * unit && down < -0.05 * unit, "{up} {down}");
}
