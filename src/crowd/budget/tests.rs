use super::*;
use crate::body::Pose;
use crate::body::Skeleton;
use crate::crowd::Level;
use crate::engine::{Clip, Engine, FrameStats};
use std::sync::Arc;

fn engine(packs: usize) -> Engine {
    let skel = Arc::new(Skeleton::default_body());
    let clip = Arc::new(Clip::hold(&Pose::rest(&skel)));
    let mut e = Engine::new(skel);
    for _ in 0..packs * crate::lanes::LANES {
        e.add_agent(Arc::clone(&clip));
    }
    e
}

/// The rate ladder without an IK level.
fn config(budget_ms: Option<f32>) -> CrowdConfig {
    CrowdConfig {
        budget_ms,
        min_frames_per_level: 5,
        levels: vec![
            Level::Full,
            Level::Interpolate(2),
            Level::Interpolate(4),
            Level::Hold(4),
            Level::Hold(8),
        ],
        ..CrowdConfig::default()
    }
}

/// A frame of `packs` per kind of work taking `busy_ms` thread milliseconds per kind,
/// on two threads with a sample + FK pass overhead of 0.3 ms and 1 ms for the rest,
/// planning nothing.
fn observe(b: &mut Budget, packs: [usize; 4], busy_ms: [f64; 4]) {
    observe_with_rest(b, packs, busy_ms, 1.0);
}

/// As [`observe`], with `rest_ms` for the rest.
fn observe_with_rest(b: &mut Budget, packs: [usize; 4], busy_ms: [f64; 4], rest_ms: f64) {
    let engine = FrameStats {
        packs,
        busy_ns: busy_ms.map(|m| (m * 1e6).round() as u64),
        ..FrameStats::default()
    };
    let pass_ms = busy_ms.iter().sum::<f64>() / 2.0 + 0.3;
    let r = FrameReport {
        pass_s: [0.0, 0.0, pass_ms * 1e-3],
        engine,
        ..FrameReport::default()
    };
    b.observe(&r, 2, rest_ms * 1e-3);
}

fn levels(b: &Budget) -> Vec<u8> {
    (0..10).map(|p| b.level(p)).collect()
}

#[test]
fn overruns_degrade_least_significant_first_and_room_restores() {
    let mut e = engine(10);
    let significance: Vec<f32> = (0..10).map(|p| p as f32).collect();
    let cfg = CrowdConfig {
        smoothing: 1.0,
        planning_share: 0.0,
        ..config(Some(5.1))
    };
    // With half the frame reserved for planning the packs get 2.55 ms: nine degrade.
    let mut shared = Budget::new(
        CrowdConfig {
            planning_share: 0.5,
            ..cfg.clone()
        },
        &significance,
    );
    observe(&mut shared, [10, 0, 0, 0], [10.0, 0.0, 0.0, 0.0]);
    assert!(
        shared.adjust(100, &mut engine(10), 0) > 10,
        "packs drop several levels at once"
    );
    assert!(shared.predicted_s() <= 0.00255 + 1e-9);
    assert_eq!(shared.degraded_packs(), 9);
    // 10 packs sampled at 1 ms of thread time each on 2 threads: 0.5 ms per pack,
    // 6.3 ms with the overhead and the rest, against a 5.1 ms budget.
    let mut b = Budget::new(cfg, &significance);
    observe(&mut b, [10, 0, 0, 0], [10.0, 0.0, 0.0, 0.0]);
    assert!((b.predicted_s() - 6.3e-3).abs() < 1e-9);
    // Blends are not measured yet, so they are priced as samples and save nothing:
    // the least significant packs go down the whole ladder (Hold(4) saves 0.375 ms,
    // Hold(8) 0.0625 ms more) before the next is touched.
    assert_eq!(b.adjust(100, &mut e, 0), 11);
    assert!((b.predicted_s() - 5.05e-3).abs() < 1e-9);
    assert_eq!(levels(&b), [4, 4, 3, 0, 0, 0, 0, 0, 0, 0]);
    assert_eq!(
        (e.rate(0), e.rate(2), e.rate(9)),
        (Rate::Hold(8), Rate::Hold(4), Rate::Full)
    );
    // Cheaper samples (0.4 ms), holds measured at 0.02 ms: 2.825 ms predicted. There
    // is room, but changes are throttled at first.
    observe(&mut b, [7, 0, 0, 3], [2.8, 0.0, 0.0, 0.06]);
    assert!((b.predicted_s() - 2.825e-3).abs() < 1e-9);
    assert_eq!(b.adjust(102, &mut e, 0), 0);
    // Then the most significant degraded packs come back a level each while the
    // prediction stays under the headroom (2.825 → 3.015 ms ≤ 4.08 ms).
    assert_eq!(b.adjust(200, &mut e, 0), 3);
    assert_eq!(levels(&b), [3, 3, 2, 0, 0, 0, 0, 0, 0, 0]);
    assert!((b.predicted_s() - 3.015e-3).abs() < 1e-9);
    assert_eq!(b.degraded_packs(), 3);
    // The camera moves: pack 0 now matters most and is restored first.
    let mut moved = significance.clone();
    moved[0] = 100.0;
    b.set_significance(&moved);
    assert_eq!(b.adjust(300, &mut e, 0), 3);
    assert_eq!(levels(&b), [2, 2, 1, 0, 0, 0, 0, 0, 0, 0]);
}

#[test]
fn each_kind_of_work_is_priced_by_its_own_measurement() {
    let mut b = Budget::new(
        CrowdConfig {
            smoothing: 1.0,
            ..config(Some(8.0))
        },
        &[0.0; 10],
    );
    // Thread ms per pack: sample 1, sample ahead 1.2, blend 0.5, hold 0.02.
    observe(&mut b, [4, 2, 2, 2], [4.0, 2.4, 1.0, 0.04]);
    let ms = |l: u8| b.level_s(l) * 1e3;
    let close = |a: f64, e: f64| (a - e).abs() < 1e-9;
    // Per frame: work averaged over the interval / 2 threads.
    assert!(close(ms(0), 1.0 / 2.0));
    assert!(close(ms(1), (1.2 + 0.5) / 2.0 / 2.0));
    assert!(close(ms(2), (1.2 + 3.0 * 0.5) / 4.0 / 2.0));
    assert!(close(ms(4), (1.0 + 7.0 * 0.02) / 8.0 / 2.0));
    // The frame observed (all packs at full rate in the budget's view) is predicted
    // from those costs, not from the pass time divided by the sampled packs.
    assert!(close(b.predicted_s() * 1e3, 1.0 + 0.3 + 10.0 * ms(0)));
}

#[test]
fn the_spread_of_frame_times_is_held_back_from_the_budget() {
    // Ten packs sampled at 1 ms of thread time each: 6.8 ms predicted with a rest of
    // 1.5 ms, under the 8 ms budget. The calm crowd's rest is always 1.5 ms; the
    // noisy one's swings between 0.5 and 2.5 ms, the same on average.
    let cfg = CrowdConfig {
        planning_share: 0.0,
        ..config(Some(8.0))
    };
    let (mut calm, mut noisy) = (
        Budget::new(cfg.clone(), &[0.0; 10]),
        Budget::new(cfg, &[0.0; 10]),
    );
    let (mut e_calm, mut e_noisy) = (engine(10), engine(10));
    for frame in 0..60 {
        let swing = if frame % 2 == 0 { -1.0 } else { 1.0 };
        observe_with_rest(&mut calm, [10, 0, 0, 0], [10.0, 0.0, 0.0, 0.0], 1.5);
        observe_with_rest(
            &mut noisy,
            [10, 0, 0, 0],
            [10.0, 0.0, 0.0, 0.0],
            1.5 + swing,
        );
        calm.adjust(frame, &mut e_calm, 0);
        noisy.adjust(frame, &mut e_noisy, 0);
    }
    assert!(calm.margin_s() < 1e-9, "{}", calm.margin_s());
    assert_eq!(calm.degraded_packs(), 0);
    assert!(noisy.margin_s() > 1e-3, "{}", noisy.margin_s());
    assert!(noisy.degraded_packs() > 0);
}

/// A frame in which two blocks took 2 ms of thread time on 2 threads (1 ms of the frame)
/// beside 10 packs sampled at 1 ms of thread time each: 6.3 ms for both.
fn two_blocks_beside_ten_packs() -> FrameReport {
    FrameReport {
        pass_s: [0.2e-3, 0.8e-3, 5.3e-3],
        arrivals: 2,
        engine: FrameStats {
            packs: [10, 0, 0, 0],
            busy_ns: [10_000_000, 0, 0, 0],
            ..FrameStats::default()
        },
        ..FrameReport::default()
    }
}

#[test]
fn planning_beside_the_step_is_charged_its_share_only() {
    let mut b = Budget::new(config(Some(8.0)), &[0.0; 10]);
    assert_eq!(b.planning_s(), Some(2e-3));
    // Two blocks took 2 ms of thread time on 2 threads, beside 10 packs sampled at
    // 1 ms each: 6.3 ms for both, of which 1 ms is planning's share of the frame.
    let r = two_blocks_beside_ten_packs();
    b.observe(&r, 2, 1e-3);
    // Packs 5 ms, overhead 0.3 ms, rest 1 ms: planning is not charged to the packs.
    assert!((b.predicted_s() - 6.3e-3).abs() < 1e-9);
    // A block took 1 ms of a thread: the last block starts 1 ms before the frame's
    // 8 ms less its 1 ms rest.
    assert!((b.block_s() - 1e-3).abs() < 1e-12);
    assert!((b.planning_deadline_s().unwrap() - 6e-3).abs() < 1e-12);
}

#[test]
fn fewer_ik_iterations_are_priced_by_their_own_measurement() {
    let cfg = CrowdConfig {
        smoothing: 1.0,
        planning_share: 0.0,
        levels: vec![
            Level::Full,
            Level::FewerIk(4),
            Level::Interpolate(2),
            Level::Hold(4),
        ],
        ..config(Some(8.0))
    };
    let significance: Vec<f32> = (0..10).map(|p| p as f32).collect();
    let mut b = Budget::new(cfg, &significance);
    // Ten packs sampled at 1 ms each, all of them running the reach pass.
    let frame = |ik_packs: [usize; 2], ik_ms: [f64; 2]| FrameReport {
        pass_s: [0.0, 0.0, (10.0 + ik_ms[0] + ik_ms[1]) / 2.0 * 1e-3],
        engine: FrameStats {
            packs: [10, 0, 0, 0],
            busy_ns: [10_000_000, 0, 0, 0],
            ik_packs,
            ik_ns: ik_ms.map(|m| (m * 1e6).round() as u64),
            ..FrameStats::default()
        },
        ..FrameReport::default()
    };
    let ms = |b: &Budget, l: u8| b.level_s(l) * 1e3;
    let close = |a: f64, e: f64| (a - e).abs() < 1e-9;
    // Full IK at 2 ms a pack: 1.5 ms per pack-frame on 2 threads, 16 ms predicted.
    // Fewer iterations are not measured yet: priced as full, they save nothing, so
    // the least significant packs go on to Interpolate(2), IK every other frame,
    // 1 ms, and Hold(4), 0.375 ms.
    b.observe(&frame([10, 0], [20.0, 0.0]), 2, 1e-3);
    assert!(close(ms(&b, 0), 1.5) && close(ms(&b, 1), 1.5));
    assert!(close(ms(&b, 2), (1.0 + 2.0 + 1.0) / 2.0 / 2.0));
    assert!(close(ms(&b, 3), (1.0 + 2.0) / 4.0 / 2.0));
    let mut e = engine(10);
    b.adjust(100, &mut e, 0);
    // Seven packs down the ladder save 7.875 ms; the eighth stops where the frame
    // fits, at Interpolate(2).
    assert_eq!(levels(&b), [3, 3, 3, 3, 3, 3, 3, 2, 0, 0]);
    assert_eq!(b.reduced_rate_packs(), 8);
    // Holding packs keep the fewest iterations; full-quality packs keep them all.
    assert_eq!((e.rate(0), e.ik_iterations(0)), (Rate::Hold(4), 4));
    assert_eq!(e.ik_iterations(9), e.full_ik_iterations());
    // Measured: fewer iterations cost 0.5 ms a pack, the level 0.75 ms.
    b.observe(&frame([5, 5], [10.0, 2.5]), 2, 1e-3);
    assert!(
        close(ms(&b, 0), 1.5) && close(ms(&b, 1), 0.75),
        "{}",
        ms(&b, 1)
    );
}

#[test]
fn without_a_budget_nothing_degrades() {
    let mut e = engine(4);
    let mut b = Budget::new(config(None), &[0.0; 4]);
    observe(&mut b, [4, 0, 0, 0], [40.0, 0.0, 0.0, 0.0]);
    assert_eq!(b.adjust(1000, &mut e, 0), 0);
    assert_eq!(b.degraded_packs(), 0);
    assert_eq!(b.planning_deadline_s(), None);
}

#[test]
fn planning_takes_what_the_arrivals_need_as_far_as_the_packs_can_degrade() {
    let significance: Vec<f32> = (0..10).map(|p| p as f32).collect();
    let mut b = Budget::new(
        CrowdConfig {
            smoothing: 1.0,
            ..config(Some(8.0))
        },
        &significance,
    );
    // Two blocks at 0.5 ms of the frame each, beside 10 packs sampled at 1 ms of
    // thread time each on 2 threads; 0.3 ms overhead, 1 ms rest.
    let r = two_blocks_beside_ten_packs();
    b.observe(&r, 2, 1e-3);
    let mut e = engine(10);
    let close = |a: f64, e: f64| (a - e).abs() < 1e-9;
    // Few blocks wanted: planning keeps its least share, a quarter of 8 ms; the packs'
    // 6.3 ms fit in the other 6 ms once the least significant one holds.
    b.adjust(100, &mut e, 2);
    assert!(close(b.planning_s().unwrap(), 2e-3));
    assert_eq!(b.degraded_packs(), 1);
    // Eight wanted: planning takes their 4 ms, the packs degrade to fit the other 4.
    b.adjust(110 - 5, &mut e, 8);
    assert!(close(b.planning_s().unwrap(), 4e-3));
    assert!(b.predicted_s() <= 4e-3 + 1e-9, "{}", b.predicted_s());
    assert!(b.degraded_packs() > 1);
    // A hundred wanted: planning takes all but what the packs need at the bottom of the
    // ladder, Hold(8) (a sample every 8 frames, 0.0625 ms a pack): 8 - 1.3 - 0.625 ms
    // (once the packs that just changed may change again).
    b.adjust(110, &mut e, 100);
    assert!(
        close(b.planning_s().unwrap(), 6.075e-3),
        "{:?}",
        b.planning_s()
    );
    assert_eq!(b.degraded_packs(), 10);
    assert!(b.predicted_s() <= 8e-3 - 6.075e-3 + 1e-9);
}
