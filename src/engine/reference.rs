//! The scalar reference path: one agent at a time, array-of-structs, exact glam slerp.
//!
//! It is what a straightforward engine does per agent; tests check the SoA engine against
//! it and `benches/sample_fk.rs` measures the SoA engine's speed-up over it.

use std::sync::Arc;

use glam::{Quat, Vec3};

use super::Clip;
use crate::body::fk;
use crate::body::Skeleton;

/// One agent playing a clip on the scalar path.
#[derive(Debug, Clone)]
pub struct ScalarAgent {
    clip: Arc<Clip>,
    cursor: usize,
    time: f32,
    /// Local rotation per joint.
    pub local: Vec<Quat>,
    /// Root position.
    pub root: Vec3,
    /// World rotation per joint (after [`ScalarAgent::step`]).
    pub world_rot: Vec<Quat>,
    /// World position per joint (after [`ScalarAgent::step`]).
    pub world_pos: Vec<Vec3>,
}

impl ScalarAgent {
    /// An agent at the start of `clip`, posed at time 0.
    pub fn new(skel: &Skeleton, clip: Arc<Clip>) -> ScalarAgent {
        let n = skel.len();
        let mut agent = ScalarAgent {
            clip,
            cursor: 0,
            time: 0.0,
            local: vec![Quat::IDENTITY; n],
            root: Vec3::ZERO,
            world_rot: vec![Quat::IDENTITY; n],
            world_pos: vec![Vec3::ZERO; n],
        };
        agent.step(skel, 0.0);
        agent
    }

    /// Goes back to the clip's start once it has ended (as [`super::Engine::loop_clips`]).
    pub fn loop_clip(&mut self) {
        if self.time >= self.clip.duration() {
            self.time = 0.0;
            self.cursor = 0;
        }
    }

    /// Advances by `dt`, samples with exact slerp and runs FK.
    pub fn step(&mut self, skel: &Skeleton, dt: f32) {
        self.time += dt;
        let (alpha, _) = self.clip.advance(&mut self.cursor, self.time);
        let (k0, k1) = (self.cursor, self.clip.next(self.cursor));
        let (a, b) = (self.clip.posture(k0), self.clip.posture(k1));
        for ((out, qa), qb) in self.local.iter_mut().zip(a).zip(b) {
            *out = qa.slerp(qb, alpha);
        }
        self.root = self.clip.root(k0).lerp(self.clip.root(k1), alpha);
        fk::local_to_world(
            skel,
            &self.local,
            self.root,
            &mut self.world_rot,
            &mut self.world_pos,
        );
    }
}
