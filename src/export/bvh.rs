//! Biovision hierarchy (BVH) writer: Blender, bvhio and most DCC tools read it.
//!
//! Offsets and positions are metres. The root has six channels (position, then
//! `Zrotation Xrotation Yrotation`), every other joint three; ZXY Euler angles in degrees,
//! so that `R = Rz·Rx·Ry` reproduces our local rotation exactly.

use std::io::{self, Write};

use glam::{EulerRot, Vec3};

use crate::body::Skeleton;
use crate::engine::Recording;

/// Length of an end site relative to its joint's own bone, so leaves show a stub.
const END_SITE_FRACTION: f32 = 0.5;

/// Writes `rec` as BVH. Joints are written depth-first; motion columns follow that order.
pub fn write(out: &mut impl Write, skel: &Skeleton, rec: &Recording) -> io::Result<()> {
    let children = children_of(skel);
    let mut order = Vec::with_capacity(skel.len());
    writeln!(out, "HIERARCHY")?;
    write_joint(out, skel, &children, 0, 0, &mut order)?;
    writeln!(out, "MOTION")?;
    writeln!(out, "Frames: {}", rec.frames())?;
    writeln!(out, "Frame Time: {:.6}", 1.0 / rec.fps())?;
    let mut line = String::new();
    for f in 0..rec.frames() {
        line.clear();
        let root = rec.world_at(f)[0];
        line.push_str(&format!("{:.6} {:.6} {:.6}", root.x, root.y, root.z));
        for &j in &order {
            let (z, x, y) = rec.local_at(f)[j].to_euler(EulerRot::ZXY);
            let d = Vec3::new(z, x, y).map(f32::to_degrees);
            line.push_str(&format!(" {:.6} {:.6} {:.6}", d.x, d.y, d.z));
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

fn children_of(skel: &Skeleton) -> Vec<Vec<usize>> {
    let mut children = vec![Vec::new(); skel.len()];
    for j in 1..skel.len() {
        children[skel.parents()[j] as usize].push(j);
    }
    children
}

fn write_joint(
    out: &mut impl Write,
    skel: &Skeleton,
    children: &[Vec<usize>],
    j: usize,
    depth: usize,
    order: &mut Vec<usize>,
) -> io::Result<()> {
    let pad = "  ".repeat(depth);
    order.push(j);
    if j == 0 {
        writeln!(out, "ROOT {}", skel.names()[j])?;
        writeln!(out, "{{\n{pad}  OFFSET 0.000000 0.000000 0.000000")?;
        writeln!(
            out,
            "{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
        )?;
    } else {
        let o = skel.offsets()[j];
        writeln!(out, "{pad}JOINT {}\n{pad}{{", skel.names()[j])?;
        writeln!(out, "{pad}  OFFSET {:.6} {:.6} {:.6}", o.x, o.y, o.z)?;
        writeln!(out, "{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")?;
    }
    if children[j].is_empty() {
        let stub = skel.offsets()[j] * END_SITE_FRACTION;
        writeln!(out, "{pad}  End Site\n{pad}  {{")?;
        writeln!(
            out,
            "{pad}    OFFSET {:.6} {:.6} {:.6}\n{pad}  }}",
            stub.x, stub.y, stub.z
        )?;
    }
    for &c in &children[j] {
        write_joint(out, skel, children, c, depth + 1, order)?;
    }
    writeln!(out, "{pad}}}")
}
