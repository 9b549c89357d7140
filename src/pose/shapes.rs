//! The hand shapes key postures take: looked up in the lexicon by name, the rest shape
//! once per solve, and blended between two keys.

use crate::lexicon::{HandShape, Lexicon};
use crate::targeting::HandTarget;

/// Hand shape an arm at rest takes (falls back to a flat hand).
const REST_SHAPE: &str = "relaxed";

/// A lexicon's hand shapes, with the one an arm at rest takes looked up once (arms rest
/// at many keys).
#[derive(Debug, Clone, Copy)]
pub(super) struct Shapes<'l> {
    lexicon: &'l Lexicon,
    pub(super) rest: Option<&'l HandShape>,
}

impl<'l> Shapes<'l> {
    pub(super) fn new(lexicon: &'l Lexicon) -> Shapes<'l> {
        Shapes {
            lexicon,
            rest: lexicon.shapes.get(REST_SHAPE),
        }
    }

    /// The shape a hand target names (`None`: an arm at rest), else the rest shape.
    pub(super) fn of(&self, target: Option<&HandTarget>) -> Option<&'l HandShape> {
        target
            .and_then(|h| self.lexicon.shapes.get(h.shape.as_str()))
            .or(self.rest)
    }
}

/// The hand shape a fraction `s` of the way from `a` to `b`.
pub(super) fn lerp_shape(a: &HandShape, b: &HandShape, s: f32) -> HandShape {
    let l3 = |x: [f32; 3], y: [f32; 3]| [0, 1, 2].map(|i| x[i] + (y[i] - x[i]) * s);
    let thumb = [0, 1, 2, 3].map(|i| a.thumb[i] + (b.thumb[i] - a.thumb[i]) * s);
    HandShape {
        index: l3(a.index, b.index),
        middle: l3(a.middle, b.middle),
        ring: l3(a.ring, b.ring),
        pinky: l3(a.pinky, b.pinky),
        thumb,
    }
}
