//! A worker's sampling context: the buffers it poses packs in.

use glam::Vec3;

use super::reach::{ReachRig, POOLED};
use crate::ik::ArmBatch;
use crate::lanes::{QuatLanes, Vec3Lanes, LANES};

/// The buffers one worker poses packs in (as ozz-animation's sampling job context): needed
/// only while a pack is posed, so one set per worker replaces one per pack and stays in
/// that core's cache. An engine makes one per worker slot when it is built, sized for its
/// skeleton and rig, so that no frame allocates them.
#[derive(Debug, Clone)]
pub(super) struct SamplingContext {
    /// A pose's buffers for each pack posed at once ([`run_pooled`](super::kernel::run_pooled) poses [`POOLED`]).
    poses: [PoseContext; POOLED],
    /// World positions of an interpolating pack's sample ahead (FK for its reach pass).
    pos: Vec<Vec3Lanes>,
    /// A pack's output on its way to a streamed one ([`crate::lanes::stream_agent_major`]).
    stage: Vec<Vec3>,
    /// The reach pass's solver pack (`None` without a rig).
    arms: Option<ArmBatch>,
}

/// One pose's buffers in a [`SamplingContext`].
#[derive(Debug, Clone)]
struct PoseContext {
    /// World rotations of the pack being posed (FK).
    rot: Vec<QuatLanes>,
    /// The pose of a pack that does not keep it (`Kept` in `kernel.rs`).
    local: Vec<QuatLanes>,
    world: Vec<Vec3Lanes>,
}

impl PoseContext {
    fn new(joints: usize) -> PoseContext {
        PoseContext {
            rot: vec![QuatLanes::IDENTITY; joints],
            local: vec![QuatLanes::IDENTITY; joints],
            world: vec![Vec3Lanes::ZERO; joints],
        }
    }

    fn buffers(&mut self) -> PoseBuffers<'_> {
        PoseBuffers {
            rot: &mut self.rot,
            local: &mut self.local,
            world: &mut self.world,
        }
    }
}

impl SamplingContext {
    /// Buffers for packs of a `joints`-joint skeleton and its reach rig.
    pub(super) fn new(joints: usize, rig: Option<&ReachRig>) -> SamplingContext {
        SamplingContext {
            poses: std::array::from_fn(|_| PoseContext::new(joints)),
            pos: vec![Vec3Lanes::ZERO; joints],
            stage: Vec::with_capacity(LANES * joints),
            arms: rig.map(ReachRig::solver),
        }
    }

    /// The buffers, borrowed for one pack.
    pub(super) fn buffers(&mut self) -> Buffers<'_> {
        let pose = &mut self.poses[0];
        Buffers {
            rot: &mut pose.rot,
            pos: &mut self.pos,
            local: &mut pose.local,
            world: &mut pose.world,
            stage: &mut self.stage,
            arms: self.arms.as_mut(),
        }
    }

    /// The buffers, borrowed for [`POOLED`] packs posed at once.
    pub(super) fn pooled_buffers(&mut self) -> PooledBuffers<'_> {
        PooledBuffers {
            poses: self.poses.each_mut().map(PoseContext::buffers),
            stage: &mut self.stage,
            arms: self.arms.as_mut(),
        }
    }
}

/// A [`SamplingContext`]'s buffers, borrowed for one pack.
pub(super) struct Buffers<'s> {
    pub(super) rot: &'s mut [QuatLanes],
    pub(super) pos: &'s mut [Vec3Lanes],
    pub(super) local: &'s mut [QuatLanes],
    pub(super) world: &'s mut [Vec3Lanes],
    pub(super) stage: &'s mut Vec<Vec3>,
    pub(super) arms: Option<&'s mut ArmBatch>,
}

/// One pose's buffers, borrowed.
pub(super) struct PoseBuffers<'s> {
    pub(super) rot: &'s mut [QuatLanes],
    pub(super) local: &'s mut [QuatLanes],
    pub(super) world: &'s mut [Vec3Lanes],
}

/// A [`SamplingContext`]'s buffers, borrowed for [`POOLED`] packs.
pub(super) struct PooledBuffers<'s> {
    pub(super) poses: [PoseBuffers<'s>; POOLED],
    pub(super) stage: &'s mut Vec<Vec3>,
    pub(super) arms: Option<&'s mut ArmBatch>,
}
