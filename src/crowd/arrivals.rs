//! When each agent's blocks arrive and how a frame's arrivals are planned: the lookahead
//! and its pacing, the pauses between blocks, the spread of the first blocks over the
//! feed's mean block cycle, and one arrival's block task.

use std::sync::Arc;
use std::time::Instant;

use super::{feed, BlockPlanner, BlockSample, Spread};
use crate::engine::Clip;
use crate::profile::zone;
use crate::targeting::RestPosture;

/// Agents whose next block is due within this many seconds have it planned ahead.
pub(super) const LOOKAHEAD: f32 = 1.0;
/// Each frame plans ahead the share `dt / SPREAD` of the agents within [`LOOKAHEAD`]
/// without a planned block, soonest first: a burst of arrivals spreads over about this
/// many seconds instead of landing on one frame, and the plans held ahead stay few
/// (those of about `LOOKAHEAD − SPREAD` seconds of arrivals).
pub(super) const SPREAD: f32 = 0.5;
/// A frame plans at most this multiple of the arrivals' mean rate (the agents over their
/// mean block cycle), what is due now included: the lookahead window, full at the start,
/// fills over a few seconds instead of in the first frames, and a burst of arrivals
/// spreads further. Blocks that come due unplanned are planned in any case.
pub(super) const BURST: f32 = 1.25;
/// Pause between an agent's blocks, seconds (varied per agent).
pub(super) const PAUSE: (f32, f32) = (0.1, 0.8);
/// Agents start their first block within this many seconds where the feed's block cycle
/// cannot be measured (no block of the sample planned).
pub(super) const STAGGER: f32 = 3.0;
/// The blocks planned before the first frame to measure the mean block cycle, the time
/// the agents' starts spread over: the first `.1` blocks of the first `.0` agents (a
/// posture shift comes every fourth block). The mean of 64 is within about 0.1 s.
pub(super) const CYCLE_SAMPLE: (usize, u32) = (16, 4);
/// Agent `a` starts `(a · START_SPREAD) mod 1000` thousandths into the start spread: 7919
/// (the 1000th prime) is coprime with 1000, so each run of 1000 agents takes every start
/// once, and neighbours start far apart.
pub(super) const START_SPREAD: usize = 7919;
/// An agent's pause after its n-th block is `(agent · a + n · b) mod 100` hundredths of
/// the way through [`PAUSE`], for `(a, b)` here: primes coprime with 100, so pauses vary
/// across agents and from block to block.
pub(super) const PAUSE_SPREAD: (usize, usize) = (31, 17);

/// The pause `hundredths` of the way through [`PAUSE`].
pub(super) fn pause(hundredths: f32) -> f32 {
    PAUSE.0 + (PAUSE.1 - PAUSE.0) * hundredths / 100.0
}

/// The mean time from the start of an agent's block to the start of its next: the mean
/// length of the [`CYCLE_SAMPLE`] blocks, planned afresh from rest (the plan cache does
/// not see them), plus the mean pause. `None` when none of them plans.
pub(super) fn mean_cycle(planner: &BlockPlanner, feed: &feed::Feed) -> Option<f32> {
    let rest = RestPosture::default();
    let mut text = String::new();
    let (agents, blocks) = CYCLE_SAMPLE;
    let mut lengths = Spread::default();
    for agent in 0..agents {
        for block in 0..blocks {
            feed.block(agent, block, &planner.assets().scene, &mut text);
            let end = planner
                .parse(&text, "crowd feed")
                .and_then(|doc| planner.plan_afresh(&doc, &rest))
                .map(|p| p.end);
            if let Some(end) = end.filter(|e| e.is_finite() && *e > 0.0) {
                lengths.add(f64::from(end));
            }
        }
    }
    // The hundredths of [`PAUSE_SPREAD`] are uniform over 0..100.
    let mean_pause = pause(49.5);
    (lengths.n > 0).then_some(lengths.mean as f32 + mean_pause)
}

/// One arrival after its block task: what came of it and the task's thread time.
pub(super) struct Arrival {
    pub(super) agent: usize,
    pub(super) outcome: Outcome,
    /// What the block brings to the feed's figures (`None` if it did not parse).
    pub(super) sample: Option<BlockSample>,
    pub(super) parse_s: f64,
    pub(super) plan_s: f64,
}

impl Arrival {
    /// An arrival whose task did not start: it waits for the next frame.
    pub(super) fn late(agent: usize) -> Arrival {
        Arrival {
            agent,
            outcome: Outcome::Late,
            sample: None,
            parse_s: 0.0,
            plan_s: 0.0,
        }
    }

    /// Parses and plans block `block` of agent `agent`'s stream.
    pub(super) fn plan(
        planner: &BlockPlanner,
        feed: &feed::Feed,
        agent: usize,
        block: u32,
        rest: &RestPosture,
    ) -> Arrival {
        let t0 = Instant::now();
        let doc = {
            zone!("ingest");
            let mut text = String::with_capacity(1024);
            feed.block(agent, block, &planner.assets().scene, &mut text);
            planner.parse(&text, "crowd feed")
        };
        let t1 = Instant::now();
        let (outcome, sample) = {
            zone!("plan");
            match doc.map(|d| (planner.plan(&d, rest), d)) {
                Some((planned, doc)) => {
                    let sample = BlockSample::of(&doc, planned.digest);
                    let outcome = match planned.plan {
                        Some(p) => Outcome::Planned(p.clip, p.end, p.rest, planned.cached),
                        None => Outcome::Failed,
                    };
                    (outcome, Some(sample))
                }
                None => (Outcome::Failed, None),
            }
        };
        Arrival {
            agent,
            outcome,
            sample,
            parse_s: (t1 - t0).as_secs_f64(),
            plan_s: t1.elapsed().as_secs_f64(),
        }
    }
}

pub(super) enum Outcome {
    /// The clip, when it ends, the rest posture it leaves if that changed, and whether
    /// it came from the plan cache.
    Planned(Arc<Clip>, f32, Option<Arc<RestPosture>>, bool),
    /// The block could not be parsed or planned: the agent waits for its next one.
    Failed,
    /// The planning share of the frame was spent before its task started: it waits a
    /// frame.
    Late,
}
