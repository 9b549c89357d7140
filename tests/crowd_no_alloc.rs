//! Crowd frames in which no block arrives allocate nothing, per-frame IK included:
//! planning arrivals is the only part of a crowd frame that does (its own binary, so that no other test's allocations
//! are counted).

use std::sync::Arc;

use gestus::crowd::{Crowd, CrowdConfig};
use gestus::realize::Assets;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn crowd_frames_without_arrivals_do_not_allocate() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    // With a budget, so that the timed step, the budget's bookkeeping and level changes
    // run every frame too.
    let cfg = CrowdConfig {
        budget_ms: Some(0.5),
        ..CrowdConfig::default()
    };
    let significance = (0..24).map(|a| 1.0 / (1.0 + a as f32)).collect();
    let mut crowd = Crowd::new(Arc::new(Assets::builtin()), significance, cfg).unwrap();
    let (mut quiet, mut planning, mut reaching) = (0, 0, 0);
    pool.install(|| {
        for frame in 0..400 {
            let before = allocations();
            let r = crowd.frame(1.0 / 60.0).unwrap();
            let allocated = allocations() - before;
            if r.arrivals + r.deferred > 0 {
                planning += usize::from(allocated > 0);
            } else if frame > 0 {
                quiet += 1;
                reaching += usize::from(r.engine.ik_arms > 0);
                assert_eq!(allocated, 0, "frame {frame} allocated {allocated} times");
            }
        }
    });
    assert!(
        quiet > 100 && planning > 10 && reaching > 50,
        "{quiet} quiet frames ({reaching} with per-frame IK), {planning} planning frames"
    );
}
