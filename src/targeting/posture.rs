//! Postures: `<posture>` holds its poses from `ready` to `relax` and returns to the rest
//! posture by `end`; `<postureShift>` reaches them at `end` and makes them the rest
//! posture, which later behaviours start from and return to. Poses come from the
//! [`crate::lexicon::PostureLexicon`] by part (`ARMS`, `LEFT_ARM`, `RIGHT_ARM`, `HEAD`,
//! `WHOLEBODY`, `LEGS`, `LEFT_LEG`, `RIGHT_LEG`). The body stands: a `STANDING` stance is
//! what it does, other stances are refused with a warning (the poses still play).

use glam::Vec3;

use super::arms::hand_target;
use super::{
    key, rest_key, ArmTarget, BodyPart, MotionPlan, PartKey, PartValue, Refusal, RestKey, Targeting,
};
use crate::bml::{Expressivity, PostureSpec, ScheduledBehaviour, Stance, WarningType};
use crate::body::Side;

/// One part's value in a posture, with the openness its arm is solved with.
struct Pose {
    part: BodyPart,
    value: PartValue,
    openness: Option<f32>,
}

/// The parts and values a `<pose part lexeme>` stands for.
fn resolve(
    part: &str,
    lexeme: &str,
    ctx: &Targeting,
    rest: &super::RestPosture,
) -> Result<Vec<Pose>, String> {
    let lex = ctx.postures;
    let missing = || format!("pose {part}={lexeme} is not in the posture lexicon");
    let part_upper = part.trim().to_ascii_uppercase();
    let arm_sides: &[Side] = match part_upper.as_str() {
        "ARMS" => &Side::BOTH,
        "LEFT_ARM" => &[Side::Left],
        "RIGHT_ARM" => &[Side::Right],
        _ => &[],
    };
    if !arm_sides.is_empty() {
        let pose = lex.arms(lexeme).ok_or_else(missing)?;
        let e = Expressivity::default();
        return Ok(arm_sides
            .iter()
            .map(|&side| Pose {
                part: BodyPart::arm(side),
                value: PartValue::Arm(match pose.hand(side) {
                    Some(h) => ArmTarget::Hand(hand_target(h, side, e, ctx.space)),
                    None => ArmTarget::Rest,
                }),
                openness: Some(pose.openness),
            })
            .collect());
    }
    let one = |part, value| {
        Ok(vec![Pose {
            part,
            value,
            openness: None,
        }])
    };
    match part_upper.as_str() {
        "HEAD" => one(BodyPart::Head, PartValue::Head(lex.head(lexeme).ok_or_else(missing)?)),
        "WHOLEBODY" => one(
            BodyPart::Torso,
            PartValue::Torso(lex.wholebody(lexeme).ok_or_else(missing)?),
        ),
        "LEGS" | "LEFT_LEG" | "RIGHT_LEG" => {
            let spread = lex.legs(lexeme).ok_or_else(missing)?;
            let PartValue::Legs(mut v) = rest.get(BodyPart::Legs).value else {
                return Err(missing());
            };
            if part_upper != "RIGHT_LEG" {
                v.x = spread;
            }
            if part_upper != "LEFT_LEG" {
                v.y = spread;
            }
            one(BodyPart::Legs, PartValue::Legs(Vec3::new(v.x, v.y, 0.0)))
        }
        _ => Err(format!(
            "pose part '{part}' is none of ARMS, LEFT_ARM, RIGHT_ARM, HEAD, WHOLEBODY, LEGS, LEFT_LEG, RIGHT_LEG"
        )),
    }
}

/// A posture (`shift`: a postureShift).
pub(super) fn posture(
    plan: &mut MotionPlan,
    b: &ScheduledBehaviour,
    spec: &PostureSpec,
    ctx: &Targeting,
    shift: bool,
) -> Result<(), Refusal> {
    let element = b.kind.element_name();
    if let Some(stance) = spec.stance.filter(|s| *s != Stance::Standing) {
        let text = format!(
            "<{element}> stance {} is not realised: the body stands (no seat, no root motion); its poses play standing",
            stance.as_str()
        );
        if spec.poses.is_empty() {
            return Err(Refusal::cannot(text));
        }
        plan.warn(b, WarningType::CannotCreateBehavior, text);
    }
    let mut poses = Vec::new();
    for (part, lexeme) in &spec.poses {
        match resolve(part, lexeme, ctx, &plan.rest) {
            Ok(p) => poses.extend(p),
            Err(text) => plan.warn(b, WarningType::CannotCreateBehavior, text),
        }
    }
    if poses.is_empty() {
        // A bare STANDING stance is what the body does already.
        return match spec.stance {
            Some(Stance::Standing) if spec.poses.is_empty() => Ok(()),
            _ => Err(Refusal::cannot(format!("<{element}> has no pose to take"))),
        };
    }
    let start = b.start() as f32;
    for pose in poses {
        let rest = plan.rest.get(pose.part).clone();
        let at = |time: f64| {
            let k = key(b, time as f32, pose.value.clone());
            PartKey {
                expressivity: Expressivity {
                    opn: pose.openness.unwrap_or(k.expressivity.opn),
                    ..k.expressivity
                },
                ..k
            }
        };
        let keys = match (shift, b.sync("ready"), b.sync("relax")) {
            (false, Some(ready), Some(relax)) => {
                vec![at(ready), at(relax), rest_key(b, b.end() as f32, &rest)]
            }
            _ => vec![at(b.end())],
        };
        plan.splice(b, pose.part, start, keys, &rest);
        if shift {
            plan.rest.set(
                pose.part,
                RestKey {
                    value: pose.value,
                    target: None,
                    openness: pose.openness,
                },
            );
        }
    }
    Ok(())
}
