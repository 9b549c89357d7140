//! The engine's per-frame IK (the batched reach pass) against the scalar per-frame IK of
//! `gestus realize --mode per-frame-ik` (`follow_paths`), and what it leaves alone.

use std::sync::Arc;

use gestus::bml;
use gestus::body::{Side, Skeleton};
use gestus::crowd::feed;
use gestus::engine::LANES;
use gestus::engine::{reach_track, Clip, Engine, Rate, Recording, Work};
use gestus::ik::ArmChain;
use gestus::realize::follow_paths;
use gestus::realize::{Assets, Planner};
use gestus::targeting::WristTrajectory;

const FPS: f32 = 60.0;

/// A crowd feed block planned: the key-posture clip, the same clip with its wrist paths
/// sampled at `hz` for the reach pass, the paths, and the clip's length in frames.
struct Planned {
    base: Arc<Clip>,
    reach: Arc<Clip>,
    paths: [Option<WristTrajectory>; 2],
    frames: usize,
}

fn plan(assets: &Assets, agent: usize, hz: f32) -> Planned {
    let mut text = String::new();
    feed::block(agent, 0, &assets.scene, &mut text);
    let doc = bml::parse(&text, "feed").unwrap();
    let planned = Planner::new(assets).unwrap().plan(&doc, assets).unwrap();
    let skel = &assets.skeleton;
    let mut reach = (*planned.motion.clip).clone();
    for (path, side) in planned.motion.paths.iter().zip(Side::BOTH) {
        if let Some(path) = path {
            let chain = ArmChain::new(skel, side).unwrap();
            reach.set_reach(reach_track(path, &chain, hz).unwrap());
        }
    }
    Planned {
        base: planned.motion.clip,
        reach: Arc::new(reach),
        paths: planned.motion.paths,
        frames: (planned.end * FPS).round() as usize + 1,
    }
}

/// An engine playing `clips` (one agent each).
fn engine(skel: &Arc<Skeleton>, clips: &[Arc<Clip>]) -> Engine {
    let mut engine = Engine::new(Arc::clone(skel));
    for clip in clips {
        engine.add_agent(Arc::clone(clip));
    }
    engine
}

/// Plays `clips` together (one agent each) and records agent `agent`.
fn record(skel: &Arc<Skeleton>, clips: &[Arc<Clip>], agent: usize, frames: usize) -> Recording {
    let mut engine = engine(skel, clips);
    let mut rec = Recording::with_capacity(FPS, skel.len(), frames).unwrap();
    engine
        .play(frames, 1.0 / FPS, |e| rec.capture(e, agent))
        .unwrap();
    rec
}

fn wrists(skel: &Skeleton) -> [usize; 2] {
    Side::BOTH.map(|s| skel.joint_on(s, "wrist").unwrap())
}

/// The largest distance of joint `j` between two recordings, over all frames.
fn max_distance(a: &Recording, b: &Recording, j: usize) -> f32 {
    (0..a.frames().min(b.frames()))
        .map(|f| a.world_at(f)[j].distance(b.world_at(f)[j]))
        .fold(0.0, f32::max)
}

#[test]
fn batched_per_frame_ik_follows_the_scalar_reference() {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let elbows = Side::BOTH.map(|s| skel.joint_on(s, "elbow").unwrap());
    let (mut wrist_err, mut elbow_err, mut moved) = (0.0f32, 0.0f32, 0.0f32);
    // The reach track samples the paths finely so that what is measured is the batched
    // solver against the scalar one; the crowd's sampling rate has its own test below
    // (at 120 Hz a WAVE raised to the top of the gesture space is 1.5 mm off).
    for agent in 0..8 {
        let p = plan(&assets, agent, 480.0);
        let base = record(&skel, std::slice::from_ref(&p.base), 0, p.frames);
        let (reference, _) = follow_paths(&skel, &base, &p.paths);
        let batched = record(&skel, std::slice::from_ref(&p.reach), 0, p.frames);
        for (side, path) in p.paths.iter().enumerate() {
            if path.is_none() {
                continue;
            }
            let w = wrists(&skel)[side];
            wrist_err = wrist_err.max(max_distance(&batched, &reference, w));
            elbow_err = elbow_err.max(max_distance(&batched, &reference, elbows[side]));
            moved = moved.max(max_distance(&base, &reference, w));
        }
    }
    // The paths differ from the slerped key postures by centimetres (the test means
    // something); the batched pass lands within a millimetre of the scalar one.
    assert!(moved > 0.01, "per-frame IK moved the wrists {moved} m");
    assert!(wrist_err < 1e-3, "wrist {wrist_err} m from the reference");
    assert!(elbow_err < 5e-3, "elbow {elbow_err} m from the reference");
}

#[test]
fn the_paths_sampled_at_the_crowd_rate_stay_near_the_exact_paths() {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let mut worst = 0.0f32;
    for agent in 0..8 {
        let (fine, crowd) = (plan(&assets, agent, 240.0), plan(&assets, agent, 30.0));
        let a = record(&skel, std::slice::from_ref(&fine.reach), 0, fine.frames);
        let b = record(&skel, std::slice::from_ref(&crowd.reach), 0, crowd.frames);
        for w in wrists(&skel) {
            worst = worst.max(max_distance(&a, &b, w));
        }
    }
    // The worst is a WAVE's zigzag (two cycles of 0.06 arm lengths in a stroke of about
    // 0.3 s, sped up by power): some three samples a cycle put it 11 mm off; the other
    // feeds stay within 4 mm.
    assert!(worst < 1.2e-2, "30 Hz samples put a wrist {worst} m off");
}

#[test]
fn lanes_without_paths_play_exactly_as_without_the_pass() {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let planned: Vec<Planned> = (0..LANES).map(|a| plan(&assets, a, 30.0)).collect();
    let frames = planned.iter().map(|p| p.frames).max().unwrap();
    // Lanes 1, 4 and 6 follow their paths; the others play key postures.
    let mixed: Vec<Arc<Clip>> = planned
        .iter()
        .enumerate()
        .map(|(i, p)| {
            Arc::clone(if [1, 4, 6].contains(&i) {
                &p.reach
            } else {
                &p.base
            })
        })
        .collect();
    let plain: Vec<Arc<Clip>> = planned.iter().map(|p| Arc::clone(&p.base)).collect();
    let mut reached = 0.0f32;
    for lane in 0..LANES {
        let a = record(&skel, &mixed, lane, frames);
        let b = record(&skel, &plain, lane, frames);
        let same = a.world_at(0).len() * a.frames();
        let diff = (0..frames)
            .map(|f| {
                a.world_at(f)
                    .iter()
                    .zip(b.world_at(f))
                    .filter(|(x, y)| x != y)
                    .count()
            })
            .sum::<usize>();
        if [1, 4, 6].contains(&lane) {
            reached = reached.max(
                wrists(&skel)
                    .map(|w| max_distance(&a, &b, w))
                    .into_iter()
                    .fold(0.0, f32::max),
            );
        } else {
            assert_eq!(diff, 0, "lane {lane}: {diff} of {same} positions changed");
        }
        // Bones stay rigid.
        for f in 0..frames {
            let w = a.world_at(f);
            for j in 1..skel.len() {
                let len = w[j].distance(w[skel.parents()[j] as usize]);
                assert!(
                    (len - skel.offsets()[j].length()).abs() < 1e-4,
                    "lane {lane} frame {f}"
                );
            }
        }
    }
    assert!(reached > 0.005, "the lanes with paths moved {reached} m");
}

/// The largest distances of the wrists and shoulders between full-quality playback and
/// playback with the reach pass capped at `iterations`, over a few feed blocks.
fn capped_distances(iterations: u32) -> (f32, f32) {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let shoulders = Side::BOTH.map(|s| skel.joint_on(s, "shoulder").unwrap());
    let (mut wrist, mut shoulder) = (0.0f32, 0.0f32);
    for agent in 0..8 {
        let p = plan(&assets, agent, 30.0);
        let full = record(&skel, std::slice::from_ref(&p.reach), 0, p.frames);
        let mut engine = engine(&skel, std::slice::from_ref(&p.reach));
        engine.set_ik_iterations(0, iterations);
        assert_eq!(engine.ik_iterations(0), iterations);
        let mut capped = Recording::with_capacity(FPS, skel.len(), p.frames).unwrap();
        engine
            .play(p.frames, 1.0 / FPS, |e| capped.capture(e, 0))
            .unwrap();
        for (w, s) in wrists(&skel).into_iter().zip(shoulders) {
            wrist = wrist.max(max_distance(&full, &capped, w));
            shoulder = shoulder.max(max_distance(&full, &capped, s));
        }
    }
    (wrist, shoulder)
}

#[test]
fn fewer_iterations_settle_the_girdle_less() {
    // Four steps from the last frame's girdle: under a millimetre anywhere.
    let (wrist, shoulder) = capped_distances(4);
    assert!(wrist < 5e-4, "wrists {wrist} m apart");
    assert!(
        shoulder > 1e-5 && shoulder < 3e-3,
        "shoulders {shoulder} m apart"
    );
    // One step a frame: the girdle lags; far targets fall short by what it has not
    // reached yet.
    let (wrist, shoulder) = capped_distances(1);
    assert!(wrist < 0.01, "wrists {wrist} m apart");
    assert!(
        shoulder > 1e-3 && shoulder < 0.02,
        "shoulders {shoulder} m apart"
    );
}

#[test]
fn seeking_poses_the_arm_on_its_path() {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let p = plan(&assets, 3, 30.0);
    let played = record(&skel, std::slice::from_ref(&p.reach), 0, p.frames);
    let mut engine = engine(&skel, std::slice::from_ref(&p.reach));
    for f in [p.frames / 3, p.frames / 2] {
        // `play` captures before each step: frame f is at f steps.
        engine.seek(0, f as f32 / FPS).unwrap();
        for w in wrists(&skel) {
            let d = engine.world_position(0, w).distance(played.world_at(f)[w]);
            assert!(d < 1e-3, "frame {f}: {d} m");
        }
    }
}

#[test]
fn interpolating_packs_solve_their_samples_ahead_only() {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let p = plan(&assets, 5, 30.0);
    let full = record(&skel, std::slice::from_ref(&p.reach), 0, p.frames);
    let mut engine = engine(&skel, std::slice::from_ref(&p.reach));
    engine.set_rate(0, Rate::Interpolate(4));
    let (mut on_samples, mut between, mut solved) = (0.0f32, 0.0f32, 0);
    for f in 1..p.frames {
        let stats = engine.step(1.0 / FPS).unwrap();
        let sampled = stats.packs[Work::SampleAhead as usize] == 1;
        // Only the frames that sample solve arms; blends reuse the solved sample.
        if !sampled {
            assert_eq!(stats.ik_arms, 0, "frame {f}");
        }
        solved += stats.ik_arms;
        for w in wrists(&skel) {
            let d = engine.world_position(0, w).distance(full.world_at(f)[w]);
            if sampled {
                on_samples = on_samples.max(d);
            } else {
                between = between.max(d);
            }
        }
        let world: Vec<_> = (0..skel.len())
            .map(|j| engine.world_position(0, j))
            .collect();
        for j in 1..skel.len() {
            let len = world[j].distance(world[skel.parents()[j] as usize]);
            assert!((len - skel.offsets()[j].length()).abs() < 1e-4, "frame {f}");
        }
    }
    assert!(solved > 0);
    // A sample is the pose solved a few frames earlier for its time: on the path; the
    // blends between leave it by the slerp of solved arms.
    assert!(on_samples < 2e-3, "{on_samples} m on sample frames");
    assert!(between < 0.03, "{between} m between them");
}

/// The largest step of joint `j` from one frame to the next.
fn max_step(rec: &Recording, j: usize) -> f32 {
    (1..rec.frames())
        .map(|f| rec.world_at(f)[j].distance(rec.world_at(f - 1)[j]))
        .fold(0.0, f32::max)
}

/// Openness and power move between keys (and take a while where keys fall close
/// together), and the solution fades in and out over a path's first and last segments:
/// the elbows move about as smoothly as in the slerped key postures, in the batched pass
/// and in the scalar reference alike. (With the parameters switching at keys and no
/// fades, elbows jumped up to 17 cm in a frame on these blocks.)
#[test]
fn elbows_move_as_smoothly_as_the_key_postures() {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let elbows = Side::BOTH.map(|s| skel.joint_on(s, "elbow").unwrap());
    let (mut worst, mut arms) = (f32::NEG_INFINITY, 0);
    for agent in 0..16 {
        let p = plan(&assets, agent, 30.0);
        let base = record(&skel, std::slice::from_ref(&p.base), 0, p.frames);
        let batched = record(&skel, std::slice::from_ref(&p.reach), 0, p.frames);
        let (reference, _) = follow_paths(&skel, &base, &p.paths);
        for (side, path) in p.paths.iter().enumerate() {
            if path.is_none() {
                continue;
            }
            let e = elbows[side];
            let slerped = max_step(&base, e);
            for rec in [&batched, &reference] {
                worst = worst.max(max_step(rec, e) - slerped);
            }
            arms += 1;
        }
    }
    assert!(arms >= 16, "{arms} arms with paths");
    assert!(
        worst < 0.02,
        "an elbow stepped {worst} m more than the key postures' did"
    );
}

/// Packs stepped together pool their arms into shared solver batches: fewer solves, and
/// every pose exactly as when each pack is stepped alone (lanes solve independently).
#[test]
fn packs_solved_together_pose_exactly_as_each_alone() {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let clips: Vec<Arc<Clip>> = (0..LANES).map(|a| plan(&assets, a, 30.0).reach).collect();
    // One thread, so that a step cuts these packs into chunks of several (a pair pools
    // only within a chunk); one engine with every pack, one per pack alone.
    let packs = 32;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| {
        let agent_clip = |a: usize| &clips[(a * 3 + a / LANES) % clips.len()];
        let start = |a: usize| (a as f32 * 0.37) % 2.0;
        let mut together = Engine::new(Arc::clone(&skel));
        let mut alone: Vec<Engine> = (0..packs).map(|_| Engine::new(Arc::clone(&skel))).collect();
        for a in 0..packs * LANES {
            let id = together.add_agent(Arc::clone(agent_clip(a)));
            together.seek(id, start(a)).unwrap();
            let e = &mut alone[a / LANES];
            let id = e.add_agent(Arc::clone(agent_clip(a)));
            e.seek(id, start(a)).unwrap();
        }
        let (mut pooled, mut separate, mut arms) = (0, 0, 0);
        for frame in 0..90 {
            let s = together.step(1.0 / FPS).unwrap();
            pooled += s.ik_solves;
            arms += s.ik_arms;
            let mut alone_arms = 0;
            for e in &mut alone {
                let s = e.step(1.0 / FPS).unwrap();
                separate += s.ik_solves;
                alone_arms += s.ik_arms;
            }
            assert_eq!(s.ik_arms, alone_arms, "frame {frame}: the same arms solved");
            for a in 0..packs * LANES {
                for j in 0..skel.len() {
                    let (got, want) = (
                        together.world_position(a, j),
                        alone[a / LANES].world_position(a % LANES, j),
                    );
                    assert_eq!(got, want, "frame {frame}, agent {a}, joint {j}");
                }
            }
        }
        // Solves hold up to LANES arms: pooled, the batches are fuller.
        assert!(arms > 0 && pooled > 0);
        assert!(
            pooled * 10 < separate * 9,
            "{pooled} pooled solves against {separate} alone ({arms} arms)"
        );
        assert!(pooled * LANES >= arms);
    });
}
