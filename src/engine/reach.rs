//! Per-frame arm IK on wrist paths: the engine's reach pass.
//!
//! A clip may carry a [`ReachTrack`] per arm: the wrist path of its gestures, sampled at a
//! fixed rate in the rest pose's gesture space, with the IK parameters at its keys (they
//! move from key to key in between). At every frame that poses a pack, after the slerp
//! (or blend), each lane inside a track's span has its arm solved onto the path, a pack
//! of arms at once ([`ArmBatch`]):
//! - FK walks the body but the arms being solved, which gives the chains' base frames
//!   and the torso that carries the planned points (the sector box of `targeting::SectorBox`);
//! - the slerped chain rotations are the warm start, and the shoulder girdle relaxes from
//!   where the last frame left it, carried on by how it moved between the last two
//!   frames (the path moves smoothly), so it settles in a few steps;
//! - over the path's first and last key segments the solution fades in from and out to
//!   the slerped arm (`ik::path_weight`: the key postures there are at or toward
//!   rest, not on the path's swivel);
//! - the wrist keeps its slerped local rotation (the palm), and FK walks the solved arms.
//!
//! It is the batched form of `realize::follow_paths`, the scalar per-frame IK
//! of `gestus realize` (tests/engine_reach.rs bounds the difference). The sample index is
//! `(t − start) · rate`: no search. A pack can cap the relaxation steps (the budget's
//! "fewer IK iterations" levels): the girdle then settles less, or lags.

use std::ops::Range;

use glam::Vec3;

use super::reach_track::PathPoint;
use crate::body::{JointId, Side, Skeleton};
use crate::ik::{ArmBatch, ArmChain, ArmLayouts};
use crate::lanes::{FLanes, Kernel, LaneBits, QuatLanes, Vec3Lanes, LANES, Q4, V3};
use crate::targeting::SectorBox;

/// The skeleton's side of the reach pass, found once per engine.
#[derive(Debug, Clone)]
pub(super) struct ReachRig {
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

impl ReachRig {
    /// `None` for a skeleton without both arm chains (its clips play without IK).
    pub(super) fn new(skel: &Skeleton) -> Option<ReachRig> {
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
            chains,
            base,
            sector,
            fk_walks: std::array::from_fn(|sides| FkWalk {
                before: runs(n, |j| arm[j] & sides as u8 == 0),
                after: runs(n, |j| arm[j] & sides as u8 != 0),
            }),
            layouts: ArmLayouts::new(skel)?,
            batch: Box::new(ArmBatch::new(skel)?),
            iterations: crate::ik::IkParams::default().max_iterations,
        })
    }

    /// FK's walks when the arms of `sides` (bits: left 1, right 2) are solved.
    pub(super) fn fk_walk(&self, sides: u8) -> &FkWalk {
        &self.fk_walks[usize::from(sides & 3)]
    }

    /// A solver pack of the rig's arms, for a sampling context to solve packs in.
    pub(super) fn solver(&self) -> ArmBatch {
        (*self.batch).clone()
    }
}

/// A pack's girdle particles of one side after its last solve (base frame), and the
/// lanes where they are the last frame's: the next solve starts there, moved on by the
/// particles' last step where the frame before was solved too (a first-order prediction
/// of where the girdle settles now, a step or so closer than the last frame's).
#[derive(Debug, Clone, Copy)]
pub(super) struct Girdle {
    particles: [Vec3Lanes; 2],
    valid: LaneBits,
    /// The lanes of `valid` solved again this frame (scratch of [`solve`]).
    warm: LaneBits,
    /// The lanes whose last solve settled in its first relaxation step (see [`solve`]).
    settled: LaneBits,
    /// The particles of the solve before the last, where `steady` has the lane.
    before: [Vec3Lanes; 2],
    steady: LaneBits,
}

impl Girdle {
    pub(super) const NONE: Girdle = Girdle {
        particles: [Vec3Lanes::ZERO; 2],
        valid: 0,
        warm: 0,
        settled: 0,
        before: [Vec3Lanes::ZERO; 2],
        steady: 0,
    };

    /// Forgets `lane`'s particles (its clip restarted or jumped).
    pub(super) fn forget(&mut self, lane: usize) {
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

/// The most packs whose arms one [`solve`] pools into its solver batches.
pub(super) const POOLED: usize = 2;

/// One pack's part of a [`solve`]: its wanted points, its pose and its girdles.
pub(super) struct PackArms<'a> {
    pub wanted: &'a Wanted,
    pub pose: ArmsIn<'a>,
    pub girdle: &'a mut [Girdle; 2],
}

/// Solves every lane in each pack's `wanted` onto its planned wrist, carried by its
/// torso, at most `iterations` relaxation steps from the pack's girdle where it is the
/// last frame's; returns the arms solved per pack and the solver batches run. FK of the
/// arms follows.
///
/// The live arms of both sides of up to [`POOLED`] packs are packed into the solver's
/// lanes, left ones first: a pack of agents has fewer gesturing arms than two solver
/// batches hold (about six of its sixteen in a crowd), and a solve costs the same for
/// one live lane as for all, so packs solved together run fewer, fuller solves. A solve
/// also runs as many relaxation steps as its slowest lane needs, and most arms (those
/// holding a stroke, or within reach with the girdle at rest) settle in one step: arms
/// whose last solve settled at once go into solves of their own, so that the solves of
/// moving arms are not also paid by still ones. Lanes solve independently (a lane's steps
/// and answer do not depend on the others'), so neither pooling nor the order changes a
/// result.
#[inline(always)]
pub(super) fn solve(
    rig: &ReachRig,
    packs: &mut [PackArms<'_>],
    iterations: u32,
    kernel: Kernel,
    batch: &mut ArmBatch,
) -> ([u32; POOLED], u32) {
    assert!(packs.len() <= POOLED, "at most POOLED packs per solve");
    // The planned points carried, and the lanes wanted.
    let mut targets = [[V3::ZERO; 2]; POOLED];
    for s in [0, 1] {
        for (p, pack) in packs.iter_mut().enumerate() {
            let mut planned = V3::ZERO;
            let mut bits: LaneBits = 0;
            for (lane, want) in pack.wanted[s].iter().enumerate() {
                if let Some(point) = want {
                    planned.set(lane, point.wrist);
                    bits |= 1 << lane;
                }
            }
            if bits != 0 {
                targets[p][s] = carry(rig, &pack.pose, planned);
            }
            // Lanes not solved now start afresh when they are next.
            let girdle = &mut pack.girdle[s];
            girdle.warm = girdle.valid & bits;
            girdle.valid = bits;
        }
    }
    let mut lanes = [[(0, 0); 2]; POOLED];
    for (l, pack) in lanes.iter_mut().zip(packs.iter()) {
        *l = pack.girdle.map(|g| (g.valid, g.warm & g.settled));
    }
    let mut list = [(0usize, 0usize, 0usize); POOLED * 2 * LANES];
    let n = solve_order(&lanes[..packs.len()], &mut list);
    let mut arms = [0; POOLED];
    let mut solves = 0;
    for chunk in list[..n].chunks_mut(LANES) {
        solves += 1;
        let left = left_first(chunk);
        batch.set_layout(&rig.layouts, left);
        let (mut base_rot, mut base_pos, mut target) =
            (QuatLanes::IDENTITY, Vec3Lanes::ZERO, Vec3Lanes::ZERO);
        let mut warm = [QuatLanes::IDENTITY; 5];
        let mut particles = [Vec3Lanes::ZERO; 2];
        let mut from_girdle: LaneBits = 0;
        for (k, &(p, s, lane)) in chunk.iter().enumerate() {
            let pack = &packs[p];
            let point = pack.wanted[s][lane]
                .as_ref()
                .expect("listed lanes are wanted");
            batch.set_lane_params(k, &point.params);
            let base = rig.base[s];
            base_rot.set(k, pack.pose.world_rot[base].get(lane));
            base_pos.set(k, pack.pose.world_pos[base].get(lane));
            target.set(k, targets[p][s].get(lane));
            for (w, &j) in warm.iter_mut().zip(&rig.chains[s]) {
                w.set(k, pack.pose.local[j].get(lane));
            }
            let girdle = &pack.girdle[s];
            if girdle.warm & (1 << lane) != 0 {
                from_girdle |= 1 << k;
                let steady = girdle.steady & (1 << lane) != 0;
                for ((q, g), b) in particles
                    .iter_mut()
                    .zip(&girdle.particles)
                    .zip(&girdle.before)
                {
                    let g = g.get(lane);
                    q.set(k, if steady { g + (g - b.get(lane)) } else { g });
                }
            }
        }
        batch.set_target_lanes(&base_rot, &base_pos, &target);
        batch.set_rotation_lanes(&warm);
        batch.set_girdle_lanes(&particles, from_girdle);
        batch.set_kernel(kernel);
        let solves = batch.solve(iterations);
        let (solved, relaxed) = (batch.rotation_lanes(), batch.girdle_lanes());
        for (k, &(p, s, lane)) in chunk.iter().enumerate() {
            if solves[k].invalid_input {
                continue;
            }
            arms[p] += 1;
            let pack = &mut packs[p];
            // The wrist (last) keeps its slerped rotation: the palm's orientation.
            let weight = pack.wanted[s][lane].as_ref().map_or(1.0, |p| p.weight);
            for (&j, q) in rig.chains[s][..4].iter().zip(&solved) {
                let q = q.get(k);
                let q = if weight < 1.0 {
                    pack.pose.local[j].get(lane).slerp(q, weight)
                } else {
                    q
                };
                pack.pose.local[j].set(lane, q);
            }
            let girdle = &mut pack.girdle[s];
            for ((g, b), q) in girdle
                .particles
                .iter_mut()
                .zip(&mut girdle.before)
                .zip(&relaxed)
            {
                b.set(lane, g.get(lane));
                g.set(lane, q.get(k));
            }
            let bit: LaneBits = 1 << lane;
            let mark =
                |bits: &mut LaneBits, on: bool| *bits = (*bits & !bit) | if on { bit } else { 0 };
            mark(&mut girdle.steady, girdle.warm & bit != 0);
            mark(&mut girdle.settled, solves[k].iterations <= 1);
        }
    }
    (arms, solves)
}

/// The arms to solve, as (pack, side, agent lane), from each pack's side's (wanted,
/// expected still) lanes: those expected to move first, then those expected still, each
/// by side, then pack. Returns how many arms `list` holds.
fn solve_order(lanes: &[[(LaneBits, LaneBits); 2]], list: &mut [(usize, usize, usize)]) -> usize {
    let mut n = 0;
    for still in [false, true] {
        for s in [0, 1] {
            for (p, sides) in lanes.iter().enumerate() {
                let (wanted, expected_still) = sides[s];
                let mut bits = wanted
                    & if still {
                        expected_still
                    } else {
                        !expected_still
                    };
                while bits != 0 {
                    list[n] = (p, s, bits.trailing_zeros() as usize);
                    n += 1;
                    bits &= bits - 1;
                }
            }
        }
    }
    n
}

/// Orders a solve's arms left ones first (the layouts' order), keeping each side's order,
/// and returns how many are left arms.
fn left_first(chunk: &mut [(usize, usize, usize)]) -> usize {
    let mut sorted = [(0usize, 0usize, 0usize); LANES];
    let mut n = 0;
    for side in [0, 1] {
        for &arm in chunk.iter().filter(|a| a.1 == side) {
            sorted[n] = arm;
            n += 1;
        }
    }
    chunk.copy_from_slice(&sorted[..chunk.len()]);
    chunk.iter().filter(|a| a.1 == 0).count()
}

/// The planned points of every lane carried by its torso: about vl5, turned by vl5's
/// world rotation and scaled by how far vt1 now is from it (`SectorBox::carry`).
#[inline(always)]
fn carry(rig: &ReachRig, pose: &ArmsIn<'_>, planned: V3) -> V3 {
    let Some((vl5, vt1, rest, rest_len)) = rig.sector else {
        return planned;
    };
    let pivot = V3::from(pose.world_pos[vl5]);
    let scale = (V3::from(pose.world_pos[vt1]) - pivot).length() * FLanes::splat(1.0 / rest_len);
    let turn = Q4::from(pose.world_rot[vl5]);
    pivot + turn.rotate((planned - V3::splat(rest)).scale(scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn still_arms_are_solved_apart_from_moving_ones_left_arms_first_in_each_solve() {
        // Two packs: pack 0 moves five left arms and keeps three still; pack 1 moves two
        // left arms and three right ones and keeps four right ones still (its right lane 7
        // is expected still but not wanted).
        let lanes = [
            [(0b1111_1111, 0b1110_0000), (0, 0)],
            [(0b0110_0000, 0), (0b0111_1111, 0b1011_1100)],
        ];
        let mut list = [(0, 0, 0); POOLED * 2 * LANES];
        let n = solve_order(&lanes, &mut list);
        assert_eq!(n, 8 + 2 + 7);
        let still = |&(p, s, l): &(usize, usize, usize)| lanes[p][s].1 & (1 << l) != 0;
        // Every wanted arm once.
        let mut seen = std::collections::BTreeSet::new();
        for &(p, s, l) in &list[..n] {
            assert!(lanes[p][s].0 & (1 << l) != 0, "{p} {s} {l} not wanted");
            assert!(seen.insert((p, s, l)), "{p} {s} {l} twice");
        }
        // The moving ones (5 + 2 + 3) fill the first solve and two lanes of the second.
        let moving = list[..n].iter().filter(|a| !still(a)).count();
        assert_eq!(moving, 10);
        assert!(list[..moving].iter().all(|a| !still(a)));
        assert!(list[moving..n].iter().all(still));
        for chunk in list[..n].chunks_mut(LANES) {
            let before: Vec<_> = chunk.to_vec();
            let left = left_first(chunk);
            assert_eq!(left, before.iter().filter(|a| a.1 == 0).count());
            assert!(chunk[..left].iter().all(|a| a.1 == 0));
            assert!(chunk[left..].iter().all(|a| a.1 == 1));
            // The same arms, each side in its order.
            for side in [0, 1] {
                let of = |c: &[(usize, usize, usize)]| {
                    c.iter()
                        .filter(|a| a.1 == side)
                        .copied()
                        .collect::<Vec<_>>()
                };
                assert_eq!(of(chunk), of(&before));
            }
        }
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
