//! Forward kinematics (local-to-model), the scalar reference: one pass parents-first.

use glam::{Quat, Vec3};

use super::Pose;
use crate::body::{JointId, Skeleton};

/// World rotation and position of every joint from local rotations and the root position.
///
/// The root's world rotation is its local rotation; every other joint sits at its rest
/// offset rotated by its parent's world rotation.
pub fn local_to_world(
    skel: &Skeleton,
    local: &[Quat],
    root: Vec3,
    world_rot: &mut [Quat],
    world_pos: &mut [Vec3],
) {
    debug_assert!(local.len() == skel.len() && world_rot.len() == skel.len());
    debug_assert!(world_pos.len() == skel.len());
    world_rot[0] = local[0];
    world_pos[0] = root;
    for j in 1..skel.len() {
        let p = skel.parents()[j] as usize;
        world_rot[j] = world_rot[p] * local[j];
        world_pos[j] = world_pos[p] + world_rot[p] * skel.offsets()[j];
    }
}

/// World rotation and position of joint `j` alone, walking up its ancestors.
pub fn joint_world(skel: &Skeleton, local: &[Quat], root: Vec3, j: usize) -> (Quat, Vec3) {
    walk_up(skel, local, root, (0, local[0], root), j)
}

/// [`joint_world`] in `pose`, walking up only as far as `from`: a joint, with its world
/// rotation and position known, that is usually an ancestor of `j`. The levels below it
/// are the same arithmetic, so the result is [`joint_world`]'s to the bit, without the
/// walk from the root (about 30 levels to a hand); past the root (`from` was no
/// ancestor) it is the whole walk.
pub(crate) fn joint_world_from(
    skel: &Skeleton,
    pose: &Pose,
    from: (JointId, Quat, Vec3),
    j: JointId,
) -> (Quat, Vec3) {
    walk_up(skel, &pose.local, pose.root, from, j)
}

/// The walk of both: up from `j` to `from` (or the root), composing on the way back.
fn walk_up(
    skel: &Skeleton,
    local: &[Quat],
    root: Vec3,
    from: (JointId, Quat, Vec3),
    j: JointId,
) -> (Quat, Vec3) {
    if j == from.0 {
        return (from.1, from.2);
    }
    match skel.parent(j) {
        None => (local[0], root),
        Some(p) => {
            let (r, t) = walk_up(skel, local, root, from, p);
            (r * local[j], t + r * skel.offsets()[j])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::Pose;
    use crate::body::Skeleton;
    use std::f32::consts::FRAC_PI_2;

    #[test]
    fn elbow_flexion_moves_the_wrist_forward_by_the_forearm_length() {
        let skel = Skeleton::default_body();
        let mut pose = Pose::rest(&skel);
        let elbow = skel.joint("l_elbow").unwrap();
        let wrist = skel.joint("l_wrist").unwrap();
        let forearm = skel.offsets()[wrist].length();
        // Flexion is negative X: the forearm swings from hanging (−Y) to forward (+Z).
        pose.local[elbow] = Quat::from_rotation_x(-FRAC_PI_2);
        let w = pose.world_positions(&skel);
        let expected = w[elbow] + Vec3::new(skel.offsets()[wrist].x, 0.0, forearm);
        assert!(
            w[wrist].distance(expected) < 1e-5,
            "{:?} vs {expected:?}",
            w[wrist]
        );
    }

    #[test]
    fn hand_computed_shoulder_abduction() {
        let skel = Skeleton::default_body();
        let mut pose = Pose::rest(&skel);
        let sh = skel.joint("l_shoulder").unwrap();
        let el = skel.joint("l_elbow").unwrap();
        let upper = skel.offsets()[el].length();
        // Abduction (+Z on the left) raises the arm sideways to horizontal: elbow at +X.
        pose.local[sh] = Quat::from_rotation_z(FRAC_PI_2);
        let w = pose.world_positions(&skel);
        assert!(w[el].distance(w[sh] + Vec3::X * upper) < 1e-5);
        // Root translation carries everything.
        pose.root += Vec3::new(1.0, 0.0, 2.0);
        let moved = pose.world_positions(&skel);
        assert!(moved[el].distance(w[el] + Vec3::new(1.0, 0.0, 2.0)) < 1e-5);
    }

    #[test]
    fn joint_world_matches_full_pass() {
        let skel = Skeleton::default_body();
        let mut pose = Pose::rest(&skel);
        for (j, q) in pose.local.iter_mut().enumerate() {
            *q = Quat::from_euler(glam::EulerRot::XYZ, 0.01 * j as f32, -0.02, 0.015);
        }
        let w = pose.world_positions(&skel);
        let j = skel.joint("r_index3").unwrap();
        let (_, p) = joint_world(&skel, &pose.local, pose.root, j);
        assert!(p.distance(w[j]) < 1e-5);
    }
}
