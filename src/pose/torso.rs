//! The torso: analytic torso behaviours spread over the vertebrae, the dependent lean toward
//! hand targets out of the arms' reach (pipeline.md section 5), and the full-body key
//! posture solve (torso lean, then both arms on the new torso).

use glam::{Quat, Vec3};

use super::world_frames::WorldFrames;
use crate::body::fk::joint_world_from;
use crate::body::Pose;
use crate::body::{JointId, Side, Skeleton};
use crate::ik::{ArmChain, ArmSolve, IkParams};

/// Share of an analytic torso behaviour per vertebra *(Greta)*.
pub(crate) const TORSO_SHARES: [(&str, f32); 4] =
    [("vl5", 0.3), ("vl3", 0.3), ("vt12", 0.2), ("vt7", 0.2)];
/// Share of the dependent lean per vertebra *(Greta: a quarter each)*.
pub(crate) const LEAN_SHARES: [(&str, f32); 4] =
    [("vl5", 0.25), ("vt12", 0.25), ("vt5", 0.25), ("vt2", 0.25)];
/// Torso behaviour range per direction (radians, about each axis).
pub(crate) const TORSO_RANGE: f32 = 45.0 * std::f32::consts::PI / 180.0;
/// Openness raises the lean by this fraction at 1 (paper 3.5: a bigger torso rotation
/// releases the arms' tension).
pub(crate) const OPENNESS_LEAN: f32 = 0.15;
/// At Power 1 the torso starts helping when the target is this fraction of the arm's
/// reach closer than the reach (Power ≤ 0: only beyond the reach).
pub(crate) const POWER_LEAN_ONSET: f32 = 0.3;

/// Sets the local rotations of `shares` (joint, fraction; parents first, rest frames
/// aligned) so that together they turn by `rotation`, each within its own limits; what a
/// joint cannot take passes to the next one. Returns the rotation achieved.
pub(crate) fn distribute(
    skel: &Skeleton,
    local: &mut [Quat],
    shares: &[(JointId, f32)],
    rotation: Quat,
) -> Quat {
    let mut achieved = Quat::IDENTITY;
    let mut wanted_so_far = 0.0;
    for (k, &(j, share)) in shares.iter().enumerate() {
        wanted_so_far += share;
        let goal = if k + 1 == shares.len() {
            rotation
        } else {
            Quat::IDENTITY.slerp(rotation, wanted_so_far)
        };
        let step = skel.limits()[j].clamp((achieved.inverse() * goal).normalize());
        local[j] = step;
        achieved = (achieved * step).normalize();
    }
    achieved
}

/// Clamps each component of `q`'s rotation vector (axis × angle) to ±`range`: unlike Euler
/// angles this stays meaningful for turns past 90°.
pub(crate) fn clamp_range(q: Quat, range: Vec3) -> Quat {
    Quat::from_scaled_axis(q.to_scaled_axis().clamp(-range, range))
}

/// The joints named in `shares` that the skeleton has, with their shares.
fn resolve(skel: &Skeleton, shares: &[(&str, f32)]) -> Vec<(JointId, f32)> {
    shares
        .iter()
        .filter_map(|&(n, s)| Some((skel.joint(n)?, s)))
        .collect()
}

/// The vertebrae of [`TORSO_SHARES`] that the skeleton has, with their shares.
pub(crate) fn torso_shares(skel: &Skeleton) -> Vec<(JointId, f32)> {
    resolve(skel, &TORSO_SHARES)
}

/// Analytic torso behaviour: the torso turned by `rotation` (relative to the pelvis,
/// clamped to [`TORSO_RANGE`] per axis), spread over `shares` (from [`torso_shares`],
/// looked up once per skeleton).
pub(crate) fn set_torso(
    skel: &Skeleton,
    pose: &mut Pose,
    shares: &[(JointId, f32)],
    rotation: Quat,
) -> Quat {
    distribute(
        skel,
        &mut pose.local,
        shares,
        clamp_range(rotation, Vec3::splat(TORSO_RANGE)),
    )
}

/// The joints that a lean moves (for reports).
pub fn spine_joints(skel: &Skeleton) -> Vec<JointId> {
    resolve(skel, &LEAN_SHARES)
        .into_iter()
        .map(|(j, _)| j)
        .collect()
}

/// Leans/turns the torso toward hand targets out of the arms' reach; returns whether it moved
/// ([`Lean::toward`] with the joints looked up now).
///
/// For each target T at distance d from its shoulder S beyond the onset (the arm's reach,
/// earlier with Power), the excess `(T − S)·(1 − L/d)` asks the shoulder to move. The
/// torso turns about the vertical by the yaw that best moves the shoulders along their
/// excess (the horizontal pointer: toward the targets' side), and tilts at vl5 so that vt1
/// travels by the mean remaining excess (the vertical lean, from the vl5 → vt1 geometry,
/// measured at the reaching shoulders);
/// Openness scales the whole up. The rotation is spread over [`LEAN_SHARES`] on top of the
/// torso's own behaviour, within the vertebrae's limits.
pub(crate) fn lean_toward(
    skel: &Skeleton,
    pose: &mut Pose,
    targets: &[(Side, Vec3)],
    params: &IkParams,
) -> bool {
    Lean::new(skel).is_some_and(|lean| {
        let mut frames = WorldFrames::new(skel.len());
        lean.toward(skel, pose, &mut frames, targets, params)
    })
}

/// The joints a lean reads and moves, looked up once per skeleton (a key posture solve
/// leans at every key).
#[derive(Debug, Clone)]
pub(crate) struct Lean {
    vl5: JointId,
    /// Per side ([`Side`] order): the shoulder and the arm's reach at rest.
    arms: [Option<(JointId, f32)>; 2],
    shares: Vec<(JointId, f32)>,
}

impl Lean {
    /// `None` for a skeleton without vl5.
    pub(crate) fn new(skel: &Skeleton) -> Option<Lean> {
        Some(Lean {
            vl5: skel.joint("vl5")?,
            arms: Side::BOTH
                .map(|side| Some((skel.joint_on(side, "shoulder")?, skel.arm_length(side)?))),
            shares: resolve(skel, &LEAN_SHARES),
        })
    }

    /// [`lean_toward`], with `frames` the world frames of `pose` (cleared if it leans).
    pub(crate) fn toward(
        &self,
        skel: &Skeleton,
        pose: &mut Pose,
        frames: &mut WorldFrames,
        targets: &[(Side, Vec3)],
        params: &IkParams,
    ) -> bool {
        let params = params.sanitized();
        let vl5 = self.vl5;
        let onset = 1.0 - POWER_LEAN_ONSET * params.power.max(0.0);
        let pelvis = skel.parent(vl5).unwrap_or(0);
        let (pelvis_rot, _) = frames.get(skel, pose, pelvis);
        let (_, vl5_at) = frames.get(skel, pose, vl5);
        let mut at = |j| frames.get(skel, pose, j).1;
        let up = pelvis_rot * Vec3::Y;
        let flat = |v: Vec3| v - v.dot(up) * up;
        // Per reaching hand: its shoulder (from vl5) and the excess asked of it.
        let mut asks = [(Vec3::ZERO, Vec3::ZERO); 2];
        let mut needing = 0;
        for &(side, target) in targets.iter().filter(|(_, t)| t.is_finite()).take(2) {
            let Some((sh, reach)) = self.arms[side as usize] else {
                continue;
            };
            let sh_at = at(sh);
            let to = target - sh_at;
            let d = to.length();
            if d > onset * reach {
                asks[needing] = (sh_at - vl5_at, to * (1.0 - onset * reach / d));
                needing += 1;
            }
        }
        if needing == 0 {
            return false;
        }
        let asks = &asks[..needing];
        // Horizontal pointer: the yaw about vl5 that best moves the shoulders along their
        // excess (least squares); two hands reaching to one side turn the torso toward them.
        let (torque, inertia) = asks.iter().fold((0.0, 0.0), |(t, i), (r, e)| {
            (
                t + flat(*r).cross(flat(*e)).dot(up),
                i + flat(*r).length_squared(),
            )
        });
        let yaw = (torque / inertia.max(1e-6))
            .atan()
            .clamp(-TORSO_RANGE, TORSO_RANGE);
        let turn = Quat::from_axis_angle(up, yaw);
        // Vertical lean: tilt at vl5 so that the reaching shoulders' centre moves by what the
        // turn left of the excess (with both hands reaching it sits near vt1).
        let rest_of = asks
            .iter()
            .map(|(r, e)| *e - (turn * *r - *r))
            .sum::<Vec3>()
            / needing as f32;
        let spine = asks.iter().map(|(r, _)| *r).sum::<Vec3>() / needing as f32;
        let tilt = Quat::from_rotation_arc(
            spine.normalize(),
            (spine + rest_of).normalize_or(spine.normalize()),
        );
        let (axis, angle) = (tilt * turn).normalize().to_axis_angle();
        let lean = Quat::from_axis_angle(axis, angle * (1.0 + OPENNESS_LEAN * params.openness));
        spread_world(skel, pose, &self.shares, lean);
        frames.clear();
        true
    }
}

/// Composes a world-frame rotation `rotation` onto the joints of `shares`, each taking its
/// share (as a fractional rotation in its own frame), clamped to its limits.
fn spread_world(skel: &Skeleton, pose: &mut Pose, shares: &[(JointId, f32)], rotation: Quat) {
    // Shares run down the spine: each parent frame is walked from the last one.
    let mut known = (0, pose.local[0], pose.root);
    for &(j, share) in shares {
        let parent = skel.parent(j).unwrap_or(0);
        let (parent_rot, parent_pos) = joint_world_from(skel, pose, known, parent);
        known = (parent, parent_rot, parent_pos);
        let part = Quat::IDENTITY.slerp(rotation, share);
        // A world rotation R applied at joint j: local ← P⁻¹·R·P·local.
        let local = (parent_rot.inverse() * part * parent_rot * pose.local[j]).normalize();
        pose.local[j] = skel.limits()[j].clamp(local).normalize();
    }
}

/// What a full-body key posture solve did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodySolve {
    /// The left arm's solve, if it had a target.
    pub left: Option<ArmSolve>,
    /// The right arm's solve, if it had a target.
    pub right: Option<ArmSolve>,
    /// The torso leaned toward targets out of the arms' reach.
    pub torso_moved: bool,
}

impl BodySolve {
    /// The solve of the arm on `side`.
    pub fn arm(&self, side: Side) -> Option<ArmSolve> {
        match side {
            Side::Left => self.left,
            Side::Right => self.right,
        }
    }
}

/// The key-posture IK pass: the torso leans toward hand targets out of reach, then each
/// arm with a target is solved on the new torso (warm-started from `pose`).
pub fn solve_body(
    skel: &Skeleton,
    pose: &mut Pose,
    left: Option<Vec3>,
    right: Option<Vec3>,
    params: &IkParams,
) -> BodySolve {
    let targets: Vec<(Side, Vec3)> = [(Side::Left, left), (Side::Right, right)]
        .into_iter()
        .filter_map(|(s, t)| Some((s, t?)))
        .collect();
    let torso_moved = lean_toward(skel, pose, &targets, params);
    let mut out = BodySolve {
        torso_moved,
        ..BodySolve::default()
    };
    for &(side, target) in &targets {
        let solve = ArmChain::new(skel, side).map(|c| c.solve(skel, pose, target, params));
        match side {
            Side::Left => out.left = solve,
            Side::Right => out.right = solve,
        }
    }
    out
}
