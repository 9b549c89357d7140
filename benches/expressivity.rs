//! What each realisation mode costs: the whole pipeline on the demo scene (BML to frames)
//! with key postures slerped (the paper) and with IK at every frame on the wrist paths,
//! at 25 and 60 fps; and one evaluation of a TCB wrist trajectory.

use criterion::{criterion_group, criterion_main, Criterion};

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
    // Tens of nanoseconds: too short to time alone (a clock read would be half of it), so
    // criterion's centre only.
    c.bench_function("wrist_trajectory_at", |b| {
        let mut t = t0;
        b.iter(|| {
            t = if t > t1 { t0 } else { t + 0.013 };
            path.at(std::hint::black_box(t))
        })
    });
}

/// The binary's allocator, so that what allocates is timed as `gestus` runs it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, modes);
criterion_main!(benches);
