//! Crowds under budgets: full quality without one, bounded degradation with one.

use std::sync::Arc;

use gestus::crowd::{Crowd, CrowdConfig, Spread};
use gestus::realize::Assets;

fn crowd(agents: usize, budget_ms: Option<f32>) -> Crowd {
    let significance = (0..agents).map(|a| 1.0 / (1.0 + a as f32)).collect();
    let cfg = CrowdConfig {
        budget_ms,
        min_frames_per_level: 3,
        ..CrowdConfig::default()
    };
    Crowd::new(Arc::new(Assets::builtin()), significance, cfg).unwrap()
}

#[test]
fn without_a_budget_every_agent_gets_full_quality_deterministically() {
    let (mut a, mut b) = (crowd(40, None), crowd(40, Some(10_000.0)));
    let mut planned = 0;
    for _ in 0..120 {
        let ra = a.frame(1.0 / 30.0).unwrap();
        let rb = b.frame(1.0 / 30.0).unwrap();
        assert_eq!(
            (ra.engine.held(), ra.deferred, ra.degraded_agents),
            (0, 0, 0)
        );
        assert_eq!(ra.arrivals, rb.arrivals);
        planned += ra.arrivals;
        // A generous budget changes nothing: the same poses to the bit.
        assert_eq!(a.output(), b.output());
    }
    assert!(planned >= 40, "every agent received blocks ({planned})");
    assert_eq!(a.invalid_poses(), 0);
}

#[test]
fn agents_keep_the_rest_posture_a_block_shifted_them_to() {
    let mut c = crowd(8, None);
    for _ in 0..450 {
        c.frame(1.0 / 30.0).unwrap();
    }
    // Every fourth block of the feed shifts the arms (crossed, akimbo, clasped or back
    // to neutral); the agents keep what it left for their next blocks.
    let shifted = (0..8).filter(|&a| !c.rest_posture(a).is_neutral()).count();
    assert!(shifted > 0, "no agent kept a shifted rest posture");
    assert_eq!(c.invalid_poses(), 0);
}

#[test]
fn per_frame_ik_solves_the_gesturing_arms_and_can_be_turned_off() {
    let with = crowd(40, None);
    let cfg = CrowdConfig {
        per_frame_ik: false,
        ..CrowdConfig::default()
    };
    let significance = vec![1.0; 40];
    let without = Crowd::new(Arc::new(Assets::builtin()), significance, cfg).unwrap();
    let (mut a, mut b) = (with, without);
    let (mut solved, mut differ) = (0, 0);
    for _ in 0..120 {
        let (ra, rb) = (a.frame(1.0 / 30.0).unwrap(), b.frame(1.0 / 30.0).unwrap());
        assert_eq!(rb.engine.ik_arms, 0);
        solved += ra.engine.ik_arms;
        differ += usize::from(a.output() != b.output());
    }
    // Roughly one arm per agent gestures at a time.
    assert!(solved > 40 * 120 / 4, "{solved} arms solved");
    assert!(differ > 60, "poses differed in {differ} frames");
    assert_eq!(a.invalid_poses(), 0);
}

#[test]
fn a_tight_budget_degrades_but_never_breaks_or_freezes_poses() {
    // 240 agents start about 1.3 blocks a frame, more than the one a frame this budget
    // plans: planning falls behind, so blocks wait as well as packs degrading.
    let agents = 240;
    let mut c = crowd(agents, Some(0.01));
    let max_hold = c.budget().config().max_hold_frames;
    let (mut degraded, mut deferred) = (0, 0);
    for f in 0..150 {
        let r = c.frame(1.0 / 60.0).unwrap();
        degraded += r.degraded_agents;
        deferred += r.deferred;
        assert!(
            r.engine.max_held <= max_hold,
            "frame {f}: a pack held {} frames",
            r.engine.max_held
        );
        assert!(r.degraded_agents <= agents);
        if f % 10 == 0 {
            assert_eq!(c.invalid_poses(), 0, "frame {f}");
        }
    }
    assert!(
        degraded > 0 && deferred > 0,
        "degraded {degraded}, deferred {deferred}"
    );
    // The most significant pack is the last to degrade.
    let packs = c.engine().packs();
    assert!(c.budget().level(0) <= c.budget().level(packs - 1));
}

#[test]
fn a_tight_budget_still_plans_a_block_every_frame() {
    // Planning runs after the packs: every frame's deadline within 0.01 ms has passed
    // before its second block, yet the first always plans, most significant agents first.
    let mut c = crowd(400, Some(0.01));
    let mut pressed = 0;
    for f in 0..60 {
        let r = c.frame(1.0 / 60.0).unwrap();
        if r.arrivals + r.deferred > 0 {
            assert_eq!(r.arrivals, 1, "frame {f}: one block, and only one, plans");
        }
        pressed += usize::from(r.deferred > 0);
    }
    assert!(pressed > 10, "only {pressed} frames had blocks waiting");
}

#[test]
fn calibration_degrades_before_the_first_frame_and_changes_nothing_else() {
    let mut tight = crowd(96, Some(0.01));
    tight.calibrate();
    assert!(tight.budget().degraded_packs() > 0);
    let (mut plain, mut calibrated) = (crowd(40, None), crowd(40, None));
    calibrated.calibrate();
    assert_eq!(calibrated.budget().degraded_packs(), 0);
    for _ in 0..60 {
        plain.frame(1.0 / 30.0).unwrap();
        calibrated.frame(1.0 / 30.0).unwrap();
        assert_eq!(plain.output(), calibrated.output());
    }
}

#[test]
fn one_or_two_threads_give_the_same_crowd() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut c = crowd(40, None);
        pool.install(|| {
            let mut planned = 0;
            for _ in 0..90 {
                planned += c.frame(1.0 / 30.0).unwrap().arrivals;
            }
            (planned, c.output().to_vec())
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(one.0 >= 40, "{} blocks planned", one.0);
    assert_eq!(one, two);
}

#[test]
fn with_a_scene_agents_look_at_the_characters_placed_in_it() {
    use gestus::body::Skeleton;
    use gestus::scene::{Placement, Scene};
    use glam::Vec3;
    let mut scene = Scene::default();
    // agent1 stands ahead of agent0 and 1.5 m to its left (+X), facing it.
    for (name, position, facing) in [
        ("agent0", Vec3::ZERO, 0.0),
        ("agent1", Vec3::new(1.5, 0.0, 1.0), -2.16),
    ] {
        scene
            .characters
            .insert(name.into(), Placement { position, facing });
    }
    let mut assets = Assets::builtin();
    assets.set_scene(scene);
    let skel = Skeleton::default_body();
    let joint = |name| skel.joint(name).unwrap();
    let (skull, l_eye, r_eye) = (
        joint("skullbase"),
        joint("l_eyeball_joint"),
        joint("r_eyeball_joint"),
    );
    // Mean sideways offset (m, + left) of agent 0's eyes from its skull base.
    let mean_turn = |assets: Assets| {
        let mut c = Crowd::new(Arc::new(assets), vec![1.0; 2], CrowdConfig::default()).unwrap();
        let mut sum = 0.0;
        for _ in 0..300 {
            c.frame(1.0 / 30.0).unwrap();
            let o = c.output();
            sum += ((o[l_eye] + o[r_eye]) / 2.0 - o[skull]).x;
        }
        assert_eq!(c.invalid_poses(), 0);
        sum / 300.0
    };
    let (with, without) = (mean_turn(assets), mean_turn(Assets::builtin()));
    assert!(
        with > without + 0.01,
        "eyes {with:.4} m left of the skull with the scene, {without:.4} m without"
    );
}

#[test]
fn a_bad_time_step_is_refused_before_anything_plans_or_moves() {
    let mut c = crowd(16, None);
    c.frame(1.0 / 30.0).unwrap();
    let before = c.output().to_vec();
    for dt in [f32::NAN, -0.01, f32::INFINITY] {
        assert!(c.frame(dt).is_err(), "dt {dt} was played");
    }
    assert_eq!(c.output(), &before[..]);
    let r = c.frame(1.0 / 30.0).unwrap();
    assert!(
        r.engine.posed() > 0,
        "the crowd plays on after a refused frame"
    );
}

#[test]
fn pass_times_are_never_negative_zero() {
    // A frame without arrivals has no ingest or planning time: +0, which prints "0.000".
    let mut c = crowd(8, None);
    let mut quiet = 0;
    for _ in 0..60 {
        let r = c.frame(1.0 / 60.0).unwrap();
        assert!(
            r.pass_s.iter().all(|s| s.is_sign_positive()),
            "pass times {:?}",
            r.pass_s
        );
        quiet += usize::from(r.arrivals + r.deferred == 0);
    }
    assert!(quiet > 0, "no frame without arrivals");
}

#[test]
fn blocks_are_planned_ahead_at_a_steady_rate_and_start_when_due() {
    // Agents' blocks, their first ones included, are planned before they are due, a
    // share of the upcoming ones per frame: the blocks planned per frame vary less than
    // the arrivals themselves (which bunch up: a Poisson-like count's variance is its
    // mean), and no agent waits for its block.
    let mut c = crowd(160, None);
    let mut planned = Vec::new();
    let (mut ahead, mut waited) = (0, 0);
    for f in 0..480 {
        let r = c.frame(1.0 / 60.0).unwrap();
        waited += r.deferred;
        // After the first second, in which the lookahead window fills.
        if f >= 60 {
            planned.push(r.arrivals as f64);
            ahead += r.ahead;
        }
    }
    let n = planned.len() as f64;
    let total: f64 = planned.iter().sum();
    let mean = total / n;
    let variance = planned.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / n;
    assert_eq!(waited, 0);
    assert!(total > 100.0, "{total} blocks planned");
    assert!(
        ahead as f64 >= 0.95 * total,
        "{ahead} of {total} blocks planned ahead"
    );
    assert!(
        variance < 0.5 * mean,
        "blocks per frame: mean {mean:.2}, variance {variance:.2}"
    );
}

#[test]
fn arrivals_are_even_from_the_first_block_cycle_on() {
    // The agents' starts spread over one mean block cycle, so the blocks planned per half
    // second, once the lookahead window has filled, vary about as little as in a crowd
    // that has run for long. Starts spread over a shorter time bunch the arrivals with
    // the cycle's period: with 3 s (the cycle is about 4 s) the half-second counts of
    // this run range from 30 to 90 (sd 0.31 of the mean, against 0.14).
    let mut c = crowd(480, None);
    let frames_per_window = 30;
    let mut windows = Vec::new();
    let mut count = 0;
    for f in 0..8 * 60 {
        count += c.frame(1.0 / 60.0).unwrap().arrivals;
        if (f + 1) % frames_per_window == 0 {
            windows.push(count as f64);
            count = 0;
        }
    }
    let loaded = &windows[2..];
    let mut spread = Spread::default();
    loaded.iter().for_each(|&w| spread.add(w));
    let (mean, sd) = (spread.mean, spread.sd());
    assert!(mean > 40.0, "{mean:.1} blocks per half second");
    assert!(
        sd < 0.25 * mean,
        "half-second counts {loaded:?}: mean {mean:.1}, sd {sd:.1}"
    );
}

#[test]
fn the_first_frames_plan_at_about_the_arrivals_rate_not_the_whole_lookahead() {
    // At the start the lookahead window holds a second of first blocks: planned a share
    // of the window per frame, the first frames would take twice the arrivals' rate and
    // more (24 blocks in the first frame here); capped at 1.25 times the mean rate, the
    // window fills over the first seconds. The first frames' own due blocks take part of
    // the cap, so a few come due unplanned, then none.
    let agents = 2000;
    let dt = 1.0 / 60.0;
    let mut c = crowd(agents, None);
    let most = (1.25 * agents as f32 * dt / c.start_spread_s()).ceil() as usize;
    let mut planned = 0;
    let mut late_frames = Vec::new();
    for f in 0..60 {
        let r = c.frame(dt).unwrap();
        assert!(
            r.arrivals <= most,
            "frame {f}: {} blocks, at most {most}",
            r.arrivals
        );
        planned += r.arrivals;
        if r.arrivals > r.ahead {
            late_frames.push(f);
        }
    }
    assert!(
        late_frames.iter().all(|&f| f < 5),
        "blocks planned only when due at frames {late_frames:?}"
    );
    // The first second's blocks and some of the next's.
    let first_second = agents as f32 / c.start_spread_s();
    assert!(
        planned as f32 > first_second,
        "{planned} planned, {first_second:.0} due"
    );
}
