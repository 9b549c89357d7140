//! Per-frame IK in the engine (the reach pass), one group: an engine step of 1024 agents
//! playing planned crowd-feed blocks on one thread, per agent:
//! - `key_postures`: the clips without wrist paths (slerp + FK only, the baseline);
//! - `reach_full`: with their wrist paths, IK at full iterations;
//! - `reach_fewer_ik_4`, `reach_fewer_ik_1`: the budget's "fewer IK iterations" levels.
//!
//! Agents start at staggered times and restart every two seconds (untimed), so every
//! measured frame has the crowd's mix of gesturing and resting arms.

use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

#[path = "support/tail.rs"]
mod tail;
use tail::Tail;

use gestus::bml;
use gestus::body::Side;
use gestus::crowd::feed;
use gestus::engine::reach_track;
use gestus::engine::{Clip, Engine};
use gestus::ik::ArmChain;
use gestus::realize::{Assets, Planner};

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

const AGENTS: usize = 1024;
const BLOCKS: usize = 64;
const DT: f32 = 1.0 / 60.0;
/// Frames between restarts.
const CYCLE: usize = 120;

/// The feed's first block of agents `0..BLOCKS`, planned: key postures only, and with
/// wrist paths sampled at the crowd's rate.
fn clips(assets: &Assets) -> (Vec<Arc<Clip>>, Vec<Arc<Clip>>) {
    let planner = Planner::new(assets).unwrap();
    let chains = Side::BOTH.map(|s| ArmChain::new(&assets.skeleton, s).unwrap());
    let (mut base, mut reach) = (Vec::new(), Vec::new());
    for agent in 0..BLOCKS {
        let mut text = String::new();
        feed::block(agent, 0, &assets.scene, &mut text);
        let doc = bml::parse(&text, "feed").unwrap();
        let planned = planner.plan(&doc, assets).unwrap();
        let mut with = (*planned.motion.clip).clone();
        for (path, chain) in planned.motion.paths.iter().zip(&chains) {
            if let Some(path) = path {
                with.set_reach(reach_track(path, chain, 30.0).unwrap());
            }
        }
        base.push(planned.motion.clip);
        reach.push(Arc::new(with));
    }
    (base, reach)
}

/// An engine of [`AGENTS`] agents playing `clips` in turn, reach capped at `iterations`.
fn engine(assets: &Assets, clips: &[Arc<Clip>], iterations: u32) -> Engine {
    let mut e = Engine::new(Arc::clone(&assets.skeleton));
    for a in 0..AGENTS {
        e.add_agent(Arc::clone(&clips[a % clips.len()]));
    }
    for p in 0..e.packs() {
        e.set_ik_iterations(p, iterations);
    }
    e
}

/// Puts every agent back at its staggered start.
fn restart(e: &mut Engine) {
    for a in 0..AGENTS {
        e.seek(a, (a % 97) as f32 * 0.02).unwrap();
    }
}

fn bench(c: &mut Criterion) {
    let assets = Assets::builtin();
    let (base, reach) = clips(&assets);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut g = c.benchmark_group("reach_pass");
    g.throughput(Throughput::Elements(AGENTS as u64));
    let full = u32::MAX;
    for (name, clips, iterations) in [
        ("key_postures", &base, full),
        ("reach_full", &reach, full),
        ("reach_fewer_ik_4", &reach, 4),
        ("reach_fewer_ik_1", &reach, 1),
    ] {
        let mut e = engine(&assets, clips, iterations);
        let mut frame = 0usize;
        let mut tail = Tail::new(format!("reach_pass/{name}"));
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                pool.install(|| {
                    let mut spent = Duration::ZERO;
                    for _ in 0..iters {
                        if frame % CYCLE == 0 {
                            restart(&mut e);
                        }
                        frame += 1;
                        spent += tail.time(1, || e.step(DT).unwrap());
                    }
                    spent
                })
            })
        });
        tail.report();
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
