//! What each realisation mode costs: the whole pipeline on the demo scene (BML to frames)
//! with key postures slerped (the paper) and with IK at every frame on the wrist paths,
//! at 25 and 60 fps; and evaluations of a TCB wrist trajectory, a thousand per iteration
//! (one takes tens of nanoseconds: timed alone, a clock read would be half of it).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

#[path = "support/bench.rs"]
mod bench;
#[path = "support/tail.rs"]
mod tail;
use bench::timed;

use gestus::expressivity::RealizationMode;
use gestus::realize::{realize, Assets};

fn modes(c: &mut Criterion) {
    let doc = gestus::bml::parse(include_str!("../data/bml/demo.xml"), "demo.xml").unwrap();
    let mut group = c.benchmark_group("realize_demo");
    group.sample_size(10);
    for (name, mode) in [
        ("key_postures", RealizationMode::KeyPostures),
        ("per_frame_ik", RealizationMode::PerFrameIk),
    ] {
        let mut assets = Assets::builtin();
        assets.expressivity.mode = mode;
        for fps in [25.0f32, 60.0] {
            timed(&mut group, "realize_demo", &format!("{name}/{fps}"), || {
                realize(&doc, &assets, fps).unwrap()
            });
        }
    }
    group.finish();

    let r = realize(&doc, &Assets::builtin(), 25.0).unwrap();
    let path = r.paths.iter().flatten().next().unwrap().clone();
    let (t0, t1) = path.span();
    let mut group = c.benchmark_group("wrist_trajectory");
    group.throughput(Throughput::Elements(EVALUATIONS));
    let mut t = t0;
    timed(&mut group, "wrist_trajectory", "at", || {
        for _ in 0..EVALUATIONS {
            t = if t > t1 { t0 } else { t + 0.013 };
            std::hint::black_box(path.at(std::hint::black_box(t)));
        }
    });
    group.finish();
}

/// Wrist trajectory evaluations per timed iteration.
const EVALUATIONS: u64 = 1000;

/// The binary's allocator, so that what allocates is timed as `gestus` runs it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, modes);
criterion_main!(benches);
