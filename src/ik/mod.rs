//! Arm inverse kinematics: the constrained mass-spring solver of pipeline.md section 5.1,
//! the machinery that posture generation, expressivity and the engine's reach pass share.
//!
//! The chain is sternoclavicular → acromioclavicular → shoulder → elbow → wrist (H-ANIM).
//! A solve has three stages, each in its own file:
//!
//! 1. `mass_spring`: particles at the acromioclavicular joint and the shoulder (masses from
//!    the skeleton, scaled by Power) relax by damped Verlet under bone springs, a holding
//!    spring per particle toward its rest place (stiffness ∝ mass, so heavy proximal
//!    particles move less), and the arm's reach spring toward the target. This is the
//!    energy distribution: it decides how much of the reach the shoulder girdle takes.
//! 2. `joint_limits`: the clavicle rotations are rebuilt from the particles (shortest arc from
//!    the rest bone), clamped to the skeleton's limits, and the shoulder placed by FK.
//! 3. `swivel`: an exact shoulder/elbow closure from that shoulder to the target. The
//!    elbow lies on Tolani's swivel circle at the angle given by Openness, carried over the
//!    sphere of arm directions by a transport that is continuous everywhere the arm can
//!    point (so nothing flips when the arm straightens: the hinge axis comes from the swivel,
//!    not from the bent elbow). When the shoulder's limits reject that swivel the excess goes
//!    to the swivel angle, searched outward from the preferred one.
//!
//! Out of reach, the closure leaves the arm straight on the shoulder → target line (pointing).
//! [`ArmBatch`] runs all three stages for a pack of arms at once in struct-of-arrays lanes; the
//! scalar [`ArmChain::solve`] is the reference it is tested against.

mod batch;
mod chain;
mod joint_limits;
mod lanes_chain;
mod limit_lanes;
mod mass_spring;
mod swivel;

use glam::Quat;

pub use batch::ArmBatch;
pub(crate) use batch::{ArmLaneParams, ArmLayouts};
pub use chain::{ArmChain, ChainBase};

/// Expressivity and budget for one arm solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkParams {
    /// Openness in [0, 1] (paper section 3.5): swivels the elbow away from the body.
    pub openness: f32,
    /// Power in [−1, 1]: higher lightens the proximal particles so more of the reach flows
    /// into the shoulder girdle (pipeline.md 6.3).
    pub power: f32,
    /// Verlet iterations allowed for the particle relaxation.
    pub max_iterations: u32,
    /// The relaxation stops once no particle moves more than this per step (metres).
    pub tolerance: f32,
    /// World orientation wanted for the wrist joint, if any.
    pub wrist_orientation: Option<Quat>,
}

impl Default for IkParams {
    fn default() -> Self {
        Self {
            openness: 0.3,
            power: 0.0,
            max_iterations: 32,
            tolerance: 1e-5,
            wrist_orientation: None,
        }
    }
}

impl IkParams {
    /// The parameters with non-finite values replaced by defaults and ranges clamped, so
    /// that bad input never reaches the arithmetic.
    pub fn sanitized(&self) -> IkParams {
        let d = IkParams::default();
        let finite_or = |v: f32, dflt: f32| if v.is_finite() { v } else { dflt };
        IkParams {
            openness: finite_or(self.openness, d.openness).clamp(0.0, 1.0),
            power: finite_or(self.power, d.power).clamp(-1.0, 1.0),
            max_iterations: self.max_iterations,
            tolerance: finite_or(self.tolerance, d.tolerance).max(0.0),
            wrist_orientation: self
                .wrist_orientation
                .filter(|q| q.is_finite() && q.length_squared() > 1e-12)
                .map(Quat::normalize),
        }
    }
}

/// How much of the per-frame IK solution an arm on a wrist path takes at `t`, against
/// its slerped key posture: 0 at the path's ends, rising over its first segment
/// (`first`, the key times around it) and falling over its last (`last`) with a
/// smoothstep. The key postures at a path's ends are the arm at or toward rest, not
/// solved with the path's openness: the fades keep the elbow from jumping there.
pub(crate) fn path_weight(t: f32, first: (f32, f32), last: (f32, f32)) -> f32 {
    let rise = |from: f32, to: f32, t: f32| {
        if to > from {
            let x = ((t - from) / (to - from)).clamp(0.0, 1.0);
            x * x * (3.0 - 2.0 * x)
        } else {
            1.0
        }
    };
    rise(first.0, first.1, t).min(rise(-last.1, -last.0, -t))
}

impl IkParams {
    /// The parameters a fraction `s` of the way from `self` to `next`: openness and power
    /// linearly (the elbow swivels and the girdle's give changes smoothly between
    /// keys), the rest `next`'s.
    pub fn toward(&self, next: &IkParams, s: f32) -> IkParams {
        let lerp = |a: f32, b: f32| a + (b - a) * s;
        IkParams {
            openness: lerp(self.openness, next.openness),
            power: lerp(self.power, next.power),
            ..*next
        }
    }
}

/// What a solve achieved.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ArmSolve {
    /// The wrist is within [`REACHED_TOLERANCE`] of the target.
    pub reached: bool,
    /// Distance from the wrist (FK of the returned rotations) to the target, metres;
    /// infinite when the input was rejected.
    pub error: f32,
    /// Relaxation iterations run.
    pub iterations: u32,
    /// A joint limit bound the solution (the posture is the nearest one within limits).
    pub limited: bool,
    /// The target or the base frame was not finite: the pose was left untouched.
    pub invalid_input: bool,
}

impl ArmSolve {
    /// The result for a rejected input.
    pub const INVALID: ArmSolve = ArmSolve {
        reached: false,
        error: f32::INFINITY,
        iterations: 0,
        limited: false,
        invalid_input: true,
    };
}

/// Wrist-to-target distance under which a target counts as reached (metres).
pub const REACHED_TOLERANCE: f32 = 1e-3;
