//! Crowd throughput: one full crowd frame (ingest, plan, sample + FK, output) at 256 to
//! 16384 agents on 1 and 2 threads, each pair printed with the host's own thread scaling
//! ([`gestus::host::compute_scaling`]). `cargo bench --bench crowd -- --quick` is the short run.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

#[path = "support/tail.rs"]
mod tail;
use tail::Tail;

use gestus::crowd::{Crowd, CrowdConfig};
use gestus::host::{compute_scaling, Host};
use gestus::realize::Assets;

/// Seconds of warm-up: every agent has started its first block (the starts spread over
/// one block cycle, about 4 s) and the planning lookahead is in its steady state.
const WARM_UP_S: usize = 5;

/// One crowd frame in the steady state (blocks arriving, clips playing).
fn crowd_frame(c: &mut Criterion) {
    let assets = Arc::new(Assets::builtin());
    let cpus = Host::detect().logical_cpus;
    let mut group = c.benchmark_group("crowd_frame");
    group.sample_size(20);
    for agents in [256usize, 1024, 4096, 16384] {
        group.throughput(Throughput::Elements(agents as u64));
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let significance = (0..agents).map(|a| 1.0 / (1.0 + a as f32)).collect();
            let mut crowd =
                Crowd::new(Arc::clone(&assets), significance, CrowdConfig::default()).unwrap();
            pool.install(|| {
                for _ in 0..WARM_UP_S * 60 {
                    crowd.frame(1.0 / 60.0).unwrap();
                }
            });
            let id = BenchmarkId::new(format!("{threads}_threads"), agents);
            let mut tail = Tail::new(format!("crowd_frame/{threads}_threads/{agents}"));
            group.bench_with_input(id, &agents, |b, _| {
                pool.install(|| {
                    b.iter_custom(|iters| tail.time(iters, || crowd.frame(1.0 / 60.0).unwrap()))
                })
            });
            tail.report();
        }
        // Beside the 1- and 2-thread figures, what the host's CPUs give together now.
        println!(
            "crowd_frame/{agents}: host {cpus} CPUs together do {:.2}x one CPU's work",
            compute_scaling(cpus)
        );
    }
    group.finish();
}

/// The binary's allocator, so that what allocates is timed as `gestus` runs it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, crowd_frame);
criterion_main!(benches);
