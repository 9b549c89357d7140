//! Crowds: thousands of agents, each fed a stream of BML blocks, stepped as batched passes
//! within a per-frame time budget.
//!
//! One frame runs three passes on the same threads at once (rayon):
//! 1. **ingest**: agents whose block is due, or soon due, get the next block of their
//!    stream, parsed;
//! 2. **plan**: schedule → targeting → gathering → key postures (IK) → clip
//!    ([`BlockPlanner`]), or the clip planned before for the same block ([`PlanCache`]);
//! 3. **sample_fk**: the engine's sample + FK pass over all packs, each pack then writing
//!    its agents' world joint positions into one buffer for a renderer
//!    ([`Engine::step_into_after`], [`Engine::step_into_then`]).
//!
//! Without a budget, every thread first claims arriving blocks, most significant first,
//! and parses and plans them; then it claims chunks of packs, which fill in around the
//! blocks still being planned: a few costly block tasks and many small chunks, so the
//! threads finish together. Under a budget the threads step the packs first and then
//! plan, starting blocks while the frame has room for one more: planning takes what the
//! packs leave, so the frame ends near its budget whether the packs ran fast or slow. A
//! clip planned in a frame starts playing at the next one.
//!
//! Blocks are planned ahead: an agent's next block, its first included, is planned
//! within a lookahead (1 s) of its due time, each frame taking its share of the agents
//! in that window (soonest first, at most 1.25 times the arrivals' mean rate), and starts
//! when due. So planning runs at the arrivals' mean rate, not in their bursts, and
//! agents do not wait for it. The first blocks are due over one mean block cycle
//! (measured on a sample of the feed before the first frame), so arrivals are as even
//! from the first cycle on as in a crowd that has run for long, instead of bunching with
//! the cycle's period. An agent due with nothing planned (planning fell behind) is
//! planned first, most significant first. The sample + FK pass allocates nothing;
//! planning builds clips, so it allocates. Under a budget
//! ([`Budget`]), arrivals whose block did not start by the deadline wait (most
//! significant agents go first) and the least significant packs sample at lower rates,
//! blending between samples, then holding.

mod arrivals;
mod budget;
mod config;
pub mod feed;
mod plan;
mod plan_cache;
mod plan_key;
mod variety;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use glam::Vec3;
use rayon::prelude::*;

use arrivals::{
    mean_cycle, pause, Arrival, Outcome, BURST, LOOKAHEAD, PAUSE_SPREAD, SPREAD, STAGGER,
    START_SPREAD,
};
pub use budget::Budget;
pub use config::{CrowdConfig, Level};
pub use plan::{BlockPlan, BlockPlanner, Planned};
pub use plan_cache::{CacheStats, PlanCache, PlanInputs, PlanKey};
pub use variety::{BlockSample, Spread, Variety, PARAMETERS, WINDOW};

use crate::body::Pose;
use crate::engine::{Clip, Engine, FrameStats, StepError};
use crate::lanes::LANES;
use crate::profile::{self, zone};
use crate::realize::{Assets, RealizeError};
use crate::targeting::RestPosture;

/// Pass names, in frame order (the keys of the crowd JSON's `pass_ms`).
pub const PASSES: [&str; 3] = ["ingest", "plan", "sample_fk"];

/// What one crowd frame did and cost.
#[derive(Debug, Clone, Copy, Default)]
pub struct FrameReport {
    /// Seconds per pass, in [`PASSES`] order. The three run on the threads together:
    /// ingest and plan get their thread time over the worker threads (their share of
    /// the frame), sample_fk the rest of the time the threads took.
    pub pass_s: [f64; 3],
    /// Wall time of the whole frame, in seconds.
    pub frame_s: f64,
    /// Blocks planned this frame, and blocks that wait for a later frame.
    pub arrivals: usize,
    /// See [`FrameReport::arrivals`].
    pub deferred: usize,
    /// Blocks planned ahead of their agent's due time (part of `arrivals`): they start
    /// when due, without waiting.
    pub ahead: usize,
    /// Arrivals whose plan came from the plan cache (part of `arrivals`).
    pub cached: usize,
    /// Agents below full quality this frame (reduced update rate or waiting block).
    pub degraded_agents: usize,
    /// Agents whose pack is below full rate next frame (part of `degraded_agents`).
    pub reduced_rate_agents: usize,
    /// Agents whose pack runs the reach pass at fewer iterations at full rate next frame
    /// (part of `degraded_agents`).
    pub fewer_ik_agents: usize,
    /// What the engine step did.
    pub engine: FrameStats,
}

/// A crowd of agents on one skeleton.
pub struct Crowd {
    planner: BlockPlanner,
    /// What the agents' blocks draw from (the lexicon's lexemes).
    feed: feed::Feed,
    engine: Engine,
    budget: Budget,
    /// Clip time at which each agent's next block arrives.
    due: Vec<f32>,
    /// Blocks each agent has received.
    blocks: Vec<u32>,
    /// Each agent's rest posture, where a shift changed it (`None`: the skeleton's), which
    /// its next block starts from.
    rests: Vec<Option<Arc<RestPosture>>>,
    /// The skeleton's rest posture.
    neutral: RestPosture,
    significance: Vec<f32>,
    /// The blocks a frame plans, in order (see [`Crowd::choose_arrivals`]).
    arrivals: Vec<usize>,
    /// Each agent's next block, planned ahead of its due time (`None`: not yet).
    ahead: Vec<Option<Arrival>>,
    /// Agents due this frame whose block was planned ahead (scratch).
    ready: Vec<usize>,
    /// Agents due this frame that wait for a later one (scratch).
    waiting: Vec<usize>,
    /// Agents due within [`LOOKAHEAD`] without a planned block, with the seconds left
    /// (scratch).
    upcoming: Vec<(f32, usize)>,
    /// One slot per arrival a frame may take, filled by its block task (kept from frame
    /// to frame, so that a frame allocates nothing of its own).
    slots: Vec<OnceLock<Arrival>>,
    /// The frame's arrivals after their tasks, in `arrivals` order (kept likewise).
    planned: Vec<Arrival>,
    output: Vec<Vec3>,
    frame: u32,
    variety: Variety,
    /// Seconds the agents' first blocks are due over (see [`mean_cycle`]).
    start_spread: f32,
}

/// Each pack's significance: that of its most significant agent.
fn pack_significance(agents: &[f32]) -> Vec<f32> {
    agents
        .chunks(LANES)
        .map(|c| c.iter().copied().fold(f32::MIN, f32::max))
        .collect()
}

impl Crowd {
    /// `agents` agents standing at rest; `significance[a]` ranks agent a for the budget
    /// (e.g. closeness to the camera); agents of a pack share its level of detail, so
    /// callers should add agents in significance order.
    pub fn new(
        assets: Arc<Assets>,
        significance: Vec<f32>,
        cfg: CrowdConfig,
    ) -> Result<Crowd, RealizeError> {
        let planner = BlockPlanner::new(assets, &cfg)?;
        let skel = Arc::clone(&planner.assets().skeleton);
        let agents = significance.len();
        let rest = Arc::new(Clip::hold(&Pose::rest(&skel)));
        let mut engine = Engine::new(Arc::clone(&skel));
        engine.set_timed(cfg.budget_ms.is_some());
        for _ in 0..agents {
            engine.add_agent(Arc::clone(&rest));
        }
        let pack_significance = pack_significance(&significance);
        let feed = feed::Feed::for_lexicon(&planner.assets().lexicon);
        let start_spread = mean_cycle(&planner, &feed).unwrap_or(STAGGER);
        let due = (0..agents)
            .map(|a| start_spread * ((a * START_SPREAD) % 1000) as f32 / 1000.0)
            .collect();
        Ok(Crowd {
            feed,
            planner,
            budget: Budget::new(cfg, &pack_significance),
            output: vec![Vec3::ZERO; agents * skel.len()],
            arrivals: Vec::with_capacity(agents),
            ahead: (0..agents).map(|_| None).collect(),
            ready: Vec::with_capacity(agents),
            waiting: Vec::with_capacity(agents),
            upcoming: Vec::with_capacity(agents),
            slots: (0..agents).map(|_| OnceLock::new()).collect(),
            planned: Vec::with_capacity(agents),
            blocks: vec![0; agents],
            rests: vec![None; agents],
            neutral: RestPosture::default(),
            due,
            significance,
            engine,
            frame: 0,
            variety: Variety::default(),
            start_spread,
        })
    }

    /// Changes how much agent `agent` matters to the budget (a pack ranks by its most
    /// significant agent).
    pub fn set_significance(&mut self, agent: usize, significance: f32) {
        self.significance[agent] = significance;
        self.budget
            .set_significance(&pack_significance(&self.significance));
    }

    /// The engine the crowd plays on.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The budget that sets the packs' levels.
    pub fn budget(&self) -> &Budget {
        &self.budget
    }

    /// What the plan cache did so far (`None` without one).
    pub fn plan_cache(&self) -> Option<CacheStats> {
        self.planner.cache().map(|c| c.stats())
    }

    /// Seconds the agents' first blocks are due over: the feed's mean block cycle (the
    /// mean block and pause), or 3 s where none of its sample planned.
    pub fn start_spread_s(&self) -> f32 {
        self.start_spread
    }

    /// How varied the blocks planned so far were.
    pub fn variety(&self) -> &Variety {
        &self.variety
    }

    /// World joint positions of every agent after the last frame (`[a * joints + j]`).
    pub fn output(&self) -> &[Vec3] {
        &self.output
    }

    /// Measures a frame's costs before the first frame: one sample + FK step at the
    /// current time, planning nothing. With a budget, what does not fit
    /// is degraded before the first frame instead of after it overran (the step runs
    /// cold, so the start is cautious and the packs climb back as they fit). Run it on
    /// the thread pool the frames will use.
    pub fn calibrate(&mut self) {
        zone!("calibrate");
        let t0 = Instant::now();
        // 0 s into the crowd's own output, sized for every agent: the step cannot fail.
        let engine = self
            .engine
            .step_into(0.0, &mut self.output)
            .unwrap_or_default();
        let step_s = t0.elapsed().as_secs_f64();
        let report = FrameReport {
            pass_s: [0.0, 0.0, step_s],
            engine,
            ..FrameReport::default()
        };
        self.budget
            .observe(&report, rayon::current_num_threads(), 0.0);
        self.budget.adjust(self.frame, &mut self.engine, 0);
    }

    /// Runs one frame of `dt` seconds; a `dt` that is NaN, infinite or negative is
    /// refused before anything changes.
    pub fn frame(&mut self, dt: f32) -> Result<FrameReport, StepError> {
        zone!("crowd frame");
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(StepError::Time(dt));
        }
        let start = Instant::now();
        let mut report = FrameReport::default();

        let urgent = self.choose_arrivals(dt);
        let threads = rayon::current_num_threads();
        let t0 = Instant::now();
        report.engine = self.plan_and_step(dt)?;
        let t1 = Instant::now();
        let mut planned = std::mem::take(&mut self.planned);
        let is_late = |a: &Arrival| matches!(a.outcome, Outcome::Late);
        report.arrivals = planned.iter().filter(|a| !is_late(a)).count();
        report.ahead = planned[urgent..].iter().filter(|a| !is_late(a)).count();
        report.cached = planned
            .iter()
            .filter(|a| matches!(a.outcome, Outcome::Planned(_, _, _, true)))
            .count();
        // Folded from +0.0: an empty f64 sum is −0.0, which would print as "-0.000".
        let per_thread = |task_s: fn(&Arrival) -> f64| {
            planned.iter().map(task_s).fold(0.0, |sum, s| sum + s) / threads as f64
        };
        let ingest_s = per_thread(|a| a.parse_s);
        let plan_s = per_thread(|a| a.plan_s);
        report.pass_s = [
            ingest_s,
            plan_s,
            ((t1 - t0).as_secs_f64() - ingest_s - plan_s).max(0.0),
        ];
        // Due agents still without a block: their task came too late.
        self.waiting.clear();
        report.deferred = self.install(&mut planned, urgent);
        self.planned = planned;
        let rest = (t0 - start).as_secs_f64() + t1.elapsed().as_secs_f64();
        self.budget.observe(&report, threads, rest);
        // The next frame wants about what this one did: the blocks still due, the
        // newly due and the window's share.
        let wanted = self.arrivals.len();
        self.budget.adjust(self.frame, &mut self.engine, wanted);
        self.frame = self.frame.wrapping_add(1);
        // Agents of degraded packs, plus waiting agents whose pack is at full rate.
        let agents = self.due.len();
        let in_degraded = self.budget.degraded_packs() * LANES;
        let budget = &self.budget;
        let waiting = self
            .waiting
            .iter()
            .filter(|&&a| budget.level(a / LANES) == 0)
            .count();
        let reduced = self.budget.reduced_rate_packs();
        report.reduced_rate_agents = (reduced * LANES).min(agents);
        report.fewer_ik_agents = ((self.budget.degraded_packs() - reduced) * LANES).min(agents);
        report.degraded_agents = (in_degraded + waiting).min(agents);
        report.frame_s = start.elapsed().as_secs_f64();
        if let Some(b) = self.budget.config().budget_ms {
            profile::plot_budget(
                self.budget.predicted_s() * 1e3 / f64::from(b),
                report.degraded_agents,
            );
        }
        profile::frame_mark();
        Ok(report)
    }

    /// Plans the arrivals and steps the engine on all the pool's threads at once (see the
    /// module docs), into `self.planned`; arrivals whose block did not start come back
    /// late.
    fn plan_and_step(&mut self, dt: f32) -> Result<FrameStats, StepError> {
        // Under a budget, blocks start while the frame has room for one more: the
        // deadline is set from the budget's measurements, and the first block always
        // starts, so that planning never starves.
        let deadline = self
            .budget
            .planning_deadline_s()
            .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
        let block = Duration::from_secs_f64(self.budget.block_s());
        self.planned.clear();
        let next = AtomicUsize::new(0);
        let arrivals = &self.arrivals[..];
        let slots = &self.slots[..arrivals.len()];
        let (planner, feed, blocks) = (&self.planner, &self.feed, &self.blocks);
        let (rests, neutral) = (&self.rests, &self.neutral);
        let plan_blocks = || loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(&agent) = arrivals.get(i) else { break };
            if i > 0 && deadline.is_some_and(|d| Instant::now() + block > d) {
                break;
            }
            let rest = rests[agent].as_deref().unwrap_or(neutral);
            let _ = slots[i].set(Arrival::plan(planner, feed, agent, blocks[agent], rest));
        };
        let engine = {
            zone!("plan and sample_fk");
            // Without a budget every block is planned: first, so that the packs' many
            // small chunks fill in around the few costly block tasks and the threads
            // finish together. Under one, after the packs, up to the deadline.
            match deadline {
                None => self
                    .engine
                    .step_into_after(dt, &mut self.output, plan_blocks),
                Some(_) => self
                    .engine
                    .step_into_then(dt, &mut self.output, plan_blocks),
            }
        };
        // The slots are emptied whether or not the step failed, for the next frame.
        self.planned.extend(
            self.slots
                .iter_mut()
                .zip(&self.arrivals)
                .map(|(slot, &agent)| slot.take().unwrap_or_else(|| Arrival::late(agent))),
        );
        engine
    }

    /// Fills `self.arrivals` with the blocks to plan this frame, in the order they
    /// should: first the agents due now whose block is not planned yet, most
    /// significant first (returns how many), then agents past their first block due
    /// within [`LOOKAHEAD`], soonest first, as many as plan the window's unplanned
    /// agents over [`SPREAD`].
    /// Agents due now whose block was planned ahead go to `self.ready`.
    fn choose_arrivals(&mut self, dt: f32) -> usize {
        self.arrivals.clear();
        self.ready.clear();
        self.upcoming.clear();
        for a in 0..self.due.len() {
            let left = self.due[a] - (self.engine.time(a) + dt);
            match (left <= 0.0, self.ahead[a].is_some()) {
                (true, true) => self.ready.push(a),
                (true, false) => self.arrivals.push(a),
                (false, false) if left <= LOOKAHEAD => self.upcoming.push((left, a)),
                (false, _) => {}
            }
        }
        let sig = &self.significance;
        self.arrivals
            .sort_unstable_by(|&a, &b| sig[b].total_cmp(&sig[a]));
        let urgent = self.arrivals.len();
        let quota = (self.upcoming.len() as f32 * dt / SPREAD).ceil() as usize;
        let most = (BURST * self.due.len() as f32 * dt / self.start_spread).ceil() as usize;
        let quota = quota
            .min(most.saturating_sub(urgent))
            .min(self.upcoming.len());
        if quota > 0 && quota < self.upcoming.len() {
            self.upcoming
                .select_nth_unstable_by(quota - 1, |x, y| x.0.total_cmp(&y.0));
        }
        self.upcoming[..quota].sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        self.arrivals
            .extend(self.upcoming[..quota].iter().map(|&(_, a)| a));
        urgent
    }

    /// Starts the planned clips of the first `urgent` arrivals and of the agents whose
    /// block was planned ahead and is due (`self.ready`) at the next step, keeps the
    /// rest's plans until their agents are due, and schedules each started agent's next
    /// block; empties `planned`, adds the urgent arrivals that came late to
    /// `self.waiting` and returns how many.
    fn install(&mut self, planned: &mut Vec<Arrival>, urgent: usize) -> usize {
        let mut late = 0;
        for (i, a) in planned.drain(..).enumerate() {
            match (&a.outcome, i < urgent) {
                (Outcome::Late, true) => {
                    late += 1;
                    self.waiting.push(a.agent);
                }
                (Outcome::Late, false) => {}
                (_, true) => self.start(a),
                (_, false) => {
                    let agent = a.agent;
                    self.ahead[agent] = Some(a);
                }
            }
        }
        for i in 0..self.ready.len() {
            if let Some(a) = self.ahead[self.ready[i]].take() {
                self.start(a);
            }
        }
        late
    }

    /// Starts `a`'s clip at the next step (or skips its block if it failed) and
    /// schedules the agent's next block.
    fn start(&mut self, a: Arrival) {
        let pause_after = |blocks: u32| {
            let (per_agent, per_block) = PAUSE_SPREAD;
            pause(((a.agent * per_agent + blocks as usize * per_block) % 100) as f32)
        };
        self.blocks[a.agent] += 1;
        match &a.outcome {
            Outcome::Planned(clip, end, rest, _) => {
                if let Some(sample) = &a.sample {
                    self.variety.add(sample, *end);
                }
                if let Some(rest) = rest {
                    self.rests[a.agent] = (!rest.is_neutral()).then(|| Arc::clone(rest));
                }
                self.engine.start_clip(a.agent, Arc::clone(clip));
                self.due[a.agent] = end + pause_after(self.blocks[a.agent]);
                profile::message("block start");
            }
            // (A late arrival never starts: `install` keeps it waiting.)
            Outcome::Failed | Outcome::Late => {
                self.due[a.agent] = self.engine.time(a.agent) + pause_after(self.blocks[a.agent]);
            }
        }
    }

    /// Whether agent `agent`'s next block is planned already (ahead of its due time).
    pub fn next_block_planned(&self, agent: usize) -> bool {
        self.ahead[agent].is_some()
    }

    /// Blocks agent `agent` has received so far, planned or not: the index in its stream
    /// of its next block.
    pub fn blocks_received(&self, agent: usize) -> u32 {
        self.blocks[agent]
    }

    /// The rest posture agent `agent`'s next block starts from.
    pub fn rest_posture(&self, agent: usize) -> &RestPosture {
        self.rests[agent].as_deref().unwrap_or(&self.neutral)
    }

    /// Agents whose current pose is invalid: a non-finite joint or a bone whose length
    /// differs from the skeleton's by more than 1e-4 m.
    pub fn invalid_poses(&self) -> usize {
        let skel = &self.planner.assets().skeleton;
        let n = skel.len();
        self.output
            .par_chunks(n)
            .filter(|world| {
                world.iter().any(|p| !p.is_finite())
                    || (1..n).any(|j| {
                        let len = world[j].distance(world[skel.parents()[j] as usize]);
                        (len - skel.offsets()[j].length()).abs() > 1e-4
                    })
            })
            .count()
    }
}
