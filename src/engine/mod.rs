//! The data-oriented engine core: agents in packs of [`LANES`], per-frame passes over
//! struct-of-arrays buffers, no allocation and no key search inside a frame.
//!
//! Each frame runs two passes per pack, in parallel across packs (rayon):
//! - **sample**: advance every agent's key cursor, refresh the hot segment copy (the two
//!   key postures around "now") when a key is passed, and slerp between them; or, for a
//!   pack at a reduced [`Rate`], blend toward its sample ahead, or hold;
//! - **fk**: local-to-world over the parents-first joint order for a whole pack at once;
//! - **reach**: for lanes whose clip carries a wrist path ([`ReachTrack`]), the arms are
//!   solved onto it by the batched mass-spring IK, then FK runs again over the arms.
//!
//! One agent is a pack with one live lane: there is no separate single-agent path.

mod clip;
mod context;
mod kernel;
mod pack;
mod reach;
mod reach_track;
mod record;
pub mod reference;
mod split;

use std::sync::Arc;

use glam::{Quat, Vec3};

pub use crate::lanes::{Kernel, LANES};
pub use clip::{Clip, ClipError};
pub use pack::{Rate, Work};
pub use reach_track::{reach_track, ReachTrack};
pub use record::{Recording, RecordingError};

use context::SamplingContext;
use pack::{Agent, Pack, StepCtx};
use reach::ReachRig;
use split::{SharedStep, StepInput};

use crate::body::Skeleton;

/// Outputs of [`Engine::step_into`] from this size on are written by non-temporal
/// stores: past what a core's caches keep until a renderer reads them, where fetching
/// each line before overwriting it would double the copy's memory traffic.
const STREAM_OUTPUT_BYTES: usize = 4 << 20;

/// Index of an agent in an [`Engine`].
pub type AgentId = usize;

/// Why a frame was not stepped: the engine checks what the caller passes per frame and
/// leaves every agent as it was.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A time step that is NaN, infinite or negative, or a seek time that is NaN or
    /// infinite.
    #[error("time must be finite and non-negative, got {0} s")]
    Time(f32),
    /// An output buffer that does not hold every agent's joints.
    #[error("output holds {got} positions, the agents have {expected} joints in all")]
    Output {
        /// Agents times joints.
        expected: usize,
        /// The buffer's length.
        got: usize,
    },
}

/// `t` if it is a time the engine can play: finite and not negative.
fn checked_time(t: f32) -> Result<f32, StepError> {
    if t.is_finite() && t >= 0.0 {
        Ok(t)
    } else {
        Err(StepError::Time(t))
    }
}

/// What one frame did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Packs per kind of work, indexed by [`Work`] (`packs[Work::Hold as usize]`).
    pub packs: [usize; 4],
    /// Thread time per kind of work in nanoseconds, indexed by [`Work`]; zero unless
    /// [`Engine::set_timed`] is on.
    pub busy_ns: [u64; 4],
    /// Packs that posed this frame on another worker thread than the last time.
    pub migrated: usize,
    /// The longest any pack has now kept its pose, in frames.
    pub max_held: u32,
    /// Arms solved by the reach pass.
    pub ik_arms: usize,
    /// Packs whose reach pass solved arms, at full iterations `[0]` and fewer `[1]`,
    /// and the thread time of those passes in nanoseconds (timed engines only; not part
    /// of `busy_ns`).
    pub ik_packs: [usize; 2],
    /// See [`FrameStats::ik_packs`].
    pub ik_ns: [u64; 2],
    /// Solver batches (of up to [`LANES`] arms) the reach pass ran: packs stepped
    /// together share them.
    pub ik_solves: usize,
}

impl FrameStats {
    fn merge(self, o: FrameStats) -> FrameStats {
        FrameStats {
            packs: std::array::from_fn(|i| self.packs[i] + o.packs[i]),
            busy_ns: std::array::from_fn(|i| self.busy_ns[i] + o.busy_ns[i]),
            migrated: self.migrated + o.migrated,
            max_held: self.max_held.max(o.max_held),
            ik_arms: self.ik_arms + o.ik_arms,
            ik_packs: std::array::from_fn(|i| self.ik_packs[i] + o.ik_packs[i]),
            ik_ns: std::array::from_fn(|i| self.ik_ns[i] + o.ik_ns[i]),
            ik_solves: self.ik_solves + o.ik_solves,
        }
    }

    /// Packs that sampled their clips.
    pub fn sampled(&self) -> usize {
        self.packs[Work::Sample as usize] + self.packs[Work::SampleAhead as usize]
    }

    /// Packs whose pose changed (sampled or blended): what [`Engine::step_into`] writes.
    pub fn posed(&self) -> usize {
        self.sampled() + self.packs[Work::Blend as usize]
    }

    /// Packs that kept their pose.
    pub fn held(&self) -> usize {
        self.packs[Work::Hold as usize]
    }
}

/// Many agents sharing one skeleton, each playing its own clip.
#[derive(Debug, Clone)]
pub struct Engine {
    skel: Arc<Skeleton>,
    /// The reach pass's rig (`None` for a skeleton without arms).
    rig: Option<Arc<ReachRig>>,
    agents: Vec<Agent>,
    packs: Vec<Pack>,
    /// Frames stepped so far.
    frame: u32,
    kernel: Kernel,
    /// Whether each pack's work is timed ([`FrameStats::busy_ns`]).
    timed: bool,
    /// One per worker slot of the pool the engine was built in (grown if a step runs
    /// on a larger one); the first also serves setup ([`Engine::seek`]).
    contexts: Vec<SamplingContext>,
}

impl Engine {
    /// An engine without agents, for bodies of `skel`, with a sampling context per
    /// worker of the current rayon pool (build it in the pool that steps it, or its first
    /// step there sizes the rest).
    pub fn new(skel: Arc<Skeleton>) -> Engine {
        let mut engine = Engine {
            rig: ReachRig::new(&skel).map(Arc::new),
            skel,
            agents: Vec::new(),
            packs: Vec::new(),
            frame: 0,
            kernel: Kernel::detect(),
            timed: false,
            contexts: Vec::new(),
        };
        engine.size_contexts();
        engine
    }

    /// A sampling context for each slot of a step on the current pool (setup: it
    /// allocates when the pool is larger than any before).
    fn size_contexts(&mut self) {
        let slots = SharedStep::slots_for(rayon::current_num_threads());
        while self.contexts.len() < slots {
            let sc = SamplingContext::new(self.skel.len(), self.rig.as_deref());
            self.contexts.push(sc);
        }
    }

    /// Times each pack's work every frame (two clock reads per pack), for budgets.
    pub fn set_timed(&mut self, timed: bool) {
        self.timed = timed;
    }

    /// Chooses the per-pack kernel (for comparisons); a kernel the CPU lacks falls back
    /// to the baseline.
    pub fn set_kernel(&mut self, kernel: Kernel) {
        self.kernel = kernel.or_baseline();
    }

    /// The build of the per-pack pass that runs.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The body every agent has.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skel
    }

    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.agents.len()
    }

    /// Adds an agent playing `clip` from its start; sizes its buffers now so that frames
    /// never allocate. Panics if the clip was built for another joint count.
    pub fn add_agent(&mut self, clip: Arc<Clip>) -> AgentId {
        self.check_joints(&clip);
        let id = self.agents.len();
        if id % LANES == 0 {
            let phase = self.packs.len() as u32;
            let iterations = self.full_ik_iterations();
            self.packs
                .push(Pack::new(self.skel.len(), phase, iterations));
        }
        self.agents.push(Agent {
            clip,
            cursor: 0,
            time: 0.0,
            restart: false,
        });
        self.restart(id);
        id
    }

    fn check_joints(&self, clip: &Clip) {
        assert_eq!(
            clip.joints(),
            self.skel.len(),
            "clip built for another skeleton"
        );
    }

    /// Replaces an agent's clip and plays it from its start, posing the agent now.
    pub fn set_clip(&mut self, agent: AgentId, clip: Arc<Clip>) {
        self.start_clip(agent, clip);
        self.restart(agent);
    }

    /// Replaces an agent's clip, to play from its start at the next step, which poses
    /// the agent on its pack's worker: the cheap way to install many clips between
    /// frames ([`Engine::set_clip`] poses at once, serially). Until then the agent keeps
    /// its pose, and [`Engine::time`] reads 0.
    pub fn start_clip(&mut self, agent: AgentId, clip: Arc<Clip>) {
        self.check_joints(&clip);
        let a = &mut self.agents[agent];
        a.clip = clip;
        a.time = 0.0;
        a.restart = true;
    }

    /// Restarts, as [`Engine::start_clip`] does, every agent whose clip has ended, so
    /// that agents play their clips in a loop and keep passing keys (benchmarks and
    /// profiles run this way). A search of every agent's time: call it between frames.
    pub fn loop_clips(&mut self) {
        for a in &mut self.agents {
            if a.time >= a.clip.duration() {
                a.time = 0.0;
                a.restart = true;
            }
        }
    }

    fn restart(&mut self, id: AgentId) {
        self.place(id, 0.0);
    }

    /// Jumps an agent to `time` in its clip and refreshes its pack's outputs (a search
    /// from the clip start: for setup, not for frames). A negative time holds the clip's
    /// first pose that long before it plays (a clip installed ahead of its start, as the
    /// server does); a NaN or infinite one is refused ([`StepError::Time`]).
    pub fn seek(&mut self, id: AgentId, time: f32) -> Result<(), StepError> {
        if !time.is_finite() {
            return Err(StepError::Time(time));
        }
        self.place(id, time);
        Ok(())
    }

    /// [`Engine::seek`] to a time already checked.
    fn place(&mut self, id: AgentId, time: f32) {
        let (pack, lane) = (id / LANES, id % LANES);
        let agents = pack * LANES..((pack + 1) * LANES).min(self.agents.len());
        let ctx = StepCtx {
            skel: &self.skel,
            kernel: self.kernel,
            rig: self.rig.as_deref(),
            timed: false,
            stream: false,
        };
        let sc = &mut self.contexts[0];
        self.packs[pack].seek(lane, &mut self.agents[agents], time, &ctx, sc);
    }

    /// Advances every agent by `dt` seconds: sample then FK per pack, packs in parallel.
    ///
    /// Packs at a reduced [`Rate`] sample every few frames and blend or hold in between
    /// (level of detail; see [`Engine::set_rate`]).
    ///
    /// Parallel split: the packs are cut into 8 chunks per worker thread; each thread
    /// runs its own run of chunks, then takes the chunks not yet started from the others'
    /// (see `split.rs`). So packs stay on the same core from frame to frame (warm
    /// caches) while a descheduled thread cannot stall the frame; the `migrated` count
    /// in [`FrameStats`] measures it.
    ///
    /// A `dt` that is NaN, infinite or negative is refused ([`StepError::Time`]): time
    /// only moves forward, and no agent moves.
    pub fn step(&mut self, dt: f32) -> Result<FrameStats, StepError> {
        self.run(dt, None, &|| {}, &|| {})
    }

    /// [`Engine::step`], then each pack writes the world joint positions of its agents
    /// into `world`, agent-major (`world[a * joints + j]`), while they are still in
    /// cache: the frame output a renderer reads. Packs that held this frame (level of
    /// detail) skip it, since their poses have not changed: keep passing the same buffer.
    /// A `world` that does not hold every agent's joints is refused
    /// ([`StepError::Output`]), as is a bad `dt`.
    ///
    /// The poses go to `world` only: the packs keep no copy of what nothing else reads
    /// (it halves the memory a frame streams through), so [`Engine::world_position`],
    /// [`Engine::local_rotation`] and [`Engine::read_pose`] are unspecified until the
    /// next [`Engine::step`].
    pub fn step_into(&mut self, dt: f32, world: &mut [Vec3]) -> Result<FrameStats, StepError> {
        self.step_into_after(dt, world, || {})
    }

    /// [`Engine::step_into`] with work of the caller's on the same threads: each
    /// thread runs `before` first (which should claim its items from a shared counter,
    /// as a crowd does with arriving blocks), then takes chunks of packs, so the threads
    /// that finish `before` early step the packs while the others still work on it.
    pub fn step_into_after(
        &mut self,
        dt: f32,
        world: &mut [Vec3],
        before: impl Fn() + Sync,
    ) -> Result<FrameStats, StepError> {
        self.check_output(world)?;
        self.run(dt, Some(world), &before, &|| {})
    }

    /// [`Engine::step_into`] with work of the caller's on the same threads after the
    /// packs: each thread runs `after` once no chunk of packs is left to claim, so the
    /// caller's work fills what the frame has left (a crowd under a budget plans its
    /// blocks up to a deadline).
    pub fn step_into_then(
        &mut self,
        dt: f32,
        world: &mut [Vec3],
        after: impl Fn() + Sync,
    ) -> Result<FrameStats, StepError> {
        self.check_output(world)?;
        self.run(dt, Some(world), &|| {}, &after)
    }

    /// Refuses an output buffer that does not hold every agent's joints.
    fn check_output(&self, world: &[Vec3]) -> Result<(), StepError> {
        let expected = self.agents.len() * self.skel.len();
        if world.len() != expected {
            return Err(StepError::Output {
                expected,
                got: world.len(),
            });
        }
        Ok(())
    }

    fn run(
        &mut self,
        dt: f32,
        world: Option<&mut [Vec3]>,
        before: &(impl Fn() + Sync),
        after: &(impl Fn() + Sync),
    ) -> Result<FrameStats, StepError> {
        let dt = checked_time(dt)?;
        self.size_contexts();
        let frame = self.frame;
        self.frame = self.frame.wrapping_add(1);
        let stream = world
            .as_deref()
            .is_some_and(|w| std::mem::size_of_val(w) >= STREAM_OUTPUT_BYTES);
        let input = StepInput {
            packs: &mut self.packs,
            agents: &mut self.agents,
            world,
            contexts: &mut self.contexts,
            ctx: StepCtx {
                skel: &self.skel,
                kernel: self.kernel,
                rig: self.rig.as_deref(),
                timed: self.timed,
                stream,
            },
            frame,
            dt,
        };
        Ok(SharedStep::new(input, rayon::current_num_threads()).run_all(before, after))
    }

    /// Packs of [`LANES`] agents (agent `a` is in pack `a / LANES`).
    pub fn packs(&self) -> usize {
        self.packs.len()
    }

    /// Sets how often pack `pack` samples its clips and what it does in between
    /// (time is never lost). It takes effect at the pack's next sample.
    pub fn set_rate(&mut self, pack: usize, rate: Rate) {
        self.packs[pack].rate = rate.normalized();
    }

    /// The rate a pack plays at.
    pub fn rate(&self, pack: usize) -> Rate {
        self.packs[pack].rate
    }

    /// Relaxation iterations of the reach pass at full quality (0 for a skeleton
    /// without arms).
    pub fn full_ik_iterations(&self) -> u32 {
        self.rig.as_ref().map_or(0, |r| r.iterations)
    }

    /// Caps the reach pass's relaxation iterations for pack `pack` (from the next frame;
    /// at most [`Engine::full_ik_iterations`]): the shoulder girdle settles less each
    /// frame (with 0 it stays where the last frame left it).
    pub fn set_ik_iterations(&mut self, pack: usize, iterations: u32) {
        self.packs[pack].ik_iterations = iterations.min(self.full_ik_iterations());
    }

    /// The relaxation iterations a pack's reach pass runs.
    pub fn ik_iterations(&self, pack: usize) -> u32 {
        self.packs[pack].ik_iterations
    }

    /// Runs `frames` frames: calls `each` with the engine, then steps by `dt`.
    ///
    /// The loop runs on a rayon worker, so each frame's parallel passes go through that
    /// worker's own job deque; calling [`Engine::step`] from a thread outside the pool
    /// instead injects jobs into rayon's global queue, which allocates now and then.
    /// A bad `dt` is refused before the first frame.
    pub fn play(
        &mut self,
        frames: usize,
        dt: f32,
        mut each: impl FnMut(&Engine) + Send,
    ) -> Result<(), StepError> {
        let dt = checked_time(dt)?;
        rayon::scope(|_| {
            for _ in 0..frames {
                each(self);
                // `dt` is checked, and no output is passed: the step cannot fail.
                let _ = self.step(dt);
            }
        });
        Ok(())
    }

    /// Seconds into the agent's clip.
    pub fn time(&self, agent: AgentId) -> f32 {
        self.agents[agent].time
    }

    /// The local rotation of the last [`Engine::step`] (see [`Engine::step_into`]).
    pub fn local_rotation(&self, agent: AgentId, joint: usize) -> Quat {
        self.packs[agent / LANES].local[joint].get(agent % LANES)
    }

    /// The world position of the last [`Engine::step`] (see [`Engine::step_into`]).
    pub fn world_position(&self, agent: AgentId, joint: usize) -> Vec3 {
        self.packs[agent / LANES].world_pos[joint].get(agent % LANES)
    }

    /// Copies one agent's local rotations and world positions of the last
    /// [`Engine::step`] out (see [`Engine::step_into`]).
    pub fn read_pose(&self, agent: AgentId, local: &mut [Quat], world: &mut [Vec3]) {
        let (pack, lane) = (&self.packs[agent / LANES], agent % LANES);
        for (out, l) in local.iter_mut().zip(pack.local.iter()) {
            *out = l.get(lane);
        }
        for (out, w) in world.iter_mut().zip(pack.world_pos.iter()) {
            *out = w.get(lane);
        }
    }
}
