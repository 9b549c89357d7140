//! Pictures of the animation for people, pure Rust on the CPU (tiny-skia): an animated
//! GIF of every frame ([`gif`]) and a PNG contact sheet of the key postures ([`sheet`]).
//!
//! Both draw the same stick figure in two orthographic views side by side: **front**
//! (the camera faces the character, whose left is on the picture's right) and **side**
//! (seen from the character's right, facing right). Limbs of the left side are red,
//! of the right side blue, the spine and head dark; the head carries a nose tick so that
//! nods and shakes show. Drawing is aliased on purpose: every pixel is one of the
//! [`PALETTE`] colours, so GIF frames need no quantisation.

mod digits;
pub mod gif;
pub mod sheet;

use glam::{Quat, Vec3};
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

use crate::pose::fk;
use crate::skeleton::Skeleton;

/// The colours of every preview, as RGB; indices are [`Ink`] values.
pub const PALETTE: [[u8; 3]; 6] = [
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
pub enum Ink {
    Paper = 0,
    Rule = 1,
    Trunk = 2,
    Left = 3,
    Right = 4,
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
pub enum View {
    Front,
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

/// A pixel rectangle of a picture that one view is drawn into.
#[derive(Clone, Copy, Debug)]
pub struct Panel {
    pub x: f32,
    pub y: f32,
    pub w: f32,
    pub h: f32,
}

/// One skeleton's figure: the per-frame pose buffers (sized once) and the framing.
pub struct Figure<'a> {
    skel: &'a Skeleton,
    rot: Vec<Quat>,
    pos: Vec<Vec3>,
    /// Rest position of the root: the framing's centre, so root motion shows.
    centre: Vec3,
    /// Height that the panel shows, metres.
    extent: f32,
    head: Option<usize>,
}

impl<'a> Figure<'a> {
    pub fn new(skel: &'a Skeleton) -> Figure<'a> {
        let rest = skel.rest_positions();
        let top = rest.iter().map(|p| p.y).fold(0.0f32, f32::max);
        Figure {
            skel,
            rot: vec![Quat::IDENTITY; skel.len()],
            pos: vec![Vec3::ZERO; skel.len()],
            centre: rest.first().copied().unwrap_or(Vec3::ZERO),
            extent: (top * (1.0 + HEADROOM)).max(0.1),
            head: skel.joint(HEAD_JOINT),
        }
    }

    /// Poses the figure: forward kinematics of local rotations and the root position.
    pub fn set_pose(&mut self, local: &[Quat], root: Vec3) {
        fk::local_to_world(self.skel, local, root, &mut self.rot, &mut self.pos);
    }

    /// Draws the posed figure in `view` into `panel` of `pixmap`, over a floor line.
    pub fn draw(&self, pixmap: &mut Pixmap, panel: Panel, view: View) {
        let scale = panel.h / self.extent;
        let floor_y = panel.y + panel.h - 2.0;
        let project = |p: Vec3| {
            let across = match view {
                View::Front => p.x - self.centre.x,
                View::Side => p.z - self.centre.z,
            };
            (
                panel.x + panel.w * 0.5 + across * scale,
                floor_y - p.y * scale,
            )
        };
        fill(pixmap, Ink::Rule, panel.x, floor_y, panel.w, 1.0);
        // Far side first: seen from the right (side view), the left limbs are behind.
        for ink in [Ink::Left, Ink::Trunk, Ink::Right] {
            for j in 1..self.skel.len() {
                if side_ink(&self.skel.names[j]) != ink {
                    continue;
                }
                let p = self.pos[self.skel.parents[j] as usize];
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
            let centre = self.pos[h] + self.rot[h] * Vec3::new(0.0, HEAD_ABOVE, 0.0);
            let nose = centre + self.rot[h] * Vec3::new(0.0, 0.0, NOSE);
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
