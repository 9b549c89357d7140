//! Pointing, postures and shifts seen on the realized motion: world positions of the
//! joints, measured frame by frame.

use gestus::bml;
use gestus::body::Skeleton;
use gestus::realize::{realize, Assets, Realization};
use gestus::scene;
use glam::Vec3;

const NS: &str = "xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\"";

fn play_with(body: &str, assets: &Assets) -> Realization {
    let text = format!("<bml {NS} id=\"b\" characterId=\"anna\">{body}</bml>");
    let doc = bml::parse(&text, "test.xml").unwrap_or_else(|e| panic!("{e}"));
    realize(&doc, assets, 25.0).unwrap()
}

fn play(body: &str) -> Realization {
    play_with(body, &Assets::builtin())
}

/// A world position of `joint` at time `t`.
fn at(r: &Realization, joint: &str, t: f64) -> Vec3 {
    let skel = Skeleton::default_body();
    let f = ((t * 25.0).round() as usize).min(r.recording.frames() - 1);
    r.recording.world_at(f)[skel.joint(joint).unwrap()]
}

fn sync(r: &Realization, id: &str, name: &str) -> f64 {
    r.schedule.behaviour("b", id).unwrap().sync(name).unwrap()
}

/// A scene with objects at the given points (world, metres).
fn assets_with(objects: &[(&str, Vec3)]) -> Assets {
    let mut scene = scene::Scene::default();
    for (name, p) in objects {
        scene.objects.insert((*name).into(), *p);
    }
    let mut assets = Assets::builtin();
    assets.set_scene(scene);
    assets
}

/// Degrees between the index finger (knuckle to tip) and its line to `target`, and the
/// wrist's distance from the shoulder→target line and from the shoulder, at time `t`.
fn pointing_error(r: &Realization, side: &str, target: Vec3, t: f64) -> (f32, f32, f32) {
    let j = |n: &str| at(r, &format!("{side}_{n}"), t);
    let (knuckle, tip) = (j("index1"), j("index3"));
    let finger = (tip - knuckle).angle_between(target - knuckle).to_degrees();
    let (shoulder, wrist) = (j("shoulder"), j("wrist"));
    let line = (target - shoulder).normalize();
    let off_line = (wrist - shoulder).reject_from_normalized(line).length();
    (finger, off_line, (wrist - shoulder).length())
}

#[test]
fn pointing_aims_the_index_finger_at_the_target_near_and_far_and_with_both_hands() {
    let arm = gestus::lexicon::GestureSpace::of(&Skeleton::default_body())
        .unwrap()
        .unit;
    // A lamp to the right at shoulder height, a tower far away front-left and up, the
    // built-in user straight ahead.
    let lamp = Vec3::new(-1.2, 1.4, 1.0);
    let tower = Vec3::new(30.0, 12.0, 60.0);
    let assets = assets_with(&[("lamp", lamp), ("tower", tower)]);
    let user = Vec3::new(0.0, 0.936 * 1.75, 1.2 + 0.096);
    for (target, point, mode, sides) in [
        ("lamp", lamp, "", &["r"][..]),
        ("tower", tower, "", &["l"][..]),
        ("user", user, r#" mode="BOTH_HANDS""#, &["l", "r"][..]),
    ] {
        let r = play_with(
            &format!(r#"<pointing id="p" target="{target}"{mode}/>"#),
            &assets,
        );
        assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
        let t = (sync(&r, "p", "stroke") + sync(&r, "p", "relax")) / 2.0;
        for side in sides {
            let (finger, off_line, reach) = pointing_error(&r, side, point, t);
            eprintln!(
                "pointing at {target} ({side}): finger {finger:.1}° off, wrist {:.1} cm off the line, {:.2} arm lengths out",
                off_line * 100.0,
                reach / arm
            );
            assert!(finger < 10.0, "{target} {side}: {finger}°");
            assert!(off_line < 0.05, "{target} {side}: {off_line} m");
            assert!(reach > 0.8 * arm, "{target} {side}: {reach} m");
        }
        // The hand returns to rest at the end.
        let end = sync(&r, "p", "end");
        let rest = gestus::body::Pose::rest(&Skeleton::default_body());
        let w = rest.world_positions(&Skeleton::default_body());
        let wrist = Skeleton::default_body().joint("r_wrist").unwrap();
        assert!((at(&r, "r_wrist", end) - w[wrist]).length() < 0.02);
    }
}

#[test]
fn an_unknown_target_is_a_warning_naming_the_behaviour() {
    let r = play(
        r#"<pointing id="p" target="nowhere"/><gaze id="g" target="nowhere"/><gesture id="x" lexeme="BEAT" target="nowhere"/>"#,
    );
    for id in ["b:p", "b:g", "b:x"] {
        let w: Vec<_> = r.plan_warnings.iter().filter(|w| w.id == id).collect();
        assert_eq!(w.len(), 1, "{id}: {:?}", r.plan_warnings);
        assert_eq!(w[0].ty, bml::WarningType::NoSuchTarget);
        assert!(w[0].text.contains("nowhere"));
    }
}

#[test]
fn a_gesture_target_aims_a_deictic_and_turns_other_gestures_toward_it() {
    // A lamp 40° to the left (+X) at chest height.
    let lamp = Vec3::new(0.9, 1.3, 1.07);
    let assets = assets_with(&[("lamp", lamp)]);
    // A deictic lexeme points at it like <pointing>.
    let r = play_with(
        r#"<gesture id="g" lexeme="POINT" mode="LEFT_HAND" target="lamp"/>"#,
        &assets,
    );
    assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
    let t = (sync(&r, "g", "stroke") + sync(&r, "g", "relax")) / 2.0;
    let (finger, off_line, _) = pointing_error(&r, "l", lamp, t);
    eprintln!(
        "POINT at the lamp: finger {finger:.1}° off, wrist {:.1} cm off the line",
        off_line * 100.0
    );
    assert!(finger < 10.0, "{finger}°");
    assert!(off_line < 0.05, "{off_line} m");
    // Another class turns its gesture space toward it about the vertical through the
    // space's origin: the wrist at the stroke sits 40° further left than untargeted.
    let origin = gestus::lexicon::GestureSpace::of(&Skeleton::default_body())
        .unwrap()
        .origin;
    let wrist_yaw = |body: &str| {
        let r = play_with(body, &assets);
        assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
        let v = at(&r, "r_wrist", sync(&r, "g", "stroke")) - origin;
        v.x.atan2(v.z).to_degrees()
    };
    let turned = wrist_yaw(r#"<gesture id="g" lexeme="OFFER" mode="RIGHT_HAND" target="lamp"/>"#)
        - wrist_yaw(r#"<gesture id="g" lexeme="OFFER" mode="RIGHT_HAND"/>"#);
    eprintln!("OFFER toward the lamp: the wrist turned {turned:.1}° left");
    assert!((turned - 40.0).abs() < 8.0, "{turned}°");
}

#[test]
fn arms_crossed_puts_each_wrist_at_the_other_elbow() {
    let r = play(
        r#"<posture id="p"><stance type="STANDING"/><pose part="ARMS" lexeme="ARMS_CROSSED"/></posture>"#,
    );
    assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
    let t = (sync(&r, "p", "ready") + sync(&r, "p", "relax")) / 2.0;
    let (lw, rw, le, re) = (
        at(&r, "l_wrist", t),
        at(&r, "r_wrist", t),
        at(&r, "l_elbow", t),
        at(&r, "r_elbow", t),
    );
    let (l, rr) = ((lw - re).length(), (rw - le).length());
    eprintln!(
        "ARMS_CROSSED: left wrist {:.1} cm from the right elbow, right wrist {:.1} cm from the left elbow",
        l * 100.0,
        rr * 100.0
    );
    assert!(l < 0.1 && rr < 0.1, "{l} {rr}");
    // The forearms cross in front of the body, the left over the right.
    assert!(lw.x < 0.0 && rw.x > 0.0 && lw.z > 0.1 && rw.z > 0.1);
    assert!(lw.y > rw.y);
    // And return by the end.
    let end = sync(&r, "p", "end");
    assert!(at(&r, "l_wrist", end).x > 0.1);
}

#[test]
fn arms_akimbo_puts_the_hands_at_the_hips_with_the_elbows_out() {
    let r = play(r#"<postureShift id="p"><pose part="ARMS" lexeme="ARMS_AKIMBO"/></postureShift>"#);
    assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
    let t = sync(&r, "p", "end") + 0.5;
    for (side, sign) in [("l", 1.0), ("r", -1.0)] {
        let hip = at(&r, &format!("{side}_hip"), t);
        let waist = at(&r, "vl5", t);
        let hand = at(&r, &format!("{side}_middle1"), t);
        let elbow = at(&r, &format!("{side}_elbow"), t);
        let shoulder = at(&r, &format!("{side}_shoulder"), t);
        eprintln!(
            "ARMS_AKIMBO {side}: hand at {hand:.3} (hip joint {hip:.3}, vl5 {waist:.3}), elbow {elbow:.3}"
        );
        // On its own side of the pelvis, out from the hip joint, between the hip joint's
        // height and a hand above the waist, neither in front nor behind.
        let out = sign * hand.x;
        assert!(out > sign * hip.x + 0.03 && out < 0.3, "{side}: {hand}");
        assert!(
            hand.y > hip.y - 0.05 && hand.y < waist.y + 0.12,
            "{side}: {hand}"
        );
        assert!(hand.z.abs() < 0.12, "{side}: {hand}");
        // The elbow out to the side, beyond the shoulder.
        assert!(
            sign * elbow.x > sign * shoulder.x + 0.05,
            "{side}: elbow {elbow}"
        );
    }
}

/// Yaw (radians, + left) of a joint's forward axis at time `t`.
fn yaw(r: &Realization, joint: &str, t: f64) -> f32 {
    let skel = Skeleton::default_body();
    let f = ((t * 25.0).round() as usize).min(r.recording.frames() - 1);
    let (rot, _) = gestus::body::fk::joint_world(
        &skel,
        r.recording.local_at(f),
        r.recording.world_at(f)[0],
        skel.joint(joint).unwrap(),
    );
    let fwd = rot * Vec3::Z;
    fwd.x.atan2(fwd.z)
}

#[test]
fn a_head_direction_shift_turns_the_head_and_later_heads_return_to_it() {
    // A target 40° to the right of the eyes, at their height.
    let eyes = Vec3::new(0.0, 0.936 * 1.75, 0.096);
    let aside = -40f32.to_radians();
    let lamp = eyes + 2.0 * Vec3::new(aside.sin(), 0.0, aside.cos());
    let assets = assets_with(&[("lamp", lamp)]);
    let r = play_with(
        r#"<headDirectionShift id="s" target="lamp" start="0"/><head id="n" lexeme="NOD" start="s:end+1"/>"#,
        &assets,
    );
    assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
    let shifted = sync(&r, "s", "end") + 0.5;
    let turned = yaw(&r, "skullbase", shifted).to_degrees();
    eprintln!("headDirectionShift 40° right: the head turned {turned:.1}°");
    assert!(turned < -0.8 * 40.0 && turned > -45.0, "{turned}");
    // The nod after it nods where the head looks, and ends there.
    let end = sync(&r, "n", "end") + 0.2;
    let stroke = sync(&r, "n", "stroke");
    assert!((yaw(&r, "skullbase", stroke).to_degrees() - turned).abs() < 5.0);
    assert!((yaw(&r, "skullbase", end).to_degrees() - turned).abs() < 1.0);
}

#[test]
fn a_gaze_shift_is_kept_and_a_later_gaze_returns_to_it() {
    let r = play(
        r#"<gazeShift id="s" target="user" offsetDirection="LEFT" offsetAngle="30" start="0"/>
           <gaze id="g" target="user" start="s:end+1" end="s:end+2.5"/>"#,
    );
    assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
    let shifted = yaw(&r, "l_eyeball_joint", sync(&r, "s", "end") + 0.5).to_degrees();
    let during = yaw(&r, "l_eyeball_joint", sync(&r, "g", "relax") - 0.1).to_degrees();
    let after = yaw(&r, "l_eyeball_joint", sync(&r, "g", "end") + 0.3).to_degrees();
    eprintln!(
        "gazeShift 30° left {shifted:.1}°, gaze at the user {during:.1}°, after it {after:.1}°"
    );
    assert!(shifted > 25.0, "{shifted}");
    assert!(during.abs() < 5.0, "{during}");
    assert!((after - shifted).abs() < 2.0, "{after} vs {shifted}");
}

#[test]
fn a_later_gesture_starts_from_and_retracts_to_the_shifted_posture() {
    let r = play(
        r#"<postureShift id="s" start="0" end="1"><pose part="ARMS" lexeme="ARMS_AKIMBO"/></postureShift>
           <gesture id="g" lexeme="BEAT" mode="RIGHT_HAND" start="2"/>"#,
    );
    assert!(r.plan_warnings.is_empty(), "{:?}", r.plan_warnings);
    let before = at(&r, "r_wrist", 1.9);
    let stroke = at(&r, "r_wrist", sync(&r, "g", "stroke"));
    let after = at(&r, "r_wrist", sync(&r, "g", "end") + 0.2);
    eprintln!(
        "right wrist: akimbo {before:.3}, beat stroke {stroke:.3}, after the beat {after:.3}"
    );
    assert!((stroke - before).length() > 0.15, "the beat moves the hand");
    assert!(
        (after - before).length() < 0.02,
        "back on the hip: {after} vs {before}"
    );
    // The other hand stayed on its hip throughout.
    let left = |t| at(&r, "l_wrist", t);
    assert!((left(sync(&r, "g", "stroke")) - left(1.9)).length() < 0.02);
}

#[test]
fn the_rest_posture_lasts_from_one_document_to_the_next() {
    let assets = Assets::builtin();
    let planner = gestus::realize::Planner::new(&assets).unwrap();
    let shift = bml::parse(
        &format!(r#"<bml {NS} id="a"><postureShift id="s"><pose part="ARMS" lexeme="ARMS_CROSSED"/></postureShift></bml>"#),
        "a.xml",
    )
    .unwrap();
    let first = planner.plan(&shift, &assets).unwrap();
    assert!(!first.motion.rest.is_neutral());
    let nod = bml::parse(
        &format!(r#"<bml {NS} id="b"><head id="n" lexeme="NOD"/></bml>"#),
        "b.xml",
    )
    .unwrap();
    let skel = Skeleton::default_body();
    let wrist = skel.joint("l_wrist").unwrap();
    let wrist_in = |p: &gestus::realize::Planned| {
        let pose = p
            .motion
            .postures
            .keys
            .last()
            .unwrap()
            .1
            .world_positions(&skel);
        pose[wrist]
    };
    let kept = planner
        .plan_from(&nod, &assets, &first.motion.rest)
        .unwrap();
    let fresh = planner.plan(&nod, &assets).unwrap();
    let crossed = wrist_in(&first);
    assert!(
        (wrist_in(&kept) - crossed).length() < 0.01,
        "arms still crossed"
    );
    assert!(
        (wrist_in(&fresh) - crossed).length() > 0.2,
        "a fresh body hangs its arms"
    );
}

#[test]
fn refused_stances_and_poses_warn_and_the_rest_still_plays() {
    let r = play(
        r#"<posture id="p"><stance type="SITTING"/><pose part="HEAD" lexeme="HEAD_DOWN"/><pose part="LEGS" lexeme="LEGS_CROSSED"/></posture>
           <postureShift id="q"><stance type="LYING"/></postureShift>"#,
    );
    let of = |id: &str| -> Vec<&str> {
        r.plan_warnings
            .iter()
            .filter(|w| w.id == id)
            .map(|w| w.text.as_str())
            .collect()
    };
    let p = of("b:p");
    assert!(
        p.iter().any(|t| t.contains("SITTING")) && p.iter().any(|t| t.contains("LEGS_CROSSED")),
        "{p:?}"
    );
    assert_eq!(of("b:q").len(), 1);
    // HEAD_DOWN still tilts the head (chin down: the face's forward axis points lower).
    let t = (sync(&r, "p", "ready") + sync(&r, "p", "relax")) / 2.0;
    let (skull, eye) = (at(&r, "skullbase", t), at(&r, "l_eyeball_joint", t));
    let rest = (at(&r, "skullbase", 0.0), at(&r, "l_eyeball_joint", 0.0));
    assert!((eye - skull).y < (rest.1 - rest.0).y - 0.01);
}

/// A gesture with no time to prepare (`ready` at its `start`, as FML-generated BML writes
/// `start` and `stroke` on one marker) still starts at rest and ends there: its first key
/// comes a moment late, warned.
#[test]
fn a_gesture_without_time_to_prepare_leaves_from_rest_and_returns_to_it() {
    for timing in [r#"start="1" ready="1""#, r#"start="1" stroke="1""#] {
        let r = play(&format!(
            r#"<gesture id="g" mode="RIGHT_HAND" lexeme="BEAT" {timing}/><gesture id="g2" mode="LEFT_HAND" lexeme="BEAT" start="4"/>"#
        ));
        let rest = at(&r, "r_wrist", 0.0);
        let moved = |t: f64| at(&r, "r_wrist", t).distance(rest);
        assert!(moved(0.96) < 1e-3, "{timing}: moved before its start");
        let most = (25..50).map(|f| moved(f as f64 / 25.0)).fold(0.0, f32::max);
        assert!(most > 0.2, "{timing}: the gesture moves the wrist ({most})");
        let end = sync(&r, "g", "end");
        assert!(
            moved(end + 0.1) < 0.02,
            "{timing}: back at rest after its end"
        );
        assert!(moved(4.5) < 0.02, "{timing}: and stays there");
        let late: Vec<_> = r
            .feedback()
            .into_iter()
            .filter(|w| w.id == "b:g" && w.text.as_deref().is_some_and(|t| t.contains("late")))
            .collect();
        assert_eq!(late.len(), 1, "{timing}: {:#?}", r.feedback());
    }
}

/// The angle (radians) a joint has turned at time `t` from where it was at the start.
fn turn(r: &Realization, joint: &str, t: f64) -> f32 {
    let skel = Skeleton::default_body();
    let rot = |f: usize| {
        let (rot, _) = gestus::body::fk::joint_world(
            &skel,
            r.recording.local_at(f),
            r.recording.world_at(f)[0],
            skel.joint(joint).unwrap(),
        );
        rot
    };
    let f = ((t * 25.0).round() as usize).min(r.recording.frames() - 1);
    rot(f).angle_between(rot(0))
}

#[test]
fn every_head_lexeme_turns_the_head_and_holds_it_at_half_and_one_and_a_half_cycles() {
    let assets = Assets::builtin();
    for head in assets.lexicon.heads() {
        let (x, y, z) = head.rotation;
        let full = glam::Quat::from_euler(
            glam::EulerRot::XYZ,
            x.to_radians(),
            y.to_radians(),
            z.to_radians(),
        )
        .angle_between(glam::Quat::IDENTITY);
        for reps in [0.5, 1.5] {
            let r = play(&format!(
                r#"<head id="h" lexeme="{}" amount="1" repetition="{reps}" start="0"/>"#,
                head.lexeme
            ));
            let (s0, relax) = (sync(&r, "h", "strokeStart"), sync(&r, "h", "relax"));
            let frames = (s0 * 25.0).round() as usize..=(relax * 25.0).round() as usize;
            let most = frames
                .map(|f| turn(&r, "skullbase", f as f64 / 25.0))
                .fold(0.0, f32::max);
            let held = turn(&r, "skullbase", relax);
            let name = &head.lexeme;
            eprintln!(
                "{name} × {reps}: {:.1}° at most, {:.1}° at relax, of {:.1}°",
                most.to_degrees(),
                held.to_degrees(),
                full.to_degrees()
            );
            assert!(most > 0.8 * full, "{name} × {reps}: {most} of {full}");
            assert!(held > 0.7 * full, "{name} × {reps}: {held} held of {full}");
        }
    }
}
