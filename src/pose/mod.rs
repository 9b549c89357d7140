//! Posture generation (paper section 3.4): the key postures of the gathered keyframes,
//! from forward kinematics of the gesture phase descriptions, then inverse kinematics
//! where targets require it (torso lean, head, gaze, arms); and the per-frame look-at
//! pass that keeps a gaze on a target that moves ([`LookAt`]).

mod deferred;
pub(crate) mod gaze;
pub(crate) mod head;
mod held;
mod ik_report;
pub(crate) mod keypose;
pub(crate) mod legs;
mod look_at;
mod shapes;
mod slots;
pub(crate) mod torso;
mod world_frames;

pub use ik_report::{solve_report, IkError, IkReport};
pub use keypose::{KeyPostures, PostureSolver};
pub use look_at::LookAt;
pub use torso::{solve_body, spine_joints, BodySolve};
