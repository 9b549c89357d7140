//! The hand shapes key postures take: looked up in the lexicon by name, the rest shape
//! once per solve, and blended between two keys.

use std::cell::Cell;

use crate::lexicon::{HandShape, Lexicon};
use crate::targeting::HandTarget;

/// Hand shape an arm at rest takes (falls back to a flat hand).
const REST_SHAPE: &str = "relaxed";

/// A lexicon's hand shapes, with the one an arm at rest takes looked up once (arms rest
/// at many keys), and the two shapes named last kept by their lexicon names: an arm's
/// keys name one or two shapes over and over, and comparing a short name costs a
/// fraction of hashing it.
#[derive(Debug)]
pub(super) struct Shapes<'l> {
    lexicon: &'l Lexicon,
    pub(super) rest: Option<&'l HandShape>,
    /// Newest first.
    last: Cell<[Option<(&'l str, &'l HandShape)>; 2]>,
}

impl<'l> Shapes<'l> {
    pub(super) fn new(lexicon: &'l Lexicon) -> Shapes<'l> {
        Shapes {
            lexicon,
            rest: lexicon.shapes.get(REST_SHAPE),
            last: Cell::new([None; 2]),
        }
    }

    /// The shape a hand target names (`None`: an arm at rest), else the rest shape.
    pub(super) fn of(&self, target: Option<&HandTarget>) -> Option<&'l HandShape> {
        let Some(h) = target else {
            return self.rest;
        };
        let name = h.shape.as_str();
        let [newest, older] = self.last.get();
        let kept = |last: Option<(&'l str, &'l HandShape)>| last.filter(|(n, _)| *n == name);
        if let Some((_, shape)) = kept(newest).or_else(|| kept(older)) {
            return Some(shape);
        }
        match self.lexicon.shapes.get_key_value(name) {
            Some((n, shape)) => {
                self.last.set([Some((n.as_str(), shape)), newest]);
                Some(shape)
            }
            None => self.rest,
        }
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
