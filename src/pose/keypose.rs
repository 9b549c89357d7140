//! Key postures: each gathered keyframe becomes a full-body [`Pose`] (paper §3.4):
//! analytic torso, shoulders, legs, head and eyes, then mass-spring IK for the arms (on
//! the torso just posed; on their wrist trajectories when given), hand shapes and palm
//! orientation (or, for a pointing hand, the fingers along its line).
//!
//! Head and gaze are posed at every keyframe, from their own keys or interpolated between
//! them whatever the gathering deferred: the gaze turns the head on top of the head's own
//! rotation, so each needs the other's value at every keyframe.

use glam::{EulerRot, Quat, Vec3};

use super::deferred::fill_deferred;
use super::held::Held;
use super::legs::Legs;
use super::shapes::{lerp_shape, Shapes};
use super::slots::{arm_slot, every_frame, hand_of, rotation_of, value_of};
use super::torso::Lean;
use super::world_frames::WorldFrames;
use crate::bml::Expressivity;
use crate::body::fk::{joint_world, joint_world_from};
use crate::body::{from_xyz, JointId, Pose, Side, Skeleton};
use crate::expressivity::ik_params;
use crate::gather::{Fill, Gathered, KeyFrame, Slot};
use crate::ik::{ArmChain, ChainBase};
use crate::lexicon::{HandRig, KeptShape, Lexicon};
use crate::targeting::{BodyPart, PartValue, RestPosture, SectorBox, WristTrajectory, PARTS};

/// Parts in solving order: the torso first (it carries the arms' base), the arms last.
const SOLVE_ORDER: [BodyPart; PARTS] = [
    BodyPart::Torso,
    BodyPart::Shoulders,
    BodyPart::Legs,
    BodyPart::Head,
    BodyPart::Gaze,
    BodyPart::LeftArm,
    BodyPart::RightArm,
];

/// Parts posed at every keyframe (see the module doc).
pub(super) const EVERY_FRAME: [BodyPart; 2] = [BodyPart::Head, BodyPart::Gaze];

/// Per-skeleton lookups, made once so that solving never searches joints by name.
#[derive(Debug, Clone)]
pub struct PostureSolver {
    arms: [Option<(ArmChain, HandRig)>; 2],
    /// Left and right eyeball joints.
    eyes: [Option<JointId>; 2],
    /// Left and right sternoclavicular joints (shoulder elevation).
    clavicles: [Option<JointId>; 2],
    /// The cervical joints and vertebrae that head and torso behaviours turn, with their
    /// shares.
    neck: Vec<(JointId, f32)>,
    torso: Vec<(JointId, f32)>,
    /// Joints each part owns, for slerp filling of deferred parts.
    part_joints: [Vec<JointId>; PARTS],
    /// Carries planned wrist targets with the torso.
    sector_box: Option<SectorBox>,
    lean: Option<Lean>,
    legs: Legs,
    /// The joint rotations of the head and of the torso at their zero rotation, the one
    /// they hold between behaviours and return to after each.
    neutral: [Held; 2],
}

/// What solving a keyframe reuses from the ones before: world frames, the head and torso
/// as last posed ([`Held`]) and each hand's rest shape and other shape as last applied.
#[derive(Debug)]
struct Scratch {
    frames: WorldFrames,
    /// The world frames of a key posture's leaned working copy.
    leaned: WorldFrames,
    head: Held,
    torso: Held,
    hands: [[KeptShape; 2]; 2],
}

impl Scratch {
    fn new(skel: &Skeleton) -> Scratch {
        Scratch {
            frames: WorldFrames::new(skel.len()),
            leaned: WorldFrames::new(skel.len()),
            head: Held::default(),
            torso: Held::default(),
            hands: Default::default(),
        }
    }
}

/// Key postures with their times, and what solving them cost.
#[derive(Debug, Clone, Default)]
pub struct KeyPostures {
    /// `(time, posture)` per keyframe, in time order.
    pub keys: Vec<(f32, Pose)>,
    /// Arm IK solves run.
    pub ik_solves: usize,
    /// Arm targets the solver could not reach within tolerance (arm points at them).
    pub unreached: usize,
    /// Part slots slerped between their solved neighbours.
    pub slerp_filled: usize,
    /// Keyframes where the torso leaned toward the hands' targets (dependent movement).
    pub torso_leans: usize,
}

impl PostureSolver {
    /// A solver for bodies of `skel`, its joints looked up once.
    pub fn new(skel: &Skeleton) -> PostureSolver {
        let arm = |side| Some((ArmChain::new(skel, side)?, HandRig::new(skel, side)?));
        let side_joints = |side: Side| -> Vec<JointId> {
            (0..skel.len())
                .filter(|&j| {
                    skel.names()[j].starts_with(side.prefix())
                        && !skel.names()[j].contains("eyeball")
                })
                .collect()
        };
        let neck = super::head::neck(skel);
        let torso = super::torso::torso_shares(skel);
        let eyes = Side::BOTH.map(|s| skel.joint_on(s, "eyeball_joint"));
        let clavicles = Side::BOTH.map(|s| skel.joint_on(s, "sternoclavicular"));
        let legs = Legs::new(skel);
        let mut posed = Pose::rest(skel);
        let zero = Quat::from_euler(EulerRot::XYZ, 0.0, 0.0, 0.0);
        super::head::set_head(skel, &mut posed, &neck, zero);
        super::torso::set_torso(skel, &mut posed, &torso, zero);
        let neutral = [&neck, &torso].map(|joints| {
            let mut held = Held::default();
            held.keep(Vec3::ZERO, joints, &posed.local);
            held
        });
        PostureSolver {
            arms: [arm(Side::Left), arm(Side::Right)],
            part_joints: [
                side_joints(Side::Left),
                side_joints(Side::Right),
                neck.iter().map(|n| n.0).collect(),
                torso.iter().map(|n| n.0).collect(),
                eyes.iter().flatten().copied().collect(),
                clavicles.iter().flatten().copied().collect(),
                legs.joints().collect(),
            ],
            eyes,
            clavicles,
            neck,
            torso,
            sector_box: SectorBox::new(skel),
            lean: Lean::new(skel),
            legs,
            neutral,
        }
    }

    /// The rest posture as a full-body pose: what the body holds while nothing moves it.
    pub fn rest_pose(&self, skel: &Skeleton, lexicon: &Lexicon, rest: &RestPosture) -> Pose {
        self.rest_pose_in(skel, &Shapes::new(lexicon), rest, &mut Scratch::new(skel))
    }

    /// [`PostureSolver::rest_pose`] with `scratch`.
    fn rest_pose_in(
        &self,
        skel: &Skeleton,
        shapes: &Shapes,
        rest: &RestPosture,
        scratch: &mut Scratch,
    ) -> Pose {
        let mut pose = Pose::rest(skel);
        for side in Side::BOTH {
            self.rest_arm(
                side,
                shapes,
                &mut pose,
                &mut scratch.hands[side as usize][0],
            );
        }
        if rest.is_neutral() {
            return pose;
        }
        let frame = KeyFrame {
            time: 0.0,
            parts: BodyPart::ALL.map(|part| {
                let key = rest.get(part);
                Some(Slot {
                    fill: Fill::Key(key.value.clone()),
                    expressivity: key.expressivity_of(Expressivity::default()),
                })
            }),
            path_only: false,
        };
        let every = [BodyPart::Head, BodyPart::Gaze].map(|p| frame.parts[p.index()].as_ref());
        let mut out = KeyPostures::default();
        self.frame(
            skel,
            shapes,
            &frame,
            every,
            &[None, None],
            &mut pose,
            scratch,
            &mut out,
        );
        out.keys.pop().map_or(pose, |(_, p)| p)
    }

    /// Solves every keyframe from the rest posture `rest` (what parts without keys hold);
    /// parts a lazy gathering deferred are slerped afterwards. Arms with a trajectory
    /// (indexed by [`Side`]) are solved onto it at the keyframe's time, whatever their
    /// slot holds.
    pub fn solve(
        &self,
        skel: &Skeleton,
        lexicon: &Lexicon,
        gathered: &Gathered,
        paths: &[Option<WristTrajectory>; 2],
        rest: &RestPosture,
    ) -> KeyPostures {
        let mut out = KeyPostures {
            keys: Vec::with_capacity(gathered.frames.len()),
            ..KeyPostures::default()
        };
        let mut scratch = Scratch::new(skel);
        let shapes = Shapes::new(lexicon);
        let mut pose = self.rest_pose_in(skel, &shapes, rest, &mut scratch);
        let [heads, gazes] = EVERY_FRAME.map(|part| every_frame(gathered, part));
        for (k, frame) in gathered.frames.iter().enumerate() {
            let every = [heads[k].as_deref(), gazes[k].as_deref()];
            self.frame(
                skel,
                &shapes,
                frame,
                every,
                paths,
                &mut pose,
                &mut scratch,
                &mut out,
            );
        }
        fill_deferred(&self.part_joints, gathered, &mut out);
        out
    }

    /// Solves one keyframe on `pose` (which keeps the parts it does not set) and pushes
    /// its posture; `every` holds the head and gaze slots of [`EVERY_FRAME`]; `scratch`
    /// is what it reuses from the keyframes before.
    #[allow(clippy::too_many_arguments)]
    fn frame(
        &self,
        skel: &Skeleton,
        shapes: &Shapes,
        frame: &KeyFrame,
        every: [Option<&Slot>; 2],
        paths: &[Option<WristTrajectory>; 2],
        pose: &mut Pose,
        scratch: &mut Scratch,
        out: &mut KeyPostures,
    ) {
        let [head, gaze] = every;
        let head_rot = head.and_then(|h| rotation_of(&h.fill)).map(from_xyz);
        for part in SOLVE_ORDER.into_iter().filter(|p| !is_arm(*p)) {
            let slot = match part {
                BodyPart::Head => head,
                BodyPart::Gaze => gaze,
                _ => frame.parts[part.index()].as_ref(),
            };
            if let Some(slot) = slot {
                match part {
                    BodyPart::Gaze => {
                        self.gaze(skel, &slot.fill, head_rot.unwrap_or(Quat::IDENTITY), pose)
                    }
                    _ => self.apply(skel, part, slot, pose, scratch),
                }
            }
        }
        // Arm targets, carried by the torso the behaviours set; then the torso leans
        // toward targets out of reach (earlier with power), on a working copy so that
        // a lean never accumulates from one keyframe to the next. `frames` holds the
        // world frames of `pose` as the behaviours set it (and of `work` until a lean);
        // `work` as it leaned has its own, so that neither pose's frames are found anew
        // at every keyframe.
        let mut frames = &mut scratch.frames;
        frames.clear();
        let mut work = pose.clone();
        // Per side with an arm slot: the slot and its wrist target (`None`: at rest).
        let mut arms: [Option<(&Slot, Option<Vec3>)>; 2] = [None, None];
        let mut carried = None;
        for side in Side::BOTH {
            if let Some(slot) = &frame.parts[BodyPart::arm(side).index()] {
                let path = paths[side as usize].as_ref().map(|p| p.at(frame.time));
                let target = self.arm_target(skel, side, slot, path, pose, frames, &mut carried);
                arms[side as usize] = Some((slot, target));
            }
        }
        let mut reaching = [(Side::Left, Vec3::ZERO); 2];
        let mut reach_count = 0;
        for (side, arm) in Side::BOTH.into_iter().zip(&arms) {
            if let Some((_, Some(t))) = arm {
                reaching[reach_count] = (side, *t);
                reach_count += 1;
            }
        }
        let reaching = &reaching[..reach_count];
        if let Some(strongest) = arms
            .iter()
            .flatten()
            .map(|a| a.0.expressivity)
            .max_by(|a, b| a.pwr.total_cmp(&b.pwr))
            .filter(|_| !reaching.is_empty())
        {
            let leaned = self.lean.as_ref().is_some_and(|lean| {
                lean.toward(skel, &mut work, frames, reaching, &ik_params(&strongest))
            });
            out.torso_leans += usize::from(leaned);
            if leaned {
                scratch.leaned.clear();
                frames = &mut scratch.leaned;
            }
        }
        let torso = carried.map(|(rot, _, _)| rot).unwrap_or(Quat::IDENTITY);
        // Each reaching arm's base on the torso as it leaned, found before any arm is
        // solved (a solve moves its own chain only: the bases stay where they are).
        let reaches = Side::BOTH.map(|side| {
            let target = arms[side as usize]?.1?;
            let (chain, _) = self.arms[side as usize].as_ref()?;
            let (rot, pos) = frames.get(skel, &work, chain.base_joint());
            Some((target, ChainBase { rot, pos }))
        });
        for side in Side::BOTH {
            let Some((slot, _)) = arms[side as usize] else {
                continue;
            };
            let reach = reaches[side as usize];
            let kept = &mut scratch.hands[side as usize];
            self.arm(skel, shapes, side, slot, reach, torso, &mut work, kept, out);
            if let Some((chain, _)) = &self.arms[side as usize] {
                for j in self.part_joints[BodyPart::arm(side).index()]
                    .iter()
                    .copied()
                    .chain(chain.joints())
                {
                    pose.local[j] = work.local[j];
                }
            }
        }
        out.keys.push((frame.time, work));
    }

    /// Poses a non-arm part analytically (the gaze: [`PostureSolver::gaze`]); the head
    /// and torso take the joint rotations they last took if their rotation repeats.
    fn apply(
        &self,
        skel: &Skeleton,
        part: BodyPart,
        slot: &Slot,
        pose: &mut Pose,
        scratch: &mut Scratch,
    ) {
        let Some(rot) = rotation_of(&slot.fill) else {
            return;
        };
        let q = || from_xyz(rot);
        match part {
            BodyPart::Head => {
                if !self.neutral[0].restore(rot, &self.neck, &mut pose.local)
                    && !scratch.head.restore(rot, &self.neck, &mut pose.local)
                {
                    super::head::set_head(skel, pose, &self.neck, q());
                    scratch.head.keep(rot, &self.neck, &pose.local);
                }
            }
            BodyPart::Torso => {
                if !self.neutral[1].restore(rot, &self.torso, &mut pose.local)
                    && !scratch.torso.restore(rot, &self.torso, &mut pose.local)
                {
                    super::torso::set_torso(skel, pose, &self.torso, q());
                    scratch.torso.keep(rot, &self.torso, &pose.local);
                }
            }
            BodyPart::Shoulders => {
                // Elevation lifts each clavicle about the forward axis (the arm IK, where
                // it runs on that arm, re-solves the clavicle from there).
                for (side, j) in Side::BOTH.into_iter().zip(self.clavicles) {
                    let Some(j) = j else { continue };
                    let angle = if side == Side::Left { rot.x } else { rot.y };
                    let q = Quat::from_rotation_z(side.sign() * angle);
                    pose.local[j] = skel.limits()[j].clamp(q);
                }
            }
            BodyPart::Legs => self.legs.set(skel, pose, rot),
            BodyPart::LeftArm | BodyPart::RightArm | BodyPart::Gaze => {}
        }
    }

    /// Aims the eyes (and, as far as the influence allows, head, shoulders and waist) at
    /// the point along the gaze direction, relative to the pelvis, at the gaze's
    /// distance; the head turns on top of `head`, the head part's own rotation.
    fn gaze(&self, skel: &Skeleton, fill: &Fill, head: Quat, pose: &mut Pose) {
        let Some(PartValue::Gaze(dir, influence)) = value_of(fill) else {
            return;
        };
        if dir.z <= 0.0 {
            // Neutral: the eyes rest in the head; the head is left to its own behaviour.
            for &j in self.eyes.iter().flatten() {
                pose.local[j] = Quat::IDENTITY;
            }
            return;
        }
        let eyes: Vec<Vec3> = {
            let world = pose.world_positions(skel);
            self.eyes.iter().flatten().map(|&j| world[j]).collect()
        };
        if eyes.is_empty() {
            return;
        }
        let centre = eyes.iter().sum::<Vec3>() / eyes.len() as f32;
        let pelvis = skel.joint("vl5").and_then(|j| skel.parent(j)).unwrap_or(0);
        let (pelvis_rot, _) = joint_world(skel, &pose.local, pose.root, pelvis);
        let (pitch, yaw) = (dir.x, dir.y);
        let ahead = Vec3::new(
            pitch.cos() * yaw.sin(),
            -pitch.sin(),
            pitch.cos() * yaw.cos(),
        );
        super::gaze::gaze(
            skel,
            pose,
            centre + pelvis_rot * ahead * dir.z,
            influence,
            head,
        );
    }

    fn rest_arm(&self, side: Side, shapes: &Shapes, pose: &mut Pose, kept: &mut KeptShape) {
        let Some((chain, hand)) = &self.arms[side as usize] else {
            return;
        };
        for j in chain.joints() {
            pose.local[j] = Quat::IDENTITY;
        }
        if let Some(shape) = shapes.rest {
            hand.apply_shape_kept(shape, pose, kept);
        }
    }

    /// Where an arm's wrist must go (carried by the torso of `pose`, whose world
    /// `frames` these are and whose sector box factors `carried` keeps for the other
    /// arm); `None` at rest.
    #[allow(clippy::too_many_arguments)]
    fn arm_target(
        &self,
        skel: &Skeleton,
        side: Side,
        slot: &Slot,
        path: Option<Vec3>,
        pose: &Pose,
        frames: &mut WorldFrames,
        carried: &mut Option<(Quat, f32, Vec3)>,
    ) -> Option<Vec3> {
        let (_, hand) = self.arms[side as usize].as_ref()?;
        let (a, b, s) = arm_slot(slot)?;
        let targets = (hand_of(a), hand_of(b));
        if targets == (None, None) {
            return None;
        }
        // Planned positions are in the rest pose's sector box, rest wrists too.
        let wrist = |t: Option<&crate::targeting::HandTarget>| {
            t.map_or_else(|| skel.rest_positions()[hand.wrist], |h| h.wrist)
        };
        let planned = path.unwrap_or_else(|| wrist(targets.0).lerp(wrist(targets.1), s));
        Some(match &self.sector_box {
            Some(b) => b.carry_by(
                *carried.get_or_insert_with(|| b.factors_by(|j| frames.get(skel, pose, j))),
                planned,
            ),
            None => planned,
        })
    }

    /// Solves one arm onto its `reach` (the wrist target and the chain's base frame in
    /// `pose`; `None`: at rest) and shapes and turns its hand; `torso` is the rotation
    /// the torso carries planned targets (and pointing directions) by.
    #[allow(clippy::too_many_arguments)]
    fn arm(
        &self,
        skel: &Skeleton,
        shapes: &Shapes,
        side: Side,
        slot: &Slot,
        reach: Option<(Vec3, ChainBase)>,
        torso: Quat,
        pose: &mut Pose,
        kept: &mut [KeptShape; 2],
        out: &mut KeyPostures,
    ) {
        let Some((chain, hand)) = &self.arms[side as usize] else {
            return;
        };
        let Some((a, b, s)) = arm_slot(slot) else {
            return;
        };
        let targets = (hand_of(a), hand_of(b));
        let Some((target, base)) = reach else {
            self.rest_arm(side, shapes, pose, &mut kept[0]);
            return;
        };
        let result = chain.solve_on(&base, pose, target, &ik_params(&slot.expressivity));
        out.ik_solves += 1;
        if !result.reached {
            out.unreached += 1;
        }
        let sa = shapes.of(targets.0);
        // A keyed slot's two targets are one: its shape is looked up once.
        let sb = match targets {
            (Some(a), Some(b)) if std::ptr::eq(a, b) => sa,
            _ => shapes.of(targets.1),
        };
        if let (Some(sa), Some(sb)) = (sa, sb) {
            hand.apply_shape_kept(&lerp_shape(sa, sb, s), pose, &mut kept[1]);
        }
        // The palm turns with the nearer key's orientation.
        if let Some(h) = if s < 0.5 {
            targets.0.or(targets.1)
        } else {
            targets.1.or(targets.0)
        } {
            // The arm's solve changed nothing above its base: FK from there.
            let from = (chain.base_joint(), base.rot, base.pos);
            let elbow = joint_world_from(skel, pose, from, hand.elbow);
            match h.aim {
                Some(aim) => hand.orient_along(skel, elbow, torso * aim, h.palm, pose),
                None => hand.orient(skel, elbow, h.palm, h.fingers, pose),
            }
        }
    }
}

fn is_arm(part: BodyPart) -> bool {
    matches!(part, BodyPart::LeftArm | BodyPart::RightArm)
}

#[cfg(test)]
mod tests {
    use super::super::head::set_head;
    use super::super::torso::set_torso;
    use super::*;

    /// What the solver keeps for the head's and the torso's zero rotation is what posing
    /// them at it gives, to the bit, whatever they held before; only those bits restore it.
    #[test]
    fn neutral_head_and_torso_are_the_zero_rotation_posed() {
        let skel = Skeleton::default_body();
        let solver = PostureSolver::new(&skel);
        let mut turned = Pose::rest(&skel);
        set_head(&skel, &mut turned, &solver.neck, Quat::from_rotation_y(0.7));
        set_torso(
            &skel,
            &mut turned,
            &solver.torso,
            Quat::from_rotation_x(0.3),
        );
        let zero = Quat::from_euler(EulerRot::XYZ, 0.0, 0.0, 0.0);
        let mut posed = turned.clone();
        set_head(&skel, &mut posed, &solver.neck, zero);
        set_torso(&skel, &mut posed, &solver.torso, zero);
        let mut restored = turned.clone();
        let [head, torso] = &solver.neutral;
        assert!(head.restore(Vec3::ZERO, &solver.neck, &mut restored.local));
        assert!(torso.restore(Vec3::ZERO, &solver.torso, &mut restored.local));
        let bits = |p: &Pose| {
            p.local
                .iter()
                .map(|q| q.to_array().map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&restored), bits(&posed));
        assert_ne!(bits(&restored), bits(&turned));
        let negative_zero = Vec3::new(-0.0, 0.0, 0.0);
        assert!(!head.restore(negative_zero, &solver.neck, &mut restored.local));
    }
}
