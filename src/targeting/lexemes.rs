//! Whether a behaviour can be created: its lexeme is in the lexicon in use and its kind
//! is one the body animates. Targeting looks its lexemes up here, and the scheduler asks
//! the same question (through the timing model it schedules with) when a block arrives,
//! so that a `<required>` one fails its block and another is timed but not played.

use glam::Vec3;

use super::{posture, Refusal};
use crate::bml::BehaviourKind;
use crate::lexicon::{
    resolve_gesture, Gesture, HeadGesture, Lexicon, PostureLexicon, TorsoLexicon,
};

/// The lexicons behaviours are made from.
#[derive(Debug, Clone, Copy)]
pub struct Lexemes<'a> {
    /// Gestures, hand shapes and head movements.
    pub lexicon: &'a Lexicon,
    /// Torso and shoulder movements.
    pub torso: &'a TorsoLexicon,
    /// Posture lexemes by part.
    pub postures: &'a PostureLexicon,
}

impl<'a> Lexemes<'a> {
    /// The gesture `lexeme` (or Greta's `reference`) names.
    pub(crate) fn gesture(
        &self,
        lexeme: &str,
        reference: Option<&str>,
    ) -> Result<&'a Gesture, Refusal> {
        resolve_gesture(self.lexicon, lexeme, reference).ok_or_else(|| {
            Refusal::cannot(format!(
                "gesture lexeme `{lexeme}` is not in lexicon `{}`",
                self.lexicon.name
            ))
        })
    }

    /// The head movement `lexeme` names.
    pub(crate) fn head(&self, lexeme: &str) -> Result<&'a HeadGesture, Refusal> {
        self.lexicon.head(lexeme).ok_or_else(|| {
            Refusal::cannot(format!(
                "head lexeme `{lexeme}` is not in lexicon `{}`",
                self.lexicon.name
            ))
        })
    }

    /// The torso rotations `lexeme` names.
    pub(crate) fn torso(&self, lexeme: &str) -> Result<&'a [Vec3], Refusal> {
        let pattern = self.torso.torso.get(&lexeme.to_ascii_uppercase());
        pattern.map(Vec::as_slice).ok_or_else(|| {
            Refusal::cannot(format!(
                "torso lexeme `{lexeme}` is not in the torso lexicon"
            ))
        })
    }

    /// The (left, right) shoulder elevations `lexeme` names.
    pub(crate) fn shoulders(&self, lexeme: &str) -> Result<(f32, f32), Refusal> {
        let lift = self.torso.shoulders.get(&lexeme.to_ascii_uppercase());
        lift.copied().ok_or_else(|| {
            Refusal::cannot(format!(
                "shoulder lexeme `{lexeme}` is not in the torso lexicon"
            ))
        })
    }

    /// Why a behaviour of `kind` (with Greta's lexicon `reference`) cannot be created, if
    /// it cannot: nothing of it would move the body.
    pub(crate) fn refusal(&self, kind: &BehaviourKind, reference: Option<&str>) -> Option<Refusal> {
        let element = kind.element_name();
        match kind {
            BehaviourKind::Gesture(g) => self.gesture(&g.lexeme, reference).err(),
            BehaviourKind::Head(h) => self.head(&h.lexeme).err(),
            BehaviourKind::Torso(t) => self.torso(&t.lexeme).err(),
            BehaviourKind::Shoulder(t) => self.shoulders(&t.lexeme).err(),
            BehaviourKind::Posture(p) | BehaviourKind::PostureShift(p) => {
                posture::refusal(element, p, self.postures)
            }
            BehaviourKind::FaceLexeme(_)
            | BehaviourKind::FaceFacs { .. }
            | BehaviourKind::FaceShift(_) => Some(Refusal::unsupported(
                element,
                "gestus animates the body; the face is left to the renderer",
            )),
            BehaviourKind::Locomotion { .. } => Some(Refusal::unsupported(
                element,
                "the body stands where the scene places it (no steps, as in the paper)",
            )),
            _ => None,
        }
    }
}
