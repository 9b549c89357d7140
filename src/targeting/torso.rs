//! Torso and shoulder movements: rotations from the [`crate::lexicon::TorsoLexicon`] keyed at their
//! behaviours' sync points, on top of the rest posture's torso.

use glam::Vec3;

use super::head::{on_top, rest_rotation};
use super::{key, rest_key, BodyPart, Lexemes, MotionPlan, PartKey, PartValue, Refusal};
use crate::bml::ScheduledBehaviour;

/// Keys of a pattern on `part` (from its rest `base`): first value at ready, the pattern
/// over the stroke, last held to relax, the rest at end; spliced into the part's track.
fn pattern_keys(
    plan: &mut MotionPlan,
    b: &ScheduledBehaviour,
    part: BodyPart,
    pattern: &[Vec3],
    wrap: fn(Vec3) -> PartValue,
) -> Result<(), Refusal> {
    let [start, ready, s0, _, s1, relax, end] = super::gesture_syncs(b)?;
    let rest = plan.rest.get(part).clone();
    let base = rest_rotation(&rest);
    let at = |time: f32, v: Vec3| {
        let turned = if part == BodyPart::Torso {
            on_top(base, v)
        } else {
            base + v
        };
        key(b, time, wrap(turned))
    };
    let mut keys: Vec<PartKey> = vec![at(ready, pattern[0])];
    let steps = (pattern.len() - 1).max(1) as f32;
    for (i, &v) in pattern.iter().enumerate() {
        keys.push(at(s0 + (s1 - s0) * i as f32 / steps, v));
    }
    keys.push(at(relax, pattern[pattern.len() - 1]));
    keys.push(rest_key(b, end, &rest));
    keys.retain(|k| k.time >= start);
    plan.splice(b, part, b.start() as f32, keys, &rest);
    Ok(())
}

pub(super) fn torso(
    plan: &mut MotionPlan,
    b: &ScheduledBehaviour,
    lexeme: &str,
    lex: &Lexemes,
) -> Result<(), Refusal> {
    let pattern = lex.torso(lexeme)?;
    pattern_keys(plan, b, BodyPart::Torso, pattern, PartValue::Torso)
}

pub(super) fn shoulders(
    plan: &mut MotionPlan,
    b: &ScheduledBehaviour,
    lexeme: &str,
    lex: &Lexemes,
) -> Result<(), Refusal> {
    let (l, r) = lex.shoulders(lexeme)?;
    let pattern = [Vec3::new(l, r, 0.0)];
    pattern_keys(plan, b, BodyPart::Shoulders, &pattern, PartValue::Shoulders)
}
