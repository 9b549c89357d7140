//! One pack of [`LANES`] agents: its hot buffers, its update rate (level of detail), and
//! the per-pack pass (sample or blend, then FK), compiled for the baseline target and
//! for AVX2.

use std::cell::RefCell;
use std::sync::Arc;

use glam::Vec3;

use super::lanes::{self, Lane, QuatLanes, QuatLanes16, Vec3Lanes, LANES};
use super::Clip;
use crate::skeleton::Skeleton;

/// Playback state of one agent (cold: touched once per frame, not per joint).
#[derive(Debug, Clone)]
pub(super) struct Agent {
    pub clip: Arc<Clip>,
    /// Key that starts the segment of the agent's latest sample (ahead of `time` while
    /// its pack interpolates).
    pub cursor: usize,
    /// Seconds since the clip started.
    pub time: f32,
    /// Whether the clip starts over at the pack's next step ([`super::Engine::start_clip`]).
    pub restart: bool,
}

/// How often a pack samples its agents' clips (its level of detail).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
pub enum Rate {
    /// Every frame.
    #[default]
    Full,
    /// Every n-th frame, sampling the clips at the time of the next sample (the schedule
    /// is known, so this adds no lag); the frames between blend the local rotations
    /// toward that sample and run FK, so motion stays continuous and bones rigid.
    Interpolate(u32),
    /// Every n-th frame; the frames between keep the last pose.
    Hold(u32),
}

impl Rate {
    /// Frames from one sample to the next.
    pub fn interval(self) -> u32 {
        match self {
            Rate::Full => 1,
            Rate::Interpolate(n) | Rate::Hold(n) => n.max(1),
        }
    }

    /// The same rate with an interval of at most 1 spelled [`Rate::Full`].
    pub(super) fn normalized(self) -> Rate {
        if self.interval() == 1 {
            Rate::Full
        } else {
            self
        }
    }
}

/// What a pack did in one frame (the index of [`super::FrameStats`]'s per-work arrays).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Work {
    /// Sampled its clips at the current time (full rate, or a holding pack's update).
    Sample,
    /// An interpolating pack's update: took its sample ahead as the pose and sampled the
    /// next one.
    SampleAhead,
    /// Blended toward its sample ahead.
    Blend,
    /// Kept its pose.
    Hold,
}

impl Work {
    pub const ALL: [Work; 4] = [Work::Sample, Work::SampleAhead, Work::Blend, Work::Hold];
}

/// The two key postures around each lane's latest sample, copied from the lane's clip
/// when it passes a key, and where between them the sample lies.
#[derive(Debug, Clone)]
struct Segment {
    from: Box<[QuatLanes16]>,
    to: Box<[QuatLanes16]>,
    root_from: Vec3Lanes,
    root_to: Vec3Lanes,
    /// Eased segment parameter per lane.
    alpha: Lane,
}

impl Segment {
    /// Slerps every lane at its `alpha` into `local` and `root`.
    #[inline(always)]
    fn slerp_into(&self, local: &mut [QuatLanes], root: &mut Vec3Lanes) {
        for ((from, to), out) in self.from.iter().zip(self.to.iter()).zip(local.iter_mut()) {
            lanes::slerp(&from.widen(), &to.widen(), &self.alpha, out);
        }
        lanes::lerp(&self.root_from, &self.root_to, &self.alpha, root);
    }
}

/// Hot per-frame buffers of eight agents, one entry per joint.
#[derive(Debug, Clone)]
pub(super) struct Pack {
    seg: Segment,
    /// The pose: output of the sample or blend pass, input of FK.
    pub local: Box<[QuatLanes]>,
    pub root: Vec3Lanes,
    /// An interpolating pack's sample for its next update.
    next: Box<[QuatLanes]>,
    root_next: Vec3Lanes,
    /// Output of the FK pass.
    pub world_pos: Box<[Vec3Lanes]>,
    /// The rate asked for; a change takes effect at the pack's next sample, so that a
    /// blend under way ends where it was heading.
    pub rate: Rate,
    /// Whether `next` is the sample for the next update (the pack is interpolating).
    blending: bool,
    /// Frames until the next sample (0: this frame).
    left: u32,
    /// Offsets which frames a pack samples at, so that packs at the same reduced rate
    /// spread their samples over frames.
    phase: u32,
    /// Time that passed while the pack held; added at its next sample.
    pending: f32,
    /// Consecutive frames the pose was kept.
    pub held: u32,
    /// The rayon worker that updated this pack last (for the affinity statistic).
    pub last_thread: usize,
}

impl Pack {
    pub fn new(joints: usize, phase: u32) -> Pack {
        let keys = || vec![QuatLanes16::IDENTITY; joints].into_boxed_slice();
        let quats = || vec![QuatLanes::IDENTITY; joints].into_boxed_slice();
        Pack {
            seg: Segment {
                from: keys(),
                to: keys(),
                root_from: Vec3Lanes::ZERO,
                root_to: Vec3Lanes::ZERO,
                alpha: [0.0; LANES],
            },
            local: quats(),
            root: Vec3Lanes::ZERO,
            next: quats(),
            root_next: Vec3Lanes::ZERO,
            world_pos: vec![Vec3Lanes::ZERO; joints].into_boxed_slice(),
            rate: Rate::Full,
            blending: false,
            left: 0,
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
        let (a, b) = (clip.posture_fixed(k0), clip.posture_fixed(k1));
        for (((from, to), a), b) in self
            .seg
            .from
            .iter_mut()
            .zip(self.seg.to.iter_mut())
            .zip(a)
            .zip(b)
        {
            from.set(lane, *a);
            to.set(lane, *b);
        }
        self.seg.root_from.set(lane, clip.root(k0));
        self.seg.root_to.set(lane, clip.root(k1));
    }

    /// Jumps `agent` (in `lane`) to `time` and poses that lane only: the others may be
    /// blending toward samples ahead. A blending pack holds the lane until its next
    /// update, which starts the lane's blend from here.
    pub fn seek(&mut self, lane: usize, agent: &mut Agent, time: f32, skel: &Skeleton) {
        self.pose_lane(lane, agent, time);
        with_scratch(skel, |rot| fk_pack(self, skel, rot));
    }

    /// [`Pack::seek`] without the FK pass.
    fn pose_lane(&mut self, lane: usize, agent: &mut Agent, time: f32) {
        agent.restart = false;
        agent.cursor = 0;
        agent.time = time;
        let (alpha, _) = agent.clip.advance(&mut agent.cursor, time);
        self.load_segment(lane, agent);
        self.seg.alpha[lane] = alpha;
        let seg = &self.seg;
        let mut q = QuatLanes::IDENTITY;
        for (j, (from, to)) in seg.from.iter().zip(seg.to.iter()).enumerate() {
            lanes::slerp(&from.widen(), &to.widen(), &seg.alpha, &mut q);
            self.local[j].set(lane, q.get(lane));
            self.next[j].set(lane, q.get(lane));
        }
        let mut root = Vec3Lanes::ZERO;
        lanes::lerp(&seg.root_from, &seg.root_to, &seg.alpha, &mut root);
        self.root.set(lane, root.get(lane));
        self.root_next.set(lane, root.get(lane));
    }

    /// Copies the world joint positions out, agent-major (`world[lane * joints + j]`),
    /// for as many lanes as `world` holds.
    pub fn write_world(&self, world: &mut [Vec3]) {
        for (lane, agent) in world.chunks_mut(self.world_pos.len()).enumerate() {
            for (o, w) in agent.iter_mut().zip(self.world_pos.iter()) {
                *o = w.get(lane);
            }
        }
    }

    /// Runs frame `frame` (`dt` seconds) for the pack: a sample, a blend or a hold.
    pub fn step(
        &mut self,
        agents: &mut [Agent],
        frame: u32,
        dt: f32,
        kernel: Kernel,
        skel: &Skeleton,
    ) -> Work {
        // Clips started since the last step restart here, on the pack's worker: posed
        // now, and placed by this frame's FK (a held pack runs its own).
        let mut restarted = false;
        for (lane, agent) in agents.iter_mut().enumerate().filter(|(_, a)| a.restart) {
            self.pose_lane(lane, agent, 0.0);
            restarted = true;
        }
        let work = self.update(agents, frame, dt, kernel, skel);
        if restarted && work == Work::Hold {
            with_scratch(skel, |rot| fk_pack(self, skel, rot));
        }
        work
    }

    /// [`Pack::step`] after restarts.
    fn update(
        &mut self,
        agents: &mut [Agent],
        frame: u32,
        dt: f32,
        kernel: Kernel,
        skel: &Skeleton,
    ) -> Work {
        if self.left > 0 {
            self.left -= 1;
            if self.blending {
                // `left + 2` frames to the target before this one: move 1/that of the way,
                // which reaches it exactly at the update.
                let t = 1.0 / (self.left + 2) as f32;
                kernel.run(self, agents, Pass::Blend { dt, t }, skel);
                return Work::Blend;
            }
            self.pending += dt;
            self.held += 1;
            return Work::Hold;
        }
        let n = self.rate.interval();
        // The next sample is at the next frame whose phase is a multiple of n.
        let span = n - frame.wrapping_add(self.phase) % n;
        self.left = span - 1;
        self.held = 0;
        let catch_up = dt + std::mem::take(&mut self.pending);
        let interpolate = matches!(self.rate, Rate::Interpolate(_));
        let pass = if interpolate {
            Pass::SampleAhead {
                dt: catch_up,
                ahead: span as f32 * dt,
                fresh: !self.blending,
            }
        } else {
            Pass::Sample { dt: catch_up }
        };
        self.blending = interpolate;
        kernel.run(self, agents, pass, skel);
        if interpolate {
            Work::SampleAhead
        } else {
            Work::Sample
        }
    }
}

/// One frame's work for a pack's sample or blend pass.
#[derive(Debug, Clone, Copy)]
enum Pass {
    /// Advance by `dt` and sample.
    Sample { dt: f32 },
    /// Advance by `dt`; the pose is the last sample ahead (a new sample if `fresh`);
    /// then sample `ahead` seconds on, into `next`.
    SampleAhead { dt: f32, ahead: f32, fresh: bool },
    /// Advance by `dt` and blend the pose the fraction `t` toward `next`.
    Blend { dt: f32, t: f32 },
}

/// Advances every lane's time by `dt`; with `sample`, also its cursor to `ahead`
/// seconds beyond that, refreshing its segment when a key is passed.
#[inline(always)]
fn advance(pack: &mut Pack, agents: &mut [Agent], dt: f32, sample: Option<f32>) {
    for (lane, agent) in agents.iter_mut().enumerate() {
        agent.time += dt;
        if let Some(ahead) = sample {
            let (alpha, moved) = agent.clip.advance(&mut agent.cursor, agent.time + ahead);
            if moved {
                pack.load_segment(lane, agent);
            }
            pack.seg.alpha[lane] = alpha;
        }
    }
}

/// The pass then FK for one pack (`rot`: FK scratch for at least the skeleton's joints).
#[inline(always)]
fn run_pass(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    skel: &Skeleton,
    rot: &mut [QuatLanes],
) {
    match pass {
        Pass::Sample { dt } => {
            advance(pack, agents, dt, Some(0.0));
            pack.seg.slerp_into(&mut pack.local, &mut pack.root);
        }
        Pass::SampleAhead { dt, ahead, fresh } => {
            if fresh {
                advance(pack, agents, dt, Some(0.0));
                pack.seg.slerp_into(&mut pack.local, &mut pack.root);
                advance(pack, agents, 0.0, Some(ahead));
            } else {
                advance(pack, agents, dt, Some(ahead));
                // The sample ahead becomes the pose; the old pose's buffer takes the next.
                std::mem::swap(&mut pack.local, &mut pack.next);
                pack.root = pack.root_next;
            }
            pack.seg.slerp_into(&mut pack.next, &mut pack.root_next);
        }
        Pass::Blend { dt, t } => {
            advance(pack, agents, dt, None);
            for (q, next) in pack.local.iter_mut().zip(pack.next.iter()) {
                let from = *q;
                lanes::nlerp(&from, next, t, q);
            }
            let from = pack.root;
            lanes::lerp(&from, &pack.root_next, &[t; LANES], &mut pack.root);
        }
    }
    fk_pack(pack, skel, rot);
}

/// The pass compiled for the baseline target (SSE2 on x86-64).
fn run_baseline(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    skel: &Skeleton,
    rot: &mut [QuatLanes],
) {
    run_pass(pack, agents, pass, skel, rot);
}

/// The same pass compiled for AVX2: each 8-lane loop becomes one 256-bit instruction per
/// operation instead of two 128-bit ones.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    skel: &Skeleton,
    rot: &mut [QuatLanes],
) {
    run_pass(pack, agents, pass, skel, rot);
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

    /// Runs `pass` and FK with this kernel. The FK scratch is fetched here, outside the
    /// kernel, so that FK is inlined into (and compiled with) the kernel.
    fn run(self, pack: &mut Pack, agents: &mut [Agent], pass: Pass, skel: &Skeleton) {
        with_scratch(skel, |rot| match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Avx2` is only chosen after `is_x86_feature_detected!("avx2")`
            // (`detect`, `Engine::set_kernel`).
            Kernel::Avx2 => unsafe { run_avx2(pack, agents, pass, skel, rot) },
            _ => run_baseline(pack, agents, pass, skel, rot),
        })
    }
}

thread_local! {
    /// World rotations of the pack being posed. FK needs them only while it walks the
    /// joints, so one buffer per worker thread (sized on its first pack) replaces one per
    /// pack: less memory written per frame, and it stays in L1.
    static WORLD_ROT: RefCell<Vec<QuatLanes>> = const { RefCell::new(Vec::new()) };
}

/// Sizes the calling thread's FK scratch for `joints` joints.
pub(super) fn prepare_thread(joints: usize) {
    WORLD_ROT.with_borrow_mut(|rot| {
        if rot.len() < joints {
            rot.resize(joints, QuatLanes::IDENTITY);
        }
    });
}

/// Runs `f` with the calling thread's FK scratch, sized for `skel`.
fn with_scratch<R>(skel: &Skeleton, f: impl FnOnce(&mut [QuatLanes]) -> R) -> R {
    prepare_thread(skel.len());
    WORLD_ROT.with_borrow_mut(|rot| f(rot))
}

/// FK pass for one pack: world positions, parents first (`rot` holds the world
/// rotations and has at least the skeleton's length).
// Indexed: the iterator form of this loop measured 15% more instructions per frame.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn fk_pack(pack: &mut Pack, skel: &Skeleton, rot: &mut [QuatLanes]) {
    let n = skel.len();
    let (rot, local, pos) = (&mut rot[..n], &pack.local[..n], &mut pack.world_pos[..n]);
    rot[0] = local[0];
    pos[0] = pack.root;
    for j in 1..n {
        let p = skel.parents[j] as usize;
        // Parents precede children, so the parent's outputs are final here.
        let (done, rest) = rot.split_at_mut(j);
        let (done_pos, rest_pos) = pos.split_at_mut(j);
        lanes::fk_step(
            &done[p],
            &done_pos[p],
            &local[j],
            skel.offsets[j],
            &mut rest[0],
            &mut rest_pos[0],
        );
    }
}
