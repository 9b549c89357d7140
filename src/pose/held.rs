//! A part held still from one keyframe to the next: keyframes hold the head and torso
//! at one rotation before their first key and after their last, and the rotations an
//! analytic part spreads over its joints depend on its rotation alone (the skeleton's
//! limits and shares being fixed), so a repeated rotation reuses them.

use glam::{Quat, Vec3};

use crate::body::JointId;

/// The last rotation an analytic part was posed with and the local rotations its
/// joints took.
#[derive(Debug, Clone, Default)]
pub(crate) struct Held {
    /// The rotation's bits (`None`: nothing kept).
    rot: Option<[u32; 3]>,
    local: Vec<Quat>,
}

impl Held {
    /// Writes the rotations kept for `rot` onto `joints` (those it was kept for) in
    /// `local`; `false`, writing nothing, if `rot` is not the one kept.
    pub(crate) fn restore(&self, rot: Vec3, joints: &[(JointId, f32)], local: &mut [Quat]) -> bool {
        if self.rot != Some(bits(rot)) {
            return false;
        }
        for (&(j, _), &q) in joints.iter().zip(&self.local) {
            local[j] = q;
        }
        true
    }

    /// Keeps the rotations of `joints` in `local` as what `rot` gives.
    pub(crate) fn keep(&mut self, rot: Vec3, joints: &[(JointId, f32)], local: &[Quat]) {
        self.rot = Some(bits(rot));
        self.local.clear();
        self.local.extend(joints.iter().map(|&(j, _)| local[j]));
    }
}

fn bits(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{Pose, Skeleton};
    use crate::pose::head::{neck, set_head};

    #[test]
    fn a_kept_rotation_restores_its_joints_to_the_bit_and_only_it() {
        let skel = Skeleton::default_body();
        let neck = neck(&skel);
        let rot = Vec3::new(0.3, -0.5, 0.1);
        let q = |r: Vec3| Quat::from_euler(glam::EulerRot::XYZ, r.x, r.y, r.z);
        let mut posed = Pose::rest(&skel);
        set_head(&skel, &mut posed, &neck, q(rot));
        let mut held = Held::default();
        let mut pose = Pose::rest(&skel);
        assert!(!held.restore(rot, &neck, &mut pose.local));
        held.keep(rot, &neck, &posed.local);
        // Another rotation restores nothing.
        assert!(!held.restore(Vec3::new(0.3, -0.5, 0.2), &neck, &mut pose.local));
        assert_eq!(pose.local, Pose::rest(&skel).local);
        // Whatever the neck held (a gaze turned it), the kept rotation's joints return.
        set_head(&skel, &mut pose, &neck, q(Vec3::new(-0.4, 0.9, 0.0)));
        assert!(held.restore(rot, &neck, &mut pose.local));
        let to_bits = |p: &Pose| {
            p.local
                .iter()
                .map(|q| q.to_array().map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(to_bits(&pose), to_bits(&posed));
    }
}
