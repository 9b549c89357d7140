//! Per-frame arm solves allocate nothing: a counting global allocator around many frames of
//! the batched and the scalar solver (including lanes that take the swivel search, the
//! retry from the rest girdle and the scalar wrist-orientation path).

use gestus::body::{Side, Skeleton};
use gestus::engine::LANES;
use gestus::ik::{ArmBatch, ChainBase, IkParams};
use glam::{Quat, Vec3};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn arm_solves_do_not_allocate() {
    let skel = Skeleton::default_body();
    let mut batch = ArmBatch::new(&skel).unwrap();
    let chains = [Side::Left, Side::Right].map(|s| batch.chain(s).clone());
    let shoulder = chains
        .each_ref()
        .map(|c| c.forward(&[Quat::IDENTITY; 5])[2]);
    let base = ChainBase {
        rot: Quat::from_rotation_y(0.2),
        pos: Vec3::new(0.0, 1.3, 0.0),
    };
    for lane in 0..LANES {
        let params = IkParams {
            openness: lane as f32 / 7.0,
            wrist_orientation: (lane == 3).then_some(Quat::from_rotation_z(0.5)),
            ..IkParams::default()
        };
        batch.set_arm(
            lane,
            if lane % 2 == 0 {
                Side::Left
            } else {
                Side::Right
            },
            &params,
        );
    }
    batch.remove(6);
    let mut scalar = [[Quat::IDENTITY; 5]; 2];
    let (mut reached, mut missed) = (0, 0);
    let mut before = 0;
    for frame in 0..121 {
        // Frame 0 warms up: what the first call initialises once is not per-frame work.
        if frame == 1 {
            before = allocations();
        }
        let a = frame as f32 * 0.05;
        for lane in 0..LANES {
            let s = lane % 2;
            // Near, far (out of reach) and behind-the-body targets in turn.
            let r = 0.2 + 0.5 * ((a + lane as f32).sin() * 0.5 + 0.5);
            let local =
                shoulder[s] + Vec3::new(r * (a * 1.3).cos(), r * a.sin(), r * (a * 0.7).cos());
            batch.set_target(lane, &base, base.to_world(local));
        }
        for solve in batch.solve(8) {
            (reached, missed) = if solve.reached {
                (reached + 1, missed)
            } else {
                (reached, missed + 1)
            };
        }
        for (s, chain) in chains.iter().enumerate() {
            let t = base.to_world(shoulder[s] + Vec3::new(0.3 * a.cos(), -0.2, 0.3 * a.sin()));
            chain.solve_in(&base, &mut scalar[s], t, &IkParams::default());
        }
    }
    let count = allocations() - before;
    assert!(
        reached > 0 && missed > 0,
        "both kinds of target: {reached} / {missed}"
    );
    assert_eq!(count, 0, "{count} allocations in 120 frames");
}
