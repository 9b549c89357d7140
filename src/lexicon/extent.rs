//! The extent of the gesture space: how far McNeill's sectors reach on a given body.
//!
//! Spatial extent (SPC) scales sector positions about the space's origin, which lies
//! inside the body (the midline, at elbow height, in the shoulders' plane): scaled up,
//! positions leave what the arm reaches and rise over the head; scaled down, they sink
//! into the chest. The extent keeps them in the space a person gestures in, bounded by
//! walls: to the side and forward what the arm reaches, across the midline the other
//! shoulder, up the top of the head, and the torso.
//!
//! Targets ([`Extent::target`]): past the sectors of the extreme periphery (XEP,
//! YUpperP, ZFar, XOppC) a position approaches its wall smoothly, stopping
//! [`WALL_MARGIN`] short of it, and a position in the torso is moved out to
//! [`TORSO_MARGIN`] beyond its surface. Positions inside those sectors and clear of the
//! torso are left exactly as they are. Paths between targets ([`Extent::path`]) may use
//! that margin: what a spline's overshoot or a stroke's path form would carry past it
//! is eased into the wall itself, smoothly (no corner for the frames to sample), and a
//! target, inside the margin, stays where it is, so a path still passes through it.

use glam::{Vec2, Vec3};

use super::Coord;
use crate::body::{Side, Skeleton};

/// How far beyond the shoulder a hand reaches out to the side, in arm lengths (the elbow
/// not locked straight).
const REACH_SIDE: f32 = 0.85;
/// How far forward of the shoulders a hand reaches, in arm lengths (the arm straight,
/// the shoulder brought forward).
const REACH_FRONT: f32 = 1.1;
/// A wrist stays this far below the top of the head (metres, for a 1.75 m body): the
/// hand above it may reach the crown, not rise over it.
const BELOW_CROWN: f32 = 0.06;
/// Targets stop this far short of a wall (arm lengths); paths may use the room.
const WALL_MARGIN: f32 = 0.05;
/// The narrowest soft zone before a target's bound, arm lengths.
const MIN_SOFT: f32 = 0.05;
/// The chest the hands stay out of, as the GLB body draws it (metres, for a 1.75 m
/// body): half-width as a share of the shoulder joint's distance from the midline,
/// half-depth, and its centre's offset forward of the shoulders.
const CHEST_HALF_WIDTH: f32 = 0.72;
const CHEST_HALF_DEPTH: f32 = 0.105;
const CHEST_FORWARD: f32 = 0.015;
/// The gap kept between the wrist joint and the chest (metres, for a 1.75 m body): about
/// the forearm's radius at the wrist.
const CHEST_CLEARANCE: f32 = 0.015;
/// Targets in the torso move out to this share beyond its surface; paths may use the room.
const TORSO_MARGIN: f32 = 0.1;
/// The torso tapers to nothing over this height (arm lengths) below the hip joints and
/// above the shoulders.
const TORSO_FADE: f32 = 0.1;

/// A bound approached smoothly: values up to `knee` are kept, values beyond it tend
/// to `bound` (exponentially, with the slope continuous at the knee) and never pass it.
/// `bound` may lie on either side of `knee`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Limit {
    /// Values up to here are kept.
    pub(crate) knee: f32,
    /// What values beyond the knee tend to.
    pub(crate) bound: f32,
}

impl Limit {
    /// `v` kept up to the knee, eased toward the bound beyond it.
    pub(crate) fn apply(&self, v: f32) -> f32 {
        let d = self.bound - self.knee;
        let t = (v - self.knee) / d;
        // `t` positive and finite: its bits in 1..=f32::MAX's, one unsigned comparison
        // (the float tests compile to a dozen instructions, and paths ease every sample).
        if t.to_bits().wrapping_sub(1) < f32::MAX.to_bits() {
            self.knee + d * (1.0 - (-t).exp())
        } else {
            v
        }
    }
}

/// One side's wall: where easing toward it starts (a sector centre) and the wall, with
/// the limits of targets and paths found once (paths are eased at every sample).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Wall {
    /// The sector centre where easing starts.
    pub(crate) knee: f32,
    /// The wall itself.
    pub(crate) wall: f32,
    /// Where targets stop: [`WALL_MARGIN`] short of the wall.
    target: Limit,
    /// Paths: kept up to where targets stop, eased into the wall beyond.
    path: Limit,
}

impl Wall {
    fn new(knee: f32, wall: f32) -> Wall {
        let toward = (wall - knee).signum();
        let bound = wall - WALL_MARGIN * toward;
        let soft = (bound - knee).abs().max(MIN_SOFT);
        Wall {
            knee,
            wall,
            target: Limit {
                knee: bound - soft * toward,
                bound,
            },
            path: Limit {
                knee: bound,
                bound: wall,
            },
        }
    }
}

/// The torso hands stay out of: an elliptic cylinder around the midline, in sector
/// coordinates (arm lengths), tapering to nothing below the hips and above the
/// shoulders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Torso {
    /// Half-axes across (X) and in depth (Z), the clearance included.
    pub(crate) half: Vec2,
    /// Its axis's Z.
    pub(crate) z: f32,
    /// From the hips to the shoulders (Y).
    pub(crate) heights: (f32, f32),
    /// Half-axes [`CLEAR_OF_TORSO`] times `half` (infinite if `half` is not positive).
    clear: Vec2,
}

/// A point farther than this many half-axes from the torso's axis, across or in depth,
/// lies beyond the margin paths are eased in, whatever the taper (which only narrows the
/// section): with room for rounding over `1 + TORSO_MARGIN`.
const CLEAR_OF_TORSO: f32 = 1.25;

impl Torso {
    fn new(half: Vec2, z: f32, heights: (f32, f32)) -> Torso {
        Torso {
            half,
            z,
            heights,
            clear: if half.min_element() > 0.0 {
                half * CLEAR_OF_TORSO
            } else {
                Vec2::INFINITY
            },
        }
    }

    /// `p` with its radius in the torso's section (1 on the surface) mapped by `radius`,
    /// along that radius; untouched where the torso has tapered away.
    fn moved(&self, p: Vec3, radius: impl Fn(f32) -> f32) -> Vec3 {
        let (y0, y1) = self.heights;
        let taper =
            smooth01((p.y - y0) / TORSO_FADE + 1.0) * smooth01((y1 - p.y) / TORSO_FADE + 1.0);
        if taper <= 0.0 {
            return p;
        }
        let half = self.half * taper.sqrt();
        let q = Vec2::new(p.x, p.z - self.z) / half;
        let rho = q.length();
        let to = radius(rho);
        if to == rho || !to.is_finite() {
            return p;
        }
        let dir = if rho > 1e-6 { q / rho } else { Vec2::Y };
        let out = dir * to * half;
        Vec3::new(out.x, p.y, out.y + self.z)
    }

    /// A target in the torso moved out to [`TORSO_MARGIN`] beyond its surface.
    pub(crate) fn target(&self, p: Vec3) -> Vec3 {
        self.moved(p, |rho| rho.max(1.0 + TORSO_MARGIN))
    }

    /// A path point within the margin eased out toward the surface: targets, at the
    /// margin, stay.
    pub(crate) fn path(&self, p: Vec3) -> Vec3 {
        // Well clear of the section the point is kept, as `moved` would keep it.
        if p.x.abs() > self.clear.x || (p.z - self.z).abs() > self.clear.y {
            return p;
        }
        let limit = Limit {
            knee: 1.0 + TORSO_MARGIN,
            bound: 1.0,
        };
        self.moved(p, |rho| limit.apply(rho))
    }
}

/// 0 below 0, 1 above 1, smoothstep between.
fn smooth01(x: f32) -> f32 {
    let t = x.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Where a body's hands may go in its gesture space (arm lengths, X toward the hand's
/// own side, Y up from elbow height, Z forward from the shoulders).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extent {
    /// Out to the hand's own side (X): the arm's reach.
    pub(crate) side: Wall,
    /// Across the midline (−X): the other shoulder.
    pub(crate) across: Wall,
    /// Up (Y): below the top of the head.
    pub(crate) top: Wall,
    /// Forward (Z): the arm's reach.
    pub(crate) front: Wall,
    /// The chest the hands stay out of.
    pub(crate) torso: Torso,
}

impl Extent {
    /// The extent of `skel`'s gesture space, whose origin is `origin` and unit `unit`.
    pub(crate) fn of(skel: &Skeleton, origin: Vec3, unit: f32) -> Option<Extent> {
        let rest = skel.rest_positions();
        let shoulder = rest[skel.joint_on(Side::Left, "shoulder")?];
        let stature = skel.stature();
        let s = stature.scale();
        let sector = |metres: f32| metres / unit;
        let shoulder_x = sector((shoulder.x - origin.x).abs());
        let hips = match (
            skel.joint_on(Side::Left, "hip"),
            skel.joint_on(Side::Right, "hip"),
        ) {
            (Some(l), Some(r)) => (rest[l].y + rest[r].y) * 0.5,
            _ => origin.y - 0.5 * unit,
        };
        let clearance = s * CHEST_CLEARANCE;
        let wall = |knee: Coord, wall: f32| Wall::new(knee.value(), wall);
        Some(Extent {
            side: wall(Coord::XEP, shoulder_x + REACH_SIDE),
            across: wall(Coord::XOppC, -shoulder_x),
            top: wall(
                Coord::YUpperP,
                sector(stature.top() - s * BELOW_CROWN - origin.y),
            ),
            front: wall(Coord::ZFar, REACH_FRONT),
            torso: Torso::new(
                Vec2::new(
                    sector(CHEST_HALF_WIDTH * (shoulder.x - origin.x).abs() + clearance),
                    sector(s * CHEST_HALF_DEPTH + clearance),
                ),
                sector(s * CHEST_FORWARD + shoulder.z - origin.z),
                (sector(hips - origin.y), sector(shoulder.y - origin.y)),
            ),
        })
    }

    /// A (scaled) sector position as a target: eased toward the walls past the extreme
    /// periphery, stopping short of them, and moved out of the torso.
    pub(crate) fn target(&self, p: Vec3) -> Vec3 {
        let x = if p.x >= 0.0 { self.side } else { self.across };
        let bounded = Vec3::new(
            x.target.apply(p.x),
            self.top.target.apply(p.y),
            self.front.target.apply(p.z),
        );
        self.torso.target(bounded)
    }

    /// A sector position on a path between targets: where it passes the targets' margin
    /// it is eased into the walls and the torso's surface; targets stay as they are.
    pub(crate) fn path(&self, p: Vec3) -> Vec3 {
        let x = if p.x >= 0.0 { self.side } else { self.across };
        let bounded = Vec3::new(
            x.path.apply(p.x),
            self.top.path.apply(p.y),
            self.front.path.apply(p.z),
        );
        self.torso.path(bounded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> super::super::GestureSpace {
        super::super::GestureSpace::of(&Skeleton::default_body()).unwrap()
    }

    #[test]
    fn limits_keep_values_to_the_knee_and_never_pass_the_bound() {
        for l in [
            Limit {
                knee: 0.8,
                bound: 1.2,
            },
            Limit {
                knee: -0.25,
                bound: -0.4,
            },
        ] {
            let toward = (l.bound - l.knee).signum();
            assert_eq!(l.apply(l.knee), l.knee);
            let inside = l.knee - 0.3 * toward;
            assert_eq!(l.apply(inside), inside);
            let mut last = l.knee;
            for i in 1..200 {
                let a = l.apply(l.knee + (l.bound - l.knee) * i as f32 * 0.05);
                assert!((a - last) * toward >= 0.0, "not monotone at step {i}");
                assert!((a - l.knee) * toward >= 0.0 && (l.bound - a) * toward >= 0.0);
                last = a;
            }
            // The slope is continuous at the knee.
            let e = 1e-3 * (l.bound - l.knee);
            assert!(((l.apply(l.knee + e) - l.knee) / e - 1.0).abs() < 1e-2);
        }
    }

    /// `Limit::apply` decides as `t <= 0 || !t.is_finite()` keeps `v`, to the bit, on
    /// either side of the knee, at the knee, at infinities and NaN, for bounds on either
    /// side, at the knee and not finite.
    #[test]
    fn limits_decide_as_the_finiteness_test() {
        let reference = |l: &Limit, v: f32| {
            let d = l.bound - l.knee;
            let t = (v - l.knee) / d;
            if t <= 0.0 || !t.is_finite() {
                v
            } else {
                l.knee + d * (1.0 - (-t).exp())
            }
        };
        let specials = [
            0.0,
            -0.0,
            0.8,
            1.2,
            -0.4,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let mut next = crate::lanes::signed_noise(0x5eed_u32);
        let mut values: Vec<f32> = specials.to_vec();
        values.extend((0..2000).map(|_| 3.0 * next()));
        values.extend([f32::MAX, f32::MIN_POSITIVE, 1e-40, -1e-40]);
        let (mut eased, mut kept) = (0, 0);
        for knee in [0.8, -0.25, 0.0, f32::NAN, f32::INFINITY] {
            for bound in [1.2, -0.4, 0.8, 0.0, f32::INFINITY, f32::NAN, 0.8 + 1e-7] {
                let l = Limit { knee, bound };
                for &v in &values {
                    let (got, want) = (l.apply(v), reference(&l, v));
                    assert_eq!(got.to_bits(), want.to_bits(), "{l:?} at {v}");
                    if got.to_bits() == v.to_bits() {
                        kept += 1;
                    } else {
                        eased += 1;
                    }
                }
            }
        }
        assert!(eased > 5000 && kept > 5000, "{eased} {kept}");
    }

    /// A torso path point well clear of the section is kept as the eased radius keeps
    /// it: every point's path is `moved`'s to the bit, near and far, at every height,
    /// and for torsos of no or non-finite size.
    #[test]
    fn torso_paths_clear_of_the_section_are_moveds() {
        let t = space().extent.torso;
        let limit = Limit {
            knee: 1.0 + TORSO_MARGIN,
            bound: 1.0,
        };
        let bits = |v: Vec3| v.to_array().map(f32::to_bits);
        let mut next = crate::lanes::signed_noise(0x70_850_u32);
        let (mut eased, mut cleared) = (0, 0);
        let odd = [
            Torso::new(Vec2::ZERO, t.z, t.heights),
            Torso::new(Vec2::new(-0.1, 0.2), t.z, t.heights),
            Torso::new(Vec2::new(f32::NAN, 0.2), t.z, t.heights),
        ];
        for torso in std::iter::once(t).chain(odd) {
            for _ in 0..20_000 {
                let y = t.heights.0 + (t.heights.1 - t.heights.0) * (0.5 + 0.7 * next());
                // Within about two section widths: inside, on the margin and clear of it.
                let p = Vec3::new(2.6 * t.half.x * next(), y, t.z + 2.6 * t.half.y * next());
                let (got, want) = (torso.path(p), torso.moved(p, |rho| limit.apply(rho)));
                assert_eq!(bits(got), bits(want), "{torso:?} {p}");
                if got != p {
                    eased += 1;
                } else if p.x.abs() > torso.clear.x || (p.z - torso.z).abs() > torso.clear.y {
                    cleared += 1;
                }
            }
        }
        assert!(eased > 1000 && cleared > 10_000, "{eased} {cleared}");
    }

    #[test]
    fn sector_centres_stay_and_extremes_stop_short_of_the_walls() {
        let space = space();
        let ext = space.extent;
        // Every sector centre in front of the chest is kept.
        for x in [Coord::XEP, Coord::XP, Coord::XC, Coord::XOppC] {
            for y in [Coord::YUpperP, Coord::YUpperC, Coord::YCC, Coord::YLowerC] {
                for z in [Coord::ZMiddle, Coord::ZFar] {
                    let p = Vec3::new(x.value(), y.value(), z.value());
                    assert_eq!(ext.target(p), p, "{x:?} {y:?} {z:?}");
                }
            }
        }
        // Far out, up, forward and across: between the knee and the wall, short of it.
        let far = ext.target(Vec3::new(3.0, 3.0, 3.0));
        let across = ext.target(Vec3::new(-3.0, 0.2, 0.6));
        for (v, w) in [
            (far.x, ext.side),
            (far.y, ext.top),
            (far.z, ext.front),
            (across.x, ext.across),
        ] {
            let toward = (w.wall - w.knee).signum();
            assert!((v - w.knee) * toward > 0.0, "{v} not past {w:?}");
            assert!(
                (w.wall - v) * toward >= WALL_MARGIN - 1e-5,
                "{v} too near {w:?}"
            );
        }
        // The top wall is below the crown: 1.75 m less 6 cm, from elbow height.
        let crown = space.origin.y + ext.top.wall * space.unit;
        assert!((crown - (1.75 - 0.06)).abs() < 0.02, "{crown}");
    }

    #[test]
    fn targets_in_the_chest_come_out_beyond_it() {
        let ext = space().extent;
        let t = ext.torso;
        let y = 0.5 * (t.heights.0 + t.heights.1);
        for (x, z) in [
            (0.0, t.z),
            (0.05, t.z + 0.5 * t.half.y),
            (0.1, 0.0),
            (-0.05, 0.1),
        ] {
            let p = ext.target(Vec3::new(x, y, z));
            let q = Vec2::new(p.x, p.z - t.z) / t.half;
            assert!(
                (q.length() - 1.0 - TORSO_MARGIN).abs() < 1e-5,
                "({x}, {z}) -> {p}"
            );
        }
        // Well below the hips and above the shoulders the torso is gone.
        for y in [t.heights.0 - TORSO_FADE, t.heights.1 + TORSO_FADE] {
            let p = Vec3::new(0.05, y, t.z);
            assert_eq!(ext.target(p), p);
        }
    }

    #[test]
    fn paths_keep_targets_and_ease_into_the_walls() {
        let ext = space().extent;
        let t = ext.torso;
        let y = 0.5 * (t.heights.0 + t.heights.1);
        for p in [
            Vec3::new(3.0, 3.0, 3.0),
            Vec3::new(-2.0, 0.3, 0.5),
            Vec3::new(0.0, y, t.z),
            Vec3::new(Coord::XP.value(), Coord::YCC.value(), Coord::ZNear.value()),
        ] {
            let target = ext.target(p);
            assert_eq!(ext.path(target), target, "{p}");
        }
        // Past the targets' margin, a path nears the walls and never crosses them.
        let over = ext.path(Vec3::new(5.0, 5.0, 5.0));
        assert!(over.x <= ext.side.wall && over.x > ext.side.wall - WALL_MARGIN);
        assert!(over.y <= ext.top.wall && over.y > ext.top.wall - WALL_MARGIN);
        assert!(over.z <= ext.front.wall && over.z > ext.front.wall - WALL_MARGIN);
        // Through the chest, it stays outside its surface.
        for z in [t.z - 0.1, t.z, t.z + 0.1] {
            let p = ext.path(Vec3::new(0.02, y, z));
            assert!(
                (Vec2::new(p.x, p.z - t.z) / t.half).length() >= 1.0 - 1e-5,
                "{p}"
            );
        }
    }
}
