//! McNeill's gesture space: symbolic sectors in units of arm length (pipeline.md §3).

use glam::Vec3;
use serde::Deserialize;

use super::Extent;
use crate::body::{Side, Skeleton};

/// One coordinate of a hand position: a McNeill sector or a number of arm lengths.
///
/// X is measured toward the hand's own side (mirrored for the right hand), Y up from
/// elbow height, Z forward from the shoulders.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[allow(clippy::upper_case_acronyms)]
pub enum Coord {
    /// Extreme periphery.
    XEP,
    /// Periphery.
    XP,
    /// Centre.
    XC,
    /// Centre-centre (the midline).
    XCC,
    /// Centre on the opposite side.
    XOppC,
    /// Upper extreme periphery.
    YUpperEP,
    /// Upper periphery.
    YUpperP,
    /// Upper centre.
    YUpperC,
    /// Centre-centre.
    YCC,
    /// Lower centre.
    YLowerC,
    /// Lower periphery.
    YLowerP,
    /// Lower extreme periphery.
    YLowerEP,
    /// Near the body.
    ZNear,
    /// Halfway out.
    ZMiddle,
    /// Far out.
    ZFar,
    /// Arm lengths along the axis of the slot it stands in.
    Value(f32),
}

/// The axis a coordinate belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Sideways (toward the hand's own side).
    X,
    /// Up.
    Y,
    /// Forward.
    Z,
}

impl Coord {
    /// Axis of a symbolic sector, `None` for a number (valid on any axis).
    pub fn axis(self) -> Option<Axis> {
        use Coord::*;
        match self {
            XEP | XP | XC | XCC | XOppC => Some(Axis::X),
            YUpperEP | YUpperP | YUpperC | YCC | YLowerC | YLowerP | YLowerEP => Some(Axis::Y),
            ZNear | ZMiddle | ZFar => Some(Axis::Z),
            Value(_) => None,
        }
    }

    /// Arm lengths (Greta's sector centres).
    pub fn value(self) -> f32 {
        use Coord::*;
        match self {
            XEP => 0.8,
            XP => 0.5,
            XC => 0.25,
            XCC => 0.0,
            XOppC => -0.25,
            YUpperEP => 1.2,
            YUpperP => 0.9,
            YUpperC => 0.6,
            YCC => 0.25,
            YLowerC => 0.0,
            YLowerP => -0.3,
            YLowerEP => -0.5,
            ZNear => 0.4,
            ZMiddle => 0.65,
            ZFar => 0.95,
            Value(v) => v,
        }
    }
}

/// Where a skeleton's sector box sits: origin at (root.x, elbow.y, shoulder.z), unit L,
/// and how far its sectors reach on that body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GestureSpace {
    /// Origin of the sector coordinates (root X, elbow height, shoulder depth), metres.
    pub origin: Vec3,
    /// Arm length (shoulder to wrist at rest), metres.
    pub unit: f32,
    /// How far its sectors reach on that body: the walls targets and paths keep within.
    pub(crate) extent: Extent,
}

impl GestureSpace {
    /// The sector box of `skel` at rest; `None` if it lacks an H-ANIM arm.
    pub fn of(skel: &Skeleton) -> Option<GestureSpace> {
        let rest = skel.rest_positions();
        let elbow = rest[skel.joint_on(Side::Left, "elbow")?];
        let shoulder = rest[skel.joint_on(Side::Left, "shoulder")?];
        let origin = Vec3::new(rest[0].x, elbow.y, shoulder.z);
        let unit = skel.arm_length(Side::Left)?;
        Some(GestureSpace {
            origin,
            unit,
            extent: Extent::of(skel, origin, unit)?,
        })
    }

    /// World position of a sector point (arm lengths) for the hand on `side`.
    pub fn world(&self, side: Side, arm_lengths: Vec3) -> Vec3 {
        let mirrored = Vec3::new(side.sign() * arm_lengths.x, arm_lengths.y, arm_lengths.z);
        self.origin + mirrored * self.unit
    }

    /// The sector point (arm lengths) of a world position for the hand on `side`: the
    /// inverse of [`GestureSpace::world`].
    pub fn sector(&self, side: Side, world: Vec3) -> Vec3 {
        let p = (world - self.origin) / self.unit;
        Vec3::new(side.sign() * p.x, p.y, p.z)
    }

    /// A world position of the hand on `side` on a path between targets, held within
    /// the extent (`Extent::path`).
    pub fn on_path(&self, side: Side, world: Vec3) -> Vec3 {
        let p = self.sector(side, world);
        let out = self.extent.path(p);
        // Untouched positions keep their bits (no round trip through the sector box).
        if out == p {
            world
        } else {
            self.world(side, out)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sectors_mirror_and_scale_with_arm_length() {
        let skel = Skeleton::default_body();
        let gs = GestureSpace::of(&skel).unwrap();
        let p = Vec3::new(
            Coord::XP.value(),
            Coord::YCC.value(),
            Coord::ZMiddle.value(),
        );
        let l = gs.world(Side::Left, p);
        let r = gs.world(Side::Right, p);
        assert!((l.x + r.x - 2.0 * gs.origin.x).abs() < 1e-6);
        assert!((l.x - gs.origin.x - 0.5 * gs.unit).abs() < 1e-6);
        assert!((l.z - gs.origin.z - 0.65 * gs.unit).abs() < 1e-6);
    }
}
