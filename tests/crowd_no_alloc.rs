//! A crowd frame allocates only to plan its arrivals: frames in which no block arrives
//! allocate nothing, per-frame IK included, and a frame with arrivals allocates no more
//! than planning those blocks alone does (its own binary, so that no other test's
//! allocations are counted; one test, so that nothing else runs beside it).

use std::sync::Arc;

use gestus::crowd::{feed::Feed, BlockPlanner, BlockSample, Crowd, CrowdConfig, Level};
use gestus::realize::Assets;
use gestus::targeting::RestPosture;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// Allocations of planning agent `agent`'s block `block` from `rest` as a crowd frame
/// plans an arrival: the text written, parsed and planned, the feed's sample taken.
fn planning_allocations(
    planner: &BlockPlanner,
    feed: &Feed,
    agent: usize,
    block: u32,
    rest: &RestPosture,
) -> usize {
    let before = allocations();
    let mut text = String::with_capacity(1024);
    feed.block(agent, block, &planner.assets().scene, &mut text);
    if let Some(doc) = planner.parse(&text, "crowd feed") {
        let planned = planner.plan(&doc, rest);
        let sample = BlockSample::of(&doc, planned.digest);
        drop((planned, sample));
    }
    drop(text);
    allocations() - before
}

#[test]
fn crowd_frames_allocate_only_to_plan_their_arrivals() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    // With a budget, so that the timed step, the budget's bookkeeping, level changes and
    // late arrivals run too; without a plan cache, so that planning a block again
    // allocates as the crowd's planning did; with a ladder whose bottom samples every
    // eighth frame, so that many quiet frames run the per-frame IK too.
    let cfg = CrowdConfig {
        budget_ms: Some(0.5),
        plan_cache_mb: 0.0,
        levels: vec![
            Level::Full,
            Level::FewerIk(4),
            Level::FewerIk(1),
            Level::Interpolate(2),
            Level::Interpolate(4),
            Level::Hold(4),
            Level::Hold(8),
        ],
        max_hold_frames: 7,
        ..CrowdConfig::default()
    };
    let assets = Arc::new(Assets::builtin());
    let planner = BlockPlanner::new(Arc::clone(&assets), &cfg).unwrap();
    let feed = Feed::for_lexicon(&planner.assets().lexicon);
    let agents = 24;
    let significance = (0..agents).map(|a| 1.0 / (1.0 + a as f32)).collect();
    let mut crowd = Crowd::new(assets, significance, cfg).unwrap();
    let (mut quiet, mut reaching, mut planning) = (0, 0, 0);
    pool.install(|| {
        for frame in 0..400 {
            // Each agent's next block, whether it is planned, and the rest posture it
            // starts from (outside the count).
            let next: Vec<(u32, bool, RestPosture)> = (0..agents)
                .map(|a| {
                    let block = crowd.blocks_received(a);
                    (
                        block,
                        crowd.next_block_planned(a),
                        crowd.rest_posture(a).clone(),
                    )
                })
                .collect();
            let before = allocations();
            let r = crowd.frame(1.0 / 60.0).unwrap();
            let allocated = allocations() - before;
            // The first frames warm the threads' scratch and the planner's.
            if frame < 20 {
                continue;
            }
            if r.arrivals + r.deferred == 0 {
                quiet += 1;
                reaching += usize::from(r.engine.ik_arms > 0);
                assert_eq!(allocated, 0, "frame {frame} allocated {allocated} times");
                continue;
            }
            // The blocks this frame planned (started now, or held until due; planned or
            // failed) and what planning them costs.
            let replanned: usize = next
                .iter()
                .enumerate()
                .filter(|&(a, (block, was_planned, _))| {
                    !was_planned
                        && (crowd.blocks_received(a) != *block || crowd.next_block_planned(a))
                })
                .map(|(a, (block, _, rest))| planning_allocations(&planner, &feed, a, *block, rest))
                .sum();
            planning += usize::from(r.arrivals > 0);
            assert!(
                allocated <= replanned,
                "frame {frame} allocated {allocated} times, planning its {} arrivals {replanned}",
                r.arrivals
            );
        }
    });
    assert!(
        quiet > 100 && planning > 10 && reaching > 50,
        "{quiet} quiet frames ({reaching} with per-frame IK), {planning} planning frames"
    );
}
