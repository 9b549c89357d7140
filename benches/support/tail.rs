//! The tail beside criterion's centre: every iteration of a benchmark timed alone (one
//! clock read more inside each, about 20 ns), and its p50 and p99 printed after
//! criterion's report with the host's CPU, since the CI-class VM's host changes from day
//! to day. Include with `#[path = "support/tail.rs"] mod tail;`.

use std::time::{Duration, Instant};

use gestus::host::Host;

/// Iterations kept per benchmark (the first ones): a p99 over a million.
const KEPT: usize = 1 << 20;

/// The per-iteration times of one benchmark.
pub struct Tail {
    name: String,
    times: Vec<f64>,
    seen: usize,
}

impl Tail {
    /// An empty record for the benchmark `name` (as criterion names it).
    pub fn new(name: impl Into<String>) -> Tail {
        Tail {
            name: name.into(),
            times: Vec::with_capacity(KEPT),
            seen: 0,
        }
    }

    /// For `Bencher::iter_custom`: runs `f` `iters` times, timing each alone, and returns
    /// the sum of the times.
    pub fn time<O>(&mut self, iters: u64, mut f: impl FnMut() -> O) -> Duration {
        let mut spent = Duration::ZERO;
        for _ in 0..iters {
            let t = Instant::now();
            std::hint::black_box(f());
            let d = t.elapsed();
            self.record(d);
            spent += d;
        }
        spent
    }

    /// Counts one iteration that took `d`. The very first is left out: criterion's first
    /// warm-up iteration, which meets cold caches and unmapped pages.
    fn record(&mut self, d: Duration) {
        self.seen += 1;
        if self.seen > 1 && self.times.len() < KEPT {
            self.times.push(d.as_secs_f64());
        }
    }

    /// Prints the p50 and p99 of the iterations counted; nothing when criterion ran the
    /// benchmark once or not at all (`--test`, or a filter that leaves it out).
    pub fn report(mut self) {
        if self.times.is_empty() {
            return;
        }
        self.times.sort_unstable_by(f64::total_cmp);
        let at = |q: f64| self.times[((self.times.len() - 1) as f64 * q).round() as usize];
        println!(
            "{}: per iteration p50 {}, p99 {} ({} iterations; {})",
            self.name,
            human(at(0.5)),
            human(at(0.99)),
            self.times.len(),
            Host::detect()
        );
    }
}

/// A duration in seconds, in the unit that gives it three or four digits.
fn human(s: f64) -> String {
    match s {
        s if s >= 1.0 => format!("{s:.3} s"),
        s if s >= 1e-3 => format!("{:.3} ms", s * 1e3),
        s if s >= 1e-6 => format!("{:.3} µs", s * 1e6),
        s => format!("{:.1} ns", s * 1e9),
    }
}
