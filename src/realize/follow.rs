//! The per-frame IK realisation mode: every output frame, each moving arm is solved onto
//! its wrist trajectory, so the wrist follows the TCB path exactly (within the IK's
//! tolerance) instead of the slerp between key postures, carried by that frame's torso
//! ([`SectorBox`]); over the path's first and last segments the arm fades from and back
//! to its key postures ([`crate::ik::path_weight`]). Everything else (head, torso, hand
//! shapes, the wrist's own rotation) comes from the slerped base frames. The scalar
//! reference of the engine's reach pass ([`crate::engine::reach_track`]).

use glam::{Quat, Vec3};

use crate::body::{fk, Pose, Side, Skeleton};
use crate::engine::Recording;
use crate::ik::ArmChain;
use crate::targeting::{SectorBox, WristTrajectory};

/// What following the paths cost and achieved.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FollowStats {
    /// Arm IK solves run (one per arm per frame on a path).
    pub ik_solves: usize,
    /// Frames where the solver could not reach the path (the arm points at it).
    pub unreached: usize,
    /// Largest wrist-to-path distance over reached frames, metres.
    pub max_error: f32,
}

/// Re-solves the arms of `base` onto `paths` (indexed by [`Side`]) at every frame inside
/// each path's span, warm-started from the slerped pose of that frame.
pub fn follow_paths(
    skel: &Skeleton,
    base: &Recording,
    paths: &[Option<WristTrajectory>; 2],
) -> (Recording, FollowStats) {
    let chains = Side::BOTH.map(|side| ArmChain::new(skel, side));
    let sector_box = SectorBox::new(skel);
    let n = skel.len();
    let mut out = base.empty_like();
    let mut stats = FollowStats::default();
    let mut pose = Pose::rest(skel);
    let (mut rot, mut pos) = (vec![Quat::IDENTITY; n], vec![Vec3::ZERO; n]);
    for f in 0..base.frames() {
        let t = base.time(f);
        pose.local.copy_from_slice(base.local_at(f));
        pose.root = base.world_at(f)[0];
        for (path, chain) in paths.iter().zip(&chains) {
            let (Some(path), Some(chain)) = (path, chain) else {
                continue;
            };
            let (t0, t1) = path.span();
            if t < t0 || t > t1 {
                continue;
            }
            // The wrist's own rotation (palm) is the slerped one, whatever the solver does.
            let joints = chain.joints();
            let slerped = joints.map(|j| pose.local[j]);
            let target = match &sector_box {
                Some(b) => b.carry(skel, &pose, path.at(t)),
                None => path.at(t),
            };
            let r = chain.solve(skel, &mut pose, target, &path.ik_params(t));
            let weight = path.ik_weight(t);
            for (&j, q) in joints.iter().zip(slerped).take(4) {
                pose.local[j] = q.slerp(pose.local[j], weight);
            }
            pose.local[joints[4]] = slerped[4];
            stats.ik_solves += 1;
            if r.reached {
                stats.max_error = stats.max_error.max(r.error);
            } else {
                stats.unreached += 1;
            }
        }
        fk::local_to_world(skel, &pose.local, pose.root, &mut rot, &mut pos);
        out.push_frame(&pose.local, &pos);
    }
    (out, stats)
}
