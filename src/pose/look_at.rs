//! The per-frame look-at pass: a gaze or head that looks at a named target follows it
//! when it moves after the motion was planned (the server's targets, other characters'
//! heads). The planned clip already looks at where the target was ([`Tracking::point`]);
//! this turns the head by the change of its share of the direction (the gaze's share
//! dealt as posture generation deals it, or all of a head direction's), then the eyes by
//! the change of their line to the target, both times the stretch's weight. A target that
//! has not moved changes nothing, so the planned motion stays exact.
//!
//! Re-planning the clip whenever a target moves would cost a whole planning job (targeting,
//! gathering, IK: milliseconds) for a change of two joint groups, and land frames late;
//! this pass costs microseconds per agent and frame (`benches/look_at.rs`), and allocates
//! nothing (`tests/server_no_alloc.rs`).

use glam::{Quat, Vec2, Vec3};

use super::gaze::{turn, yaw_pitch, Shares};
use super::head::{neck, set_neck};
use crate::body::{JointId, Skeleton};
use crate::targeting::{BodyPart, Influence, Tracking};

/// The joints the pass reads and turns, found once per skeleton, and its scratch.
#[derive(Debug, Clone)]
pub struct LookAt {
    /// The root to the skull base, each joint the parent of the next.
    chain: Vec<JointId>,
    /// Index in `chain` of the pelvis (gaze directions are taken in its frame).
    pelvis: usize,
    /// The cervical joints with their shares of a head rotation.
    neck: Vec<(JointId, f32)>,
    eyes: [Option<JointId>; 2],
    /// World rotation and position of each `chain` joint.
    world: Vec<(Quat, Vec3)>,
}

/// Smallest turn worth applying, radians.
const NEGLIGIBLE: f32 = 1e-5;

impl LookAt {
    /// `None` for a skeleton without a skull base.
    pub fn new(skel: &Skeleton) -> Option<LookAt> {
        let skull = skel.joint("skullbase")?;
        let mut chain = vec![skull];
        while let Some(p) = skel.parent(*chain.last()?) {
            chain.push(p);
        }
        chain.reverse();
        let pelvis_joint = skel.joint("vl5").and_then(|j| skel.parent(j)).unwrap_or(0);
        let pelvis = chain.iter().position(|&j| j == pelvis_joint).unwrap_or(0);
        Some(LookAt {
            world: vec![(Quat::IDENTITY, Vec3::ZERO); chain.len()],
            chain,
            pelvis,
            neck: neck(skel),
            eyes: [skel.joint("l_eyeball_joint"), skel.joint("r_eyeball_joint")],
        })
    }

    /// World transforms of the chain for the pose (`local`, `root`).
    fn fk(&mut self, skel: &Skeleton, local: &[Quat], root: Vec3) {
        let mut parent = (Quat::IDENTITY, Vec3::ZERO);
        for (i, &j) in self.chain.iter().enumerate() {
            let (rot, pos) = if i == 0 {
                (local[j], root)
            } else {
                (parent.0 * local[j], parent.1 + parent.0 * skel.offsets()[j])
            };
            self.world[i] = (rot.normalize(), pos);
            parent = self.world[i];
        }
    }

    /// The skull's world rotation and each eye's world position (the skull's for a
    /// missing eye).
    fn eyes_at(&self, skel: &Skeleton) -> (Quat, [Vec3; 2]) {
        let (rot, pos) = self.world[self.world.len() - 1];
        let at = |e: Option<JointId>| e.map_or(pos, |e| pos + rot * skel.offsets()[e]);
        (rot, [at(self.eyes[0]), at(self.eyes[1])])
    }

    /// Turns the pose toward where the target of `track` is now (`now`, in the agent's
    /// frame) from where it was planned, times `weight` (0..=1).
    pub fn apply(
        &mut self,
        skel: &Skeleton,
        local: &mut [Quat],
        root: Vec3,
        track: &Tracking,
        now: Vec3,
        weight: f32,
    ) {
        let weight = weight.clamp(0.0, 1.0);
        if weight <= 0.0 || !now.is_finite() || (now - track.point).length_squared() < 1e-10 {
            return;
        }
        self.fk(skel, local, root);
        let (skull, eyes) = self.eyes_at(skel);
        let centre = (eyes[0] + eyes[1]) / 2.0;
        let pelvis = self.world[self.pelvis].0.inverse();
        let angles = |p: Vec3| yaw_pitch(pelvis * (p - centre).normalize_or(Vec3::Z));
        let (before, after) = (angles(track.point), angles(now));
        let head: Vec2 = match track.part {
            BodyPart::Head => after - before,
            _ if track.influence >= Influence::Head => {
                Shares::deal(after, track.influence).head
                    - Shares::deal(before, track.influence).head
            }
            _ => Vec2::ZERO,
        } * weight;
        if head.length() > NEGLIGIBLE {
            let current = self
                .neck
                .iter()
                .fold(Quat::IDENTITY, |q, &(j, _)| q * local[j]);
            set_neck(skel, local, &self.neck, turn(head) * current);
        }
        if track.part != BodyPart::Gaze {
            return;
        }
        // Each eye turns from its line to where the target was (as the clip aimed it,
        // before the head turned) to its line to where it is (after).
        let planned = eyes.map(|e| (skull.inverse() * (track.point - e)).normalize_or(Vec3::Z));
        self.fk(skel, local, root);
        let (skull, eyes) = self.eyes_at(skel);
        for (k, eye) in self.eyes.iter().enumerate() {
            let Some(eye) = *eye else { continue };
            let wanted = (skull.inverse() * (now - eyes[k])).normalize_or(Vec3::Z);
            let delta = Quat::IDENTITY.slerp(Quat::from_rotation_arc(planned[k], wanted), weight);
            local[eye] = skel.limits()[eye].clamp((delta * local[eye]).normalize());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::fk::joint_world;
    use crate::body::Pose;
    use crate::pose::gaze::gaze;

    fn tracking(part: BodyPart, point: Vec3) -> Tracking {
        Tracking {
            part,
            name: "ball".into(),
            point,
            influence: Influence::Head,
            start: 0.0,
            end: f32::INFINITY,
            weights: (1.0, 1.0),
        }
    }

    /// Largest angle between an eye's line of sight and its line to `p`.
    fn eye_error(skel: &Skeleton, pose: &Pose, p: Vec3) -> f32 {
        ["l_eyeball_joint", "r_eyeball_joint"]
            .iter()
            .map(|n| {
                let (r, at) = joint_world(skel, &pose.local, pose.root, skel.joint(n).unwrap());
                (r * Vec3::Z).angle_between(p - at)
            })
            .fold(0.0, f32::max)
    }

    #[test]
    fn a_moved_target_is_followed_and_an_unmoved_one_changes_nothing() {
        let skel = Skeleton::default_body();
        let mut look = LookAt::new(&skel).unwrap();
        let planned = Vec3::new(0.3, 1.6, 1.5);
        let mut pose = Pose::rest(&skel);
        gaze(&skel, &mut pose, planned, Influence::Head, Quat::IDENTITY);
        let clip = pose.clone();
        let track = tracking(BodyPart::Gaze, planned);
        look.apply(&skel, &mut pose.local, pose.root, &track, planned, 1.0);
        assert_eq!(pose.local, clip.local);
        // The target moves 40° further left: eyes and head follow it.
        let moved = Vec3::new(1.3, 1.5, 1.0);
        look.apply(&skel, &mut pose.local, pose.root, &track, moved, 1.0);
        assert!(
            eye_error(&skel, &pose, moved) < 0.02,
            "{}",
            eye_error(&skel, &pose, moved)
        );
        let yaw = |p: &Pose| {
            let (r, _) = joint_world(&skel, &p.local, p.root, skel.joint("skullbase").unwrap());
            let f = r * Vec3::Z;
            f.x.atan2(f.z)
        };
        assert!(
            yaw(&pose) > yaw(&clip) + 0.3,
            "{} {}",
            yaw(&pose),
            yaw(&clip)
        );
        // Half the weight turns about half as far.
        let mut half = clip.clone();
        look.apply(&skel, &mut half.local, half.root, &track, moved, 0.5);
        let (h, full) = (yaw(&half) - yaw(&clip), yaw(&pose) - yaw(&clip));
        assert!((h / full - 0.5).abs() < 0.1, "{h} {full}");
    }

    #[test]
    fn a_head_direction_follows_with_the_head_alone() {
        let skel = Skeleton::default_body();
        let mut look = LookAt::new(&skel).unwrap();
        let mut pose = Pose::rest(&skel);
        let eyes = pose.local[skel.joint("l_eyeball_joint").unwrap()];
        let track = tracking(BodyPart::Head, Vec3::new(0.0, 1.64, 2.0));
        look.apply(
            &skel,
            &mut pose.local,
            pose.root,
            &track,
            Vec3::new(2.0, 1.64, 2.0),
            1.0,
        );
        let (r, _) = joint_world(
            &skel,
            &pose.local,
            pose.root,
            skel.joint("skullbase").unwrap(),
        );
        let f = r * Vec3::Z;
        assert!((f.x.atan2(f.z) - std::f32::consts::FRAC_PI_4).abs() < 0.05);
        assert_eq!(pose.local[skel.joint("l_eyeball_joint").unwrap()], eyes);
    }
}
