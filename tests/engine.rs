//! The SoA engine against the scalar reference, and rigid-body invariants of its output.

use std::sync::Arc;

use gestus::engine::scalar::ScalarAgent;
use gestus::engine::{Clip, Ease, Engine};
use gestus::pose::Pose;
use gestus::skeleton::Skeleton;
use glam::{EulerRot, Quat};

/// A clip of `keys` random postures (all joints within ±0.8 rad per axis), deterministic.
fn random_clip(skel: &Skeleton, keys: usize, seed: u32) -> Clip {
    let mut s = seed.wrapping_mul(2_654_435_761).max(1);
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        (s as f32 / u32::MAX as f32) * 1.6 - 0.8
    };
    let poses: Vec<Pose> = (0..keys)
        .map(|_| {
            let mut p = Pose::rest(skel);
            for q in &mut p.local {
                *q = Quat::from_euler(EulerRot::XYZ, next(), next(), next());
            }
            p.root += glam::Vec3::new(next(), 0.0, next()) * 0.1;
            p
        })
        .collect();
    let eases = [Ease::Linear, Ease::InOutSine, Ease::OutQuad, Ease::OutBack];
    let list: Vec<_> = poses
        .iter()
        .enumerate()
        .map(|(k, p)| (k as f32 * 0.3 + (k % 3) as f32 * 0.05, p, eases[k % 4]))
        .collect();
    Clip::new(skel.len(), &list).unwrap()
}

#[test]
fn soa_engine_matches_scalar_reference() {
    let skel = Arc::new(Skeleton::default_body());
    let mut engine = Engine::new(Arc::clone(&skel));
    let mut reference = Vec::new();
    // 13 agents: one full pack and a partial one.
    for i in 0..13 {
        let clip = Arc::new(random_clip(&skel, 6 + i % 4, i as u32 + 1));
        engine.add_agent(Arc::clone(&clip));
        reference.push(ScalarAgent::new(&skel, clip));
    }
    let (mut worst_angle, mut worst_pos) = (0.0f32, 0.0f32);
    for _frame in 0..150 {
        engine.step(1.0 / 60.0);
        for (a, r) in reference.iter_mut().enumerate() {
            r.step(&skel, 1.0 / 60.0);
            for j in 0..skel.len() {
                let q = engine.local_rotation(a, j);
                let angle = 2.0 * q.dot(r.local[j]).abs().min(1.0).acos();
                worst_angle = worst_angle.max(angle.to_degrees());
                worst_pos = worst_pos.max(engine.world_position(a, j).distance(r.world_pos[j]));
            }
        }
    }
    // The SoA path approximates slerp (< 0.1°); errors accumulate along the chain.
    assert!(worst_angle < 0.1, "local rotation error {worst_angle}°");
    assert!(worst_pos < 2e-3, "world position error {worst_pos} m");
}

#[test]
fn bone_lengths_stay_constant_in_every_frame() {
    let skel = Arc::new(Skeleton::default_body());
    let mut engine = Engine::new(Arc::clone(&skel));
    for i in 0..9 {
        engine.add_agent(Arc::new(random_clip(&skel, 8, 100 + i)));
    }
    for _ in 0..120 {
        engine.step(1.0 / 50.0);
        for a in 0..engine.agents() {
            for j in 1..skel.len() {
                let p = skel.parents[j] as usize;
                let len = engine
                    .world_position(a, j)
                    .distance(engine.world_position(a, p));
                let rest = skel.offsets[j].length();
                assert!(
                    (len - rest).abs() < 1e-5,
                    "agent {a} joint {} length {len} vs {rest}",
                    skel.names[j]
                );
            }
        }
    }
}

#[test]
fn agents_hold_the_last_key_after_their_clip_ends() {
    let skel = Arc::new(Skeleton::default_body());
    let clip = Arc::new(random_clip(&skel, 3, 7));
    let mut engine = Engine::new(Arc::clone(&skel));
    engine.add_agent(Arc::clone(&clip));
    engine.seek(0, clip.duration() + 5.0);
    let last = clip.posture(clip.keys() - 1);
    for (j, q) in last.iter().enumerate() {
        assert!(engine.local_rotation(0, j).dot(*q).abs() > 1.0 - 1e-5);
    }
}

#[test]
fn reduced_update_rate_holds_then_catches_up_exactly() {
    let skel = Arc::new(Skeleton::default_body());
    let clip = Arc::new(random_clip(&skel, 8, 42));
    let mut full = Engine::new(Arc::clone(&skel));
    let mut lod = Engine::new(Arc::clone(&skel));
    for _ in 0..10 {
        full.add_agent(Arc::clone(&clip));
        lod.add_agent(Arc::clone(&clip));
    }
    lod.set_interval(1, 3);
    let wrist = skel.joint("r_wrist").unwrap();
    let mut updates = 0;
    for _ in 0..90 {
        let before = lod.world_position(9, wrist);
        let f = full.step(1.0 / 60.0);
        let l = lod.step(1.0 / 60.0);
        assert_eq!(f.updated, 2);
        assert!(l.max_held <= 2, "held {} frames", l.max_held);
        if l.updated == 2 {
            updates += 1;
            // Agent 9 lives in pack 1: after an update it is where full rate is.
            assert!((lod.time(9) - full.time(9)).abs() < 1e-4);
            assert!(
                lod.world_position(9, wrist)
                    .distance(full.world_position(9, wrist))
                    < 1e-4
            );
        } else {
            assert_eq!(l.held, 1);
            assert_eq!(
                lod.world_position(9, wrist),
                before,
                "a held pack keeps its pose"
            );
        }
        // Pack 0 is untouched by pack 1's level of detail.
        assert!(
            lod.world_position(3, wrist)
                .distance(full.world_position(3, wrist))
                < 1e-6
        );
    }
    assert_eq!(updates, 30);
}

#[test]
fn every_kernel_computes_the_same_poses() {
    use gestus::engine::Kernel;
    let skel = Arc::new(Skeleton::default_body());
    let mut engines: Vec<Engine> = [Kernel::Baseline, Kernel::detect()]
        .into_iter()
        .map(|k| {
            let mut e = Engine::new(Arc::clone(&skel));
            for i in 0..11 {
                e.add_agent(Arc::new(random_clip(&skel, 5, 300 + i)));
            }
            e.set_kernel(k);
            e
        })
        .collect();
    for _ in 0..60 {
        for e in &mut engines {
            e.step(1.0 / 30.0);
        }
        for a in 0..11 {
            for j in 0..skel.len() {
                let d = engines[0]
                    .world_position(a, j)
                    .distance(engines[1].world_position(a, j));
                assert!(d < 1e-5, "kernels differ by {d} m");
            }
        }
    }
}
