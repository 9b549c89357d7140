//! What `gestus ik` runs and prints: one arm solved from the rest pose, the torso
//! leaning first when asked to and the target is out of reach.

use glam::Vec3;

use super::torso::{solve_body, spine_joints};
use crate::body::{Pose, Side, Skeleton};
use crate::ik::{ArmChain, ArmSolve, IkParams};

/// Everything `gestus ik --json` prints (interface.md): the solve and the chain's joints.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IkReport {
    /// Whether the wrist got within the solver's tolerance of the target.
    pub reached: bool,
    /// Distance from the wrist to the target, metres.
    pub error: f32,
    /// Relaxation iterations run.
    pub iterations: u32,
    /// World position of every chain joint (and torso joint when it took part), by FK.
    pub joints: std::collections::BTreeMap<String, [f32; 3]>,
    /// Local rotation (x, y, z, w) of the same joints.
    pub rotations: std::collections::BTreeMap<String, [f32; 4]>,
}

/// Solves one arm from the rest pose to `target` (with `torso`, the torso leans first when
/// the target is out of the arm's reach) and reports it as `gestus ik` prints it.
pub fn solve_report(
    skel: &Skeleton,
    side: Side,
    target: Vec3,
    params: &IkParams,
    torso: bool,
) -> Result<IkReport, IkError> {
    let chain = ArmChain::new(skel, side).ok_or(IkError::NoArmChain(side))?;
    if !target.is_finite() {
        return Err(IkError::NonFiniteTarget);
    }
    let mut pose = Pose::rest(skel);
    let mut joints: Vec<usize> = chain.joints().to_vec();
    let solve = if torso {
        let (l, r) = match side {
            Side::Left => (Some(target), None),
            Side::Right => (None, Some(target)),
        };
        let body = solve_body(skel, &mut pose, l, r, params);
        if body.torso_moved {
            joints.extend(spine_joints(skel));
        }
        body.arm(side).unwrap_or(ArmSolve::INVALID)
    } else {
        chain.solve(skel, &mut pose, target, params)
    };
    let world = pose.world_positions(skel);
    joints.sort_unstable();
    Ok(IkReport {
        reached: solve.reached,
        error: solve.error,
        iterations: solve.iterations,
        joints: joints
            .iter()
            .map(|&j| (skel.names()[j].clone(), world[j].to_array()))
            .collect(),
        rotations: joints
            .iter()
            .map(|&j| (skel.names()[j].clone(), pose.local[j].to_array()))
            .collect(),
    })
}

/// Why an IK request could not be run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IkError {
    /// The skeleton lacks the arm.
    #[error("the skeleton has no complete {0:?} arm chain (sternoclavicular to wrist)")]
    NoArmChain(Side),
    /// The target has a NaN or infinite coordinate.
    #[error("the target must be finite")]
    NonFiniteTarget,
}
