//! The per-pack pass: sample or blend, the reach pass, FK and the output copy, compiled
//! for the baseline target and for AVX2, in a worker's sampling context.

use std::ops::Range;
use std::time::Instant;

use glam::Vec3;

use super::pack::{Agent, Pack, ReachWork, StepCtx};
use super::reach::{self, ArmsIn, ReachRig, Wanted};
use crate::body::{Side, Skeleton};
use crate::ik::ArmBatch;
use crate::lanes::{self, Kernel, LaneBits, QuatLanes, Vec3Lanes, ALL_LANES, LANES};

/// One frame's work for a pack's sample or blend pass.
#[derive(Debug, Clone, Copy)]
pub(super) enum Pass {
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

/// What of a pack's pose its own buffers keep after a frame. With an output, nothing
/// but the output reads a pose after its frame, so FK writes its positions to the
/// worker's sampling context (in cache) and the output; a full-rate pack's local
/// rotations go there too, as its next frame samples afresh. An interpolating pack keeps
/// its local rotations: its next frames blend from them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kept {
    /// Local rotations and world positions (no output).
    All,
    /// Local rotations only.
    Local,
    Nothing,
}

/// The pass then FK and the reach pass for one pack, and the pose into `out`.
#[inline(always)]
fn run_pass(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    ctx: &StepCtx,
    buf: &mut Buffers,
    out: Option<&mut [Vec3]>,
) -> ReachWork {
    let kept = match (&out, pass) {
        (None, _) => Kept::All,
        (Some(_), Pass::Sample { .. }) => Kept::Nothing,
        (Some(_), _) => Kept::Local,
    };
    let reached = pass_and_place(pack, agents, pass, ctx, buf, kept);
    if let Some(out) = out {
        let pos = if kept == Kept::All {
            &pack.world_pos
        } else {
            &*buf.world
        };
        if ctx.stream {
            lanes::stream_agent_major(pos, out, buf.stage);
        } else {
            lanes::store_agent_major(pos, out);
        }
    }
    reached
}

/// [`run_pass`] but the output.
#[inline(always)]
fn pass_and_place(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    ctx: &StepCtx,
    buf: &mut Buffers,
    kept: Kept,
) -> ReachWork {
    let pose = |lanes| Which::Pose(lanes, kept);
    match pass {
        Pass::Sample { dt } => {
            advance(pack, agents, dt, Some(0.0));
            let local = if kept == Kept::Nothing {
                &mut *buf.local
            } else {
                &mut pack.local
            };
            pack.seg.slerp_into(local, &mut pack.root);
        }
        Pass::SampleAhead { dt, ahead, fresh } => {
            let mut reached = ReachWork::default();
            if fresh {
                advance(pack, agents, dt, Some(0.0));
                pack.seg.slerp_into(&mut pack.local, &mut pack.root);
                reached = place(pack, agents, ctx, buf, pose(ALL_LANES));
                advance(pack, agents, 0.0, Some(ahead));
            } else {
                advance(pack, agents, dt, Some(ahead));
                // The sample ahead becomes the pose (its arms solved when it was sampled);
                // the old pose's buffer takes the next.
                std::mem::swap(&mut pack.local, &mut pack.next);
                pack.root = pack.root_next;
                place(pack, agents, ctx, buf, pose(0));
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
            return place(pack, agents, ctx, buf, pose(0));
        }
    }
    place(pack, agents, ctx, buf, pose(ALL_LANES))
}

/// FK of the pack's pose into its world positions, and the reach pass for the lanes in
/// the mask `lanes` (see [`place`]).
#[inline(always)]
pub(super) fn pose_world(
    pack: &mut Pack,
    agents: &[Agent],
    ctx: &StepCtx,
    buf: &mut Buffers,
    lanes: LaneBits,
) -> ReachWork {
    place(pack, agents, ctx, buf, Which::Pose(lanes, Kept::All))
}

/// Which of a pack's poses [`place`] places.
#[derive(Clone, Copy)]
enum Which {
    /// The pose (`local` into `world_pos`, or where [`Kept`] says), solving the lanes in
    /// the mask.
    Pose(LaneBits, Kept),
    /// An interpolating pack's sample this many seconds ahead (`next` into the sampling
    /// context's positions), solving every lane.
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
        Which::Pose(lanes, kept) => (
            Placing {
                local: if kept == Kept::Nothing {
                    &mut *buf.local
                } else {
                    &mut pack.local
                },
                root: pack.root,
                pos: if kept == Kept::All {
                    &mut pack.world_pos
                } else {
                    &mut *buf.world
                },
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
    // Filled in place: built by `array::from_fn`, the 1.4 KB of points would be copied
    // element by element (3% of a crowd frame).
    let mut wanted: Wanted = [[None; LANES]; 2];
    for (lane, a) in agents.iter().enumerate().take(LANES) {
        if lanes & (1 << lane) != 0 {
            for (side, want) in Side::BOTH.into_iter().zip(&mut wanted) {
                want[lane] = a.clip.reach(side).and_then(|r| r.at(a.time + ahead));
            }
        }
    }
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
    out: Option<&mut [Vec3]>,
) -> ReachWork {
    run_pass(pack, agents, pass, ctx, buf, out)
}

/// The same pass compiled for AVX2: each lane loop becomes one 256-bit instruction per
/// operation instead of two 128-bit ones.
#[cfg(target_arch = "x86_64")]
const _: () = assert!(
    LANES == 8,
    "the AVX2 build pays because 8 f32 lanes fill one 256-bit register: choose the target features for another width"
);
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2(
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    ctx: &StepCtx,
    buf: &mut Buffers,
    out: Option<&mut [Vec3]>,
) -> ReachWork {
    run_pass(pack, agents, pass, ctx, buf, out)
}

/// Runs `pass` and FK with `kernel`'s build in the context `sc`. The buffers are
/// borrowed here, outside the kernel, so that FK is inlined into (and compiled with) the
/// kernel.
pub(super) fn run(
    kernel: Kernel,
    pack: &mut Pack,
    agents: &mut [Agent],
    pass: Pass,
    ctx: &StepCtx,
    sc: &mut SamplingContext,
    out: Option<&mut [Vec3]>,
) -> ReachWork {
    let mut buf = sc.buffers();
    match kernel {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Avx2` is only chosen after `is_x86_feature_detected!("avx2")`
        // (`Kernel::detect`, `Engine::set_kernel`).
        Kernel::Avx2 => unsafe { run_avx2(pack, agents, pass, ctx, &mut buf, out) },
        _ => run_baseline(pack, agents, pass, ctx, &mut buf, out),
    }
}

/// The buffers one worker poses packs in (as ozz-animation's sampling job context): needed
/// only while a pack is posed, so one set per worker replaces one per pack and stays in
/// that core's cache. An engine makes one per worker slot when it is built, sized for its
/// skeleton and rig, so that no frame allocates them.
#[derive(Debug, Clone)]
pub(super) struct SamplingContext {
    /// World rotations of the pack being posed (FK).
    rot: Vec<QuatLanes>,
    /// World positions of an interpolating pack's sample ahead (FK for its reach pass).
    pos: Vec<Vec3Lanes>,
    /// The pose of a pack that does not keep it ([`Kept`]).
    local: Vec<QuatLanes>,
    world: Vec<Vec3Lanes>,
    /// A pack's output on its way to a streamed one ([`lanes::stream_agent_major`]).
    stage: Vec<Vec3>,
    /// The reach pass's solver pack (`None` without a rig).
    arms: Option<ArmBatch>,
}

impl SamplingContext {
    /// Buffers for packs of a `joints`-joint skeleton and its reach rig.
    pub(super) fn new(joints: usize, rig: Option<&ReachRig>) -> SamplingContext {
        SamplingContext {
            rot: vec![QuatLanes::IDENTITY; joints],
            pos: vec![Vec3Lanes::ZERO; joints],
            local: vec![QuatLanes::IDENTITY; joints],
            world: vec![Vec3Lanes::ZERO; joints],
            stage: Vec::with_capacity(LANES * joints),
            arms: rig.map(ReachRig::solver),
        }
    }

    /// The buffers, borrowed for one pack.
    pub(super) fn buffers(&mut self) -> Buffers<'_> {
        Buffers {
            rot: &mut self.rot,
            pos: &mut self.pos,
            local: &mut self.local,
            world: &mut self.world,
            stage: &mut self.stage,
            arms: self.arms.as_mut(),
        }
    }
}

/// A [`SamplingContext`]'s buffers, borrowed for one pack.
pub(super) struct Buffers<'s> {
    rot: &'s mut [QuatLanes],
    pos: &'s mut [Vec3Lanes],
    local: &'s mut [QuatLanes],
    world: &'s mut [Vec3Lanes],
    stage: &'s mut Vec<Vec3>,
    arms: Option<&'s mut ArmBatch>,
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
        let p = skel.parents()[j] as usize;
        // Parents precede children, so the parent's outputs are final here.
        let (done, rest) = rot.split_at_mut(j);
        let (done_pos, rest_pos) = pos.split_at_mut(j);
        lanes::fk_step(
            &done[p],
            &done_pos[p],
            &local[j],
            skel.offsets()[j],
            &mut rest[0],
            &mut rest_pos[0],
        );
    }
}
