//! One pack of [`LANES`] agents: its hot buffers, its update rate (level of detail), and
//! the per-pack pass (sample or blend, then FK), compiled for the baseline target and
//! for AVX2.

use std::cell::RefCell;
use std::ops::Range;
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;

use super::lanes::{self, Lane, QuatLanes, QuatLanes16, Vec3Lanes, LANES};
use super::reach::{self, ArmsIn, Girdle, ReachRig, ThreadBatch, Wanted};
use super::Clip;
use crate::pose::ik::ArmBatch;
use crate::skeleton::{Side, Skeleton};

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

impl Agent {
    /// Prefetches the clip's header (see `SharedStep::run_chunk`).
    #[inline]
    pub fn prefetch_clip(&self) {
        let header = Arc::as_ptr(&self.clip).cast::<u8>();
        let size = std::mem::size_of::<Clip>();
        for offset in (0..size).step_by(64).chain([size - 1]) {
            lanes::prefetch(header.wrapping_add(offset));
        }
    }

    /// Prefetches what the next step, `dt` seconds on, reads of the clip (behind the
    /// header).
    #[inline]
    pub fn prefetch_playback(&self, dt: f32) {
        self.clip.prefetch(self.cursor, self.time + dt);
    }

    /// Prefetches the IK parameters the next step reads (behind the playback data).
    #[inline]
    pub fn prefetch_params(&self, dt: f32) {
        self.clip.prefetch_params(self.time + dt);
    }
}

/// How often a pack samples its agents' clips (its level of detail).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Rate {
    /// Every frame.
    #[default]
    Full,
    /// Every n-th frame, sampling the clips at the time of the next sample (the schedule
    /// is known, so this adds no lag) and solving that sample's arms; the frames between
    /// blend the local rotations toward it and run FK, so motion stays continuous and
    /// bones rigid.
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

/// What a pack's frame needs besides the pack: shared by every pack of a step.
#[derive(Clone, Copy)]
pub(super) struct StepCtx<'a> {
    pub skel: &'a Skeleton,
    pub kernel: Kernel,
    /// The reach pass's rig, for skeletons with arms.
    pub rig: Option<&'a ReachRig>,
    /// Whether the reach pass is timed.
    pub timed: bool,
}

/// What a pack's reach pass did in one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct ReachWork {
    /// Arms solved.
    pub arms: u32,
    /// Thread time of the pass when timed and some arm was solved, nanoseconds.
    pub ns: u64,
}

/// Every lane of a pack (a lane mask).
const ALL_LANES: u8 = u8::MAX;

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
    /// Relaxation iterations the reach pass may run (fewer: a budget level).
    pub ik_iterations: u32,
    /// The reach pass's girdles, per side.
    girdle: [Girdle; 2],
    /// The lanes whose clip carries a wrist path (bit per lane): packs without any skip
    /// the reach pass's lookups.
    reaching: u8,
}

impl Pack {
    pub fn new(joints: usize, phase: u32, ik_iterations: u32) -> Pack {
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
            ik_iterations,
            girdle: [Girdle::NONE; 2],
            reaching: 0,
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

    /// Jumps the agent in `lane` (of the pack's `agents`) to `time` and poses that lane
    /// only: the others may be blending toward samples ahead. A blending pack holds the
    /// lane until its next update, which starts the lane's blend from here.
    pub fn seek(&mut self, lane: usize, agents: &mut [Agent], time: f32, ctx: &StepCtx) {
        self.pose_lane(lane, &mut agents[lane], time);
        with_scratch(ctx, |mut buf| {
            pose_world(self, agents, ctx, &mut buf, 1 << lane)
        });
    }

    /// [`Pack::seek`] without the FK pass.
    fn pose_lane(&mut self, lane: usize, agent: &mut Agent, time: f32) {
        for g in &mut self.girdle {
            g.forget(lane);
        }
        let reaches = Side::BOTH.iter().any(|&s| agent.clip.reach(s).is_some());
        self.reaching = (self.reaching & !(1 << lane)) | (u8::from(reaches) << lane);
        agent.restart = false;
        agent.cursor = 0;
        agent.time = time;
        let (alpha, _) = agent.clip.advance(&mut agent.cursor, time);
        self.load_segment(lane, agent);
        self.seg.alpha[lane] = alpha;
        let seg = &self.seg;
        for (j, (from, to)) in seg.from.iter().zip(seg.to.iter()).enumerate() {
            let q = lanes::slerp_lane(from, to, alpha, lane);
            self.local[j].set(lane, q);
            self.next[j].set(lane, q);
        }
        let mut root = Vec3Lanes::ZERO;
        lanes::lerp(&seg.root_from, &seg.root_to, &seg.alpha, &mut root);
        self.root.set(lane, root.get(lane));
        self.root_next.set(lane, root.get(lane));
    }

    /// Copies the world joint positions out, agent-major (`world[lane * joints + j]`),
    /// for as many lanes as `world` holds.
    pub fn write_world(&self, world: &mut [Vec3]) {
        lanes::store_agent_major(&self.world_pos, world);
    }

    /// Runs frame `frame` (`dt` seconds) for the pack: a sample, a blend or a hold.
    pub fn step(
        &mut self,
        agents: &mut [Agent],
        frame: u32,
        dt: f32,
        ctx: &StepCtx,
    ) -> (Work, ReachWork) {
        // Clips started since the last step restart here, on the pack's worker: posed
        // now, and placed by this frame's FK (a held pack runs its own).
        let mut restarted = 0u8;
        for (lane, agent) in agents.iter_mut().enumerate().filter(|(_, a)| a.restart) {
            self.pose_lane(lane, agent, 0.0);
            restarted |= 1 << lane;
        }
        let (work, reached) = self.update(agents, frame, dt, ctx);
        if restarted != 0 && work == Work::Hold {
            let r = with_scratch(ctx, |mut buf| {
                pose_world(self, agents, ctx, &mut buf, restarted)
            });
            return (work, r);
        }
        (work, reached)
    }

    /// [`Pack::step`] after restarts.
    fn update(
        &mut self,
        agents: &mut [Agent],
        frame: u32,
        dt: f32,
        ctx: &StepCtx,
    ) -> (Work, ReachWork) {
        if self.left > 0 {
            self.left -= 1;
            if self.blending {
                // `left + 2` frames to the target before this one: move 1/that of the way,
                // which reaches it exactly at the update.
                let t = 1.0 / (self.left + 2) as f32;
                let r = ctx.kernel.run(self, agents, Pass::Blend { dt, t }, ctx);
                return (Work::Blend, r);
            }
            self.pending += dt;
            self.held += 1;
            return (Work::Hold, ReachWork::default());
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
        let r = ctx.kernel.run(self, agents, pass, ctx);
        if interpolate {
            (Work::SampleAhead, r)
        } else {
            (Work::Sample, r)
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

/// The pass then FK and the reach pass for one pack.
#[inline(always)]
fn run_pass(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    ctx: &StepCtx,
    buf: &mut Buffers,
) -> ReachWork {
    match pass {
        Pass::Sample { dt } => {
            advance(pack, agents, dt, Some(0.0));
            pack.seg.slerp_into(&mut pack.local, &mut pack.root);
        }
        Pass::SampleAhead { dt, ahead, fresh } => {
            let mut reached = ReachWork::default();
            if fresh {
                advance(pack, agents, dt, Some(0.0));
                pack.seg.slerp_into(&mut pack.local, &mut pack.root);
                reached = pose_world(pack, agents, ctx, buf, ALL_LANES);
                advance(pack, agents, 0.0, Some(ahead));
            } else {
                advance(pack, agents, dt, Some(ahead));
                // The sample ahead becomes the pose (its arms solved when it was sampled);
                // the old pose's buffer takes the next.
                std::mem::swap(&mut pack.local, &mut pack.next);
                pack.root = pack.root_next;
                pose_world(pack, agents, ctx, buf, 0);
            }
            pack.seg.slerp_into(&mut pack.next, &mut pack.root_next);
            // The arms of the sample ahead are solved now, at its time, so that the
            // blends toward it need no IK of their own.
            let ahead = place(pack, agents, ctx, buf, Which::Ahead(ahead));
            return ReachWork {
                arms: reached.arms + ahead.arms,
                ns: reached.ns + ahead.ns,
            };
        }
        Pass::Blend { dt, t } => {
            advance(pack, agents, dt, None);
            for (q, next) in pack.local.iter_mut().zip(pack.next.iter()) {
                let from = *q;
                lanes::nlerp(&from, next, t, q);
            }
            let from = pack.root;
            lanes::lerp(&from, &pack.root_next, &[t; LANES], &mut pack.root);
            return pose_world(pack, agents, ctx, buf, 0);
        }
    }
    pose_world(pack, agents, ctx, buf, ALL_LANES)
}

/// FK of the pack's pose into its world positions, and the reach pass for the lanes in
/// the mask `lanes` (see [`place`]).
#[inline(always)]
fn pose_world(
    pack: &mut Pack,
    agents: &[Agent],
    ctx: &StepCtx,
    buf: &mut Buffers,
    lanes: u8,
) -> ReachWork {
    place(pack, agents, ctx, buf, Which::Pose(lanes))
}

/// Which of a pack's poses [`place`] places.
#[derive(Clone, Copy)]
enum Which {
    /// The pose (`local` into `world_pos`), solving the lanes in the mask.
    Pose(u8),
    /// An interpolating pack's sample this many seconds ahead (`next` into the thread's
    /// scratch positions), solving every lane.
    Ahead(f32),
}

/// A pose being placed: local rotations (the reach pass rewrites the arms') and root in,
/// world positions out.
struct Placing<'a> {
    local: &'a mut [QuatLanes],
    root: Vec3Lanes,
    pos: &'a mut [Vec3Lanes],
}

/// FK and the reach pass: for the lanes to solve whose clip has a wrist path at their
/// time (plus the sample's lead), FK walks the body but the arms being solved, the arms
/// are solved, then FK walks those arms; otherwise FK walks the whole body.
#[inline(always)]
fn place(
    pack: &mut Pack,
    agents: &[Agent],
    ctx: &StepCtx,
    buf: &mut Buffers,
    which: Which,
) -> ReachWork {
    let (mut pose, ahead, lanes) = match which {
        Which::Pose(lanes) => (
            Placing {
                local: &mut pack.local,
                root: pack.root,
                pos: &mut pack.world_pos,
            },
            0.0,
            lanes,
        ),
        Which::Ahead(ahead) => (
            Placing {
                local: &mut pack.next,
                root: pack.root_next,
                pos: &mut *buf.pos,
            },
            ahead,
            ALL_LANES,
        ),
    };
    let rot = &mut *buf.rot;
    let lanes = lanes & pack.reaching;
    let (Some(rig), Some(batch), true) = (ctx.rig, buf.arms.as_deref_mut(), lanes != 0) else {
        fk_run(&mut pose, ctx.skel, rot, 0..ctx.skel.len());
        return ReachWork::default();
    };
    let wanted: Wanted = std::array::from_fn(|s| {
        std::array::from_fn(|lane| {
            let a = agents.get(lane).filter(|_| lanes & (1 << lane) != 0)?;
            a.clip.reach(Side::BOTH[s])?.at(a.time + ahead)
        })
    });
    let sides = reach::sides(&wanted);
    let walk = rig.fk_walk(sides);
    fk_runs(&mut pose, ctx.skel, rot, &walk.before);
    if sides == 0 {
        return ReachWork::default();
    }
    let start = ctx.timed.then(Instant::now);
    let arms_in = ArmsIn {
        local: pose.local,
        world_pos: pose.pos,
        world_rot: rot,
    };
    let girdle = &mut pack.girdle;
    let arms = reach::solve(
        rig,
        &wanted,
        arms_in,
        girdle,
        pack.ik_iterations,
        ctx.kernel,
        batch,
    );
    fk_runs(&mut pose, ctx.skel, rot, &walk.after);
    let ns = start.map_or(0, |s| s.elapsed().as_nanos() as u64);
    ReachWork { arms, ns }
}

/// The pass compiled for the baseline target (SSE2 on x86-64).
fn run_baseline(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    ctx: &StepCtx,
    buf: &mut Buffers,
) -> ReachWork {
    run_pass(pack, agents, pass, ctx, buf)
}

/// The same pass compiled for AVX2: each 8-lane loop becomes one 256-bit instruction per
/// operation instead of two 128-bit ones.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    ctx: &StepCtx,
    buf: &mut Buffers,
) -> ReachWork {
    run_pass(pack, agents, pass, ctx, buf)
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
    fn run(self, pack: &mut Pack, agents: &mut [Agent], pass: Pass, ctx: &StepCtx) -> ReachWork {
        with_scratch(ctx, |mut buf| match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Avx2` is only chosen after `is_x86_feature_detected!("avx2")`
            // (`detect`, `Engine::set_kernel`).
            Kernel::Avx2 => unsafe { run_avx2(pack, agents, pass, ctx, &mut buf) },
            _ => run_baseline(pack, agents, pass, ctx, &mut buf),
        })
    }
}

/// A worker thread's buffers for posing packs: needed only while a pack is posed, so one
/// set per thread (sized on its first pack) replaces one per pack, and stays in cache.
struct Scratch {
    /// World rotations of the pack being posed (FK).
    rot: Vec<QuatLanes>,
    /// World positions of an interpolating pack's sample ahead (FK for its reach pass).
    pos: Vec<Vec3Lanes>,
    /// The reach pass's solver packs.
    arms: Option<Box<ThreadBatch>>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = const {
        RefCell::new(Scratch {
            rot: Vec::new(),
            pos: Vec::new(),
            arms: None,
        })
    };
}

/// The calling thread's [`Scratch`], borrowed for one pack.
pub(super) struct Buffers<'s> {
    rot: &'s mut [QuatLanes],
    pos: &'s mut [Vec3Lanes],
    arms: Option<&'s mut ArmBatch>,
}

/// Sizes the calling thread's scratch for `joints` joints and `rig` (setup, so that no
/// frame allocates it).
pub(super) fn prepare_thread(joints: usize, rig: Option<&ReachRig>) {
    SCRATCH.with_borrow_mut(|s| {
        if s.rot.len() < joints {
            s.rot.resize(joints, QuatLanes::IDENTITY);
            s.pos.resize(joints, Vec3Lanes::ZERO);
        }
        if let Some(rig) = rig {
            ThreadBatch::of(&mut s.arms, rig);
        }
    });
}

/// Runs `f` with the calling thread's scratch, prepared for `ctx`.
fn with_scratch<R>(ctx: &StepCtx, f: impl FnOnce(Buffers) -> R) -> R {
    prepare_thread(ctx.skel.len(), ctx.rig);
    SCRATCH.with_borrow_mut(|s| {
        let arms = ctx.rig.map(|rig| ThreadBatch::of(&mut s.arms, rig));
        f(Buffers {
            rot: &mut s.rot,
            pos: &mut s.pos,
            arms,
        })
    })
}

/// FK over runs of joints, parents first: world rotations into `rot` (at least the
/// skeleton's length) and positions into the pack. Every parent of a joint in a run is
/// in an earlier run or earlier in the same one.
#[inline(always)]
fn fk_runs(pose: &mut Placing, skel: &Skeleton, rot: &mut [QuatLanes], runs: &[Range<usize>]) {
    for run in runs {
        fk_run(pose, skel, rot, run.clone());
    }
}

/// [`fk_runs`] for one run.
// Indexed: the iterator form of this loop measured 15% more instructions per frame.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn fk_run(pose: &mut Placing, skel: &Skeleton, rot: &mut [QuatLanes], run: Range<usize>) {
    let n = skel.len();
    let (rot, local, pos) = (&mut rot[..n], &pose.local[..n], &mut pose.pos[..n]);
    let mut first = run.start;
    if first == 0 {
        rot[0] = local[0];
        pos[0] = pose.root;
        first = 1;
    }
    for j in first..run.end.min(n) {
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
