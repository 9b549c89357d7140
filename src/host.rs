//! The machine a measurement ran on, and what the machine took from the process while it
//! ran. The CI-class VM's host changes from day to day (AMD EPYC or Intel Xeon) and is
//! shared, so a figure means something only beside the CPU model, and a slow frame is
//! explained or not by the time the hypervisor gave to other guests (steal), the page
//! faults and the context switches of the same run.

use std::fmt;
use std::sync::Barrier;
use std::time::Instant;

/// The CPU a process runs on, as the OS names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Host {
    /// The model name, with the x86 family and model numbers where the OS gives them
    /// (they tell apart hosts that share a name: "AMD EPYC" is Zen 1 as family 23, Zen 3
    /// as family 25).
    pub cpu: String,
    /// Logical CPUs the process may run on.
    pub logical_cpus: usize,
}

impl Host {
    /// This machine (Linux: `/proc/cpuinfo`; elsewhere the architecture's name).
    pub fn detect() -> Host {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|text| cpu_of(&text))
            .unwrap_or_else(|| std::env::consts::ARCH.to_string());
        let logical_cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        Host { cpu, logical_cpus }
    }
}

impl fmt::Display for Host {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}, {} logical CPUs", self.cpu, self.logical_cpus)
    }
}

/// The first processor's model name in `/proc/cpuinfo` text, with its family and model
/// numbers where they are given (`None` without a model name).
fn cpu_of(cpuinfo: &str) -> Option<String> {
    let first = cpuinfo.split("\n\n").next()?;
    let field = |key: &str| {
        first.lines().find_map(|line| {
            let (k, v) = line.split_once(':')?;
            (k.trim() == key).then(|| v.trim().to_string())
        })
    };
    let name = field("model name").filter(|n| !n.is_empty())?;
    Some(match (field("cpu family"), field("model")) {
        (Some(family), Some(model)) => format!("{name} (family {family}, model {model})"),
        _ => name,
    })
}

/// Seconds one thread takes over the work of one [`compute_scaling`] probe.
const PROBE_S: f64 = 0.03;
/// Rounds of the probe, alone then together; the median ratio is the figure.
const PROBE_ROUNDS: usize = 5;
/// Values one probe thread sweeps: 256 KB, which stays in its core's L2.
const PROBE_BLOCK: usize = 64 << 10;

/// How many times one thread's work `threads` threads get done together on this
/// machine now: each sweeps its own block in its core's cache with vectorised multiplies
/// and adds, all at once, against one thread alone (the median of five rounds, about
/// 0.3 s in all). The work is of the crowd's kind, SIMD arithmetic on cached data, so it
/// contends for what two vCPUs on one physical core, or a busy neighbour, would share.
/// Separate idle cores give `threads`. A VM's vCPUs may share physical cores, caches and
/// memory with other guests, so what one thread alone and all together get moves from
/// minute to minute: a crowd's own thread scaling reads beside this figure taken in the
/// same minute.
pub fn compute_scaling(threads: usize) -> f64 {
    let threads = threads.max(1);
    let passes = probe_passes();
    let mut ratios: Vec<f64> = (0..PROBE_ROUNDS)
        .map(|_| {
            let alone = probe(1, passes);
            let together = probe(threads, passes);
            threads as f64 * alone / together.max(1e-9)
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    ratios[ratios.len() / 2]
}

/// The probe's work: `passes` sweeps of `v ← 0.999·v + 0.001` over a block of
/// [`PROBE_BLOCK`] values from zero; returns one of them, `1 − 0.999ⁿ`, which the
/// optimiser must compute. A multiply then an add, not `mul_add`: without FMA in the
/// build, `mul_add` is a libm call per value, which leaves the SIMD units idle.
fn probe_work(passes: u32) -> f32 {
    let mut block = vec![0.0f32; PROBE_BLOCK];
    for _ in 0..passes {
        for v in &mut block {
            *v = *v * 0.999 + 0.001;
        }
        std::hint::black_box(&mut block);
    }
    block[PROBE_BLOCK / 2]
}

/// Passes of [`probe_work`] that take one thread about [`PROBE_S`] (measured over a
/// quarter of it).
fn probe_passes() -> u32 {
    const CHUNK: u32 = 16;
    let start = Instant::now();
    let mut passes = 0u32;
    while start.elapsed().as_secs_f64() < PROBE_S / 4.0 {
        std::hint::black_box(probe_work(CHUNK));
        passes += CHUNK;
    }
    passes.saturating_mul(4)
}

/// Wall seconds `threads` threads take to run `passes` of [`probe_work`] each, released
/// together once all have started.
fn probe(threads: usize, passes: u32) -> f64 {
    let barrier = Barrier::new(threads + 1);
    std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    barrier.wait();
                    std::hint::black_box(probe_work(passes))
                })
            })
            .collect();
        barrier.wait();
        let start = Instant::now();
        for w in workers {
            let _ = w.join();
        }
        start.elapsed().as_secs_f64()
    })
}

/// Counters of the machine and the process at one moment; two of them give what a run
/// cost ([`Usage::since`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Usage {
    /// Clock ticks of all CPUs: in all (user to steal) and stolen by the hypervisor.
    ticks: u64,
    steal_ticks: u64,
    /// The process's page faults without and with I/O.
    minor_faults: u64,
    major_faults: u64,
    /// The process's context switches: it waited (voluntary), it was preempted.
    voluntary_switches: u64,
    involuntary_switches: u64,
}

/// What the machine took from a run, from two [`Usage`] readings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UsageDelta {
    /// Share of the CPUs' time the hypervisor ran other guests instead (0 to 1; 0 on
    /// bare metal).
    pub steal_fraction: f64,
    /// Page faults of the process served without I/O (a fresh page zeroed, say).
    pub minor_faults: u64,
    /// Page faults of the process that read from disk.
    pub major_faults: u64,
    /// Times the process's threads gave up the CPU to wait.
    pub voluntary_switches: u64,
    /// Times the OS preempted the process's threads for another task.
    pub involuntary_switches: u64,
}

impl Usage {
    /// The counters now (Linux: `/proc/stat` and `getrusage`); `None` where they cannot
    /// be read.
    pub fn now() -> Option<Usage> {
        let (ticks, steal_ticks) = stat_ticks(&std::fs::read_to_string("/proc/stat").ok()?)?;
        let r = rusage()?;
        Some(Usage {
            ticks,
            steal_ticks,
            ..r
        })
    }

    /// The process's counters now, without the machine's (no file is read: cheap enough
    /// for every frame); [`Usage::since`] of two such readings gives no steal.
    pub fn process_now() -> Option<Usage> {
        rusage()
    }

    /// What the machine took between `start` and this reading.
    pub fn since(&self, start: &Usage) -> UsageDelta {
        let d = |now: u64, then: u64| now.saturating_sub(then);
        let ticks = d(self.ticks, start.ticks);
        UsageDelta {
            steal_fraction: if ticks == 0 {
                0.0
            } else {
                d(self.steal_ticks, start.steal_ticks) as f64 / ticks as f64
            },
            minor_faults: d(self.minor_faults, start.minor_faults),
            major_faults: d(self.major_faults, start.major_faults),
            voluntary_switches: d(self.voluntary_switches, start.voluntary_switches),
            involuntary_switches: d(self.involuntary_switches, start.involuntary_switches),
        }
    }
}

/// All CPUs' ticks (user, nice, system, idle, iowait, irq, softirq, steal) and the
/// stolen ones, from `/proc/stat` text; `None` when its `cpu` line is not there or not
/// numbers.
fn stat_ticks(stat: &str) -> Option<(u64, u64)> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let fields: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .take(8)
        .map(|f| f.parse().ok())
        .collect::<Option<_>>()?;
    // Kernels before 2.6.11 had no steal column: nothing stolen.
    let steal = fields.get(7).copied().unwrap_or(0);
    Some((fields.iter().sum(), steal))
}

/// The process's fault and switch counters (`getrusage(RUSAGE_SELF)`).
#[cfg(unix)]
fn rusage() -> Option<Usage> {
    // SAFETY: `getrusage` writes the struct it is given and nothing else; an all-zero
    // `rusage` is a valid value of that plain C struct.
    let r = unsafe {
        let mut r: libc::rusage = std::mem::zeroed();
        if libc::getrusage(libc::RUSAGE_SELF, &mut r) != 0 {
            return None;
        }
        r
    };
    let n = |v: libc::c_long| u64::try_from(v).unwrap_or(0);
    Some(Usage {
        minor_faults: n(r.ru_minflt),
        major_faults: n(r.ru_majflt),
        voluntary_switches: n(r.ru_nvcsw),
        involuntary_switches: n(r.ru_nivcsw),
        ..Usage::default()
    })
}

#[cfg(not(unix))]
fn rusage() -> Option<Usage> {
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const CPUINFO: &str = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\n\
        model\t\t: 1\nmodel name\t: AMD EPYC\nflags\t\t: fpu avx2\n\n\
        processor\t: 1\nvendor_id\t: AuthenticAMD\ncpu family\t: 23\nmodel\t\t: 49\n\
        model name\t: Other\n";

    /// The probe does the arithmetic it times: `n` sweeps from zero leave `1 − 0.999ⁿ`.
    #[test]
    fn the_probe_sweeps_its_block_as_many_times_as_asked() {
        for n in [0, 1, 100, 1000] {
            let expected = 1.0 - 0.999f64.powi(n as i32);
            let got = f64::from(probe_work(n));
            assert!((got - expected).abs() < 1e-4, "{n}: {got} vs {expected}");
        }
    }

    #[test]
    fn compute_scaling_is_a_positive_ratio() {
        let s = compute_scaling(2);
        assert!(s.is_finite() && s > 0.0, "{s}");
        assert!(probe_passes() >= 16);
    }

    #[test]
    fn the_first_processor_is_named_with_its_family_and_model() {
        assert_eq!(
            cpu_of(CPUINFO).as_deref(),
            Some("AMD EPYC (family 25, model 1)")
        );
        // An ARM kernel's cpuinfo has no model name of the kind: the caller falls back.
        assert_eq!(cpu_of("processor\t: 0\nBogoMIPS\t: 50.00\n"), None);
        assert_eq!(
            cpu_of("model name\t: Some CPU\n").as_deref(),
            Some("Some CPU")
        );
    }

    #[test]
    fn steal_is_the_eighth_tick_column_of_the_cpu_line() {
        let stat = "cpu  100 5 20 800 10 1 2 62 0 0\ncpu0 50 2 10 400 5 0 1 31 0 0\n";
        assert_eq!(stat_ticks(stat), Some((1000, 62)));
        // A kernel without the steal column, and lines that are not numbers.
        assert_eq!(stat_ticks("cpu  1 2 3 4\n"), Some((10, 0)));
        assert_eq!(stat_ticks("cpu  1 x 3 4\n"), None);
        assert_eq!(stat_ticks("intr 5\n"), None);
    }

    #[test]
    fn a_run_costs_the_difference_of_its_readings() {
        let start = Usage {
            ticks: 1000,
            steal_ticks: 10,
            minor_faults: 5,
            major_faults: 0,
            voluntary_switches: 7,
            involuntary_switches: 1,
        };
        let end = Usage {
            ticks: 1400,
            steal_ticks: 110,
            minor_faults: 9,
            major_faults: 1,
            voluntary_switches: 17,
            involuntary_switches: 4,
        };
        let d = end.since(&start);
        assert_eq!(d.steal_fraction, 0.25);
        assert_eq!(
            (
                d.minor_faults,
                d.major_faults,
                d.voluntary_switches,
                d.involuntary_switches
            ),
            (4, 1, 10, 3)
        );
        // No time between the readings: nothing stolen, not NaN.
        assert_eq!(start.since(&start).steal_fraction, 0.0);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn this_machine_reads_and_its_counters_only_grow() {
        let host = Host::detect();
        assert!(!host.cpu.is_empty() && host.logical_cpus >= 1, "{host}");
        let start = Usage::now().expect("/proc/stat and getrusage read on Linux");
        // Touch a fresh anonymous mapping (not the heap, which may hand back pages it
        // already faulted in): every page faults once.
        let len = 16 << 12;
        // SAFETY: a private anonymous mapping of `len` bytes, written within its bounds
        // and unmapped before the end of the block.
        unsafe {
            let p = libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            );
            assert_ne!(p, libc::MAP_FAILED);
            for page in (0..len).step_by(4096) {
                std::ptr::write_volatile(p.cast::<u8>().add(page), 1);
            }
            assert_eq!(libc::munmap(p, len), 0);
        }
        let d = Usage::now().unwrap().since(&start);
        assert!((0.0..=1.0).contains(&d.steal_fraction), "{d:?}");
        assert!(d.minor_faults > 0, "{d:?}");
    }
}
