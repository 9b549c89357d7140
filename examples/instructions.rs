//! Instruction counts of the hot paths, the benchmarks CI gates on (wall-clock medians on
//! a shared 2-core VM cannot gate anything; instruction counts repeat to well under 1%).
//!
//! - `instructions run NAME` runs one workload on one thread; only [`measured`] is the
//!   measured part (its setup is not).
//! - `instructions check` runs every workload under `valgrind --tool=callgrind`, one
//!   valgrind per core at a time, counting the instructions inside [`measured`] only,
//!   prints them beside the baselines of `benches/instructions.txt` and fails when one is more than [`THRESHOLD`] above its
//!   baseline. `instructions update` writes the counts as the new baselines.
//!
//! Counts depend on the kernel the CPU runs (AVX2 or the SSE2 baseline), so each baseline
//! names its kernel and a count is compared only with a baseline of its own kernel; they
//! also move a little with the compiler and glibc's maths (ifunc builds chosen per CPU).

use std::process::{Command, ExitCode};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use gestus::crowd::{feed, BlockPlanner, Crowd, CrowdConfig};
use gestus::engine::{Clip, Engine, Kernel};
use gestus::realize::{Assets, Planner};
use gestus::targeting::RestPosture;

/// The binary's allocator, so that allocations count as `gestus` runs them.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// How far above its baseline a count may go before the check fails.
const THRESHOLD: f64 = 0.03;
/// The baselines, relative to the crate root.
const BASELINES: &str = "benches/instructions.txt";
const DT: f32 = 1.0 / 60.0;
/// Seconds a crowd runs before its frames are measured: every agent has started its
/// first block (the starts spread over one block cycle, about 4 s with the built-in
/// lexicon) and the planning lookahead is in its steady state.
const WARM_UP_S: f32 = 5.0;

/// A workload: its name, what one unit of it is, how many units it runs, and whether
/// it pins the SSE2 kernel (otherwise the CPU's widest runs).
struct Workload {
    name: &'static str,
    unit: &'static str,
    units: usize,
    baseline_kernel: bool,
}

const WORKLOADS: [Workload; 5] = [
    // Sample + FK of 256 agents playing the demo clip in a loop (keys passed as in a crowd).
    Workload {
        name: "sample_fk",
        unit: "frame",
        units: 120,
        baseline_kernel: false,
    },
    Workload {
        name: "sample_fk_sse2",
        unit: "frame",
        units: 120,
        baseline_kernel: true,
    },
    // The engine step of 256 agents playing crowd-feed blocks with wrist paths (per-frame IK).
    Workload {
        name: "reach",
        unit: "frame",
        units: 60,
        baseline_kernel: false,
    },
    // Parse and plan crowd-feed blocks, as a crowd plans an arriving block (no cache).
    Workload {
        name: "plan",
        unit: "block",
        units: 16,
        baseline_kernel: false,
    },
    // Whole crowd frames of 256 agents, blocks arriving, full quality, in the steady state
    // (after `WARM_UP_S`).
    Workload {
        name: "crowd_frame",
        unit: "frame",
        units: 60,
        baseline_kernel: false,
    },
];

/// The measured part of a workload: `callgrind --toggle-collect` counts inside it only.
#[inline(never)]
fn measured(work: &mut dyn FnMut()) {
    work();
}

fn kernel_of(w: &Workload) -> Kernel {
    if w.baseline_kernel {
        Kernel::Baseline
    } else {
        Kernel::detect()
    }
}

/// The demo's clip, as `benches/sample_fk.rs` plays it.
fn demo_clip(assets: &Assets) -> Arc<Clip> {
    let doc = gestus::bml::parse(include_str!("../data/bml/demo.xml"), "demo.xml").unwrap();
    let planner = Planner::new(assets).unwrap();
    planner.plan(&doc, assets).unwrap().motion.clip
}

/// 256 agents playing `clips` in turn, each from its own point of its clip.
fn engine(assets: &Assets, clips: &[Arc<Clip>], kernel: Kernel) -> Engine {
    let mut e = Engine::new(Arc::clone(&assets.skeleton));
    e.set_kernel(kernel);
    for a in 0..256 {
        let clip = &clips[a % clips.len()];
        let id = e.add_agent(Arc::clone(clip));
        e.seek(id, (a as f32 * 0.37) % clip.duration().max(1.0))
            .unwrap();
    }
    e
}

/// Steps `e` `frames` times inside [`measured`], clips looping.
fn step_measured(e: &mut Engine, frames: usize) {
    measured(&mut || {
        for _ in 0..frames {
            e.loop_clips();
            std::hint::black_box(e.step(DT).unwrap());
        }
    });
}

fn run(w: &Workload) {
    let assets = Arc::new(Assets::builtin());
    let cfg = CrowdConfig::default();
    let kernel = kernel_of(w);
    let rest = RestPosture::default();
    match w.name {
        "sample_fk" | "sample_fk_sse2" => {
            let mut e = engine(&assets, &[demo_clip(&assets)], kernel);
            step_measured(&mut e, w.units);
        }
        "reach" => {
            let planner = BlockPlanner::with_cache(Arc::clone(&assets), &cfg, None).unwrap();
            let mut text = String::new();
            let clips: Vec<Arc<Clip>> = (0..32)
                .map(|agent| {
                    feed::block(agent, 0, &planner.assets().scene, &mut text);
                    let doc = planner.parse(&text, "feed").unwrap();
                    planner.plan_afresh(&doc, &rest).unwrap().clip
                })
                .collect();
            let mut e = engine(&assets, &clips, kernel);
            step_measured(&mut e, w.units);
        }
        "plan" => {
            let planner = BlockPlanner::with_cache(Arc::clone(&assets), &cfg, None).unwrap();
            let texts: Vec<String> = (0..w.units)
                .map(|agent| {
                    let mut text = String::new();
                    feed::block(agent, 0, &planner.assets().scene, &mut text);
                    text
                })
                .collect();
            measured(&mut || {
                for text in &texts {
                    let doc = planner.parse(text, "feed").unwrap();
                    std::hint::black_box(planner.plan_afresh(&doc, &rest).unwrap());
                }
            });
        }
        "crowd_frame" => {
            let significance = (0..256).map(|a| 1.0 / (1.0 + a as f32)).collect();
            let mut crowd = Crowd::new(assets, significance, cfg).unwrap();
            for _ in 0..(WARM_UP_S / DT) as usize {
                crowd.frame(DT).unwrap();
            }
            measured(&mut || {
                for _ in 0..w.units {
                    std::hint::black_box(crowd.frame(DT).unwrap());
                }
            });
        }
        _ => unreachable!("every workload is run above"),
    }
}

/// `name kernel count` lines of the baseline file (`#` starts a comment).
fn read_baselines(text: &str) -> Vec<(String, String, u64)> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty())
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            match f[..] {
                [name, kernel, count] => Some((name.into(), kernel.into(), count.parse().ok()?)),
                _ => None,
            }
        })
        .collect()
}

/// Instructions counted inside [`measured`] when `w` runs under callgrind.
fn count(w: &Workload) -> Result<u64, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let out = std::env::temp_dir().join(format!("gestus-instr-{}-{}", w.name, std::process::id()));
    let status = Command::new("valgrind")
        .args([
            "--tool=callgrind",
            "--collect-atstart=no",
            "--toggle-collect=instructions::measured",
            "--quiet",
        ])
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(&exe)
        .args(["run", w.name])
        .status()
        .map_err(|e| format!("valgrind: {e} (is it installed?)"))?;
    if !status.success() {
        return Err(format!("{}: valgrind exited with {status}", w.name));
    }
    let text = std::fs::read_to_string(&out).map_err(|e| e.to_string())?;
    let _ = std::fs::remove_file(&out);
    text.lines()
        .find_map(|l| {
            l.strip_prefix("totals:")
                .or_else(|| l.strip_prefix("summary:"))
        })
        .and_then(|n| n.trim().parse().ok())
        .ok_or_else(|| format!("{}: no totals in the callgrind output", w.name))
}

/// [`count`] of every workload, in [`WORKLOADS`] order. Each count is one
/// single-threaded valgrind process, so they run side by side, one per core.
fn count_all() -> Result<Vec<u64>, String> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = AtomicUsize::new(0);
    let counts: Vec<_> = WORKLOADS.iter().map(|_| OnceLock::new()).collect();
    std::thread::scope(|s| {
        for _ in 0..cores.min(WORKLOADS.len()) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(w) = WORKLOADS.get(i) else { break };
                let _ = counts[i].set(count(w));
            });
        }
    });
    counts
        .into_iter()
        .map(|c| c.into_inner().expect("every workload is counted"))
        .collect()
}

fn check(update: bool) -> Result<bool, String> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(BASELINES);
    let text = std::fs::read_to_string(&path).unwrap_or_default();
    let baselines = read_baselines(&text);
    let mut ok = true;
    let mut counted = Vec::new();
    println!(
        "{:<16} {:<6} {:>14} {:>14} {:>8} {:>12}",
        "workload", "kernel", "instructions", "baseline", "change", "per unit"
    );
    for (w, n) in WORKLOADS.iter().zip(count_all()?) {
        let kernel = kernel_of(w).name();
        let base = baselines
            .iter()
            .find(|(name, k, _)| name == w.name && k == kernel)
            .map(|b| b.2);
        let change = base.map(|b| n as f64 / b as f64 - 1.0);
        let verdict = match change {
            None => "no baseline",
            Some(c) if c > THRESHOLD => {
                ok = false;
                "REGRESSION"
            }
            Some(c) if c < -THRESHOLD => "below: update the baseline",
            Some(_) => "ok",
        };
        println!(
            "{:<16} {:<6} {:>14} {:>14} {:>8} {:>9} /{} {verdict}",
            w.name,
            kernel,
            n,
            base.map_or("-".into(), |b| b.to_string()),
            change.map_or("-".into(), |c| format!("{:+.2}%", 100.0 * c)),
            n / w.units as u64,
            w.unit,
        );
        counted.push((w.name, kernel, n));
    }
    if update {
        // Keep the baselines of the other kernel; replace this kernel's.
        let mut lines = vec![
            "# Instructions inside `measured` per workload (examples/instructions.rs), by kernel."
                .to_string(),
            "# Written by `cargo run --release --example instructions -- update`.".to_string(),
        ];
        for (name, kernel, n) in &baselines {
            if !counted.iter().any(|(w, k, _)| w == name && k == kernel) {
                lines.push(format!("{name} {kernel} {n}"));
            }
        }
        lines.extend(counted.iter().map(|(w, k, n)| format!("{w} {k} {n}")));
        std::fs::write(&path, lines.join("\n") + "\n").map_err(|e| e.to_string())?;
        println!("baselines written to {}", path.display());
        return Ok(true);
    }
    println!(
        "fails when a count is more than {:.0}% above its baseline",
        100.0 * THRESHOLD
    );
    Ok(ok)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: instructions run NAME | check | update";
    let outcome = match args.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["run", name] => match WORKLOADS.iter().find(|w| w.name == name) {
            Some(w) => {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .unwrap();
                pool.install(|| run(w));
                Ok(true)
            }
            None => Err(format!("no workload {name}")),
        },
        ["check"] => check(false),
        ["update"] => check(true),
        _ => Err(usage.to_string()),
    };
    match outcome {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(2)
        }
    }
}
