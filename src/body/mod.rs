//! The body every stage poses: the H-ANIM skeleton ([`Skeleton`]), a full-body posture
//! ([`Pose`]) and forward kinematics ([`fk`]). Above the lane maths, below every stage.

pub mod fk;
mod greta;
mod pose;
mod ron_file;
mod skeleton;

pub use greta::from_greta_xml;
pub use pose::Pose;
pub use skeleton::{
    JointId, JointLimits, JointRecord, Side, Skeleton, SkeletonError, Stature, MAX_JOINTS,
    NO_PARENT,
};
