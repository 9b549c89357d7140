//! Gestures: lexicon hand keys placed in the gesture space at the gesture's sync points.

use glam::Vec3;

use super::{splice, ArmTarget, BodyPart, HandTarget, MotionPlan, PartKey, PartValue, Targeting};
use crate::bml::{Expressivity, GestureSpec, HandMode, ScheduledBehaviour};
use crate::lexicon::{Gesture, GestureSpace, HandKey, Lexicon};
use crate::skeleton::Side;

/// A gesture lexeme in the lexicon: as written, then without a Greta `category=` prefix
/// (`rest=Lap`), then the Greta description's reference (`performative=greet_Ges_R`).
pub fn resolve_gesture<'a>(
    lexicon: &'a Lexicon,
    lexeme: &str,
    reference: Option<&str>,
) -> Option<&'a Gesture> {
    let bare = lexeme.rsplit_once('=').map_or(lexeme, |(_, l)| l);
    let found = lexicon.gesture(lexeme).or_else(|| lexicon.gesture(bare));
    found.or_else(|| {
        let r = reference?;
        lexicon
            .gesture(r)
            .or_else(|| lexicon.gesture(r.rsplit_once('=')?.1))
    })
}

/// Spatial extent (SPC ∈ [−1, 1]) scales sector coordinates (pipeline.md §3, Greta's
/// factors): wider for X, less for Y, least for Z.
pub fn spatial_scale(arm_lengths: Vec3, spc: f32) -> Vec3 {
    let (kx, ky) = if spc > 0.0 { (1.3, 0.6) } else { (0.7, 0.25) };
    arm_lengths * Vec3::new(1.0 + spc * kx, 1.0 + spc * ky, 1.0 + 0.25 * spc)
}

fn sides(mode: Option<HandMode>, default: &'static [Side]) -> &'static [Side] {
    match mode {
        Some(HandMode::LeftHand) => &[Side::Left],
        Some(HandMode::RightHand) => &[Side::Right],
        Some(HandMode::BothHands) => &Side::BOTH,
        None => default,
    }
}

pub(super) fn gesture(
    plan: &mut MotionPlan,
    b: &ScheduledBehaviour,
    spec: &GestureSpec,
    ctx: &Targeting,
) -> Result<(), String> {
    let lex =
        resolve_gesture(ctx.lexicon, &spec.lexeme, b.reference.as_deref()).ok_or_else(|| {
            format!(
                "gesture lexeme `{}` is not in lexicon `{}`",
                spec.lexeme, ctx.lexicon.name
            )
        })?;
    let space = ctx.space;
    let form = ctx.strokes.get(&lex.lexeme);
    let [start, ready, stroke_start, stroke, stroke_end, relax, end] = super::gesture_syncs(b)?;
    let e = b.expressivity;
    for &side in sides(spec.mode, lex.hands.sides()) {
        let target = |key: &HandKey| hand_target(key, side, e, space);
        let (a, z) = (target(&lex.stroke_start), target(&lex.stroke_end));
        let key = |time: f32, value: ArmTarget| PartKey {
            time,
            value: PartValue::Arm(value),
            expressivity: e,
            stroke: None,
            path_key: false,
        };
        let mut keys = vec![key(ready, a.clone()), key(stroke_start, a.clone())];
        // The first stroke reaches the end key at `stroke`; repetitions go back and forth
        // between the two hand keys from `stroke` to `strokeEnd` (where the timing puts
        // them). The strokes proper (toward the end key) draw the lexeme's path, the
        // returns a line.
        let reps = ctx.expressivity.repetitions(spec.repetition, e.rep);
        let extra = 2 * (reps - 1);
        for i in 1..=extra + 1 {
            let time = if i == 1 {
                stroke
            } else {
                stroke + (stroke_end - stroke) * (i - 1) as f32 / extra as f32
            };
            let mut k = key(time, if i % 2 == 1 { z.clone() } else { a.clone() });
            k.stroke = Some(if i % 2 == 1 {
                form.clone()
            } else {
                Default::default()
            });
            keys.push(k);
        }
        keys.push(key(stroke_end, z.clone()));
        keys.push(key(relax, z));
        keys.push(key(end, ArmTarget::Rest));
        keys.retain(|k| k.time >= start);
        let track = &mut plan.tracks[BodyPart::arm(side).index()];
        splice(track, start, keys, PartValue::Arm(ArmTarget::Rest));
    }
    Ok(())
}

fn hand_target(key: &HandKey, side: Side, e: Expressivity, space: &GestureSpace) -> ArmTarget {
    let scaled = spatial_scale(key.arm_lengths(), e.spc);
    ArmTarget::Hand(HandTarget {
        wrist: space.world(side, scaled),
        shape: key.shape.clone(),
        palm: key.palm,
        fingers: key.fingers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spatial_widens_monotonically() {
        let p = Vec3::new(0.5, 0.6, 0.65);
        let mut last = 0.0;
        for i in -10..=10 {
            let w = spatial_scale(p, i as f32 / 10.0);
            assert!(w.x > last, "SPC {i}");
            last = w.x;
        }
        assert_eq!(spatial_scale(p, 0.0), p);
    }
}
