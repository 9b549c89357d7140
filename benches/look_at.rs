//! Following a moving target: what the per-frame look-at pass costs per agent and frame,
//! against re-planning the clip (targeting, gathering, key postures: what the server's
//! clip builder would run for every move), in the same run.

use criterion::{criterion_group, criterion_main, Criterion};
use glam::Vec3;

#[path = "support/bench.rs"]
mod bench;
#[path = "support/tail.rs"]
mod tail;
use bench::timed;

use gestus::bml;
use gestus::body::Pose;
use gestus::pose::LookAt;
use gestus::realize::{Agent, Assets, Planner};
use gestus::scene::Scene;

fn follow(c: &mut Criterion) {
    let mut scene = Scene::default();
    scene
        .objects
        .insert("ball".into(), Vec3::new(0.8, 1.6, 1.5));
    let mut assets = Assets::builtin();
    assets.set_scene(scene);
    let planner = Planner::new(&assets).unwrap();
    let text = r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="b"><gazeShift id="g" target="ball" influence="SHOULDER"/></bml>"#;
    let planned = planner
        .plan(&bml::parse(text, "bench").unwrap(), &assets)
        .unwrap();
    let track = planned.motion.tracking[0].clone();
    let skel = &assets.skeleton;
    let (_, held) = planned.motion.postures.keys.last().unwrap().clone();

    let mut group = c.benchmark_group("follow_target");
    let mut look = LookAt::new(skel).unwrap();
    let mut pose = held.clone();
    let mut i = 0u32;
    timed(&mut group, "follow_target", "look_at_pass", || {
        i = i.wrapping_add(1);
        let now = Vec3::new(0.8 - 0.001 * (i % 1000) as f32, 1.6, 1.5);
        pose.local.copy_from_slice(&held.local);
        look.apply(skel, &mut pose.local, pose.root, &track, now, 1.0);
    });
    let rest = planned.motion.rest.clone();
    let from: Pose = held.clone();
    group.sample_size(20);
    timed(&mut group, "follow_target", "replan_clip", || {
        let agent = Agent {
            character: None,
            scene: &assets.scene,
            rest: &rest,
            pose: Some(&from),
        };
        planner
            .motion(&planned.schedule.behaviours, &assets, &agent)
            .unwrap()
    });
    group.finish();
}

/// The binary's allocator, so that what allocates is timed as `gestus` runs it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, follow);
criterion_main!(benches);
