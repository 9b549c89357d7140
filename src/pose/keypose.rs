//! Key postures: each gathered keyframe becomes a full-body [`Pose`] (paper §3.4):
//! analytic head, mass-spring IK for the arms, hand shapes and palm orientation.

use glam::{EulerRot, Quat};

use super::ik::{ArmChain, IkParams};
use super::Pose;
use crate::bml::Expressivity;
use crate::gather::{Fill, Gathered, Slot};
use crate::lexicon::{HandRig, HandShape, Lexicon};
use crate::plan::{ArmTarget, BodyPart, PartValue};
use crate::skeleton::{JointId, Side, Skeleton};

/// Hand shape an arm at rest takes (falls back to a flat hand).
const REST_SHAPE: &str = "relaxed";

/// Per-skeleton lookups, made once so that solving never searches joints by name.
#[derive(Debug, Clone)]
pub struct PostureSolver {
    arms: [Option<(ArmChain, HandRig)>; 2],
    /// Joints each part owns, for slerp filling of deferred parts.
    part_joints: [Vec<JointId>; 3],
}

/// Key postures with their times, and what solving them cost.
#[derive(Debug, Clone, Default)]
pub struct KeyPostures {
    pub keys: Vec<(f32, Pose)>,
    /// Arm IK solves run.
    pub ik_solves: usize,
    /// Arm targets the solver could not reach within tolerance (arm points at them).
    pub unreached: usize,
    /// Part slots slerped between their solved neighbours.
    pub slerp_filled: usize,
}

impl PostureSolver {
    pub fn new(skel: &Skeleton) -> PostureSolver {
        let arm = |side| Some((ArmChain::new(skel, side)?, HandRig::new(skel, side)?));
        let side_joints = |side: Side| -> Vec<JointId> {
            (0..skel.len())
                .filter(|&j| {
                    skel.names[j].starts_with(side.prefix()) && !skel.names[j].contains("eyeball")
                })
                .collect()
        };
        let head_joints = super::head::neck(skel).iter().map(|n| n.0).collect();
        PostureSolver {
            arms: [arm(Side::Left), arm(Side::Right)],
            part_joints: [
                side_joints(Side::Left),
                side_joints(Side::Right),
                head_joints,
            ],
        }
    }

    /// Solves every keyframe; parts a lazy gathering deferred are slerped afterwards.
    pub fn solve(&self, skel: &Skeleton, lexicon: &Lexicon, gathered: &Gathered) -> KeyPostures {
        let mut out = KeyPostures::default();
        let mut pose = Pose::rest(skel);
        for side in Side::BOTH {
            self.rest_arm(side, lexicon, &mut pose);
        }
        for frame in &gathered.frames {
            for part in BodyPart::ALL {
                if let Some(slot) = &frame.parts[part.index()] {
                    self.apply(skel, lexicon, part, slot, &mut pose, &mut out);
                }
            }
            out.keys.push((frame.time, pose.clone()));
        }
        self.fill_deferred(gathered, &mut out);
        out
    }

    fn apply(
        &self,
        skel: &Skeleton,
        lexicon: &Lexicon,
        part: BodyPart,
        slot: &Slot,
        pose: &mut Pose,
        out: &mut KeyPostures,
    ) {
        match part {
            BodyPart::Head => {
                let rot = match &slot.fill {
                    Fill::Key(PartValue::Head(r)) => *r,
                    Fill::Between {
                        a: PartValue::Head(a),
                        b: PartValue::Head(b),
                        s,
                    } => a.lerp(*b, *s),
                    _ => return,
                };
                let q = Quat::from_euler(EulerRot::XYZ, rot.x, rot.y, rot.z);
                super::head::set_head(skel, pose, q);
            }
            BodyPart::LeftArm | BodyPart::RightArm => {
                let side = if part == BodyPart::LeftArm {
                    Side::Left
                } else {
                    Side::Right
                };
                self.arm(skel, lexicon, side, slot, pose, out);
            }
        }
    }

    fn rest_arm(&self, side: Side, lexicon: &Lexicon, pose: &mut Pose) {
        let Some((chain, hand)) = &self.arms[side as usize] else {
            return;
        };
        for j in chain.joints() {
            pose.local[j] = Quat::IDENTITY;
        }
        if let Some(shape) = lexicon.shapes.get(REST_SHAPE) {
            hand.apply_shape(shape, pose);
        }
    }

    fn arm(
        &self,
        skel: &Skeleton,
        lexicon: &Lexicon,
        side: Side,
        slot: &Slot,
        pose: &mut Pose,
        out: &mut KeyPostures,
    ) {
        let Some((chain, hand)) = &self.arms[side as usize] else {
            return;
        };
        let (a, b, s) = match &slot.fill {
            Fill::Key(PartValue::Arm(t)) => (t, t, 0.0),
            Fill::Between {
                a: PartValue::Arm(a),
                b: PartValue::Arm(b),
                s,
            } => (a, b, *s),
            _ => return,
        };
        let targets = (hand_of(a), hand_of(b));
        if targets == (None, None) {
            self.rest_arm(side, lexicon, pose);
            return;
        }
        let rest_wrist = {
            let mut rest = pose.clone();
            for j in chain.joints() {
                rest.local[j] = Quat::IDENTITY;
            }
            super::fk::joint_world(skel, &rest.local, rest.root, hand.wrist).1
        };
        let wrist = |t: Option<&crate::plan::HandTarget>| t.map_or(rest_wrist, |h| h.wrist);
        let target = wrist(targets.0).lerp(wrist(targets.1), s);
        let result = chain.solve(skel, pose, target, &ik_params(&slot.expressivity));
        out.ik_solves += 1;
        if !result.reached {
            out.unreached += 1;
        }
        let shape_of = |t: Option<&crate::plan::HandTarget>| {
            t.and_then(|h| lexicon.shapes.get(&h.shape))
                .or_else(|| lexicon.shapes.get(REST_SHAPE))
                .cloned()
        };
        if let (Some(sa), Some(sb)) = (shape_of(targets.0), shape_of(targets.1)) {
            hand.apply_shape(&lerp_shape(&sa, &sb, s), pose);
        }
        // The palm turns with the nearer key's orientation.
        if let Some(h) = if s < 0.5 {
            targets.0.or(targets.1)
        } else {
            targets.1.or(targets.0)
        } {
            hand.orient(skel, h.palm, h.fingers, pose);
        }
    }

    /// Slerps each deferred part's joints between the keyframes where it was solved.
    fn fill_deferred(&self, gathered: &Gathered, out: &mut KeyPostures) {
        for part in BodyPart::ALL {
            let solved: Vec<usize> = (0..gathered.frames.len())
                .filter(|&k| gathered.frames[k].parts[part.index()].is_some())
                .collect();
            if solved.is_empty() {
                continue;
            }
            for k in 0..gathered.frames.len() {
                if gathered.frames[k].parts[part.index()].is_some() {
                    continue;
                }
                let next = solved.partition_point(|&s| s < k);
                let (p, n) = match (
                    next.checked_sub(1).map(|i| solved[i]),
                    solved.get(next).copied(),
                ) {
                    (Some(p), Some(n)) => (p, n),
                    (Some(p), None) => (p, p),
                    (None, Some(n)) => (n, n),
                    (None, None) => continue,
                };
                let (tp, tn, tk) = (out.keys[p].0, out.keys[n].0, out.keys[k].0);
                let s = if n == p {
                    0.0
                } else {
                    ((tk - tp) / (tn - tp)).clamp(0.0, 1.0)
                };
                for &j in &self.part_joints[part.index()] {
                    let q = out.keys[p].1.local[j].slerp(out.keys[n].1.local[j], s);
                    out.keys[k].1.local[j] = q;
                }
                out.slerp_filled += 1;
            }
        }
    }
}

fn hand_of(t: &ArmTarget) -> Option<&crate::plan::HandTarget> {
    match t {
        ArmTarget::Rest => None,
        ArmTarget::Hand(h) => Some(h),
    }
}

fn lerp_shape(a: &HandShape, b: &HandShape, s: f32) -> HandShape {
    let l3 = |x: [f32; 3], y: [f32; 3]| [0, 1, 2].map(|i| x[i] + (y[i] - x[i]) * s);
    let thumb = [0, 1, 2, 3].map(|i| a.thumb[i] + (b.thumb[i] - a.thumb[i]) * s);
    HandShape {
        index: l3(a.index, b.index),
        middle: l3(a.middle, b.middle),
        ring: l3(a.ring, b.ring),
        pinky: l3(a.pinky, b.pinky),
        thumb,
    }
}

/// IK settings from a behaviour's expressivity: BML openness in [−1, 1] maps to the
/// paper's [0, 1].
fn ik_params(e: &Expressivity) -> IkParams {
    IkParams {
        openness: (e.opn + 1.0) * 0.5,
        power: e.pwr,
        ..IkParams::default()
    }
}
