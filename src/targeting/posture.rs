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
use crate::lexicon::{ArmPose, PostureLexicon};

/// One part's value in a posture, with the openness its arm is solved with.
struct Pose {
    part: BodyPart,
    value: PartValue,
    openness: Option<f32>,
}

/// What a `<pose part lexeme>` names in the posture lexicon.
enum PoseLexeme<'a> {
    /// An arms pose for these sides.
    Arms(&'a ArmPose, &'static [Side]),
    Head(Vec3),
    Wholebody(Vec3),
    /// A hip abduction for the left leg, the right, or both.
    Legs {
        spread: f32,
        left: bool,
        right: bool,
    },
}

/// Looks a `<pose part lexeme>` up.
fn lookup<'a>(part: &str, lexeme: &str, lex: &'a PostureLexicon) -> Result<PoseLexeme<'a>, String> {
    let missing = || format!("pose {part}={lexeme} is not in the posture lexicon");
    let part_upper = part.trim().to_ascii_uppercase();
    let legs = |left, right| {
        let spread = lex.legs(lexeme).ok_or_else(missing)?;
        Ok(PoseLexeme::Legs {
            spread,
            left,
            right,
        })
    };
    let arms = |sides| {
        Ok(PoseLexeme::Arms(
            lex.arms(lexeme).ok_or_else(missing)?,
            sides,
        ))
    };
    match part_upper.as_str() {
        "ARMS" => arms(&Side::BOTH),
        "LEFT_ARM" => arms(&[Side::Left]),
        "RIGHT_ARM" => arms(&[Side::Right]),
        "HEAD" => Ok(PoseLexeme::Head(lex.head(lexeme).ok_or_else(missing)?)),
        "WHOLEBODY" => Ok(PoseLexeme::Wholebody(lex.wholebody(lexeme).ok_or_else(missing)?)),
        "LEGS" => legs(true, true),
        "LEFT_LEG" => legs(true, false),
        "RIGHT_LEG" => legs(false, true),
        _ => Err(format!(
            "pose part '{part}' is none of ARMS, LEFT_ARM, RIGHT_ARM, HEAD, WHOLEBODY, LEGS, LEFT_LEG, RIGHT_LEG"
        )),
    }
}

/// The parts and values a pose stands for, from the rest posture `rest`.
fn place(pose: PoseLexeme, ctx: &Targeting, rest: &super::RestPosture) -> Vec<Pose> {
    let one = |part, value| {
        vec![Pose {
            part,
            value,
            openness: None,
        }]
    };
    match pose {
        PoseLexeme::Arms(arms, sides) => {
            let e = Expressivity::default();
            sides
                .iter()
                .map(|&side| Pose {
                    part: BodyPart::arm(side),
                    value: PartValue::Arm(match arms.hand(side) {
                        Some(h) => ArmTarget::Hand(hand_target(h, side, e, ctx.space)),
                        None => ArmTarget::Rest,
                    }),
                    openness: Some(arms.openness),
                })
                .collect()
        }
        PoseLexeme::Head(r) => one(BodyPart::Head, PartValue::Head(r)),
        PoseLexeme::Wholebody(r) => one(BodyPart::Torso, PartValue::Torso(r)),
        PoseLexeme::Legs {
            spread,
            left,
            right,
        } => {
            let mut v = match rest.get(BodyPart::Legs).value {
                PartValue::Legs(v) => v,
                _ => Vec3::ZERO,
            };
            if left {
                v.x = spread;
            }
            if right {
                v.y = spread;
            }
            one(BodyPart::Legs, PartValue::Legs(Vec3::new(v.x, v.y, 0.0)))
        }
    }
}

/// What a stance other than STANDING gets: the body stands.
fn stance_text(element: &str, stance: Stance) -> String {
    format!(
        "<{element}> stance {} is not realised: the body stands (no seat, no root motion); its poses play standing",
        stance.as_str()
    )
}

/// Why a posture cannot be created, if it cannot: it has no pose the lexicon knows
/// (a bare STANDING stance is what the body does already).
pub(super) fn refusal(element: &str, spec: &PostureSpec, lex: &PostureLexicon) -> Option<Refusal> {
    if spec.poses.is_empty() {
        return match spec.stance {
            Some(Stance::Standing) => None,
            Some(stance) => Some(Refusal::cannot(stance_text(element, stance))),
            None => Some(Refusal::cannot(format!("<{element}> has no pose to take"))),
        };
    }
    let missing: Vec<String> = spec
        .poses
        .iter()
        .filter_map(|(part, lexeme)| lookup(part, lexeme, lex).err())
        .collect();
    (missing.len() == spec.poses.len()).then(|| {
        Refusal::cannot(format!(
            "<{element}> has no pose to take: {}",
            missing.join("; ")
        ))
    })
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
    // What [`refusal`] lets through: at least one known pose, or a bare STANDING stance.
    if let Some(stance) = spec.stance.filter(|s| *s != Stance::Standing) {
        plan.warn(
            b,
            WarningType::CannotCreateBehavior,
            stance_text(element, stance),
        );
    }
    let mut poses = Vec::new();
    for (part, lexeme) in &spec.poses {
        match lookup(part, lexeme, ctx.lexemes.postures) {
            Ok(p) => poses.extend(place(p, ctx, &plan.rest)),
            Err(text) => plan.warn(b, WarningType::CannotCreateBehavior, text),
        }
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
