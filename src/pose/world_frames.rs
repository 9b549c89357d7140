//! World frames of one pose's joints, each found once: a key posture asks for the same
//! spine frames several times (the sector box, the lean's shoulders, both arms' bases),
//! and each walk from the root is some thirty levels to an arm. Frames found for an
//! earlier pose are kept where the joint and every joint above it still hold the same
//! rotations: keyframes mostly move the arms, not the spine they hang from.

use glam::{Quat, Vec3};

use crate::body::{JointId, Pose, Skeleton};

/// World rotation and position of the joints of one pose, each found on first request by
/// walking up to the nearest joint found before and composing back down, with
/// [`crate::body::fk::joint_world`]'s arithmetic: the same frames to the bit. Cleared
/// whenever the pose changes above the joints asked for next (in constant time: a frame
/// counts as checked only if stamped since the last clear); a frame found before the
/// clear is reused, unchanged, where its joint's local rotation (the root's position too)
/// is bit for bit the one it was found from and its parent's frame is not newer than it.
#[derive(Debug, Clone)]
pub(crate) struct WorldFrames {
    joints: Vec<Known>,
    found: u64,
    now: u32,
    /// Scratch (one place per joint): the joints below the nearest known one, from the
    /// asked joint up.
    walk: Vec<JointId>,
}

/// What [`WorldFrames`] knows of one joint, side by side: a walk reads them together.
#[derive(Debug, Clone, Copy)]
struct Known {
    frame: (Quat, Vec3),
    /// The local rotation the frame was found from.
    used: Quat,
    /// When the frame was found (a count of frames found; 0: never).
    made: u64,
    /// The clear the frame was checked after (`now`: known).
    stamp: u32,
}

impl WorldFrames {
    /// Frames for a skeleton of `joints` joints, none known.
    pub(crate) fn new(joints: usize) -> WorldFrames {
        let unknown = Known {
            frame: (Quat::IDENTITY, Vec3::ZERO),
            used: Quat::IDENTITY,
            made: 0,
            stamp: 0,
        };
        WorldFrames {
            joints: vec![unknown; joints],
            found: 0,
            now: 1,
            walk: vec![0; joints],
        }
    }

    /// Marks every frame to be checked again (the pose changed).
    pub(crate) fn clear(&mut self) {
        if self.now == u32::MAX {
            self.joints.iter_mut().for_each(|k| k.stamp = 0);
            self.now = 0;
        }
        self.now += 1;
    }

    /// The world rotation and position of joint `j` in `pose` (the pose these frames
    /// were checked against since they were last cleared).
    pub(crate) fn get(&mut self, skel: &Skeleton, pose: &Pose, j: JointId) -> (Quat, Vec3) {
        let now = self.now;
        let known = &mut self.joints[..];
        if known[j].stamp == now {
            return known[j].frame;
        }
        // Up to the nearest joint known since the clear (a tree has no path longer than
        // its joints: the walk fits its scratch).
        let mut depth = 0;
        let mut k = j;
        let mut above = loop {
            self.walk[depth] = k;
            depth += 1;
            match skel.parent(k) {
                None => break None,
                Some(p) if known[p].stamp == now => break Some(p),
                Some(p) => k = p,
            }
        };
        for &k in self.walk[..depth].iter().rev() {
            let local = pose.local[k];
            let frame = match above {
                None => Some((pose.local[0], pose.root))
                    .filter(|root| known[k].made == 0 || bits(*root) != bits(known[k].frame)),
                // Kept if found after its parent's frame, from this rotation.
                Some(p) if known[k].made > known[p].made && same(known[k].used, local) => None,
                Some(p) => {
                    let (r, t) = known[p].frame;
                    Some((r * local, t + r * skel.offsets()[k]))
                }
            };
            let known = &mut known[k];
            if let Some(frame) = frame {
                self.found += 1;
                known.made = self.found;
                known.frame = frame;
                known.used = local;
            }
            known.stamp = now;
            above = Some(k);
        }
        known[j].frame
    }
}

/// The bits of a frame.
fn bits((r, t): (Quat, Vec3)) -> [u32; 7] {
    let (r, t) = (r.to_array(), t.to_array());
    [r[0], r[1], r[2], r[3], t[0], t[1], t[2]].map(f32::to_bits)
}

/// Whether two rotations are the same to the bit.
fn same(a: Quat, b: Quat) -> bool {
    a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::fk::joint_world;

    #[test]
    fn frames_are_joint_world_to_the_bit_and_clear_forgets_them() {
        let skel = Skeleton::default_body();
        let mut pose = Pose::rest(&skel);
        for (j, q) in pose.local.iter_mut().enumerate() {
            *q = Quat::from_euler(glam::EulerRot::XYZ, 0.01 * j as f32, -0.02, 0.015);
        }
        pose.root = Vec3::new(0.1, 0.9, -0.2);
        let bits = |(r, t): (Quat, Vec3)| {
            (
                r.to_array().map(f32::to_bits),
                t.to_array().map(f32::to_bits),
            )
        };
        let mut frames = WorldFrames::new(skel.len());
        // In an order that reuses frames found for other joints.
        let names = [
            "l_wrist",
            "vt1",
            "r_shoulder",
            "l_index3",
            "skullbase",
            "vl5",
        ];
        for n in names {
            let j = skel.joint(n).unwrap();
            let want = joint_world(&skel, &pose.local, pose.root, j);
            assert_eq!(bits(frames.get(&skel, &pose, j)), bits(want), "{n}");
        }
        let vt1 = skel.joint("vt1").unwrap();
        pose.local[skel.joint("vl5").unwrap()] = Quat::from_rotation_y(0.4);
        frames.clear();
        let want = joint_world(&skel, &pose.local, pose.root, vt1);
        assert_eq!(bits(frames.get(&skel, &pose, vt1)), bits(want));
        // A clear forgets even when the stamps wrap around.
        frames.now = u32::MAX;
        frames.joints.iter_mut().for_each(|k| k.stamp = u32::MAX);
        pose.local[vt1] = Quat::from_rotation_x(0.3);
        frames.clear();
        let wrist = skel.joint("l_wrist").unwrap();
        let want = joint_world(&skel, &pose.local, pose.root, wrist);
        assert_eq!(bits(frames.get(&skel, &pose, wrist)), bits(want));
    }

    /// Across clears, with joints turned, turned back and the root moved between them,
    /// every frame asked for is `joint_world`'s to the bit, and kept frames are reused.
    #[test]
    fn frames_kept_across_clears_match_joint_world_to_the_bit() {
        let skel = Skeleton::default_body();
        let n = skel.len();
        let mut next = crate::lanes::signed_noise(0x00f0_a3e5_u32);
        let mut pose = Pose::rest(&skel);
        let turns: Vec<Quat> = (0..8)
            .map(|_| Quat::from_xyzw(next(), next(), next(), 1.0 + next()).normalize())
            .collect();
        let bits = |(r, t): (Quat, Vec3)| bits((r, t));
        let wrist = skel.joint("l_wrist").unwrap();
        let mut frames = WorldFrames::new(n);
        let mut fresh_found = 0;
        for round in 0..300 {
            // Turn a joint (often one turned before, or back to rest), or move the root.
            let pick = |v: f32| ((v + 1.0) * 0.5 * n as f32) as usize % n;
            match round % 4 {
                0 => pose.root = Vec3::new(next(), 1.0 + next(), next()),
                1 => pose.local[pick(next())] = Quat::IDENTITY,
                _ => pose.local[pick(next())] = turns[pick(next()) % turns.len()],
            }
            frames.clear();
            let before = frames.found;
            let mut fresh = WorldFrames::new(n);
            for _ in 0..4 {
                let j = if next() > 0.5 { wrist } else { pick(next()) };
                let want = joint_world(&skel, &pose.local, pose.root, j);
                assert_eq!(
                    bits(frames.get(&skel, &pose, j)),
                    bits(want),
                    "round {round}"
                );
                assert_eq!(
                    bits(fresh.get(&skel, &pose, j)),
                    bits(want),
                    "round {round}"
                );
            }
            // A moved root moves every frame: all are found again.
            if round % 4 == 0 {
                assert_eq!(frames.found - before, fresh.found, "round {round}");
            }
            fresh_found += fresh.found;
        }
        // Elsewhere most frames are kept.
        assert!(
            frames.found * 2 < fresh_found,
            "{} {fresh_found}",
            frames.found
        );
    }
}
