//! One pack of [`LANES`] agents: its hot buffers and its update rate (level of detail):
//! which pass it runs each frame (`kernel.rs` runs it).

use std::sync::Arc;

use glam::Vec3;

use super::context::SamplingContext;
use super::kernel::{self, pose_world, Pass};
use super::reach::{Girdle, ReachRig, POOLED};
use super::Clip;
use crate::body::{Side, Skeleton};
use crate::lanes::{self, Kernel, Lane, LaneBits, QuatLanes, QuatLanes16, Vec3Lanes, LANES};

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
    pub(super) fn prefetch_clip(&self) {
        lanes::prefetch_slice(std::slice::from_ref(&*self.clip));
    }

    /// Prefetches what the next step, `dt` seconds on, reads of the clip (behind the
    /// header).
    #[inline]
    pub(super) fn prefetch_playback(&self, dt: f32) {
        self.clip.prefetch(self.cursor, self.time + dt);
    }

    /// Prefetches the IK parameters and the new key postures the next step reads
    /// (behind the playback data).
    #[inline]
    pub(super) fn prefetch_params(&self, dt: f32) {
        self.clip.prefetch_params(self.cursor, self.time + dt);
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
    /// Every kind, in index order.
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
    /// Whether the output is written by non-temporal stores (a large one:
    /// [`lanes::stream_agent_major`]).
    pub stream: bool,
}

/// What a pack's reach pass did in one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct ReachWork {
    /// Arms solved.
    pub arms: u32,
    /// Thread time of the pass when timed and some arm was solved, nanoseconds.
    pub ns: u64,
    /// Solver batches run.
    pub solves: u32,
}

/// The two key postures around each lane's latest sample, copied from the lane's clip
/// when it passes a key, and where between them the sample lies.
#[derive(Debug, Clone)]
pub(super) struct Segment {
    from: Box<[QuatLanes16]>,
    to: Box<[QuatLanes16]>,
    root_from: Vec3Lanes,
    root_to: Vec3Lanes,
    /// Eased segment parameter per lane.
    pub(super) alpha: Lane,
}

impl Segment {
    /// Slerps every lane at its `alpha` into `local` and `root`.
    #[inline(always)]
    pub(super) fn slerp_into(&self, local: &mut [QuatLanes], root: &mut Vec3Lanes) {
        for ((from, to), out) in self.from.iter().zip(self.to.iter()).zip(local.iter_mut()) {
            lanes::slerp(&from.widen(), &to.widen(), &self.alpha, out);
        }
        lanes::lerp(&self.root_from, &self.root_to, &self.alpha, root);
    }
}

/// Hot per-frame buffers of a pack's agents, one entry per joint.
#[derive(Debug, Clone)]
pub(super) struct Pack {
    pub(super) seg: Segment,
    /// The pose: output of the sample or blend pass, input of FK.
    pub local: Box<[QuatLanes]>,
    pub root: Vec3Lanes,
    /// An interpolating pack's sample for its next update.
    pub(super) next: Box<[QuatLanes]>,
    pub(super) root_next: Vec3Lanes,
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
    pub(super) girdle: [Girdle; 2],
    /// The lanes whose clip carries a wrist path (bit per lane): packs without any skip
    /// the reach pass's lookups.
    pub(super) reaching: LaneBits,
}

impl Pack {
    pub(super) fn new(joints: usize, phase: u32, ik_iterations: u32) -> Pack {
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
    pub(super) fn load_segment(&mut self, lane: usize, agent: &Agent) {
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
    pub(super) fn seek(
        &mut self,
        lane: usize,
        agents: &mut [Agent],
        time: f32,
        ctx: &StepCtx,
        sc: &mut SamplingContext,
    ) {
        self.pose_lane(lane, &mut agents[lane], time);
        pose_world(self, agents, ctx, &mut sc.buffers(), 1 << lane);
    }

    /// [`Pack::seek`] without the FK pass.
    fn pose_lane(&mut self, lane: usize, agent: &mut Agent, time: f32) {
        for g in &mut self.girdle {
            g.forget(lane);
        }
        let reaches = Side::BOTH.iter().any(|&s| agent.clip.reach(s).is_some());
        self.reaching = (self.reaching & !(1 << lane)) | (LaneBits::from(reaches) << lane);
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

    /// Runs frame `frame` (`dt` seconds) for the pack: a sample, a blend or a hold.
    /// With `out` (the pack's agents' rows of the frame's output), every pose but a held
    /// one is written there, and only there (see [`Kept`]). The pass runs in `sc`.
    pub(super) fn step(
        &mut self,
        agents: &mut [Agent],
        frame: u32,
        dt: f32,
        ctx: &StepCtx,
        sc: &mut SamplingContext,
        out: Option<&mut [Vec3]>,
    ) -> (Work, ReachWork) {
        let (pass, restarted) = self.begin(agents, frame, dt);
        let reached = match pass {
            Some(pass) => kernel::run(ctx.kernel, self, agents, pass, ctx, sc, out),
            None => ReachWork::default(),
        };
        self.finish(agents, ctx, sc, pass, restarted, reached)
    }

    /// [`Pack::step`] for two packs at once: when both sample at full rate with the same
    /// relaxation iterations and have agents on wrist paths, their arms are solved in the
    /// same solver batches (fewer, fuller solves: `reach::solve`), with the same result.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step_pair(
        packs: [&mut Pack; POOLED],
        agents: [&mut [Agent]; POOLED],
        frame: u32,
        dt: f32,
        ctx: &StepCtx,
        sc: &mut SamplingContext,
        outs: [Option<&mut [Vec3]>; POOLED],
    ) -> [(Work, ReachWork); POOLED] {
        let [a, b] = packs;
        let [agents_a, agents_b] = agents;
        let [out_a, out_b] = outs;
        let (pass_a, restarted_a) = a.begin(agents_a, frame, dt);
        let (pass_b, restarted_b) = b.begin(agents_b, frame, dt);
        let pools = ctx.rig.is_some()
            && a.reaching != 0
            && b.reaching != 0
            && a.ik_iterations == b.ik_iterations;
        let reached = match (pass_a, pass_b) {
            (Some(Pass::Sample { dt: dt_a }), Some(Pass::Sample { dt: dt_b })) if pools => {
                kernel::run_pooled(
                    ctx.kernel,
                    [&mut *a, &mut *b],
                    [&mut *agents_a, &mut *agents_b],
                    [dt_a, dt_b],
                    ctx,
                    sc,
                    [out_a, out_b],
                )
            }
            _ => {
                let mut run = |pack: &mut Pack, agents: &mut [Agent], pass: Option<Pass>, out| {
                    pass.map_or_else(ReachWork::default, |pass| {
                        kernel::run(ctx.kernel, pack, agents, pass, ctx, sc, out)
                    })
                };
                [
                    run(a, agents_a, pass_a, out_a),
                    run(b, agents_b, pass_b, out_b),
                ]
            }
        };
        [
            a.finish(agents_a, ctx, sc, pass_a, restarted_a, reached[0]),
            b.finish(agents_b, ctx, sc, pass_b, restarted_b, reached[1]),
        ]
    }

    /// Whether the pack's next step samples its clips: a held or blending frame reads
    /// none of them, so there is nothing to prefetch for it.
    pub(super) fn samples_next(&self) -> bool {
        self.left == 0
    }

    /// The start of [`Pack::step`]: restarts the clips started since the last step (on
    /// the pack's worker: posed now, placed by this frame's FK, or [`Pack::finish`]'s for
    /// a held pack) and schedules the frame's pass (`None`: hold). Returns the pass and
    /// the lanes restarted.
    fn begin(&mut self, agents: &mut [Agent], frame: u32, dt: f32) -> (Option<Pass>, LaneBits) {
        let mut restarted: LaneBits = 0;
        for (lane, agent) in agents.iter_mut().enumerate().filter(|(_, a)| a.restart) {
            self.pose_lane(lane, agent, 0.0);
            restarted |= 1 << lane;
        }
        (self.schedule(frame, dt), restarted)
    }

    /// The end of [`Pack::step`], after the pass (`reached` its reach pass): places the
    /// restarted lanes of a held pack.
    fn finish(
        &mut self,
        agents: &[Agent],
        ctx: &StepCtx,
        sc: &mut SamplingContext,
        pass: Option<Pass>,
        restarted: LaneBits,
        reached: ReachWork,
    ) -> (Work, ReachWork) {
        match pass {
            Some(pass) => (pass.work(), reached),
            None if restarted != 0 => {
                let r = pose_world(self, agents, ctx, &mut sc.buffers(), restarted);
                (Work::Hold, r)
            }
            None => (Work::Hold, reached),
        }
    }

    /// The pass of frame `frame` (`dt` seconds) by the pack's rate, or `None` to hold;
    /// moves the pack's schedule on by the frame.
    fn schedule(&mut self, frame: u32, dt: f32) -> Option<Pass> {
        if self.left > 0 {
            self.left -= 1;
            if self.blending {
                // `left + 2` frames to the target before this one: move 1/that of the way,
                // which reaches it exactly at the update.
                let t = 1.0 / (self.left + 2) as f32;
                return Some(Pass::Blend { dt, t });
            }
            self.pending += dt;
            self.held += 1;
            return None;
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
        Some(pass)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `samples_next` says, before each step, whether the step samples the clips (so the
    /// prefetches for held and blending frames can be skipped).
    #[test]
    fn samples_next_foretells_the_frames_that_sample() {
        for rate in [
            Rate::Full,
            Rate::Hold(4),
            Rate::Interpolate(3),
            Rate::Hold(8),
        ] {
            let mut pack = Pack::new(4, 1, 8);
            pack.rate = rate;
            let (mut samples, mut others) = (0, 0);
            for frame in 0..40 {
                let foretold = pack.samples_next();
                let sampled = matches!(
                    pack.schedule(frame, 1.0 / 60.0),
                    Some(Pass::Sample { .. } | Pass::SampleAhead { .. })
                );
                assert_eq!(foretold, sampled, "{rate:?}, frame {frame}");
                if sampled {
                    samples += 1;
                } else {
                    others += 1;
                }
            }
            // One sample per interval, and the first frame samples at once.
            let n = 40 / rate.interval();
            assert!(samples == n || samples == n + 1, "{rate:?}: {samples}");
            assert_eq!(others == 0, rate == Rate::Full, "{rate:?}");
        }
    }
}
