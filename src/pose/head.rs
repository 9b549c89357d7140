//! The head: an analytic rotation relative to the torso spread over the cervical joints
//! (pipeline.md section 5), within the head's range and each joint's limits.

use glam::{Quat, Vec3};

use crate::body::Pose;
use crate::body::{JointId, Skeleton};
use crate::pose::torso::{clamp_range, distribute};

/// Share of a head rotation per joint, base of the neck first *(Greta: vc4 and vc7 0.2,
/// vc1–vc3, vc5, vc6 0.1; skullbase the rest)*.
pub(crate) const HEAD_SHARES: [(&str, f32); 8] = [
    ("vc7", 0.2),
    ("vc6", 0.1),
    ("vc5", 0.1),
    ("vc4", 0.2),
    ("vc3", 0.1),
    ("vc2", 0.1),
    ("vc1", 0.1),
    ("skullbase", 0.1),
];

/// Head range about X (sagittal), Y (torsion), Z (roll) *(Greta: 50°, 90°, 60°)*.
pub(crate) const HEAD_RANGE: Vec3 = Vec3::new(
    50.0 * std::f32::consts::PI / 180.0,
    90.0 * std::f32::consts::PI / 180.0,
    60.0 * std::f32::consts::PI / 180.0,
);

/// The cervical joints the skeleton has, with their shares.
pub(crate) fn neck(skel: &Skeleton) -> Vec<(JointId, f32)> {
    HEAD_SHARES
        .iter()
        .filter_map(|&(n, s)| Some((skel.joint(n)?, s)))
        .collect()
}

/// Sets the head to `rotation` relative to the top of the torso (vt1), clamped to
/// [`HEAD_RANGE`], over the cervical joints `neck` (from [`neck`], looked up once per
/// skeleton); returns the rotation achieved within the joints' limits.
pub(crate) fn set_head(
    skel: &Skeleton,
    pose: &mut Pose,
    neck: &[(JointId, f32)],
    rotation: Quat,
) -> Quat {
    set_neck(skel, &mut pose.local, neck, rotation)
}

/// [`set_head`] on a pose's local rotations alone (allocates nothing).
pub(crate) fn set_neck(
    skel: &Skeleton,
    local: &mut [Quat],
    neck: &[(JointId, f32)],
    rotation: Quat,
) -> Quat {
    distribute(skel, local, neck, clamp_range(rotation, HEAD_RANGE))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn head_turn_is_spread_and_reached() {
        let skel = Skeleton::default_body();
        let mut pose = Pose::rest(&skel);
        let want = Quat::from_rotation_y(0.8) * Quat::from_rotation_x(0.3);
        let neck = neck(&skel);
        let got = set_head(&skel, &mut pose, &neck, want);
        assert!(
            got.angle_between(want) < 1e-3,
            "{}",
            got.angle_between(want)
        );
        for &(j, _) in &neck {
            assert!(
                skel.limits()[j].contains(pose.local[j], 1e-4),
                "{}",
                skel.names()[j]
            );
            assert!(pose.local[j].angle_between(Quat::IDENTITY) < 0.3);
        }
        // Past the head's range the rotation is clamped, never exceeded.
        let got = set_head(&skel, &mut pose, &neck, Quat::from_rotation_y(2.5));
        assert!(got.angle_between(Quat::IDENTITY) <= HEAD_RANGE.y + 1e-3);
    }
}
