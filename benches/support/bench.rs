//! A benchmark of a group with every iteration timed alone, its tail printed after it
//! ([`Tail`]). Include after `tail.rs`: `#[path = "support/bench.rs"] mod bench;`.

use criterion::measurement::WallTime;
use criterion::BenchmarkGroup;

use crate::tail::Tail;

/// Benchmark `name` of `group` (named `group_name`): `f` once per iteration.
pub fn timed<O>(
    group: &mut BenchmarkGroup<'_, WallTime>,
    group_name: &str,
    name: &str,
    mut f: impl FnMut() -> O,
) {
    let mut tail = Tail::new(format!("{group_name}/{name}"));
    group.bench_function(name, |b| b.iter_custom(|iters| tail.time(iters, &mut f)));
    tail.report();
}
