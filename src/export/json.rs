//! JSON frames (interface.md): world positions and local rotations per frame, for scripts
//! and tests.

use std::io::{self, Write};

use serde::Serialize;

use crate::body::{Skeleton, NO_PARENT};
use crate::engine::Recording;
use crate::voice::Viseme;

#[derive(Serialize)]
struct Frame {
    t: f32,
    world: Vec<[f32; 3]>,
    local: Vec<[f32; 4]>,
}

#[derive(Serialize)]
struct Document<'a, F: Serialize> {
    fps: f32,
    joints: &'a [String],
    parents: Vec<i32>,
    frames: Vec<Frame>,
    feedback: &'a F,
    visemes: &'a [Viseme],
}

/// Writes `rec` with the run's `feedback` (any serialisable list) and the speech's mouth
/// track (`visemes`, on the same timeline; empty without a synthesizing voice).
pub fn write(
    out: &mut impl Write,
    skel: &Skeleton,
    rec: &Recording,
    feedback: &impl Serialize,
    visemes: &[Viseme],
) -> io::Result<()> {
    let doc = Document {
        fps: rec.fps(),
        joints: skel.names(),
        parents: skel
            .parents()
            .iter()
            .map(|&p| if p == NO_PARENT { -1 } else { i32::from(p) })
            .collect(),
        frames: (0..rec.frames())
            .map(|f| Frame {
                t: rec.time(f),
                world: rec.world_at(f).iter().map(|v| v.to_array()).collect(),
                local: rec.local_at(f).iter().map(|q| q.to_array()).collect(),
            })
            .collect(),
        feedback,
        visemes,
    };
    serde_json::to_writer(&mut *out, &doc).map_err(io::Error::other)?;
    writeln!(out)
}
