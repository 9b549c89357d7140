//! Pictures of the animation for people, pure Rust on the CPU (tiny-skia): an animated
//! GIF of every frame ([`gif`]) and a PNG contact sheet of the key postures ([`sheet`]).
//!
//! Both draw the same stick figure in two orthographic views side by side: **front**
//! (the camera faces the character, whose left is on the picture's right) and **side**
//! (seen from the character's right, facing right). Limbs of the left side are red,
//! of the right side blue, the spine and head dark; the head carries a nose tick so that
//! nods and shakes show. Drawing is aliased on purpose: every pixel is one of the
//! six palette colours, so GIF frames need no quantisation.

mod digits;
pub mod gif;
pub mod sheet;

use glam::{Quat, Vec3};
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

use crate::body::fk;
use crate::body::Skeleton;

/// The colours of every preview, as RGB; indices are [`Ink`] values.
pub(crate) const PALETTE: [[u8; 3]; 6] = [
    [246, 244, 238], // paper
    [196, 192, 182], // floor and separators
    [58, 62, 70],    // spine and head
    [200, 70, 50],   // left limbs
    [44, 108, 180],  // right limbs
    [24, 24, 24],    // text
];

/// A palette entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub(crate) enum Ink {
    /// Background.
    Paper = 0,
    /// Ground line and frame.
    Rule = 1,
    /// Spine and head.
    Trunk = 2,
    /// The character's left side.
    Left = 3,
    /// The character's right side.
    Right = 4,
    /// Time stamps.
    Text = 5,
}

impl Ink {
    fn paint(self) -> Paint<'static> {
        let [r, g, b] = PALETTE[self as usize];
        let mut paint = Paint::default();
        paint.set_color_rgba8(r, g, b, 255);
        paint.anti_alias = false;
        paint
    }
}

/// The two views of every preview.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum View {
    /// Seen from the front: the character faces you.
    Front,
    /// Seen from the character's right, facing right.
    Side,
}

/// Bone widths in metres: limbs and trunk, and the short bones of hands and feet.
const LIMB_WIDTH: f32 = 0.03;
const FINGER_WIDTH: f32 = 0.01;
/// Bones shorter than this (metres) are drawn with [`FINGER_WIDTH`].
const SHORT_BONE: f32 = 0.06;
/// Head circle radius, its centre above the skull base, and the nose length (metres).
const HEAD_RADIUS: f32 = 0.09;
const HEAD_ABOVE: f32 = 0.09;
const NOSE: f32 = 0.12;
const HEAD_JOINT: &str = "skullbase";
/// Room above the tallest rest joint, as a share of the figure's height.
const HEADROOM: f32 = 0.25;
/// Pixels between the lowest rest joint and the view's bottom edge.
const FLOOR_MARGIN: f32 = 2.0;

/// One skeleton's figure: the per-frame pose buffers (sized once) and the framing.
pub(crate) struct Figure<'a> {
    skel: &'a Skeleton,
    rot: Vec<Quat>,
    pos: Vec<Vec3>,
    /// Rest position of the root: the framing's centre, so root motion shows.
    centre: Vec3,
    /// Height of the lowest rest joint (the floor line), metres.
    floor: f32,
    /// Height that a view shows, metres.
    extent: f32,
    /// Everything a view must show beyond the rest framing ([`Figure::include_pose`]):
    /// low and high corners, metres; empty (low above high) until a pose is included.
    reach: (Vec3, Vec3),
    head: Option<usize>,
}

/// Where a view's world rectangle lands in pixels: metres to pixels, the world X (front)
/// or Z (side) at the picture's middle, and the height on the floor line.
struct Framing {
    scale: f32,
    middle: f32,
    floor: f32,
}

impl Framing {
    /// Pixel position of world point `p` in a `w`×`h` view.
    fn pixel(&self, p: Vec3, view: View, w: f32, h: f32) -> (f32, f32) {
        let across = match view {
            View::Front => p.x,
            View::Side => p.z,
        };
        (
            w * 0.5 + (across - self.middle) * self.scale,
            h - FLOOR_MARGIN - (p.y - self.floor) * self.scale,
        )
    }
}

/// The head circle's centre and the nose's tip for a skull base at `pos` turned by `rot`.
fn head_points(rot: Quat, pos: Vec3) -> (Vec3, Vec3) {
    let centre = pos + rot * Vec3::new(0.0, HEAD_ABOVE, 0.0);
    (centre, centre + rot * Vec3::new(0.0, 0.0, NOSE))
}

impl<'a> Figure<'a> {
    /// The figure at rest, framed so the rest pose stands on the floor line with head room.
    pub(crate) fn new(skel: &'a Skeleton) -> Figure<'a> {
        let rest = skel.rest_positions();
        let top = rest.iter().map(|p| p.y).fold(f32::MIN, f32::max);
        let floor = rest.iter().map(|p| p.y).fold(f32::MAX, f32::min);
        let height = if top > floor { top - floor } else { 1.0 };
        Figure {
            skel,
            rot: vec![Quat::IDENTITY; skel.len()],
            pos: vec![Vec3::ZERO; skel.len()],
            centre: rest.first().copied().unwrap_or(Vec3::ZERO),
            floor: if floor.is_finite() { floor } else { 0.0 },
            extent: height * (1.0 + HEADROOM),
            reach: (Vec3::INFINITY, Vec3::NEG_INFINITY),
            head: skel.joint(HEAD_JOINT),
        }
    }

    /// Poses the figure: forward kinematics of local rotations and the root position.
    pub(crate) fn set_pose(&mut self, local: &[Quat], root: Vec3) {
        fk::local_to_world(self.skel, local, root, &mut self.rot, &mut self.pos);
    }

    /// Widens the framing so that the current pose (limbs, head and nose) stays in view;
    /// a preview includes every pose it will draw before drawing any, so the figure
    /// keeps one scale throughout. Framing only grows: poses within the rest framing
    /// leave it as it is.
    pub(crate) fn include_pose(&mut self) {
        // Nothing is padded below: the lowest joints stand on the floor line.
        let mut include = |p: Vec3, pad: f32| {
            if p.is_finite() {
                self.reach.0 = self.reach.0.min(p - Vec3::new(pad, 0.0, pad));
                self.reach.1 = self.reach.1.max(p + pad);
            }
        };
        for p in &self.pos {
            include(*p, LIMB_WIDTH);
        }
        if let Some(h) = self.head {
            let (centre, nose) = head_points(self.rot[h], self.pos[h]);
            include(centre, HEAD_RADIUS + LIMB_WIDTH);
            include(nose, LIMB_WIDTH);
        }
    }

    /// The framing of a `w`×`h` view: the rest framing (rest root centred, lowest rest
    /// joint on the floor line), grown to the included poses on both views at once.
    fn framing(&self, view: View, w: f32, h: f32) -> Framing {
        let floor_y = h - FLOOR_MARGIN;
        let rest_scale = floor_y / self.extent;
        let half = 0.5 * w / rest_scale;
        let (lo, hi) = self.reach;
        let floor = self.floor.min(lo.y);
        let top = (self.floor + self.extent).max(hi.y);
        let span = |c: f32, lo: f32, hi: f32| (lo.min(c - half), hi.max(c + half));
        let x = span(self.centre.x, lo.x, hi.x);
        let z = span(self.centre.z, lo.z, hi.z);
        let scale = (floor_y / (top - floor))
            .min(w / (x.1 - x.0))
            .min(w / (z.1 - z.0));
        let (a, b) = match view {
            View::Front => x,
            View::Side => z,
        };
        Framing {
            scale,
            middle: 0.5 * (a + b),
            floor,
        }
    }

    /// Pixel position of world point `p` in a `w`×`h` view of this figure (what the
    /// tests check drawings against).
    #[cfg(test)]
    fn project(&self, p: Vec3, view: View, w: f32, h: f32) -> (f32, f32) {
        self.framing(view, w, h).pixel(p, view, w, h)
    }

    /// Draws the posed figure in `view` over the whole of `pixmap` (one view; whatever
    /// leaves it is clipped), on paper with a floor line.
    pub(crate) fn draw(&self, pixmap: &mut Pixmap, view: View) {
        let (w, h) = (pixmap.width() as f32, pixmap.height() as f32);
        let [r, g, b] = PALETTE[Ink::Paper as usize];
        pixmap.fill(Color::from_rgba8(r, g, b, 255));
        let framing = self.framing(view, w, h);
        let project = |p: Vec3| framing.pixel(p, view, w, h);
        let scale = framing.scale;
        let floor_y = project(Vec3::new(0.0, self.floor, 0.0)).1;
        fill(pixmap, Ink::Rule, 0.0, floor_y, w, 1.0);
        // Far side first: seen from the right (side view), the left limbs are behind.
        for ink in [Ink::Left, Ink::Trunk, Ink::Right] {
            for j in 1..self.skel.len() {
                if side_ink(&self.skel.names()[j]) != ink {
                    continue;
                }
                let p = self.pos[self.skel.parents()[j] as usize];
                let length = (self.pos[j] - p).length();
                let width = if length < SHORT_BONE {
                    FINGER_WIDTH
                } else {
                    LIMB_WIDTH
                };
                line(pixmap, ink, project(p), project(self.pos[j]), width * scale);
            }
        }
        if let Some(h) = self.head {
            let (centre, nose) = head_points(self.rot[h], self.pos[h]);
            let (cx, cy) = project(centre);
            if let Some(circle) = PathBuilder::from_circle(cx, cy, HEAD_RADIUS * scale) {
                let stroke = Stroke {
                    width: (LIMB_WIDTH * scale * 0.6).max(1.0),
                    ..Stroke::default()
                };
                pixmap.stroke_path(
                    &circle,
                    &Ink::Trunk.paint(),
                    &stroke,
                    Transform::identity(),
                    None,
                );
            }
            line(
                pixmap,
                Ink::Trunk,
                (cx, cy),
                project(nose),
                LIMB_WIDTH * scale * 0.6,
            );
        }
    }
}

/// Which ink a bone gets, by its child joint's H-ANIM side prefix.
fn side_ink(name: &str) -> Ink {
    if name.starts_with("l_") {
        Ink::Left
    } else if name.starts_with("r_") {
        Ink::Right
    } else {
        Ink::Trunk
    }
}

/// A round-capped segment; non-finite ends (a NaN pose) draw nothing.
fn line(pixmap: &mut Pixmap, ink: Ink, a: (f32, f32), b: (f32, f32), width: f32) {
    let mut pb = PathBuilder::new();
    pb.move_to(a.0, a.1);
    pb.line_to(b.0, b.1);
    let Some(path) = pb.finish() else { return };
    let stroke = Stroke {
        width: width.max(1.0),
        line_cap: tiny_skia::LineCap::Round,
        ..Stroke::default()
    };
    pixmap.stroke_path(&path, &ink.paint(), &stroke, Transform::identity(), None);
}

/// A filled rectangle (nothing if empty or non-finite).
fn fill(pixmap: &mut Pixmap, ink: Ink, x: f32, y: f32, w: f32, h: f32) {
    if let Some(rect) = Rect::from_xywh(x, y, w, h) {
        pixmap.fill_rect(rect, &ink.paint(), Transform::identity(), None);
    }
}

/// Copies a view drawn by [`Figure::draw`] into `canvas` at (`x`, `y`).
fn place(canvas: &mut Pixmap, view: &Pixmap, x: u32, y: u32) {
    canvas.draw_pixmap(
        x as i32,
        y as i32,
        view.as_ref(),
        &tiny_skia::PixmapPaint::default(),
        Transform::identity(),
        None,
    );
}

/// A blank picture of `w`×`h` pixels on paper.
fn paper(w: u32, h: u32) -> Pixmap {
    let mut pixmap = Pixmap::new(w, h).expect("preview sizes are non-zero constants");
    let [r, g, b] = PALETTE[Ink::Paper as usize];
    pixmap.fill(Color::from_rgba8(r, g, b, 255));
    pixmap
}

/// The palette index of every pixel (all pixels are opaque palette colours).
fn indexed(pixmap: &Pixmap, out: &mut Vec<u8>) {
    out.clear();
    // Runs of one colour are the common case: try the previous pixel's entry first.
    let mut last = 0u8;
    out.extend(pixmap.pixels().iter().map(|p| {
        let rgb = [p.red(), p.green(), p.blue()];
        if PALETTE[last as usize] != rgb {
            last = PALETTE.iter().position(|c| *c == rgb).unwrap_or(0) as u8;
        }
        last
    }));
}

#[cfg(test)]
mod image_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::JointRecord;

    /// A body with its root at the hips (as Greta's): a foot below, a head above.
    fn hips_rooted() -> Skeleton {
        Skeleton::from_joints(
            "test",
            vec![
                JointRecord::new("HumanoidRoot", None, Vec3::ZERO),
                JointRecord::new("l_ankle", Some("HumanoidRoot"), Vec3::new(0.1, -0.9, 0.0)),
                JointRecord::new("skullbase", Some("HumanoidRoot"), Vec3::new(0.0, 0.7, 0.05)),
            ],
        )
        .unwrap()
    }

    #[test]
    fn the_rest_pose_fits_the_view_feet_on_the_floor() {
        let skel = hips_rooted();
        let mut figure = Figure::new(&skel);
        figure.set_pose(&[Quat::IDENTITY; 3], Vec3::ZERO);
        let (w, h) = (90.0, 130.0);
        for view in [View::Front, View::Side] {
            for (j, p) in figure.pos.iter().enumerate() {
                let (x, y) = figure.project(*p, view, w, h);
                assert!(
                    (0.0..w).contains(&x) && (0.0..h).contains(&y),
                    "joint {j}: {x},{y}"
                );
            }
            let (_, foot) = figure.project(figure.pos[1], view, w, h);
            assert!((foot - (h - FLOOR_MARGIN)).abs() < 1e-3, "foot at {foot}");
            // Head room above the head: the head circle fits too.
            let (_, head) = figure.project(figure.pos[2], view, w, h);
            let radius = HEAD_RADIUS * (h - FLOOR_MARGIN) / figure.extent;
            let above = HEAD_ABOVE * (h - FLOOR_MARGIN) / figure.extent;
            assert!(head - above - radius > 0.0, "the head leaves the view");
        }
    }

    /// The three-joint figure at rest, and its joints projected in the front view.
    fn at_rest_in_front(skel: &Skeleton, w: f32, h: f32) -> (Figure<'_>, Vec<(f32, f32)>) {
        let mut figure = Figure::new(skel);
        figure.set_pose(&[Quat::IDENTITY; 3], Vec3::ZERO);
        let at_rest = (0..3)
            .map(|j| figure.project(figure.pos[j], View::Front, w, h))
            .collect();
        (figure, at_rest)
    }

    #[test]
    fn framing_grows_only_for_poses_that_leave_it() {
        let skel = hips_rooted();
        let (w, h) = (90.0, 130.0);
        let (mut figure, at_rest) = at_rest_in_front(&skel, w, h);
        figure.include_pose();
        for (j, p) in at_rest.iter().enumerate() {
            assert_eq!(figure.project(figure.pos[j], View::Front, w, h), *p);
        }
        // Lying down forward: the head far ahead of the root, out of the rest framing.
        let lying = [Quat::from_rotation_x(1.5), Quat::IDENTITY, Quat::IDENTITY];
        figure.set_pose(&lying, Vec3::new(0.0, 0.0, 0.4));
        let (x, _) = figure.project(figure.pos[2], View::Side, w, h);
        assert!(x >= w, "the rest framing holds the head at {x}");
        figure.include_pose();
        for view in [View::Front, View::Side] {
            for j in 0..3 {
                let (x, y) = figure.project(figure.pos[j], view, w, h);
                assert!(
                    (0.0..w).contains(&x) && (0.0..h).contains(&y),
                    "{view:?} {j}: {x},{y}"
                );
            }
        }
        // The rest pose still stands on the floor line, smaller.
        figure.set_pose(&[Quat::IDENTITY; 3], Vec3::ZERO);
        let (_, foot) = figure.project(figure.pos[1], View::Front, w, h);
        assert!((foot - (h - FLOOR_MARGIN)).abs() < 1e-3, "foot at {foot}");
        let (_, head) = figure.project(figure.pos[2], View::Front, w, h);
        assert!(
            head > at_rest[2].1,
            "not smaller: {head} vs {}",
            at_rest[2].1
        );
    }

    #[test]
    fn a_nan_pose_draws_and_leaves_the_framing_as_it_was() {
        let skel = hips_rooted();
        let (w, h) = (90.0, 130.0);
        let (mut figure, at_rest) = at_rest_in_front(&skel, w, h);
        figure.set_pose(&[Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0); 3], Vec3::NAN);
        figure.include_pose();
        let mut pixmap = paper(w as u32, h as u32);
        for view in [View::Front, View::Side] {
            figure.draw(&mut pixmap, view);
        }
        figure.set_pose(&[Quat::IDENTITY; 3], Vec3::ZERO);
        for (j, p) in at_rest.iter().enumerate() {
            assert_eq!(figure.project(figure.pos[j], View::Front, w, h), *p);
        }
    }
}
