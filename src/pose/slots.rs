//! What a keyframe's slots hold: an analytic part's rotation, the head and gaze at every
//! keyframe (the posture stage poses both everywhere: see [`super::keypose`]), and an
//! arm's two targets.

use std::borrow::Cow;

use glam::Vec3;

use crate::gather::{Fill, Gathered, Slot};
use crate::targeting::{ArmTarget, BodyPart, HandTarget, PartValue};

/// The rotation a head, torso, gaze or shoulder slot holds (interpolated when filled).
pub(super) fn rotation_of(fill: &Fill) -> Option<Vec3> {
    let v = |p: &PartValue| match p {
        PartValue::Head(r)
        | PartValue::Torso(r)
        | PartValue::Gaze(r, _)
        | PartValue::Shoulders(r)
        | PartValue::Legs(r) => Some(*r),
        PartValue::Arm(_) => None,
    };
    match fill {
        Fill::Key(p) => v(p),
        Fill::Between { a, b, s } => Some(v(a)?.lerp(v(b)?, *s)),
    }
}

/// A part's slot at every keyframe: its own, or interpolated between the nearest frames
/// that have one (held before the first and after the last); all `None` if it has none.
/// Slots a frame holds are borrowed, not copied.
pub(super) fn every_frame(gathered: &Gathered, part: BodyPart) -> Vec<Option<Cow<'_, Slot>>> {
    let frames = &gathered.frames;
    let own: Vec<usize> = (0..frames.len())
        .filter(|&k| frames[k].parts[part.index()].is_some())
        .collect();
    let slot = |k: usize| frames[k].parts[part.index()].as_ref();
    (0..frames.len())
        .map(|k| {
            if let Some(s) = slot(k) {
                return Some(Cow::Borrowed(s));
            }
            let next = own.partition_point(|&o| o < k);
            match (next.checked_sub(1).map(|i| own[i]), own.get(next).copied()) {
                (Some(p), Some(n)) => {
                    let (a, b) = (slot(p)?, slot(n)?);
                    let (tp, tn) = (frames[p].time, frames[n].time);
                    let s = ((frames[k].time - tp) / (tn - tp).max(f32::EPSILON)).clamp(0.0, 1.0);
                    Some(Cow::Owned(Slot {
                        fill: Fill::Between {
                            a: value_of(&a.fill)?,
                            b: value_of(&b.fill)?,
                            s,
                        },
                        expressivity: a.expressivity,
                    }))
                }
                (Some(o), None) | (None, Some(o)) => slot(o).map(Cow::Borrowed),
                (None, None) => None,
            }
        })
        .collect()
}

/// The head or gaze value a fill holds (interpolated for a `Between`).
pub(super) fn value_of(fill: &Fill) -> Option<PartValue> {
    match fill {
        Fill::Key(v) => Some(v.clone()),
        Fill::Between { a, b, s } => match (a, b) {
            (PartValue::Head(x), PartValue::Head(y)) => Some(PartValue::Head(x.lerp(*y, *s))),
            (PartValue::Gaze(x, i), PartValue::Gaze(y, j)) => {
                Some(PartValue::Gaze(gaze_lerp(*x, *y, *s), (*i).max(*j)))
            }
            _ => None,
        },
    }
}

/// A gaze direction between two: the angles interpolated; the distance too, unless one
/// is the neutral gaze (distance 0: no point looked at), which takes the other's.
fn gaze_lerp(a: Vec3, b: Vec3, s: f32) -> Vec3 {
    let mut v = a.lerp(b, s);
    if a.z <= 0.0 || b.z <= 0.0 {
        v.z = a.z.max(b.z);
    }
    v
}

/// The two arm targets of a slot and the fraction between them.
pub(super) fn arm_slot(slot: &Slot) -> Option<(&ArmTarget, &ArmTarget, f32)> {
    match &slot.fill {
        Fill::Key(PartValue::Arm(t)) => Some((t, t, 0.0)),
        Fill::Between {
            a: PartValue::Arm(a),
            b: PartValue::Arm(b),
            s,
        } => Some((a, b, *s)),
        _ => None,
    }
}

/// The hand an arm target holds (`None`: at rest).
pub(super) fn hand_of(t: &ArmTarget) -> Option<&HandTarget> {
    match t {
        ArmTarget::Rest => None,
        ArmTarget::Hand(h) => Some(h),
    }
}
