//! Recorded frames of one agent: what exporters read.

use glam::{Quat, Vec3};

use super::{AgentId, Engine};

/// Frames of one agent at a fixed rate, stored frame-major and sized up front.
///
/// Made only by [`Recording::with_capacity`] or [`Recording::from_frames`], both checked,
/// and grown a whole frame at a time by [`Recording::capture`]: the rate is finite and
/// positive, a frame has at least one joint, and both buffers hold whole frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    fps: f32,
    joints: usize,
    local: Vec<Quat>,
    world: Vec<Vec3>,
}

/// Why a [`Recording`] cannot be made from the given numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordingError {
    /// The rate is not finite and positive.
    #[error("fps must be finite and > 0, got {0}")]
    Fps(f32),
    /// A frame of no joints.
    #[error("a recording needs at least one joint per frame")]
    NoJoints,
    /// The buffers do not hold the same whole number of frames.
    #[error(
        "{local} rotations and {world} positions are not the same number of {joints}-joint frames"
    )]
    Lengths {
        /// Joints per frame.
        joints: usize,
        /// Local rotations given.
        local: usize,
        /// World positions given.
        world: usize,
    },
    /// A rotation or position with a NaN or infinite component.
    #[error("frame {frame}, joint {joint}: rotation and position must be finite")]
    NotFinite {
        /// The frame of the first such value.
        frame: usize,
        /// Its joint.
        joint: usize,
    },
}

impl Recording {
    /// An empty recording at `fps` of `joints` joints, with room for `frames` frames.
    pub fn with_capacity(
        fps: f32,
        joints: usize,
        frames: usize,
    ) -> Result<Recording, RecordingError> {
        check_shape(fps, joints)?;
        Ok(Recording {
            fps,
            joints,
            local: Vec::with_capacity(frames * joints),
            world: Vec::with_capacity(frames * joints),
        })
    }

    /// A recording of given frames: `local[f * joints + j]` and `world[f * joints + j]` are
    /// joint `j`'s local rotation and world position at frame `f`; all finite.
    pub fn from_frames(
        fps: f32,
        joints: usize,
        local: Vec<Quat>,
        world: Vec<Vec3>,
    ) -> Result<Recording, RecordingError> {
        check_shape(fps, joints)?;
        if local.len() != world.len() || local.len() % joints != 0 {
            return Err(RecordingError::Lengths {
                joints,
                local: local.len(),
                world: world.len(),
            });
        }
        if let Some(i) = (0..local.len()).find(|&i| !(local[i].is_finite() && world[i].is_finite()))
        {
            return Err(RecordingError::NotFinite {
                frame: i / joints,
                joint: i % joints,
            });
        }
        Ok(Recording {
            fps,
            joints,
            local,
            world,
        })
    }

    /// An empty recording of the same rate and joints, with room for as many frames.
    pub(crate) fn empty_like(&self) -> Recording {
        Recording {
            fps: self.fps,
            joints: self.joints,
            local: Vec::with_capacity(self.local.len()),
            world: Vec::with_capacity(self.world.len()),
        }
    }

    /// Frames per second.
    pub fn fps(&self) -> f32 {
        self.fps
    }

    /// Joints per frame.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.local.len() / self.joints
    }

    /// Time of frame `f`, seconds.
    pub fn time(&self, f: usize) -> f32 {
        f as f32 / self.fps
    }

    /// Local rotations of frame `f`.
    pub fn local_at(&self, f: usize) -> &[Quat] {
        &self.local[f * self.joints..(f + 1) * self.joints]
    }

    /// World positions of frame `f`.
    pub fn world_at(&self, f: usize) -> &[Vec3] {
        &self.world[f * self.joints..(f + 1) * self.joints]
    }

    /// Appends one frame (each slice [`Recording::joints`] long).
    pub(crate) fn push_frame(&mut self, local: &[Quat], world: &[Vec3]) {
        assert!(local.len() == self.joints && world.len() == self.joints);
        self.local.extend_from_slice(local);
        self.world.extend_from_slice(world);
    }

    /// Appends the engine's current pose of `agent` (no allocation within capacity).
    pub fn capture(&mut self, engine: &Engine, agent: AgentId) {
        let start = self.local.len();
        self.local.resize(start + self.joints, Quat::IDENTITY);
        self.world.resize(start + self.joints, Vec3::ZERO);
        engine.read_pose(agent, &mut self.local[start..], &mut self.world[start..]);
    }
}

fn check_shape(fps: f32, joints: usize) -> Result<(), RecordingError> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(RecordingError::Fps(fps));
    }
    if joints == 0 {
        return Err(RecordingError::NoJoints);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_frames_takes_whole_finite_frames_at_a_positive_rate() {
        let (q, p) = (Quat::IDENTITY, Vec3::X);
        let r = Recording::from_frames(25.0, 2, vec![q; 6], vec![p; 6]).unwrap();
        assert_eq!((r.fps(), r.joints(), r.frames()), (25.0, 2, 3));
        assert_eq!(r.world_at(2), [p, p]);
        assert!((r.time(2) - 0.08).abs() < 1e-6);

        let make = |fps, joints, n: usize, m: usize| {
            Recording::from_frames(fps, joints, vec![q; n], vec![p; m]).unwrap_err()
        };
        for fps in [0.0, -25.0, f32::NAN, f32::INFINITY] {
            assert!(
                matches!(make(fps, 2, 4, 4), RecordingError::Fps(_)),
                "{fps}"
            );
        }
        assert_eq!(make(25.0, 0, 0, 0), RecordingError::NoJoints);
        assert!(matches!(
            make(25.0, 2, 4, 2),
            RecordingError::Lengths { .. }
        ));
        assert!(matches!(
            make(25.0, 2, 3, 3),
            RecordingError::Lengths { .. }
        ));
        let mut world = vec![p; 4];
        world[3].y = f32::NAN;
        let e = Recording::from_frames(25.0, 2, vec![q; 4], world).unwrap_err();
        assert_eq!(e, RecordingError::NotFinite { frame: 1, joint: 1 });
        assert!(matches!(
            Recording::with_capacity(f32::NAN, 2, 10),
            Err(RecordingError::Fps(_))
        ));
        assert_eq!(
            Recording::with_capacity(25.0, 0, 10),
            Err(RecordingError::NoJoints)
        );
    }
}
