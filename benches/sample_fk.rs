//! Sample + FK per frame over 1, 256, 1024 and 4096 agents: the SoA engine (all threads
//! and one thread) against the scalar per-agent reference, in one group, as agent-frames/s.
//! Agents play the demo clip in a loop (restarted when it ends, as a crowd starts its next
//! block), so every measured frame passes keys at the crowd's rate.

use std::sync::Arc;

use criterion::measurement::WallTime;
use criterion::{
    criterion_group, criterion_main, BenchmarkGroup, BenchmarkId, Criterion, Throughput,
};

#[path = "support/tail.rs"]
mod tail;
use tail::Tail;

use gestus::engine::reference::ScalarAgent;
use gestus::engine::Kernel;
use gestus::engine::{Clip, Engine};
use gestus::realize::{Assets, Planner};

const DT: f32 = 1.0 / 60.0;

/// The demo's key postures, the realistic workload.
fn demo_clip(assets: &Assets) -> Arc<Clip> {
    let doc = gestus::bml::parse(include_str!("../data/bml/demo.xml"), "demo.xml").unwrap();
    Planner::new(assets)
        .unwrap()
        .plan(&doc, assets)
        .unwrap()
        .motion
        .clip
}

/// The engine's step of its looping agents as `name/n` of `group`, on a worker of `pool`
/// (as the engine's frame loop runs: stepping from outside a pool injects every step into
/// it), each step timed alone for the tail.
fn bench_soa(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    n: usize,
    pool: &rayon::ThreadPool,
    engine: &mut Engine,
) {
    let mut tail = Tail::new(format!("sample_fk/{name}/{n}"));
    group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
        pool.install(|| {
            b.iter_custom(|iters| {
                tail.time(iters, || {
                    engine.loop_clips();
                    engine.step(DT).unwrap()
                })
            })
        })
    });
    tail.report();
}

fn sample_fk(c: &mut Criterion) {
    let assets = Assets::builtin();
    let skel = Arc::clone(&assets.skeleton);
    let clip = demo_clip(&assets);
    // Both variants run their loop on a worker of their own pool (see `bench_soa`).
    let pool = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    };
    let (one_thread, two_threads) = (pool(1), pool(2));
    let mut group = c.benchmark_group("sample_fk");
    for n in [1usize, 256, 1024, 4096] {
        group.throughput(Throughput::Elements(n as u64));
        let mut engine = Engine::new(Arc::clone(&skel));
        let mut scalar = Vec::with_capacity(n);
        for i in 0..n {
            // Spread the agents over the clip so they pass keys at different frames.
            let a = engine.add_agent(Arc::clone(&clip));
            let offset = (i as f32 * 0.37) % clip.duration().max(1.0);
            engine.seek(a, offset).unwrap();
            let mut s = ScalarAgent::new(&skel, Arc::clone(&clip));
            s.step(&skel, offset);
            scalar.push(s);
        }
        bench_soa(&mut group, "soa", n, &two_threads, &mut engine);
        bench_soa(&mut group, "soa_1thread", n, &one_thread, &mut engine);
        if engine.kernel() != Kernel::Baseline {
            engine.set_kernel(Kernel::Baseline);
            bench_soa(
                &mut group,
                "soa_1thread_baseline",
                n,
                &one_thread,
                &mut engine,
            );
            engine.set_kernel(Kernel::detect());
        }
        let mut tail = Tail::new(format!("sample_fk/scalar/{n}"));
        group.bench_with_input(BenchmarkId::new("scalar", n), &n, |b, _| {
            b.iter_custom(|iters| {
                tail.time(iters, || {
                    scalar.iter_mut().for_each(|a| {
                        a.loop_clip();
                        a.step(&skel, DT)
                    })
                })
            })
        });
        tail.report();
    }
    group.finish();
}

/// The binary's allocator, so that what allocates is timed as `gestus` runs it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, sample_fk);
criterion_main!(benches);
