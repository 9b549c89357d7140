//! The data-oriented engine core: agents in packs of [`LANES`], per-frame passes over
//! struct-of-arrays buffers, no allocation and no key search inside a frame.
//!
//! Each frame runs two passes per pack, in parallel across packs (rayon):
//! - **sample**: advance every agent's key cursor, refresh the hot segment copy (the two
//!   key postures around "now") when a key is passed, and slerp between them;
//! - **fk**: local-to-world over the parents-first joint order for eight agents at once.
//!
//! One agent is a pack with one live lane: there is no separate single-agent path.

mod clip;
pub mod lanes;
mod record;
pub mod scalar;

use std::cell::RefCell;
use std::sync::Arc;

use glam::{Quat, Vec3};
use rayon::prelude::*;

pub use clip::{Clip, ClipError, Ease};
pub use lanes::{Lane, QuatLanes, QuatLanes16, Vec3Lanes, LANES};
pub use record::Recording;

use crate::skeleton::Skeleton;

/// Index of an agent in an [`Engine`].
pub type AgentId = usize;

/// Playback state of one agent (cold: touched once per frame, not per joint).
#[derive(Debug, Clone)]
struct Agent {
    clip: Arc<Clip>,
    /// Key that starts the current segment.
    cursor: usize,
    /// Seconds since the clip started.
    time: f32,
}

/// Hot per-frame buffers of eight agents, one entry per joint.
#[derive(Debug, Clone)]
pub struct Pack {
    /// Key postures that bracket "now", copied from each lane's clip when a key is passed.
    from: Box<[QuatLanes16]>,
    to: Box<[QuatLanes16]>,
    root_from: Vec3Lanes,
    root_to: Vec3Lanes,
    /// Eased segment parameter per lane.
    alpha: Lane,
    /// Outputs of the sample pass.
    local: Box<[QuatLanes]>,
    root: Vec3Lanes,
    /// Output of the FK pass.
    world_pos: Box<[Vec3Lanes]>,
    /// Level of detail: the pack updates every `interval` frames (1 = every frame).
    interval: u32,
    /// Offsets which frames a pack with `interval > 1` updates, so that degraded packs
    /// spread their updates over frames.
    phase: u32,
    /// Time that passed while the pack was not updated; added at its next update.
    pending: f32,
    /// Consecutive frames without an update.
    held: u32,
    /// The rayon worker that updated this pack last (for the affinity statistic).
    last_thread: usize,
}

impl Pack {
    fn new(joints: usize, phase: u32) -> Pack {
        let keys = || vec![QuatLanes16::IDENTITY; joints].into_boxed_slice();
        Pack {
            from: keys(),
            to: keys(),
            root_from: Vec3Lanes::ZERO,
            root_to: Vec3Lanes::ZERO,
            alpha: [0.0; LANES],
            local: vec![QuatLanes::IDENTITY; joints].into_boxed_slice(),
            root: Vec3Lanes::ZERO,
            world_pos: vec![Vec3Lanes::ZERO; joints].into_boxed_slice(),
            interval: 1,
            phase,
            pending: 0.0,
            held: 0,
            last_thread: usize::MAX,
        }
    }

    /// Copies the segment that starts at `agent.cursor` into `lane`.
    fn load_segment(&mut self, lane: usize, agent: &Agent) {
        let clip = &agent.clip;
        let (k0, k1) = (agent.cursor, clip.next(agent.cursor));
        for (j, (a, b)) in clip.posture(k0).iter().zip(clip.posture(k1)).enumerate() {
            self.from[j].set(lane, *a);
            self.to[j].set(lane, *b);
        }
        self.root_from.set(lane, clip.root(k0));
        self.root_to.set(lane, clip.root(k1));
    }
}

/// Sample pass for one pack: advance cursors by `dt` and interpolate the local pose.
#[inline(always)]
fn sample_pack(pack: &mut Pack, agents: &mut [Agent], dt: f32) {
    for (lane, agent) in agents.iter_mut().enumerate() {
        agent.time += dt;
        let (alpha, moved) = agent.clip.advance(&mut agent.cursor, agent.time);
        if moved {
            pack.load_segment(lane, agent);
        }
        pack.alpha[lane] = alpha;
    }
    interpolate(pack);
}

/// Slerps the hot segment of every lane at its `alpha`.
#[inline(always)]
fn interpolate(pack: &mut Pack) {
    for ((from, to), out) in pack
        .from
        .iter()
        .zip(pack.to.iter())
        .zip(pack.local.iter_mut())
    {
        lanes::slerp(&from.widen(), &to.widen(), &pack.alpha, out);
    }
    lanes::lerp(&pack.root_from, &pack.root_to, &pack.alpha, &mut pack.root);
}

/// Sample then FK for one pack, compiled for the baseline target (SSE2 on x86-64).
fn update_pack(pack: &mut Pack, agents: &mut [Agent], dt: f32, skel: &Skeleton) {
    sample_pack(pack, agents, dt);
    fk_pack(pack, skel);
}

/// The same pass compiled for AVX2: each 8-lane loop becomes one 256-bit instruction per
/// operation instead of two 128-bit ones.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn update_pack_avx2(pack: &mut Pack, agents: &mut [Agent], dt: f32, skel: &Skeleton) {
    sample_pack(pack, agents, dt);
    fk_pack(pack, skel);
}

/// Which build of the per-pack pass a frame runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// The baseline target's vector width (SSE2 on x86-64).
    Baseline,
    /// AVX2, when the CPU has it (detected at run time).
    Avx2,
}

impl Kernel {
    /// The widest kernel this CPU runs.
    pub fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Kernel::Avx2;
        }
        Kernel::Baseline
    }

    /// `self` if this CPU runs it, else [`Kernel::Baseline`].
    pub fn or_baseline(self) -> Kernel {
        if self == Kernel::detect() {
            self
        } else {
            Kernel::Baseline
        }
    }

    fn run(self, pack: &mut Pack, agents: &mut [Agent], dt: f32, skel: &Skeleton) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Avx2` is only chosen after `is_x86_feature_detected!("avx2")`
            // (`detect`, `Engine::set_kernel`).
            Kernel::Avx2 => unsafe { update_pack_avx2(pack, agents, dt, skel) },
            _ => update_pack(pack, agents, dt, skel),
        }
    }
}

thread_local! {
    /// World rotations of the pack being posed. FK needs them only while it walks the
    /// joints, so one buffer per worker thread (sized on its first pack) replaces one per
    /// pack: less memory written per frame, and it stays in L1.
    static WORLD_ROT: RefCell<Vec<QuatLanes>> = const { RefCell::new(Vec::new()) };
}

/// FK pass for one pack: world positions, parents first.
#[inline(always)]
fn fk_pack(pack: &mut Pack, skel: &Skeleton) {
    WORLD_ROT.with_borrow_mut(|rot| {
        if rot.len() < skel.len() {
            rot.resize(skel.len(), QuatLanes::IDENTITY);
        }
        rot[0] = pack.local[0];
        pack.world_pos[0] = pack.root;
        for j in 1..skel.len() {
            let p = skel.parents[j] as usize;
            // Parents precede children, so the parent's outputs are final here.
            let (done, rest) = rot.split_at_mut(j);
            let (done_pos, rest_pos) = pack.world_pos.split_at_mut(j);
            lanes::fk_step(
                &done[p],
                &done_pos[p],
                &pack.local[j],
                skel.offsets[j],
                &mut rest[0],
                &mut rest_pos[0],
            );
        }
    });
}

/// What one frame did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Packs sampled and posed this frame.
    pub updated: usize,
    /// Packs that kept their previous pose (level of detail).
    pub held: usize,
    /// Updated packs that ran on another worker thread than at their previous update.
    pub migrated: usize,
    /// The longest any pack has now gone without an update, in frames.
    pub max_held: u32,
}

impl FrameStats {
    fn merge(self, o: FrameStats) -> FrameStats {
        FrameStats {
            updated: self.updated + o.updated,
            held: self.held + o.held,
            migrated: self.migrated + o.migrated,
            max_held: self.max_held.max(o.max_held),
        }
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
}

impl Engine {
    pub fn new(skel: Arc<Skeleton>) -> Engine {
        Engine {
            skel,
            agents: Vec::new(),
            packs: Vec::new(),
            frame: 0,
            kernel: Kernel::detect(),
        }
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
        let agent = &mut self.agents[id];
        agent.cursor = 0;
        agent.time = time;
        let (alpha, _) = agent.clip.advance(&mut agent.cursor, time);
        let pack = &mut self.packs[id / LANES];
        pack.load_segment(id % LANES, agent);
        pack.alpha[id % LANES] = alpha;
        interpolate(pack);
        fk_pack(pack, &self.skel);
    }

    /// Advances every agent by `dt` seconds: sample then FK per pack, packs in parallel.
    ///
    /// Packs whose update interval is above one skip frames and catch up the elapsed
    /// time at their next update (level of detail; see [`Engine::set_interval`]).
    ///
    /// Parallel split: rayon halves the pack range recursively down to chunks of
    /// `packs / (8 · threads)`; the thread that runs the frame loop keeps the first half,
    /// an idle worker steals the second, and only the small chunks at the end of each
    /// half move when a thread falls behind. So packs stay on the same core from frame to
    /// frame (warm caches) while a descheduled thread cannot stall the frame; the
    /// `migrated` count in [`FrameStats`] measures it.
    pub fn step(&mut self, dt: f32) -> FrameStats {
        let skel = &*self.skel;
        let kernel = self.kernel;
        let frame = self.frame;
        self.frame = self.frame.wrapping_add(1);
        let min_len = (self.packs.len() / (8 * rayon::current_num_threads())).max(1);
        self.packs
            .par_iter_mut()
            .zip(self.agents.par_chunks_mut(LANES))
            .with_min_len(min_len)
            .map(|(pack, agents)| {
                crate::profile::zone!("pack");
                let mut stats = FrameStats::default();
                if (frame.wrapping_add(pack.phase)) % pack.interval == 0 {
                    kernel.run(pack, agents, dt + pack.pending, skel);
                    pack.pending = 0.0;
                    pack.held = 0;
                    let thread = rayon::current_thread_index().unwrap_or(usize::MAX);
                    stats.updated = 1;
                    stats.migrated =
                        usize::from(pack.last_thread != thread && pack.last_thread != usize::MAX);
                    pack.last_thread = thread;
                } else {
                    pack.pending += dt;
                    pack.held += 1;
                    stats.held = 1;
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

    /// Sets how often pack `pack` updates: every `interval` frames (1 = every frame).
    /// Between updates its agents keep their last pose; time is not lost.
    pub fn set_interval(&mut self, pack: usize, interval: u32) {
        self.packs[pack].interval = interval.max(1);
    }

    pub fn interval(&self, pack: usize) -> u32 {
        self.packs[pack].interval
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
        rayon::broadcast(|_| {
            WORLD_ROT.with_borrow_mut(|rot| {
                if rot.len() < joints {
                    rot.resize(joints, QuatLanes::IDENTITY);
                }
            })
        });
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

    /// Writes the world joint positions of every agent updated by the last step into
    /// `out`, agent-major (`out[a * joints + j]`), packs in parallel: the frame output a
    /// renderer reads. Held packs (level of detail) are skipped, since their poses have
    /// not changed: keep passing the same buffer.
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
