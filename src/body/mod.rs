//! The body every stage poses: the H-ANIM skeleton ([`Skeleton`]), a full-body posture
//! ([`Pose`]) and forward kinematics ([`fk`]). Above the lane maths, below every stage.

mod euler;
pub mod fk;
mod greta;
mod pose;
mod ron_file;
mod skeleton;

pub(crate) use euler::{from_xyz, to_xyz};
pub use greta::from_greta_xml;
pub use pose::Pose;
pub use skeleton::{
    JointId, JointLimits, JointRecord, Side, Skeleton, SkeletonError, Stature, BAP_COUNT, MAX_BONE,
    MAX_JOINTS, MAX_ROOT_OFFSET, NO_PARENT,
};
