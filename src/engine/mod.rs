//! The data-oriented engine core: agents in packs of [`LANES`], per-frame passes over
//! struct-of-arrays buffers, no allocation and no key search inside a frame.
//!
//! Each frame runs two passes per pack, in parallel across packs (rayon):
//! - **sample**: advance every agent's key cursor, refresh the hot segment copy (the two
//!   key postures around "now") when a key is passed, and slerp between them; or, for a
//!   pack at a reduced [`Rate`], blend toward its sample ahead, or hold;
//! - **fk**: local-to-world over the parents-first joint order for eight agents at once.
//!
//! One agent is a pack with one live lane: there is no separate single-agent path.

mod clip;
pub mod lanes;
mod pack;
mod record;
pub mod scalar;

use std::sync::Arc;
use std::time::Instant;

use glam::{Quat, Vec3};
use rayon::prelude::*;

pub use clip::{Clip, ClipError, Ease};
pub use lanes::{Lane, QuatLanes, QuatLanes16, Vec3Lanes, LANES};
pub use pack::{Kernel, Rate, Work};
pub use record::Recording;

use pack::{Agent, Pack};

use crate::skeleton::Skeleton;

/// Index of an agent in an [`Engine`].
pub type AgentId = usize;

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
}

impl FrameStats {
    fn merge(self, o: FrameStats) -> FrameStats {
        FrameStats {
            packs: std::array::from_fn(|i| self.packs[i] + o.packs[i]),
            busy_ns: std::array::from_fn(|i| self.busy_ns[i] + o.busy_ns[i]),
            migrated: self.migrated + o.migrated,
            max_held: self.max_held.max(o.max_held),
        }
    }

    /// Packs that sampled their clips.
    pub fn sampled(&self) -> usize {
        self.packs[Work::Sample as usize] + self.packs[Work::SampleAhead as usize]
    }

    /// Packs whose pose changed (sampled or blended): what [`Engine::write_world`] copies.
    pub fn posed(&self) -> usize {
        self.sampled() + self.packs[Work::Blend as usize]
    }

    pub fn held(&self) -> usize {
        self.packs[Work::Hold as usize]
    }
}

/// Many agents sharing one skeleton, each playing its own clip.
#[derive(Debug, Clone)]
pub struct Engine {
    skel: Arc<Skeleton>,
    agents: Vec<Agent>,
    packs: Vec<Pack>,
    /// Frames stepped so far.
    frame: u32,
    kernel: Kernel,
    /// Whether each pack's work is timed ([`FrameStats::busy_ns`]).
    timed: bool,
}

impl Engine {
    pub fn new(skel: Arc<Skeleton>) -> Engine {
        Engine {
            skel,
            agents: Vec::new(),
            packs: Vec::new(),
            frame: 0,
            kernel: Kernel::detect(),
            timed: false,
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

    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.skel
    }

    pub fn agents(&self) -> usize {
        self.agents.len()
    }

    /// Adds an agent playing `clip` from its start; sizes its buffers now so that frames
    /// never allocate. Panics if the clip was built for another joint count.
    pub fn add_agent(&mut self, clip: Arc<Clip>) -> AgentId {
        assert_eq!(
            clip.joints(),
            self.skel.len(),
            "clip built for another skeleton"
        );
        let id = self.agents.len();
        if id % LANES == 0 {
            let phase = self.packs.len() as u32;
            self.packs.push(Pack::new(self.skel.len(), phase));
        }
        self.agents.push(Agent {
            clip,
            cursor: 0,
            time: 0.0,
        });
        self.restart(id);
        id
    }

    /// Replaces an agent's clip and plays it from its start.
    pub fn set_clip(&mut self, agent: AgentId, clip: Arc<Clip>) {
        assert_eq!(
            clip.joints(),
            self.skel.len(),
            "clip built for another skeleton"
        );
        self.agents[agent].clip = clip;
        self.restart(agent);
    }

    fn restart(&mut self, id: AgentId) {
        self.seek(id, 0.0);
    }

    /// Jumps an agent to `time` in its clip and refreshes its pack's outputs (a search
    /// from the clip start: for setup, not for frames).
    pub fn seek(&mut self, id: AgentId, time: f32) {
        self.packs[id / LANES].seek(id % LANES, &mut self.agents[id], time, &self.skel);
    }

    /// Advances every agent by `dt` seconds: sample then FK per pack, packs in parallel.
    ///
    /// Packs at a reduced [`Rate`] sample every few frames and blend or hold in between
    /// (level of detail; see [`Engine::set_rate`]).
    ///
    /// Parallel split: rayon halves the pack range recursively down to chunks of
    /// `packs / (8 · threads)`; the thread that runs the frame loop keeps the first half,
    /// an idle worker steals the second, and only the small chunks at the end of each
    /// half move when a thread falls behind. So packs stay on the same core from frame to
    /// frame (warm caches) while a descheduled thread cannot stall the frame; the
    /// `migrated` count in [`FrameStats`] measures it.
    pub fn step(&mut self, dt: f32) -> FrameStats {
        let skel = &*self.skel;
        let (kernel, timed) = (self.kernel, self.timed);
        let frame = self.frame;
        self.frame = self.frame.wrapping_add(1);
        let min_len = (self.packs.len() / (8 * rayon::current_num_threads())).max(1);
        self.packs
            .par_iter_mut()
            .zip(self.agents.par_chunks_mut(LANES))
            .with_min_len(min_len)
            .map(|(pack, agents)| {
                crate::profile::zone!("pack");
                let start = timed.then(Instant::now);
                let work = pack.step(agents, frame, dt, kernel, skel);
                let mut stats = FrameStats::default();
                stats.packs[work as usize] = 1;
                if let Some(start) = start {
                    stats.busy_ns[work as usize] = start.elapsed().as_nanos() as u64;
                }
                if work != Work::Hold {
                    let thread = rayon::current_thread_index().unwrap_or(usize::MAX);
                    stats.migrated =
                        usize::from(pack.last_thread != thread && pack.last_thread != usize::MAX);
                    pack.last_thread = thread;
                }
                stats.max_held = pack.held;
                stats
            })
            .reduce(FrameStats::default, FrameStats::merge)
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

    pub fn rate(&self, pack: usize) -> Rate {
        self.packs[pack].rate
    }

    /// Runs `frames` frames: calls `each` with the engine, then steps by `dt`.
    ///
    /// The loop runs on a rayon worker, so each frame's parallel passes go through that
    /// worker's own job deque; calling [`Engine::step`] from a thread outside the pool
    /// instead injects jobs into rayon's global queue, which allocates now and then.
    pub fn play(&mut self, frames: usize, dt: f32, mut each: impl FnMut(&Engine) + Send) {
        self.prepare_workers();
        rayon::scope(|_| {
            for _ in 0..frames {
                each(self);
                let _ = self.step(dt);
            }
        });
    }

    /// Sizes the per-thread FK scratch on every worker of the current rayon pool, so
    /// that no frame allocates it later (setup: `broadcast` itself allocates).
    pub fn prepare_workers(&self) {
        let joints = self.skel.len();
        rayon::broadcast(|_| pack::prepare_thread(joints));
    }

    /// Seconds into the agent's clip.
    pub fn time(&self, agent: AgentId) -> f32 {
        self.agents[agent].time
    }

    pub fn local_rotation(&self, agent: AgentId, joint: usize) -> Quat {
        self.packs[agent / LANES].local[joint].get(agent % LANES)
    }

    pub fn world_position(&self, agent: AgentId, joint: usize) -> Vec3 {
        self.packs[agent / LANES].world_pos[joint].get(agent % LANES)
    }

    /// Copies one agent's current local rotations and world positions out.
    pub fn read_pose(&self, agent: AgentId, local: &mut [Quat], world: &mut [Vec3]) {
        let (pack, lane) = (&self.packs[agent / LANES], agent % LANES);
        for (out, l) in local.iter_mut().zip(pack.local.iter()) {
            *out = l.get(lane);
        }
        for (out, w) in world.iter_mut().zip(pack.world_pos.iter()) {
            *out = w.get(lane);
        }
    }

    /// Writes the world joint positions of every agent posed by the last step into
    /// `out`, agent-major (`out[a * joints + j]`), packs in parallel: the frame output a
    /// renderer reads. Packs that held this frame (level of detail) are skipped, since
    /// their poses have not changed: keep passing the same buffer.
    pub fn write_world(&self, out: &mut [Vec3]) {
        let joints = self.skel.len();
        assert_eq!(
            out.len(),
            self.agents.len() * joints,
            "output sized for every agent"
        );
        out.par_chunks_mut(LANES * joints)
            .zip(self.packs.par_iter())
            .filter(|(_, pack)| pack.held == 0)
            .for_each(|(chunk, pack)| {
                for (lane, agent) in chunk.chunks_mut(joints).enumerate() {
                    for (o, w) in agent.iter_mut().zip(pack.world_pos.iter()) {
                        *o = w.get(lane);
                    }
                }
            });
    }
}
