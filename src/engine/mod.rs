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

use std::sync::Arc;

use glam::{Quat, Vec3};
use rayon::prelude::*;

pub use clip::{Clip, ClipError, Ease};
pub use lanes::{Lane, QuatLanes, Vec3Lanes, LANES};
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
    from: Box<[QuatLanes]>,
    to: Box<[QuatLanes]>,
    root_from: Vec3Lanes,
    root_to: Vec3Lanes,
    /// Eased segment parameter per lane.
    alpha: Lane,
    /// Outputs of the sample pass.
    local: Box<[QuatLanes]>,
    root: Vec3Lanes,
    /// Outputs of the FK pass.
    world_rot: Box<[QuatLanes]>,
    world_pos: Box<[Vec3Lanes]>,
}

impl Pack {
    fn new(joints: usize) -> Pack {
        let quats = || vec![QuatLanes::IDENTITY; joints].into_boxed_slice();
        Pack {
            from: quats(),
            to: quats(),
            root_from: Vec3Lanes::ZERO,
            root_to: Vec3Lanes::ZERO,
            alpha: [0.0; LANES],
            local: quats(),
            root: Vec3Lanes::ZERO,
            world_rot: quats(),
            world_pos: vec![Vec3Lanes::ZERO; joints].into_boxed_slice(),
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
fn interpolate(pack: &mut Pack) {
    for ((from, to), out) in pack
        .from
        .iter()
        .zip(pack.to.iter())
        .zip(pack.local.iter_mut())
    {
        lanes::slerp(from, to, &pack.alpha, out);
    }
    lanes::lerp(&pack.root_from, &pack.root_to, &pack.alpha, &mut pack.root);
}

/// FK pass for one pack: world rotations and positions, parents first.
fn fk_pack(pack: &mut Pack, skel: &Skeleton) {
    pack.world_rot[0] = pack.local[0];
    pack.world_pos[0] = pack.root;
    for j in 1..skel.len() {
        let p = skel.parents[j] as usize;
        // Parents precede children, so the parent's outputs are final here.
        let (done, rest) = pack.world_rot.split_at_mut(j);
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
}

/// Many agents sharing one skeleton, each playing its own clip.
#[derive(Debug, Clone)]
pub struct Engine {
    skel: Arc<Skeleton>,
    agents: Vec<Agent>,
    packs: Vec<Pack>,
}

impl Engine {
    pub fn new(skel: Arc<Skeleton>) -> Engine {
        Engine {
            skel,
            agents: Vec::new(),
            packs: Vec::new(),
        }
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
            self.packs.push(Pack::new(self.skel.len()));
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

    /// Advances every agent by `dt` seconds: sample then FK, packs in parallel.
    pub fn step(&mut self, dt: f32) {
        let skel = &*self.skel;
        self.packs
            .par_iter_mut()
            .zip(self.agents.par_chunks_mut(LANES))
            .for_each(|(pack, agents)| {
                sample_pack(pack, agents, dt);
                fk_pack(pack, skel);
            });
    }

    /// Runs `frames` frames: calls `each` with the engine, then steps by `dt`.
    ///
    /// The loop runs on a rayon worker, so each frame's parallel passes go through that
    /// worker's own job deque; calling [`Engine::step`] from a thread outside the pool
    /// instead injects jobs into rayon's global queue, which allocates now and then.
    pub fn play(&mut self, frames: usize, dt: f32, mut each: impl FnMut(&Engine) + Send) {
        rayon::scope(|_| {
            for _ in 0..frames {
                each(self);
                self.step(dt);
            }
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
}
