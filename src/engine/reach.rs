//! Per-frame arm IK on wrist paths: the engine's reach pass.
//!
//! A clip may carry a [`ReachTrack`] per arm: the wrist path of its gestures, sampled at a
//! fixed rate in the rest pose's gesture space, with the IK parameters at its keys (they
//! move from key to key in between). At every frame that poses a pack, after the slerp
//! (or blend), each lane inside a track's span has its arm solved onto the path, eight
//! arms at once ([`ArmBatch`]):
//! - FK walks the body but the arms being solved, which gives the chains' base frames
//!   and the torso that carries the planned points (the sector box of `plan::SectorBox`);
//! - the slerped chain rotations are the warm start, and the shoulder girdle relaxes from
//!   where the last frame left it, so it settles in a few steps;
//! - over the path's first and last key segments the solution fades in from and out to
//!   the slerped arm (`pose::ik::path_weight`: the key postures there are at or toward
//!   rest, not on the path's swivel);
//! - the wrist keeps its slerped local rotation (the palm), and FK walks the solved arms.
//!
//! It is the batched form of `expressivity::frames::follow_paths`, the scalar per-frame IK
//! of `gestus realize` (tests/engine_reach.rs bounds the difference). The sample index is
//! `(t − start) · rate`: no search. A pack can cap the relaxation steps (the budget's
//! "fewer IK iterations" levels): the girdle then settles less, or lags.

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::Vec3;

use super::clip::ClipError;
use super::lanes::{QuatLanes, Vec3Lanes, F8, LANES, Q4, V3};
use crate::plan::SectorBox;
use crate::pose::ik::{ArmBatch, ArmChain, ArmLaneParams, ArmLayouts};
use crate::skeleton::{JointId, Side, Skeleton};

/// One arm's wrist path, sampled uniformly over its span.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachTrack {
    side: Side,
    start: f32,
    end: f32,
    /// Samples per second of clip time.
    rate: f32,
    samples: Vec<Sample>,
    /// The IK parameters at each key time; they move from one to the next in between.
    params: Vec<(f32, ArmLaneParams)>,
    /// The first and last key segments, over which the solution fades in and out.
    fades: [(f32, f32); 2],
}

/// Where a [`ReachTrack`] puts its arm at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// The planned wrist (rest-pose gesture space).
    pub wrist: Vec3,
    pub params: ArmLaneParams,
    /// How much of the solution the arm takes against its slerped key posture
    /// ([`crate::pose::ik::path_weight`]).
    pub weight: f32,
}

/// A planned wrist position (rest-pose gesture space, world metres) and the index of the
/// last key with IK parameters at or before its time, side by side: the four samples a
/// frame reads share one or two cache lines.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    target: Vec3,
    params: u32,
}

impl ReachTrack {
    /// Samples the wrist path `path(t)` at about `hz` samples per second from `start` to
    /// `end` (both ends sampled). `params` lists the IK parameters at key times, in time
    /// order (the first holds before its time, the last after it; between two keys they
    /// move as [`ArmLaneParams::toward`] does); they must be made for `side`'s chain. The
    /// solution fades in over the first of `fades` and out over the second (the path's
    /// first and last key segments; [`crate::pose::ik::path_weight`]).
    pub fn sample(
        side: Side,
        (start, end): (f32, f32),
        hz: f32,
        mut path: impl FnMut(f32) -> Vec3,
        params: &[(f32, ArmLaneParams)],
        fades: [(f32, f32); 2],
    ) -> Result<ReachTrack, ClipError> {
        if !(start.is_finite() && end.is_finite() && start <= end && hz.is_finite() && hz > 0.0) {
            return Err(ClipError::Reach(
                "span and rate must be finite, start ≤ end, rate > 0",
            ));
        }
        if params.is_empty()
            || params
                .iter()
                .any(|(t, p)| !t.is_finite() || p.side() != side)
            || params.windows(2).any(|w| w[0].0 > w[1].0)
        {
            return Err(ClipError::Reach(
                "IK parameters: at least one set, of this arm, at finite times in order",
            ));
        }
        let n = (((end - start) * hz).ceil() as usize).clamp(1, 1 << 20) + 1;
        let step = (end - start) / (n - 1) as f32;
        let mut track = ReachTrack {
            side,
            start,
            end,
            rate: if step > 0.0 { 1.0 / step } else { 0.0 },
            samples: Vec::with_capacity(n),
            params: Vec::new(),
            fades,
        };
        for &(t, p) in params {
            match track.params.last_mut() {
                // Of keys at one time, the last one counts (it holds from there on).
                Some(last) if last.0 >= t => *last = (t, p),
                _ => track.params.push((t, p)),
            }
        }
        let mut in_force = 0;
        for i in 0..n {
            let t = if i + 1 == n {
                end
            } else {
                start + i as f32 * step
            };
            let p = path(t);
            if !p.is_finite() {
                return Err(ClipError::Reach("a wrist target is not finite"));
            }
            while track.params.get(in_force + 1).is_some_and(|q| q.0 <= t) {
                in_force += 1;
            }
            track.samples.push(Sample {
                target: p,
                params: in_force as u32,
            });
        }
        Ok(track)
    }

    pub fn side(&self) -> Side {
        self.side
    }

    /// First and last sample times.
    pub fn span(&self) -> (f32, f32) {
        (self.start, self.end)
    }

    /// The sample [`ReachTrack::at`] starts from at `t` (clamped to the span).
    #[inline(always)]
    fn sample_at(&self, t: f32) -> usize {
        let u = ((t - self.start) * self.rate).max(0.0);
        (u as usize).min(self.samples.len() - 1)
    }

    /// See [`super::Clip::prefetch`]: the samples [`ReachTrack::at`] reads at `t`.
    #[inline]
    pub fn prefetch(&self, t: f32) {
        let i = self.sample_at(t);
        super::lanes::prefetch(&self.samples[i]);
        super::lanes::prefetch(&self.samples[(i + 2).min(self.samples.len() - 1)]);
    }

    /// See [`super::Clip::prefetch_params`]: the two parameter keys [`ReachTrack::at`]
    /// reads at `t`, found from its sample (which [`ReachTrack::prefetch`] fetched).
    #[inline]
    pub fn prefetch_params(&self, t: f32) {
        let k = self.samples[self.sample_at(t)].params as usize;
        let size = std::mem::size_of::<(f32, ArmLaneParams)>();
        for key in &self.params[k..(k + 2).min(self.params.len())] {
            let start: *const u8 = (key as *const (f32, ArmLaneParams)).cast();
            super::lanes::prefetch(start);
            super::lanes::prefetch(start.wrapping_add(size - 1));
        }
    }

    /// The planned wrist at `t` (uniform Catmull-Rom through the samples, exact on
    /// straight lines), the IK parameters and the solution's weight there; `None` outside
    /// the span. The keys around `t` are found from the sample before it, moved on past
    /// the keys since (one, nearly always): no search.
    #[inline]
    pub fn at(&self, t: f32) -> Option<PathPoint> {
        if !(t >= self.start && t <= self.end) {
            return None;
        }
        let last = self.samples.len() - 1;
        let u = (t - self.start) * self.rate;
        let i = (u as usize).min(last.saturating_sub(1));
        let f = (u - i as f32).clamp(0.0, 1.0);
        let p = |k: usize| self.samples[k.min(last)].target;
        let (p1, p2) = (p(i), p(i + 1));
        // Past the ends, the phantom samples continue the end segments' lines.
        let p0 = if i > 0 { p(i - 1) } else { 2.0 * p1 - p2 };
        let p3 = if i + 2 <= last {
            p(i + 2)
        } else {
            2.0 * p2 - p1
        };
        let (f2, f3) = (f * f, f * f * f);
        let wrist = 0.5
            * (2.0 * p1
                + (p2 - p0) * f
                + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * f2
                + (3.0 * p1 - p0 - 3.0 * p2 + p3) * f3);
        let mut k = self.samples[i].params as usize;
        while self.params.get(k + 1).is_some_and(|q| q.0 <= t) {
            k += 1;
        }
        let (t0, from) = &self.params[k];
        let params = match self.params.get(k + 1) {
            Some((t1, to)) if t > *t0 => from.toward(to, ((t - t0) / (t1 - t0)).min(1.0)),
            _ => *from,
        };
        Some(PathPoint {
            wrist,
            params,
            weight: crate::pose::ik::path_weight(t, self.fades[0], self.fades[1]),
        })
    }
}

/// The skeleton's side of the reach pass, found once per engine.
#[derive(Debug, Clone)]
pub(super) struct ReachRig {
    /// Tells a thread's solver packs which rig they were copied from.
    id: u64,
    /// Chain joints per side, sternoclavicular first, and the chain's base joint.
    chains: [[JointId; 5]; 2],
    base: [JointId; 2],
    /// vl5 and vt1 with their rest placement, when the torso carries the targets.
    sector: Option<(JointId, JointId, Vec3, f32)>,
    /// FK's two walks when the arms of some sides are solved (indexed by the sides'
    /// bits, left 1, right 2): the joints but those arms' (both chains and everything
    /// below them) before the solve, those arms' after it, as runs of joint indices in
    /// parents-first order. The arms are FK'd once, with their solved rotations.
    fk_walks: [FkWalk; 4],
    layouts: ArmLayouts,
    batch: Box<ArmBatch>,
    /// Relaxation iterations at full quality.
    pub iterations: u32,
}

/// See [`ReachRig::fk_walks`].
#[derive(Debug, Clone, Default)]
pub(super) struct FkWalk {
    pub before: Box<[Range<usize>]>,
    pub after: Box<[Range<usize>]>,
}

/// The maximal runs of consecutive indices `j` with `keep(j)`.
fn runs(n: usize, keep: impl Fn(usize) -> bool) -> Box<[Range<usize>]> {
    let mut out: Vec<Range<usize>> = Vec::new();
    for j in (0..n).filter(|&j| keep(j)) {
        match out.last_mut() {
            Some(r) if r.end == j => r.end = j + 1,
            _ => out.push(j..j + 1),
        }
    }
    out.into_boxed_slice()
}

static NEXT_RIG: AtomicU64 = AtomicU64::new(1);

impl ReachRig {
    /// `None` for a skeleton without both arm chains (its clips play without IK).
    pub fn new(skel: &Skeleton) -> Option<ReachRig> {
        let chains = Side::BOTH.map(|side| ArmChain::new(skel, side));
        let [Some(left), Some(right)] = chains else {
            return None;
        };
        let chains = [left.joints(), right.joints()];
        let base = chains.map(|c| skel.parent(c[0]).expect("a chain has a base"));
        // The arm (side bit) each joint belongs to, 0 for the rest of the body.
        let mut arm = vec![0u8; skel.len()];
        for j in 0..skel.len() {
            let from_parent = skel.parent(j).map_or(0, |p| arm[p]);
            let starts = chains.iter().position(|c| c[0] == j).map_or(0, |s| 1 << s);
            arm[j] = from_parent | starts;
        }
        let sector = SectorBox::new(skel).map(|b| {
            let ((vl5, vt1), (rest, len)) = (b.joints(), b.rest());
            (vl5, vt1, rest, len)
        });
        let n = skel.len();
        Some(ReachRig {
            id: NEXT_RIG.fetch_add(1, Ordering::Relaxed),
            chains,
            base,
            sector,
            fk_walks: std::array::from_fn(|sides| FkWalk {
                before: runs(n, |j| arm[j] & sides as u8 == 0),
                after: runs(n, |j| arm[j] & sides as u8 != 0),
            }),
            layouts: ArmLayouts::new(skel)?,
            batch: Box::new(ArmBatch::new(skel)?),
            iterations: crate::pose::ik::IkParams::default().max_iterations,
        })
    }

    /// FK's walks when the arms of `sides` (bits: left 1, right 2) are solved.
    pub fn fk_walk(&self, sides: u8) -> &FkWalk {
        &self.fk_walks[usize::from(sides & 3)]
    }
}

/// A thread's solver pack and the rig it was copied from.
#[derive(Debug)]
pub(super) struct ThreadBatch {
    rig: u64,
    batch: ArmBatch,
}

impl ThreadBatch {
    /// The pack in `slot` for `rig`: the slot is filled on a thread's first call (an
    /// allocation: setup) and overwritten (a copy) when another rig used it last.
    pub fn of<'s>(slot: &'s mut Option<Box<ThreadBatch>>, rig: &ReachRig) -> &'s mut ArmBatch {
        let b = slot.get_or_insert_with(|| {
            Box::new(ThreadBatch {
                rig: rig.id,
                batch: (*rig.batch).clone(),
            })
        });
        if b.rig != rig.id {
            b.rig = rig.id;
            b.batch = (*rig.batch).clone();
        }
        &mut b.batch
    }
}

/// A pack's girdle particles of one side after its last solve (base frame), and the
/// lanes where they are the last frame's: the next solve starts there, a few steps from
/// where the girdle settles now.
#[derive(Debug, Clone, Copy)]
pub(super) struct Girdle {
    particles: [Vec3Lanes; 2],
    valid: u8,
    /// The lanes of `valid` solved again this frame (scratch of [`solve`]).
    warm: u8,
}

impl Girdle {
    pub const NONE: Girdle = Girdle {
        particles: [Vec3Lanes::ZERO; 2],
        valid: 0,
        warm: 0,
    };

    /// Forgets `lane`'s particles (its clip restarted or jumped).
    pub fn forget(&mut self, lane: usize) {
        self.valid &= !(1 << lane);
    }
}

/// Each lane's planned wrist and IK parameters this frame, per side: `None` outside its
/// clip's track (or without one).
pub(super) type Wanted = [[Option<PathPoint>; LANES]; 2];

/// The sides (bits: left 1, right 2) with a lane in [`Wanted`].
#[inline(always)]
pub(super) fn sides(wanted: &Wanted) -> u8 {
    let any = |side: &[Option<_>; LANES]| side.iter().any(Option::is_some);
    u8::from(any(&wanted[0])) | u8::from(any(&wanted[1])) << 1
}

/// The pack's pose as the reach pass reads and writes it: local rotations, and FK's
/// world rotations and positions of everything but the arms being solved.
pub(super) struct ArmsIn<'a> {
    pub local: &'a mut [QuatLanes],
    pub world_pos: &'a [Vec3Lanes],
    pub world_rot: &'a [QuatLanes],
}

/// Solves every lane in `wanted` onto its planned wrist, carried by its torso, at most
/// `iterations` relaxation steps from the pack's `girdle` where it is the last frame's;
/// returns the arms solved. FK of the arms follows.
///
/// The live arms of both sides are packed into the solver's lanes, left ones first (a
/// pack of eight agents has about eight gesturing arms): one solve where two half-empty
/// ones per side would run, since a solve costs the same for one live lane as for eight.
#[inline(always)]
pub(super) fn solve(
    rig: &ReachRig,
    wanted: &Wanted,
    pose: ArmsIn<'_>,
    girdle: &mut [Girdle; 2],
    iterations: u32,
    kernel: super::Kernel,
    batch: &mut ArmBatch,
) -> u32 {
    // The arms to solve, as (side, agent lane), and their planned points carried.
    let mut list = [(0usize, 0usize); 2 * LANES];
    let mut n = 0;
    let mut targets = [V3::ZERO; 2];
    for (s, side) in wanted.iter().enumerate() {
        let mut planned = V3::ZERO;
        let mut bits = 0u8;
        for (lane, want) in side.iter().enumerate() {
            if let Some(point) = want {
                planned.set(lane, point.wrist);
                bits |= 1 << lane;
                list[n] = (s, lane);
                n += 1;
            }
        }
        if bits != 0 {
            targets[s] = carry(rig, &pose, planned);
        }
        // Lanes not solved now start afresh when they are next.
        girdle[s].warm = girdle[s].valid & bits;
        girdle[s].valid = bits;
    }
    let mut arms = 0;
    for chunk in list[..n].chunks(LANES) {
        let left = chunk.iter().filter(|(s, _)| *s == 0).count();
        batch.set_layout(&rig.layouts, left);
        let (mut base_rot, mut base_pos, mut target) =
            (QuatLanes::IDENTITY, Vec3Lanes::ZERO, Vec3Lanes::ZERO);
        let mut warm = [QuatLanes::IDENTITY; 5];
        let mut particles = [Vec3Lanes::ZERO; 2];
        let mut from_girdle = 0u8;
        for (k, &(s, lane)) in chunk.iter().enumerate() {
            let point = wanted[s][lane].as_ref().expect("listed lanes are wanted");
            batch.set_lane_params(k, &point.params);
            let base = rig.base[s];
            base_rot.set(k, pose.world_rot[base].get(lane));
            base_pos.set(k, pose.world_pos[base].get(lane));
            target.set(k, targets[s].get(lane));
            for (w, &j) in warm.iter_mut().zip(&rig.chains[s]) {
                w.set(k, pose.local[j].get(lane));
            }
            if girdle[s].warm & (1 << lane) != 0 {
                from_girdle |= 1 << k;
                for (p, g) in particles.iter_mut().zip(&girdle[s].particles) {
                    p.set(k, g.get(lane));
                }
            }
        }
        batch.set_target_lanes(&base_rot, &base_pos, &target);
        batch.set_rotation_lanes(&warm);
        batch.set_girdle_lanes(&particles, from_girdle);
        batch.set_kernel(kernel);
        let solves = batch.solve(iterations);
        let (solved, relaxed) = (batch.rotation_lanes(), batch.girdle_lanes());
        for (k, &(s, lane)) in chunk.iter().enumerate() {
            if solves[k].invalid_input {
                continue;
            }
            arms += 1;
            // The wrist (last) keeps its slerped rotation: the palm's orientation.
            let weight = wanted[s][lane].as_ref().map_or(1.0, |p| p.weight);
            for (&j, q) in rig.chains[s][..4].iter().zip(&solved) {
                let q = q.get(k);
                let q = if weight < 1.0 {
                    pose.local[j].get(lane).slerp(q, weight)
                } else {
                    q
                };
                pose.local[j].set(lane, q);
            }
            for (g, p) in girdle[s].particles.iter_mut().zip(&relaxed) {
                g.set(lane, p.get(k));
            }
        }
    }
    arms
}

/// The planned points of every lane carried by its torso: about vl5, turned by vl5's
/// world rotation and scaled by how far vt1 now is from it (`SectorBox::carry`).
#[inline(always)]
fn carry(rig: &ReachRig, pose: &ArmsIn<'_>, planned: V3) -> V3 {
    let Some((vl5, vt1, rest, rest_len)) = rig.sector else {
        return planned;
    };
    let pivot = V3::from(pose.world_pos[vl5]);
    let scale = (V3::from(pose.world_pos[vt1]) - pivot).length() * F8::splat(1.0 / rest_len);
    let turn = Q4::from(pose.world_rot[vl5]);
    pivot + turn.rotate((planned - V3::splat(rest)).scale(scale))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::ik::IkParams;

    fn params(skel: &Skeleton, side: Side, openness: f32) -> ArmLaneParams {
        let chain = ArmChain::new(skel, side).unwrap();
        ArmLaneParams::new(
            &chain,
            &IkParams {
                openness,
                ..IkParams::default()
            },
        )
    }

    #[test]
    fn tracks_interpolate_their_samples_and_move_parameters_between_keys() {
        let skel = Skeleton::default_body();
        let (a, b) = (
            params(&skel, Side::Left, 0.2),
            params(&skel, Side::Left, 0.8),
        );
        let line = |t: f32| Vec3::new(0.1 + t, 1.2 - 0.5 * t, 0.3);
        let keys = [(0.0, a), (1.234, b)];
        let fades = [(0.5, 1.0), (1.5, 2.0)];
        let track = ReachTrack::sample(Side::Left, (0.5, 2.0), 10.0, line, &keys, fades).unwrap();
        assert_eq!(track.span(), (0.5, 2.0));
        assert!(track.at(0.49).is_none() && track.at(2.01).is_none());
        assert!(track.at(f32::NAN).is_none());
        // Catmull-Rom reproduces a straight line between any samples, and ends exactly.
        for t in [0.5, 0.77, 1.0, 1.2345, 1.99, 2.0] {
            let p = track.at(t).unwrap().wrist;
            assert!(p.distance(line(t)) < 1e-5, "{t}: {p}");
        }
        // It passes through the samples of a curve and stays near it between them.
        let curve = |t: f32| Vec3::new(t.sin(), t.cos(), 0.0) * 0.3;
        let no_fades = [(0.0, 0.0), (1.0, 1.0)];
        let arc =
            ReachTrack::sample(Side::Left, (0.0, 1.0), 30.0, curve, &[(0.0, a)], no_fades).unwrap();
        assert_eq!(arc.at(0.0).unwrap().weight, 1.0);
        for i in 0..=30 {
            let t = i as f32 / 30.0;
            assert!(arc.at(t).unwrap().wrist.distance(curve(t)) < 1e-6, "{t}");
            let mid = (t + 1.0 / 60.0).min(1.0);
            assert!(
                arc.at(mid).unwrap().wrist.distance(curve(mid)) < 1e-4,
                "{mid}"
            );
        }
        // Between keys the parameters move in proportion to the time elapsed, whatever
        // the samples; at a key they are the key's, and after the last they hold.
        let openness = |t: f32| track.at(t).unwrap().params.params().openness;
        for t in [0.5, 0.617, 0.9, 1.2] {
            let want = 0.2 + 0.6 * t / 1.234;
            assert!((openness(t) - want).abs() < 1e-5, "{t}: {}", openness(t));
        }
        assert_eq!(track.at(1.234).unwrap().params, b);
        assert_eq!(track.at(1.9).unwrap().params, b);
        // The solution fades in over the first fade and out over the second.
        let weight = |t: f32| track.at(t).unwrap().weight;
        assert_eq!((weight(0.5), weight(1.2), weight(2.0)), (0.0, 1.0, 0.0));
        assert!(weight(0.6) > 0.0 && weight(0.6) < weight(0.8));
        assert!(weight(1.9) > 0.0 && weight(1.9) < weight(1.7));
    }

    #[test]
    fn bad_tracks_are_errors() {
        let skel = Skeleton::default_body();
        let left = params(&skel, Side::Left, 0.5);
        let right = params(&skel, Side::Right, 0.5);
        let at = |_: f32| Vec3::ZERO;
        let sample = |span, hz, path: &dyn Fn(f32) -> Vec3, ps: &[(f32, ArmLaneParams)]| {
            ReachTrack::sample(Side::Left, span, hz, path, ps, [(0.0, 0.0), (1.0, 1.0)])
        };
        assert!(sample((1.0, 0.5), 30.0, &at, &[(0.0, left)]).is_err());
        assert!(sample((0.0, 1.0), 0.0, &at, &[(0.0, left)]).is_err());
        assert!(sample((0.0, f32::INFINITY), 30.0, &at, &[(0.0, left)]).is_err());
        assert!(sample((0.0, 1.0), 30.0, &at, &[]).is_err());
        assert!(sample((0.0, 1.0), 30.0, &at, &[(0.0, right)]).is_err());
        assert!(sample((0.0, 1.0), 30.0, &at, &[(0.5, left), (0.2, left)]).is_err());
        let nan = |t: f32| Vec3::splat(if t > 0.5 { f32::NAN } else { 0.0 });
        assert!(sample((0.0, 1.0), 30.0, &nan, &[(0.0, left)]).is_err());
        // A span of one instant holds its one point.
        let point = sample((0.3, 0.3), 30.0, &|_| Vec3::ONE, &[(0.0, left)]).unwrap();
        assert_eq!(point.at(0.3).unwrap().wrist, Vec3::ONE);
    }

    #[test]
    fn fk_walks_cover_every_joint_once_parents_first() {
        let skel = Skeleton::default_body();
        let rig = ReachRig::new(&skel).unwrap();
        for sides in 0..4u8 {
            let walk = rig.fk_walk(sides);
            let order: Vec<usize> = walk
                .before
                .iter()
                .chain(walk.after.iter())
                .flat_map(|r| r.clone())
                .collect();
            let mut seen = vec![false; skel.len()];
            for &j in &order {
                assert!(!seen[j], "joint {j} twice");
                assert!(
                    skel.parent(j).is_none_or(|p| seen[p]),
                    "joint {j} before its parent"
                );
                seen[j] = true;
            }
            assert!(seen.iter().all(|&s| s), "sides {sides}");
            // The arms of the solved sides come after the solve, and nothing else does.
            let after: usize = walk.after.iter().map(|r| r.len()).sum();
            let arm = |side: Side| {
                let sc = skel.joint_on(side, "sternoclavicular").unwrap();
                (0..skel.len())
                    .filter(|&j| {
                        (j == sc)
                            || std::iter::successors(skel.parent(j), |&p| skel.parent(p))
                                .any(|p| p == sc)
                    })
                    .count()
            };
            let want = [Side::Left, Side::Right]
                .iter()
                .filter(|&&s| sides & (1 << s as u8) != 0)
                .map(|&s| arm(s))
                .sum::<usize>();
            assert_eq!(after, want, "sides {sides}");
        }
    }
}
