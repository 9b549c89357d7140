//! The SoA engine against the scalar reference, and rigid-body invariants of its output.

use std::sync::Arc;

use gestus::body::Pose;
use gestus::body::Skeleton;
use gestus::engine::reference::ScalarAgent;
use gestus::engine::{Clip, Engine, Rate, StepError, Work};
use gestus::expressivity::Ease;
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
        engine.step(1.0 / 60.0).unwrap();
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
fn looped_clips_play_again_from_the_start_as_the_scalar_reference_does() {
    let skel = Arc::new(Skeleton::default_body());
    let mut engine = Engine::new(Arc::clone(&skel));
    let mut reference = Vec::new();
    let mut durations = Vec::new();
    for i in 0..11 {
        let clip = Arc::new(random_clip(&skel, 3 + i % 4, i as u32 + 7));
        durations.push(clip.duration());
        engine.add_agent(Arc::clone(&clip));
        reference.push(ScalarAgent::new(&skel, clip));
    }
    let (mut restarts, mut worst_pos) = (0, 0.0f32);
    for _frame in 0..400 {
        let before: Vec<f32> = (0..11).map(|a| engine.time(a)).collect();
        engine.loop_clips();
        reference.iter_mut().for_each(ScalarAgent::loop_clip);
        engine.step(1.0 / 60.0).unwrap();
        for (a, r) in reference.iter_mut().enumerate() {
            r.step(&skel, 1.0 / 60.0);
            if engine.time(a) < before[a] {
                restarts += 1;
            }
            // Never past the end by a frame or more: the agent keeps looping.
            assert!(
                engine.time(a) < durations[a] + 1.0 / 60.0,
                "agent {a} held its end"
            );
            for j in 0..skel.len() {
                worst_pos = worst_pos.max(engine.world_position(a, j).distance(r.world_pos[j]));
            }
        }
    }
    // 6.7 s over clips of 0.7-1.6 s: every agent loops at least four times.
    assert!(restarts >= 11 * 4, "{restarts} restarts");
    assert!(worst_pos < 2e-3, "world position error {worst_pos} m");
}

/// Two engines with the same `agents`, agent `a` playing `clips[a % clips.len()]`.
fn twins(skel: &Arc<Skeleton>, clips: &[Arc<Clip>], agents: usize) -> (Engine, Engine) {
    let mut engines = (Engine::new(Arc::clone(skel)), Engine::new(Arc::clone(skel)));
    for a in 0..agents {
        let clip = &clips[a % clips.len()];
        engines.0.add_agent(Arc::clone(clip));
        engines.1.add_agent(Arc::clone(clip));
    }
    engines
}

#[test]
fn any_thread_count_steps_every_pack_once_to_the_same_poses() {
    // 37 agents (five packs, the last partial) with packs at every rate, on pools with
    // fewer, as many and more threads than chunks per thread: every pack steps exactly
    // once a frame (its stats count it) and the output is the same to the bit.
    let skel = Arc::new(Skeleton::default_body());
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut engine = Engine::new(Arc::clone(&skel));
        for i in 0..37 {
            engine.add_agent(Arc::new(random_clip(&skel, 5, 500 + i)));
        }
        engine.set_rate(1, Rate::Interpolate(2));
        engine.set_rate(3, Rate::Hold(4));
        let mut world = vec![glam::Vec3::ZERO; 37 * skel.len()];
        let mut packs = 0;
        pool.install(|| {
            for _ in 0..30 {
                packs += engine
                    .step_into(1.0 / 60.0, &mut world)
                    .unwrap()
                    .packs
                    .iter()
                    .sum::<usize>();
            }
        });
        (packs, world)
    };
    let one = run(1);
    assert_eq!(one.0, 30 * 5);
    for threads in [2, 3, 8] {
        assert!(run(threads) == one, "{threads} threads");
    }
}

#[test]
fn a_streamed_output_holds_the_poses_the_packs_keep() {
    // 3 930 agents: an output just over 4 MiB, which the engine writes by non-temporal
    // stores; an engine stepped alone keeps the same poses in its packs, to the bit.
    let skel = Arc::new(Skeleton::default_body());
    let agents = 3_930;
    let clips: Vec<Arc<Clip>> = (0..7)
        .map(|i| Arc::new(random_clip(&skel, 5, 700 + i)))
        .collect();
    let (mut streamed, mut kept) = twins(&skel, &clips, agents);
    for e in [&mut streamed, &mut kept] {
        e.set_rate(2, Rate::Interpolate(2));
        e.set_rate(5, Rate::Hold(4));
    }
    let joints = skel.len();
    let mut world = vec![glam::Vec3::NAN; agents * joints];
    assert!(std::mem::size_of_val(&world[..]) >= 4 << 20);
    let (mut local, mut pose) = (vec![Quat::IDENTITY; joints], vec![glam::Vec3::ZERO; joints]);
    for frame in 0..6 {
        streamed.step_into(1.0 / 30.0, &mut world).unwrap();
        kept.step(1.0 / 30.0).unwrap();
        for a in 0..agents {
            kept.read_pose(a, &mut local, &mut pose);
            assert!(
                world[a * joints..(a + 1) * joints] == pose[..],
                "frame {frame}, agent {a}"
            );
        }
    }
}

#[test]
fn bone_lengths_stay_constant_in_every_frame() {
    let skel = Arc::new(Skeleton::default_body());
    let mut engine = Engine::new(Arc::clone(&skel));
    for i in 0..9 {
        engine.add_agent(Arc::new(random_clip(&skel, 8, 100 + i)));
    }
    for _ in 0..120 {
        engine.step(1.0 / 50.0).unwrap();
        for a in 0..engine.agents() {
            for j in 1..skel.len() {
                let p = skel.parents()[j] as usize;
                let len = engine
                    .world_position(a, j)
                    .distance(engine.world_position(a, p));
                let rest = skel.offsets()[j].length();
                assert!(
                    (len - rest).abs() < 1e-5,
                    "agent {a} joint {} length {len} vs {rest}",
                    skel.names()[j]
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
    engine.seek(0, clip.duration() + 5.0).unwrap();
    let last = clip.posture(clip.keys() - 1);
    for (j, q) in last.enumerate() {
        assert!(engine.local_rotation(0, j).dot(q).abs() > 1.0 - 1e-5);
    }
}

#[test]
fn bad_time_steps_and_outputs_are_refused_and_change_nothing() {
    let skel = Arc::new(Skeleton::default_body());
    let mut engine = Engine::new(Arc::clone(&skel));
    for i in 0..9 {
        engine.add_agent(Arc::new(random_clip(&skel, 5, i + 3)));
    }
    engine.step(0.4).unwrap();
    let pose = |e: &Engine| -> Vec<Quat> {
        (0..e.agents())
            .flat_map(|a| (0..skel.len()).map(move |j| (a, j)))
            .map(|(a, j)| e.local_rotation(a, j))
            .collect()
    };
    let (before, times) = (pose(&engine), engine.time(8));
    for dt in [f32::NAN, -1.0 / 60.0, f32::INFINITY, f32::NEG_INFINITY] {
        assert!(matches!(engine.step(dt), Err(StepError::Time(t)) if t.to_bits() == dt.to_bits()));
        let mut world = vec![glam::Vec3::ZERO; engine.agents() * skel.len()];
        assert!(matches!(
            engine.step_into(dt, &mut world),
            Err(StepError::Time(_))
        ));
        assert!(matches!(
            engine.play(3, dt, |_| {}),
            Err(StepError::Time(_))
        ));
        if !dt.is_finite() {
            assert!(matches!(engine.seek(0, dt), Err(StepError::Time(_))));
        }
    }
    let mut short = vec![glam::Vec3::ZERO; engine.agents() * skel.len() - 1];
    assert_eq!(
        engine.step_into(1.0 / 60.0, &mut short),
        Err(StepError::Output {
            expected: engine.agents() * skel.len(),
            got: short.len(),
        })
    );
    assert_eq!(pose(&engine), before, "a refused step moved an agent");
    assert_eq!(engine.time(8), times);
    // A zero step is a frame at the same time.
    engine.step(0.0).unwrap();
    assert_eq!(engine.time(8), times);
}

#[test]
fn reduced_update_rate_holds_then_catches_up_exactly() {
    let skel = Arc::new(Skeleton::default_body());
    let (mut full, mut lod) = twins(&skel, &[Arc::new(random_clip(&skel, 8, 42))], 10);
    lod.set_rate(1, Rate::Hold(3));
    let wrist = skel.joint("r_wrist").unwrap();
    let mut updates = 0;
    for _ in 0..90 {
        let before = lod.world_position(9, wrist);
        let f = full.step(1.0 / 60.0).unwrap();
        let l = lod.step(1.0 / 60.0).unwrap();
        assert_eq!(f.sampled(), 2);
        assert!(l.max_held <= 2, "held {} frames", l.max_held);
        if l.sampled() == 2 {
            updates += 1;
            // Agent 9 lives in pack 1: after an update it is where full rate is.
            assert!((lod.time(9) - full.time(9)).abs() < 1e-4);
            assert!(
                lod.world_position(9, wrist)
                    .distance(full.world_position(9, wrist))
                    < 1e-4
            );
        } else {
            assert_eq!(l.held(), 1);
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
    // Pack 1 (phase 1) samples at once, then at every frame f with (f + 1) % 3 == 0.
    assert_eq!(updates, 31);
}

/// Angle between two rotations, radians: that of `a⁻¹·b`, in f64 and by `atan2`, which
/// (unlike `acos` of the dot product) resolves tiny angles.
fn angle(a: Quat, b: Quat) -> f32 {
    let r = a.as_dquat().conjugate() * b.as_dquat();
    (2.0 * r.xyz().length().atan2(r.w.abs())) as f32
}

#[test]
fn interpolated_packs_move_continuously_between_full_quality_samples() {
    let skel = Arc::new(Skeleton::default_body());
    let clips: Vec<Arc<Clip>> = (0..14)
        .map(|i| Arc::new(random_clip(&skel, 8, 500 + i)))
        .collect();
    let (mut full, mut lod) = twins(&skel, &clips, clips.len());
    // Pack 1 goes through interpolation, full rate and a hold, and back; pack 0 stays.
    let schedule = [
        (0, Rate::Interpolate(4)),
        (50, Rate::Full),
        (70, Rate::Hold(3)),
        (90, Rate::Interpolate(2)),
        (120, Rate::Interpolate(5)),
    ];
    let (n, frames, dt) = (skel.len(), 180, 1.0 / 60.0);
    let lanes = 8..14;
    // Local rotations of pack 1's agents per frame, and what pack 1 did.
    let (mut f_rot, mut l_rot, mut work) = (Vec::new(), Vec::new(), Vec::new());
    for frame in 0..frames {
        if let Some(&(_, rate)) = schedule.iter().find(|(f, _)| *f == frame) {
            lod.set_rate(1, rate);
        }
        full.step(dt).unwrap();
        let s = lod.step(dt).unwrap();
        // Pack 0 samples every frame, so what else happened was pack 1.
        let w = [Work::SampleAhead, Work::Blend, Work::Hold]
            .into_iter()
            .find(|&w| s.packs[w as usize] == 1)
            .unwrap_or(Work::Sample);
        work.push(w);
        for a in 0..8 {
            for j in 0..n {
                // Full rate is untouched by another pack's level, to the bit.
                assert_eq!(lod.world_position(a, j), full.world_position(a, j));
            }
        }
        for a in lanes.clone() {
            for j in 0..n {
                let p = lod.world_position(a, j);
                assert!(p.is_finite() && lod.local_rotation(a, j).is_finite());
                if j > 0 {
                    let len = p.distance(lod.world_position(a, skel.parents()[j] as usize));
                    assert!((len - skel.offsets()[j].length()).abs() < 1e-5, "bone {j}");
                }
                f_rot.push(full.local_rotation(a, j));
                l_rot.push(lod.local_rotation(a, j));
            }
        }
    }
    let per_frame = lanes.len() * n;
    let at = |rot: &[Quat], frame: usize, k: usize| rot[frame * per_frame + k];
    let samples: Vec<usize> = (0..frames)
        .filter(|&f| work[f] != Work::Blend && work[f] != Work::Hold)
        .collect();
    assert!(work.contains(&Work::Blend) && work.contains(&Work::Hold));
    let (mut worst_off, mut blended) = (0.0f32, 0);
    for span in samples.windows(2) {
        let (a, b) = (span[0], span[1]);
        for k in 0..per_frame {
            // At a sample the pose is full quality's (an interpolating pack's pose was
            // sampled ahead for exactly this frame).
            let d = angle(at(&l_rot, b, k), at(&f_rot, b, k));
            assert!(d < 1e-4, "frame {b}: {d} rad off");
            if work[a + 1] != Work::Blend {
                continue;
            }
            // Between samples the pose lies on the arc between full quality's poses at
            // the ends, so it is never further from full quality's pose than full
            // quality moves over the span; and it moves in steps no larger than full
            // quality's largest step there (5% for nlerp's uneven spacing).
            let steps: Vec<f32> = (a + 1..=b)
                .map(|f| angle(at(&f_rot, f, k), at(&f_rot, f - 1, k)))
                .collect();
            let path: f32 = steps.iter().sum();
            let largest = steps.iter().copied().fold(0.0, f32::max);
            for f in a + 1..b {
                let off = angle(at(&l_rot, f, k), at(&f_rot, f, k));
                worst_off = worst_off.max(off);
                assert!(off <= path + 1e-4, "frame {f}: {off} rad off, path {path}");
                let step = angle(at(&l_rot, f, k), at(&l_rot, f - 1, k));
                assert!(
                    step <= 1.05 * largest + 1e-4,
                    "frame {f}: step {step} rad, full quality at most {largest}"
                );
                blended += 1;
            }
        }
    }
    assert!(
        blended > 10_000 && worst_off > 0.0,
        "{blended} blended poses"
    );
}

#[test]
fn seeking_one_agent_of_a_blending_pack_leaves_the_others_blending() {
    let skel = Arc::new(Skeleton::default_body());
    let clips: Vec<Arc<Clip>> = (0..8)
        .map(|i| Arc::new(random_clip(&skel, 6, 900 + i)))
        .collect();
    let (mut a, mut b) = twins(&skel, &clips, clips.len());
    a.set_rate(0, Rate::Interpolate(4));
    b.set_rate(0, Rate::Interpolate(4));
    for frame in 0..40 {
        if frame == 13 {
            // Mid-blend (pack 0 samples at frames 0, 4, 8, 12, 16, …).
            b.set_clip(3, Arc::clone(&clips[0]));
        }
        a.step(1.0 / 60.0).unwrap();
        let s = b.step(1.0 / 60.0).unwrap();
        for lane in (0..8).filter(|&l| l != 3) {
            for j in 0..skel.len() {
                assert_eq!(a.world_position(lane, j), b.world_position(lane, j));
            }
        }
        if (13..16).contains(&frame) {
            // The restarted agent holds its new start pose until the pack samples.
            assert_eq!(s.packs[Work::Blend as usize], 1);
            for (j, q) in clips[0].posture(0).enumerate() {
                assert!(angle(b.local_rotation(3, j), q) < 1e-3);
            }
        }
    }
}

#[test]
fn a_clip_started_for_the_next_step_plays_as_one_set_now() {
    // Three packs: one sampling every frame, one interpolating, one holding; clips change
    // mid-blend and mid-hold. Restarting inside the step gives the same poses, to the bit.
    let skel = Arc::new(Skeleton::default_body());
    let clips: Vec<Arc<Clip>> = (0..6)
        .map(|i| Arc::new(random_clip(&skel, 5, 300 + i)))
        .collect();
    let (mut now, mut next) = twins(&skel, &clips, 24);
    for e in [&mut now, &mut next] {
        e.set_rate(1, Rate::Interpolate(4));
        e.set_rate(2, Rate::Hold(4));
    }
    let mut world = [
        vec![glam::Vec3::ZERO; 24 * skel.len()],
        vec![glam::Vec3::ZERO; 24 * skel.len()],
    ];
    for frame in 0..40 {
        if frame % 7 == 5 {
            for a in [frame % 8, 8 + frame % 8, 16 + frame % 8] {
                let clip = &clips[(a + frame) % 6];
                now.set_clip(a, Arc::clone(clip));
                next.start_clip(a, Arc::clone(clip));
                assert_eq!(next.time(a), 0.0);
            }
        }
        let (a, b) = world.split_at_mut(1);
        assert_eq!(
            now.step_into(1.0 / 60.0, &mut a[0]).unwrap().packs,
            next.step_into(1.0 / 60.0, &mut b[0]).unwrap().packs
        );
        assert_eq!(world[0], world[1], "frame {frame}");
        for agent in 0..24 {
            assert_eq!(now.time(agent), next.time(agent));
        }
    }
}

#[test]
fn every_kernel_computes_the_same_poses() {
    use gestus::engine::Kernel;
    if Kernel::detect() == Kernel::Baseline {
        println!("skipped: this CPU has no AVX2, the baseline is the only kernel");
        return;
    }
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
            e.step(1.0 / 30.0).unwrap();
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
