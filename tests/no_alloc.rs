//! Per-frame passes allocate nothing: a counting global allocator over many engine steps.

use std::sync::Arc;

use gestus::body::Pose;
use gestus::body::Skeleton;
use gestus::engine::{Clip, Engine, Rate};
use gestus::expressivity::Ease;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn engine_steps_do_not_allocate() {
    let skel = Arc::new(Skeleton::default_body());
    let mut poses = Vec::new();
    for k in 0..5 {
        let mut p = Pose::rest(&skel);
        for (j, q) in p.local.iter_mut().enumerate() {
            *q = glam::Quat::from_rotation_x(0.01 * (j + k) as f32);
        }
        poses.push(p);
    }
    let keys: Vec<_> = poses
        .iter()
        .enumerate()
        .map(|(k, p)| (k as f32 * 0.25, p, Ease::InOutSine))
        .collect();
    let clip = Arc::new(Clip::new(skel.len(), &keys).unwrap());
    // 37 agents, and 3 930 whose output (over 4 MiB) goes out by non-temporal stores
    // through each worker's stage. One test, so that no other test's allocations
    // fall between the counts.
    for (agents, frames) in [(37, 120), (3_930, 12)] {
        let mut engine = Engine::new(Arc::clone(&skel));
        for _ in 0..agents {
            engine.add_agent(Arc::clone(&clip));
        }
        // Every kind of pack work, timed: full rate, interpolating and holding packs.
        engine.set_timed(true);
        engine.set_rate(1, Rate::Interpolate(4));
        engine.set_rate(2, Rate::Hold(4));
        engine.set_rate(3, Rate::Interpolate(2));
        // Warm up: the rayon pool starts, every worker of it (see the fresh pool below).
        rayon::broadcast(|_| ());
        engine.play(10, 1.0 / 60.0, |_| {}).unwrap();
        let mut counts = Vec::with_capacity(200);
        // Frames over two seconds (the small crowd: every agent passes every key).
        // Counted between frames, inside the loop, so that entering the pool once is
        // not charged to the frames. Each frame writes every agent's world positions.
        let mut world = vec![glam::Vec3::ZERO; engine.agents() * skel.len()];
        let dt = 2.0 / frames as f32;
        rayon::scope(|_| {
            for _ in 0..frames {
                engine.step_into(dt, &mut world).unwrap();
                counts.push(allocations());
            }
        });
        let during = counts.last().unwrap() - counts[0];
        assert_eq!(
            during, 0,
            "{agents} agents: engine steps allocated {during} times"
        );
    }

    // Engines built in a fresh pool, stepped from their very first frame, two of them in
    // turn on the same workers: each engine's sampling contexts are its own, sized when
    // it was built, so neither a first frame on a worker nor a change of engine there
    // sizes or copies buffers.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    // Every worker running first: a worker allocates as it starts, and one starting
    // late on a loaded machine would do so between the counts.
    pool.broadcast(|_| ());
    pool.install(|| {
        let built = || {
            let mut e = Engine::new(Arc::clone(&skel));
            for _ in 0..37 {
                e.add_agent(Arc::clone(&clip));
            }
            e.set_rate(1, Rate::Interpolate(4));
            e
        };
        let (mut a, mut b) = (built(), built());
        let mut world = vec![glam::Vec3::ZERO; a.agents() * skel.len()];
        rayon::scope(|_| {
            let before = allocations();
            for _ in 0..60 {
                a.step_into(1.0 / 30.0, &mut world).unwrap();
                b.step(1.0 / 30.0).unwrap();
            }
            let during = allocations() - before;
            assert_eq!(
                during, 0,
                "engines in a fresh pool allocated {during} times"
            );
        });
    });
}
