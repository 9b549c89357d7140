//! MPEG-4 BAP text files (version 2.1), as Greta's players read them (pipeline.md §8).
//!
//! Line 1: `2.1 <name> <fps> <frames>`. Then per frame a mask of [`BAP_COUNT`] `0/1`
//! tokens and a line `<frame> <values…>` holding the masked BAPs in id order. A rotation
//! BAP is an XYZ Euler angle of the joint's local rotation (`R = Rx·Ry·Rz`) in units of
//! 1e-5 rad; the root translation BAPs (181 vertical, 182 lateral, 183 frontal) give the
//! root's displacement from its rest position in millimetres.

use std::io::{self, Write};

use glam::EulerRot;

use crate::engine::Recording;
use crate::skeleton::Skeleton;

/// BAPs of MPEG-4 Body Animation (ids 1..=186).
pub const BAP_COUNT: usize = 186;
/// BAP units per radian.
pub const UNITS_PER_RADIAN: f32 = 1e5;
/// Root translation BAPs: vertical (Y), lateral (X), frontal (Z).
pub const ROOT_TRANSLATION: [u16; 3] = [181, 182, 183];
const UNITS_PER_METRE: f32 = 1e3;

/// Where each BAP's value comes from.
#[derive(Clone, Copy)]
enum Source {
    /// Euler component `axis` (0 = X, 1 = Y, 2 = Z) of joint `joint`.
    Rotation { joint: usize, axis: usize },
    /// Root displacement along world axis `axis`.
    Translation { axis: usize },
}

/// BAP id → source, for the ids this skeleton drives.
fn sources(skel: &Skeleton) -> Vec<Option<Source>> {
    let mut map = vec![None; BAP_COUNT + 1];
    for (joint, ids) in skel.bap.iter().enumerate() {
        for (axis, &id) in ids.iter().enumerate() {
            if (1..=BAP_COUNT as u16).contains(&id) {
                map[id as usize] = Some(Source::Rotation { joint, axis });
            }
        }
    }
    // Vertical is Y, lateral X, frontal Z.
    for (id, axis) in ROOT_TRANSLATION.into_iter().zip([1, 0, 2]) {
        map[id as usize] = Some(Source::Translation { axis });
    }
    map
}

/// Writes `rec` as a `.bap` file named `name` in its header.
pub fn write(out: &mut impl Write, name: &str, skel: &Skeleton, rec: &Recording) -> io::Result<()> {
    let map = sources(skel);
    let mask: Vec<&str> = map[1..]
        .iter()
        .map(|s| if s.is_some() { "1" } else { "0" })
        .collect();
    let mask = mask.join(" ");
    let rest_root = skel.offsets[0];
    writeln!(out, "2.1 {name} {} {}", rec.fps, rec.frames())?;
    let mut line = String::new();
    for f in 0..rec.frames() {
        writeln!(out, "{mask}")?;
        line.clear();
        line.push_str(&f.to_string());
        let local = rec.local_at(f);
        let displacement = rec.world_at(f)[0] - rest_root;
        for source in map[1..].iter().flatten() {
            let value = match *source {
                Source::Rotation { joint, axis } => {
                    let (x, y, z) = local[joint].to_euler(EulerRot::XYZ);
                    [x, y, z][axis] * UNITS_PER_RADIAN
                }
                Source::Translation { axis } => displacement[axis] * UNITS_PER_METRE,
            };
            line.push_str(&format!(" {}", value.round() as i64));
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}
