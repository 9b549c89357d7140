//! The crowd's plan cache: a hit is the fresh plan to the bit, shared by reference; a
//! change of any input the plan reads misses; memory stays within the capacity.

use std::sync::Arc;

use gestus::crowd::{feed, BlockPlanner, CrowdConfig, PlanCache};
use gestus::diag::RonConfig;
use gestus::engine::{Clip, Engine};
use gestus::realize::Assets;
use gestus::scene::{Placement, Scene};
use gestus::targeting::RestPosture;
use glam::{Quat, Vec3};

fn config() -> CrowdConfig {
    CrowdConfig::default()
}

/// The rest posture of an agent whose shifts left it as the skeleton stands.
fn rest() -> RestPosture {
    RestPosture::default()
}

/// Block `block` of `agent`'s feed, parsed by `planner`.
fn feed_doc(planner: &BlockPlanner, agent: usize, block: u32) -> gestus::bml::Document {
    let mut text = String::new();
    feed::block(agent, block, &Scene::default(), &mut text);
    planner.parse(&text, "feed").unwrap()
}

/// The same block sent by another character under another block id.
fn renamed(planner: &BlockPlanner, agent: usize) -> gestus::bml::Document {
    let mut text = String::new();
    feed::block(agent, 0, &Scene::default(), &mut text);
    let text = text
        .replace(&format!("id=\"a{agent}b0\""), "id=\"elsewhere\"")
        .replace(
            &format!("characterId=\"agent{agent}\""),
            "characterId=\"someone\"",
        );
    assert!(text.contains("elsewhere") && text.contains("someone"));
    planner.parse(&text, "renamed").unwrap()
}

/// Clip equality to the bit: every float compared by its bits, and the clip's own
/// equality (wrist paths included).
fn assert_same_clip(a: &Clip, b: &Clip) {
    assert_eq!(a, b);
    assert_eq!(a.keys(), b.keys());
    for k in 0..a.keys() {
        let bits = |c: &Clip| -> Vec<u32> {
            let mut v: Vec<u32> = c
                .posture(k)
                .flat_map(|q| q.to_array())
                .map(f32::to_bits)
                .collect();
            v.extend(c.root(k).to_array().map(f32::to_bits));
            v.push(c.times()[k].to_bits());
            v
        };
        assert_eq!(bits(a), bits(b), "key {k}");
    }
}

#[test]
fn a_hit_is_the_fresh_plan_to_the_bit_and_shared() {
    let assets = Arc::new(Assets::builtin());
    let cached = BlockPlanner::new(Arc::clone(&assets), &config()).unwrap();
    let fresh = BlockPlanner::with_cache(assets, &config(), None).unwrap();
    assert!(fresh.cache().is_none());
    for agent in 0..12 {
        let first = cached.plan(&feed_doc(&cached, agent, 0), &rest());
        assert!(!first.cached);
        let again = cached.plan(&renamed(&cached, agent), &rest());
        assert!(again.cached, "agent {agent}: the renamed block missed");
        assert_eq!(first.digest, again.digest);
        let (first, again) = (first.plan.unwrap(), again.plan.unwrap());
        assert!(Arc::ptr_eq(&first.clip, &again.clip), "shared by reference");
        let afresh = fresh.plan_afresh(&renamed(&fresh, agent), &rest()).unwrap();
        assert_same_clip(&again.clip, &afresh.clip);
        assert_eq!(again.end.to_bits(), afresh.end.to_bits());
        // Played, the two give the same poses to the bit, wrist paths (per-frame IK)
        // included.
        let skel = Arc::clone(&cached.assets().skeleton);
        let mut engine = Engine::new(Arc::clone(&skel));
        let (a, b) = (
            engine.add_agent(Arc::clone(&again.clip)),
            engine.add_agent(Arc::clone(&afresh.clip)),
        );
        let n = skel.len();
        let mut local = [vec![Quat::IDENTITY; n], vec![Quat::IDENTITY; n]];
        let mut world = [vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]];
        for _ in 0..90 {
            engine.step(1.0 / 30.0).unwrap();
            for (i, agent) in [a, b].into_iter().enumerate() {
                engine.read_pose(agent, &mut local[i], &mut world[i]);
            }
            assert_eq!(local[0], local[1]);
            assert_eq!(world[0], world[1]);
        }
    }
    let stats = cached.cache().unwrap().stats();
    assert_eq!((stats.hits, stats.misses, stats.entries), (12, 12, 12));
    assert!((stats.hit_rate() - 0.5).abs() < 1e-12);
}

#[test]
fn a_change_of_any_input_misses() {
    let cache = Arc::new(PlanCache::new(256 << 20));
    let planner = |assets: Assets, cfg: &CrowdConfig| {
        BlockPlanner::with_cache(Arc::new(assets), cfg, Some(Arc::clone(&cache))).unwrap()
    };
    let base = planner(Assets::builtin(), &config());
    let doc = feed_doc(&base, 5, 3);
    assert!(!base.plan(&doc, &rest()).cached);
    assert!(base.plan(&doc, &rest()).cached);
    // Equal inputs built again share the entries.
    assert!(
        planner(Assets::builtin(), &config())
            .plan(&doc, &rest())
            .cached
    );

    let mut variants: Vec<(&str, Assets, CrowdConfig)> = Vec::new();
    let with = |f: &dyn Fn(&mut Assets)| {
        let mut a = Assets::builtin();
        f(&mut a);
        a
    };
    variants.push((
        "skeleton",
        with(&|a| {
            let mut offsets = a.skeleton.offsets().to_vec();
            offsets[a.skeleton.joint("l_elbow").unwrap()] *= 1.05;
            a.skeleton = Arc::new(a.skeleton.with_offsets(offsets).unwrap());
        }),
        config(),
    ));
    variants.push((
        "lexicon hand shape",
        with(&|a| a.lexicon.shapes.get_mut("open").unwrap().index[0] += 0.1),
        config(),
    ));
    variants.push((
        "lexicon gesture",
        with(&|a| {
            let text = include_str!("../data/lexicon/default.ron").replacen(
                "YLowerC, ZNear), shape: \"open\"",
                "YCC, ZNear), shape: \"open\"",
                1,
            );
            a.lexicon = gestus::lexicon::Lexicon::from_ron_str(&text, "edited.ron").unwrap();
        }),
        config(),
    ));
    variants.push((
        "torso lexicon",
        with(&|a| {
            let first = a.torso.torso.keys().next().unwrap().clone();
            a.torso.torso.get_mut(&first).unwrap()[0].x += 0.1;
        }),
        config(),
    ));
    variants.push((
        "stroke paths",
        with(&|a| a.strokes = Default::default()),
        config(),
    ));
    variants.push((
        "gathering",
        with(&|a| a.gathering.merge_window = 0.08),
        config(),
    ));
    variants.push((
        "baseline expressivity",
        with(&|a| a.expressivity.baseline.spc = 0.2),
        config(),
    ));
    variants.push((
        "schedule",
        with(&|a| a.schedule.speech_words_per_minute = 200.0),
        config(),
    ));
    variants.push((
        "scene",
        with(&|a| {
            a.scene
                .objects
                .insert("lamp".into(), Vec3::new(1.0, 1.5, 2.0));
        }),
        config(),
    ));
    variants.push((
        "voice",
        with(&|a| a.schedule.voice = Some(Arc::new(gestus::voice::RateModel::new(150.0)))),
        config(),
    ));
    variants.push((
        "path keys per second",
        Assets::builtin(),
        CrowdConfig {
            path_keys_per_second: 2.0,
            ..config()
        },
    ));
    variants.push((
        "IK samples per second",
        Assets::builtin(),
        CrowdConfig {
            ik_samples_per_second: 60.0,
            ..config()
        },
    ));
    variants.push((
        "per-frame IK",
        Assets::builtin(),
        CrowdConfig {
            per_frame_ik: false,
            ..config()
        },
    ));
    for (what, assets, cfg) in variants {
        let p = planner(assets, &cfg);
        assert!(!p.plan(&doc, &rest()).cached, "{what}: a changed input hit");
        assert!(p.plan(&doc, &rest()).cached, "{what}: not kept");
    }

    // Content: each edit of the block's text misses.
    let mut text = String::new();
    feed::block(5, 3, &Scene::default(), &mut text);
    let edits: Vec<(&str, String)> = vec![
        (
            "expressivity",
            replace_nth_number(&text, "<SPC.value>", 0.01),
        ),
        ("timing", replace_nth_number(&text, "start=\"", 0.01)),
        ("lexeme", swap_first_gesture(&text)),
        ("head", swap_head(&text)),
        (
            "composition",
            text.replacen("<bml ", "<bml composition=\"APPEND\" ", 1),
        ),
        (
            "behaviour id",
            text.replace("\"g0\"", "\"gA\"")
                .replace("g0:stroke", "gA:stroke"),
        ),
    ];
    for (what, edited) in edits {
        assert_ne!(edited, text, "{what}: the edit changed nothing");
        let doc = base.parse(&edited, what).unwrap();
        assert!(
            !base.plan(&doc, &rest()).cached,
            "{what}: a changed block hit"
        );
    }
}

/// `text` with the number after the first `marker` raised by `by`.
fn replace_nth_number(text: &str, marker: &str, by: f64) -> String {
    let at = text.find(marker).unwrap() + marker.len();
    let len = text[at..]
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .unwrap();
    let value: f64 = text[at..at + len].parse().unwrap();
    format!("{}{:.2}{}", &text[..at], value + by, &text[at + len..])
}

/// `text` with its first gesture's lexeme changed to another.
fn swap_first_gesture(text: &str) -> String {
    let at = text.find("lexeme=\"").unwrap() + "lexeme=\"".len();
    let end = at + text[at..].find('"').unwrap();
    let to = if &text[at..end] == "BEAT" {
        "WAVE"
    } else {
        "BEAT"
    };
    format!("{}{to}{}", &text[..at], &text[end..])
}

/// `text` with its head movement changed to another lexeme.
fn swap_head(text: &str) -> String {
    for (from, to) in [
        ("\"NOD\"", "\"SHAKE\""),
        ("\"SHAKE\"", "\"TILT\""),
        ("\"TILT\"", "\"NOD\""),
    ] {
        if text.contains(from) {
            return text.replace(from, to);
        }
    }
    panic!("no head lexeme in {text}");
}

#[test]
fn a_reference_to_a_block_by_name_keeps_the_block_id_in_the_key() {
    let planner = BlockPlanner::new(Arc::new(Assets::builtin()), &config()).unwrap();
    let mut text = String::new();
    feed::block(2, 0, &Scene::default(), &mut text);
    // The head starts at the first gesture's stroke named through its own block: the
    // same plan as a local reference. Renamed, the block's reference names a block that
    // does not exist: another plan, so it must miss.
    let own = text.replace("start=\"g0:stroke\"", "start=\"a2b0:g0:stroke\"");
    let other = own.replace("id=\"a2b0\"", "id=\"zz\"");
    let a = planner.plan(&planner.parse(&own, "own").unwrap(), &rest());
    let b = planner.plan(&planner.parse(&other, "other").unwrap(), &rest());
    assert!(!a.cached && !b.cached);
    assert_ne!(a.digest, b.digest);
}

#[test]
fn the_cache_keeps_within_its_capacity_dropping_the_least_recently_used() {
    let probe = BlockPlanner::with_cache(Arc::new(Assets::builtin()), &config(), None).unwrap();
    let bytes = probe
        .plan_afresh(&feed_doc(&probe, 0, 0), &rest())
        .unwrap()
        .clip
        .heap_bytes();
    // Room for about three plans of the feed.
    let cache = Arc::new(PlanCache::new(3 * bytes + bytes / 2));
    let planner = BlockPlanner::with_cache(
        Arc::new(Assets::builtin()),
        &config(),
        Some(Arc::clone(&cache)),
    )
    .unwrap();
    for agent in 0..10 {
        assert!(!planner.plan(&feed_doc(&planner, agent, 0), &rest()).cached);
        // Agent 0's block stays in use, so it is never the least recently used.
        assert!(planner.plan(&feed_doc(&planner, 0, 0), &rest()).cached || agent == 0);
        let stats = cache.stats();
        assert!(stats.bytes <= cache.capacity(), "{stats:?}");
    }
    let stats = cache.stats();
    assert!(stats.evictions >= 6 && stats.entries <= 4, "{stats:?}");
    assert!(
        planner.plan(&feed_doc(&planner, 9, 0), &rest()).cached,
        "the newest is kept"
    );
    assert!(
        !planner.plan(&feed_doc(&planner, 1, 0), &rest()).cached,
        "an old one was dropped"
    );
    // A cache of no bytes keeps nothing.
    let none = Arc::new(PlanCache::new(0));
    let p = BlockPlanner::with_cache(
        Arc::new(Assets::builtin()),
        &config(),
        Some(Arc::clone(&none)),
    )
    .unwrap();
    let doc = feed_doc(&p, 0, 0);
    assert!(!p.plan(&doc, &rest()).cached && !p.plan(&doc, &rest()).cached);
    assert_eq!(none.stats().entries, 0);
}

#[test]
fn the_rest_posture_and_a_placed_character_are_in_the_key() {
    let planner = BlockPlanner::new(Arc::new(Assets::builtin()), &config()).unwrap();
    let shift = r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="s" characterId="agent3"><postureShift id="p"><pose part="ARMS" lexeme="ARMS_AKIMBO"/></postureShift></bml>"#;
    let shift = planner.parse(shift, "shift").unwrap();
    let akimbo = planner
        .plan(&shift, &rest())
        .plan
        .unwrap()
        .rest
        .expect("the shift leaves another rest posture");
    let doc = feed_doc(&planner, 3, 0);
    assert!(!planner.plan(&doc, &rest()).cached);
    let from_akimbo = planner.plan(&doc, &akimbo);
    assert!(!from_akimbo.cached, "another rest posture hit");
    assert!(planner.plan(&doc, &akimbo).cached);
    let afresh = planner.plan_afresh(&doc, &akimbo).unwrap();
    assert_same_clip(&from_akimbo.plan.unwrap().clip, &afresh.clip);

    // In a scene that places the character, the character is part of the block.
    let mut assets = Assets::builtin();
    let placement = Placement {
        position: Vec3::new(1.0, 0.0, 2.0),
        facing: 0.5,
    };
    assets.scene.characters.insert("agent3".into(), placement);
    let placed = BlockPlanner::new(Arc::new(assets), &config()).unwrap();
    let doc = feed_doc(&placed, 3, 0);
    assert!(!placed.plan(&doc, &rest()).cached);
    assert!(placed.plan(&doc, &rest()).cached);
    let elsewhere = placed.plan(&renamed(&placed, 3), &rest());
    assert!(!elsewhere.cached, "another character of the scene hit");
}
