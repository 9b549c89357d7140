//! Gaze: the eyes aim at a target, and a far target also turns the head, then the
//! shoulders, then the waist, then the whole body, as far as the gaze's `influence` allows
//! (pipeline.md section 5: the same dependent movement as the torso lean).
//!
//! The target's yaw and pitch from the eyes, in the pelvis frame, are dealt out distal
//! first ([`Shares::deal`]): the eyes take up to their comfortable range, each allowed
//! segment after them up to its capacity, and whatever is left goes back to the eyes up
//! to their limits. The head's share turns the head on top of what the head's own
//! behaviour holds; the eyeballs are then aimed exactly (within their limits).

use glam::{Quat, Vec2, Vec3};

use crate::body::fk::joint_world;
use crate::body::{JointId, Pose, Skeleton};
use crate::pose::head::{neck, set_head};
use crate::pose::torso::distribute;
use crate::targeting::Influence;

const DEG: f32 = std::f32::consts::PI / 180.0;

/// Comfortable eye range (yaw, pitch) taken before any segment turns.
pub(crate) const EYE_COMFORT: Vec2 = Vec2::new(15.0 * DEG, 10.0 * DEG);
/// (yaw, pitch) capacity of the head, shoulders (upper thoracic) and waist (lumbar).
pub(crate) const HEAD_CAPACITY: Vec2 = Vec2::new(80.0 * DEG, 45.0 * DEG);
pub(crate) const SHOULDER_CAPACITY: Vec2 = Vec2::new(30.0 * DEG, 10.0 * DEG);
pub(crate) const WAIST_CAPACITY: Vec2 = Vec2::new(30.0 * DEG, 10.0 * DEG);

const SHOULDER_JOINTS: [&str; 6] = ["vt6", "vt5", "vt4", "vt3", "vt2", "vt1"];
const WAIST_JOINTS: [&str; 5] = ["vl5", "vl4", "vl3", "vl2", "vl1"];
const EYES: [&str; 2] = ["l_eyeball_joint", "r_eyeball_joint"];

/// What a gaze solve achieved.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct GazeSolve {
    /// Largest angle between an eye's line of sight (+Z) and its direction to the target.
    pub residual: f32,
}

/// A gaze direction (yaw + left, pitch + up, radians) dealt out over the body, distal
/// first: what the head, shoulders, waist and whole body turn by (the eyes take the rest).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Shares {
    pub(crate) head: Vec2,
    pub(crate) shoulders: Vec2,
    pub(crate) waist: Vec2,
    pub(crate) body: Vec2,
}

impl Shares {
    /// Deals `wanted` out as far as `influence` lets the body take part.
    pub(crate) fn deal(wanted: Vec2, influence: Influence) -> Shares {
        let mut left = wanted;
        let mut take = |cap: Vec2, allowed: bool| {
            if !allowed {
                return Vec2::ZERO;
            }
            let t = left.clamp(-cap, cap);
            left -= t;
            t
        };
        take(EYE_COMFORT, true);
        Shares {
            head: take(HEAD_CAPACITY, influence >= Influence::Head),
            shoulders: take(SHOULDER_CAPACITY, influence >= Influence::Shoulder),
            waist: take(WAIST_CAPACITY, influence >= Influence::Waist),
            body: take(
                Vec2::new(std::f32::consts::PI, 0.0),
                influence >= Influence::Whole,
            ),
        }
    }
}

/// (yaw + left, pitch + up) of a direction.
pub(crate) fn yaw_pitch(dir: Vec3) -> Vec2 {
    Vec2::new(dir.x.atan2(dir.z), dir.y.atan2(dir.x.hypot(dir.z)))
}

fn equal_shares(skel: &Skeleton, names: &[&str]) -> Vec<(JointId, f32)> {
    let ids: Vec<JointId> = names.iter().filter_map(|n| skel.joint(n)).collect();
    let share = 1.0 / ids.len().max(1) as f32;
    ids.into_iter().map(|j| (j, share)).collect()
}

/// A turn by (yaw, pitch): yaw about +Y (toward the character's left), then pitch (up =
/// −X).
pub(crate) fn turn(angles: Vec2) -> Quat {
    Quat::from_rotation_y(angles.x) * Quat::from_rotation_x(-angles.y)
}

/// Turns eyes (and, per `influence`, head, shoulders, waist, body) toward `target`. The
/// head turns by its share on top of `head`, the rotation the head's own behaviour holds
/// (relative to vt1). Segments beyond the influence are left as they are; so is
/// everything for a non-finite target.
pub(crate) fn gaze(
    skel: &Skeleton,
    pose: &mut Pose,
    target: Vec3,
    influence: Influence,
    head: Quat,
) -> GazeSolve {
    let eyes: Vec<JointId> = EYES.iter().filter_map(|n| skel.joint(n)).collect();
    if !target.is_finite() || eyes.is_empty() {
        return GazeSolve {
            residual: f32::INFINITY,
        };
    }
    let world = pose.world_positions(skel);
    let centre = eyes.iter().map(|&j| world[j]).sum::<Vec3>() / eyes.len() as f32;
    let pelvis = skel.joint("vl5").and_then(|j| skel.parent(j)).unwrap_or(0);
    let (pelvis_rot, _) = joint_world(skel, &pose.local, pose.root, pelvis);
    let dir = (pelvis_rot.inverse() * (target - centre)).normalize_or(Vec3::Z);
    let shares = Shares::deal(yaw_pitch(dir), influence);
    if influence >= Influence::Whole {
        pose.local[0] = (Quat::from_rotation_y(shares.body.x) * pose.local[0]).normalize();
    }
    if influence >= Influence::Waist {
        distribute(
            skel,
            &mut pose.local,
            &equal_shares(skel, &WAIST_JOINTS),
            turn(shares.waist),
        );
    }
    if influence >= Influence::Shoulder {
        distribute(
            skel,
            &mut pose.local,
            &equal_shares(skel, &SHOULDER_JOINTS),
            turn(shares.shoulders),
        );
    }
    if influence >= Influence::Head {
        set_head(skel, pose, &neck(skel), turn(shares.head) * head);
    }
    // The eyes take the rest exactly, within their limits.
    let mut residual: f32 = 0.0;
    for &eye in &eyes {
        let parent = skel.parent(eye).unwrap_or(0);
        let (parent_rot, _) = joint_world(skel, &pose.local, pose.root, parent);
        let (_, eye_pos) = joint_world(skel, &pose.local, pose.root, eye);
        let local_dir = (parent_rot.inverse() * (target - eye_pos)).normalize_or(Vec3::Z);
        let aim = skel.limits()[eye].clamp(Quat::from_rotation_arc(Vec3::Z, local_dir));
        pose.local[eye] = aim.normalize();
        residual = residual.max((aim * Vec3::Z).angle_between(local_dir));
    }
    GazeSolve { residual }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn yaw_of(skel: &Skeleton, pose: &Pose, joint: &str) -> f32 {
        let (r, _) = joint_world(skel, &pose.local, pose.root, skel.joint(joint).unwrap());
        let f = r * Vec3::Z;
        f.x.atan2(f.z)
    }

    #[test]
    fn far_targets_turn_head_then_shoulders_then_waist() {
        let skel = Skeleton::default_body();
        let eye_height = skel.rest_positions()[skel.joint("l_eyeball_joint").unwrap()].y;
        let near = Vec3::new(0.3, eye_height, 2.0); // ~8.5° left: the eyes alone
        let far = Vec3::new(1.0, eye_height, -3.0); // ~160° left
        let mut pose = Pose::rest(&skel);
        let g = gaze(&skel, &mut pose, near, Influence::Whole, Quat::IDENTITY);
        assert!(g.residual < 1e-3);
        assert!(
            yaw_of(&skel, &pose, "skullbase").abs() < 1e-4,
            "near: the head stays"
        );
        let mut pose = Pose::rest(&skel);
        let g = gaze(&skel, &mut pose, far, Influence::Waist, Quat::IDENTITY);
        assert!(g.residual < 0.02, "{}", g.residual);
        let (head, chest, waist) = (
            yaw_of(&skel, &pose, "skullbase"),
            yaw_of(&skel, &pose, "vt1"),
            yaw_of(&skel, &pose, "vl1"),
        );
        assert!(
            head > chest && chest > waist && waist > 0.1,
            "{head} {chest} {waist}"
        );
        // Influence EYES leaves the body alone.
        let mut pose = Pose::rest(&skel);
        gaze(&skel, &mut pose, far, Influence::Eyes, Quat::IDENTITY);
        assert!(yaw_of(&skel, &pose, "skullbase").abs() < 1e-6);
    }
}
