//! The per-pack pass: sample or blend, the reach pass, FK and the output copy, compiled
//! for the baseline target and for AVX2, in a worker's sampling context.

use std::ops::Range;
use std::time::Instant;

use glam::Vec3;

use super::context::{Buffers, PooledBuffers, PoseBuffers, SamplingContext};
use super::pack::{Agent, Pack, ReachWork, StepCtx, Work};
use super::reach::{self, ArmsIn, FkWalk, Girdle, PackArms, ReachRig, Wanted, POOLED};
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

impl Pass {
    /// The kind of work the pass is.
    pub(super) fn work(self) -> Work {
        match self {
            Pass::Sample { .. } => Work::Sample,
            Pass::SampleAhead { .. } => Work::SampleAhead,
            Pass::Blend { .. } => Work::Blend,
        }
    }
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
        write_out(pos, out, ctx, buf.stage);
    }
    reached
}

/// A pack's world positions into its rows of the frame's output.
#[inline(always)]
fn write_out(pos: &[Vec3Lanes], out: &mut [Vec3], ctx: &StepCtx, stage: &mut Vec<Vec3>) {
    if ctx.stream {
        lanes::stream_agent_major(pos, out, stage);
    } else {
        lanes::store_agent_major(pos, out);
    }
}

/// [`run_pass`] of [`Pass::Sample`] for [`POOLED`] packs at once (each advancing by its
/// own `dt`), their arms solved in the same solver batches ([`place_pooled`]), the
/// packs' `ik_iterations` being the same.
#[inline(always)]
fn run_pooled_pass(
    packs: [&mut Pack; POOLED],
    agents: [&mut [Agent]; POOLED],
    dts: [f32; POOLED],
    ctx: &StepCtx,
    buf: &mut PooledBuffers,
    outs: [Option<&mut [Vec3]>; POOLED],
) -> [ReachWork; POOLED] {
    let iterations = packs[0].ik_iterations;
    let PooledBuffers { poses, stage, arms } = buf;
    let [bufs_a, bufs_b] = poses;
    let [pack_a, pack_b] = packs;
    let [agents_a, agents_b] = agents;
    let [out_a, out_b] = outs;
    let parts = [
        sample_part(pack_a, agents_a, dts[0], bufs_a, out_a.is_some()),
        sample_part(pack_b, agents_b, dts[1], bufs_b, out_b.is_some()),
    ];
    let reached = match (ctx.rig, arms.as_deref_mut()) {
        (Some(rig), Some(batch)) => place_pooled(rig, batch, ctx, iterations, parts),
        _ => {
            for mut part in parts {
                fk_run(&mut part.pose, ctx.skel, part.rot, 0..ctx.skel.len());
            }
            [ReachWork::default(); POOLED]
        }
    };
    for (bufs, out) in [(bufs_a, out_a), (bufs_b, out_b)] {
        if let Some(out) = out {
            write_out(bufs.world, out, ctx, stage);
        }
    }
    reached
}

/// The sample pass of one pack of [`run_pooled_pass`], its pose in `bufs` when it goes to
/// an output (`out`), else in the pack; its part of the reach pass.
#[inline(always)]
fn sample_part<'a>(
    pack: &'a mut Pack,
    agents: &'a mut [Agent],
    dt: f32,
    bufs: &'a mut PoseBuffers<'_>,
    out: bool,
) -> PoolPart<'a> {
    advance(pack, agents, dt, Some(0.0));
    let Pack {
        seg,
        local,
        root,
        world_pos,
        girdle,
        reaching,
        ..
    } = pack;
    let (local, pos) = if out {
        (&mut *bufs.local, &mut *bufs.world)
    } else {
        (&mut **local, &mut **world_pos)
    };
    seg.slerp_into(local, root);
    PoolPart {
        agents,
        pose: Placing {
            local,
            root: *root,
            pos,
        },
        rot: &mut *bufs.rot,
        girdle,
        lanes: ALL_LANES & *reaching,
    }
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
                solves: reached.solves + ahead.solves,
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
    let mut wanted: Wanted = [[None; LANES]; 2];
    let Some(walk) = fk_before_solve(rig, agents, ctx, &mut pose, rot, lanes, ahead, &mut wanted)
    else {
        return ReachWork::default();
    };
    let start = ctx.timed.then(Instant::now);
    let arms_in = ArmsIn {
        local: pose.local,
        world_pos: pose.pos,
        world_rot: rot,
    };
    let pack_arms = PackArms {
        wanted: &wanted,
        pose: arms_in,
        girdle: &mut pack.girdle,
    };
    let ([arms, _], solves) =
        reach::solve(rig, &mut [pack_arms], pack.ik_iterations, ctx.kernel, batch);
    fk_runs(&mut pose, ctx.skel, rot, &walk.after);
    let ns = start.map_or(0, |s| s.elapsed().as_nanos() as u64);
    ReachWork { arms, ns, solves }
}

/// The reach pass's lookups for the lanes in the mask `lanes` (`ahead` seconds on) into
/// `wanted`, and FK of the body but the arms to solve; `None` when no arm is to be solved
/// (FK has then walked the whole body), else FK's walk of those arms after the solve.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fk_before_solve<'r>(
    rig: &'r ReachRig,
    agents: &[Agent],
    ctx: &StepCtx,
    pose: &mut Placing,
    rot: &mut [QuatLanes],
    lanes: LaneBits,
    ahead: f32,
    wanted: &mut Wanted,
) -> Option<&'r FkWalk> {
    // Filled in place: built by `array::from_fn`, the 1.4 KB of points would be copied
    // element by element (3% of a crowd frame).
    for (lane, a) in agents.iter().enumerate().take(LANES) {
        if lanes & (1 << lane) != 0 {
            for (side, want) in Side::BOTH.into_iter().zip(wanted.iter_mut()) {
                want[lane] = a.clip.reach(side).and_then(|r| r.at(a.time + ahead));
            }
        }
    }
    let sides = reach::sides(wanted);
    let walk = rig.fk_walk(sides);
    fk_runs(pose, ctx.skel, rot, &walk.before);
    (sides != 0).then_some(walk)
}

/// One pack's part of [`place_pooled`]: its pose and FK rotations, its girdles and the
/// lanes to solve.
struct PoolPart<'a> {
    agents: &'a [Agent],
    pose: Placing<'a>,
    rot: &'a mut [QuatLanes],
    girdle: &'a mut [Girdle; 2],
    lanes: LaneBits,
}

impl PoolPart<'_> {
    /// The part as [`reach::solve`] takes it, with its `wanted` points.
    #[inline(always)]
    fn arms<'a>(&'a mut self, wanted: &'a Wanted) -> PackArms<'a> {
        PackArms {
            wanted,
            pose: ArmsIn {
                local: &mut *self.pose.local,
                world_pos: &*self.pose.pos,
                world_rot: &*self.rot,
            },
            girdle: &mut *self.girdle,
        }
    }
}

/// [`place`] of two packs' poses (solving the lanes of each part's mask) whose arms pool
/// into the same solver batches ([`reach::solve`]), with `iterations` relaxation steps.
/// The thread time of the solve is shared between the packs by their arms.
#[inline(always)]
fn place_pooled(
    rig: &ReachRig,
    batch: &mut ArmBatch,
    ctx: &StepCtx,
    iterations: u32,
    parts: [PoolPart; POOLED],
) -> [ReachWork; POOLED] {
    let [mut a, mut b] = parts;
    let mut wanted: [Wanted; POOLED] = [[[None; LANES]; 2]; POOLED];
    let [wa, wb] = &mut wanted;
    let walks = [
        fk_before_solve(rig, a.agents, ctx, &mut a.pose, a.rot, a.lanes, 0.0, wa),
        fk_before_solve(rig, b.agents, ctx, &mut b.pose, b.rot, b.lanes, 0.0, wb),
    ];
    let start = ctx.timed.then(Instant::now);
    let arms_of = PoolPart::arms;
    let (it, k) = (iterations, ctx.kernel);
    let (arms, solves) = match walks {
        [None, None] => return [ReachWork::default(); POOLED],
        [Some(_), Some(_)] => {
            let mut both = [arms_of(&mut a, &wanted[0]), arms_of(&mut b, &wanted[1])];
            reach::solve(rig, &mut both, it, k, batch)
        }
        [Some(_), None] => reach::solve(rig, &mut [arms_of(&mut a, &wanted[0])], it, k, batch),
        [None, Some(_)] => {
            let ([arms, _], solves) =
                reach::solve(rig, &mut [arms_of(&mut b, &wanted[1])], it, k, batch);
            ([0, arms], solves)
        }
    };
    for (part, walk) in [&mut a, &mut b].into_iter().zip(walks) {
        if let Some(walk) = walk {
            fk_runs(&mut part.pose, ctx.skel, part.rot, &walk.after);
        }
    }
    let ns = start.map_or(0, |s| s.elapsed().as_nanos() as u64);
    let total = u64::from(arms[0] + arms[1]).max(1);
    let mut reached = arms.map(|n| ReachWork {
        arms: n,
        ns: ns * u64::from(n) / total,
        solves: 0,
    });
    // The batches are shared: counted once, with the first pack.
    reached[0].solves = solves;
    reached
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

#[cfg(target_arch = "x86_64")]
const _: () = assert!(
    LANES == 8,
    "the AVX2 build pays because 8 f32 lanes fill one 256-bit register: choose the target features for another width"
);

/// The same pass compiled for AVX2: each lane loop becomes one 256-bit instruction per
/// operation instead of two 128-bit ones.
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

/// [`run_pooled_pass`] compiled for the baseline target.
fn run_pooled_baseline(
    packs: [&mut Pack; POOLED],
    agents: [&mut [Agent]; POOLED],
    dts: [f32; POOLED],
    ctx: &StepCtx,
    buf: &mut PooledBuffers,
    outs: [Option<&mut [Vec3]>; POOLED],
) -> [ReachWork; POOLED] {
    run_pooled_pass(packs, agents, dts, ctx, buf, outs)
}

/// [`run_pooled_pass`] compiled for AVX2 (see [`run_avx2`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_pooled_avx2(
    packs: [&mut Pack; POOLED],
    agents: [&mut [Agent]; POOLED],
    dts: [f32; POOLED],
    ctx: &StepCtx,
    buf: &mut PooledBuffers,
    outs: [Option<&mut [Vec3]>; POOLED],
) -> [ReachWork; POOLED] {
    run_pooled_pass(packs, agents, dts, ctx, buf, outs)
}

/// Runs [`Pass::Sample`] (by each pack's `dt`) for [`POOLED`] packs with the same
/// `ik_iterations`, their arms solved together, with `kernel`'s build in the context
/// `sc`, each pose into its output as [`run`] does.
pub(super) fn run_pooled(
    kernel: Kernel,
    packs: [&mut Pack; POOLED],
    agents: [&mut [Agent]; POOLED],
    dts: [f32; POOLED],
    ctx: &StepCtx,
    sc: &mut SamplingContext,
    outs: [Option<&mut [Vec3]>; POOLED],
) -> [ReachWork; POOLED] {
    let mut buf = sc.pooled_buffers();
    match kernel {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `run`.
        Kernel::Avx2 => unsafe { run_pooled_avx2(packs, agents, dts, ctx, &mut buf, outs) },
        _ => run_pooled_baseline(packs, agents, dts, ctx, &mut buf, outs),
    }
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
