//! Targeting (paper §3.2): scheduled behaviours become per-body-part key targets in the
//! world: wrist positions from lexicon sectors (scaled by Spatial), hand shapes, palm
//! orientations, head rotations, each at an absolute time.

mod arms;
mod head;

use glam::Vec3;

use crate::bml::{BehaviourKind, Expressivity, ScheduledBehaviour, SourcePos};
use crate::lexicon::{Fingers, GestureSpace, Lexicon, Palm};
use crate::skeleton::Side;

/// The modalities that gathering merges (paper Fig. 3).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Deserialize, serde::Serialize,
)]
pub enum BodyPart {
    LeftArm,
    RightArm,
    Head,
}

impl BodyPart {
    pub const ALL: [BodyPart; 3] = [BodyPart::LeftArm, BodyPart::RightArm, BodyPart::Head];

    pub fn arm(side: Side) -> BodyPart {
        match side {
            Side::Left => BodyPart::LeftArm,
            Side::Right => BodyPart::RightArm,
        }
    }

    /// Index into per-part arrays.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Where an arm should be at a key.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmTarget {
    /// The skeleton's rest pose for that arm, with the lexicon's rest hand shape.
    Rest,
    Hand(HandTarget),
}

/// A hand configuration in the world.
#[derive(Debug, Clone, PartialEq)]
pub struct HandTarget {
    pub wrist: Vec3,
    /// Name of a lexicon hand shape.
    pub shape: String,
    pub palm: Palm,
    pub fingers: Fingers,
}

/// The value of one body part at one key.
#[derive(Debug, Clone, PartialEq)]
pub enum PartValue {
    Arm(ArmTarget),
    /// Head (tilt, torsion, roll) in radians.
    Head(Vec3),
}

/// One key of one body part.
#[derive(Debug, Clone, PartialEq)]
pub struct PartKey {
    pub time: f32,
    pub value: PartValue,
    pub expressivity: Expressivity,
}

/// Something the planner could not realise (reported as BML warnings upstream).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanWarning {
    /// `block:behaviour`.
    pub id: String,
    pub text: String,
    /// Where the behaviour was written.
    pub pos: SourcePos,
}

/// Per-part key tracks, each sorted by time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MotionPlan {
    pub tracks: [Vec<PartKey>; 3],
    pub warnings: Vec<PlanWarning>,
}

impl MotionPlan {
    pub fn track(&self, part: BodyPart) -> &[PartKey] {
        &self.tracks[part.index()]
    }

    /// Time of the last key of any part.
    pub fn end(&self) -> f32 {
        self.tracks
            .iter()
            .filter_map(|t| t.last())
            .map(|k| k.time)
            .fold(0.0, f32::max)
    }
}

/// Plans every animated behaviour of a schedule; others (speech, face…) are skipped here
/// and reported by the scheduler.
pub fn plan(
    behaviours: &[ScheduledBehaviour],
    lexicon: &Lexicon,
    space: &GestureSpace,
) -> MotionPlan {
    let mut plan = MotionPlan::default();
    let mut ordered: Vec<&ScheduledBehaviour> = behaviours.iter().collect();
    ordered.sort_by(|a, b| a.start().total_cmp(&b.start()));
    for b in ordered {
        let id = format!("{}:{}", b.block, b.id);
        let result = match &b.kind {
            BehaviourKind::Gesture(g) => arms::gesture(&mut plan, b, g, lexicon, space),
            BehaviourKind::Head(h) => head::head(&mut plan, b, h, lexicon),
            _ => Ok(()),
        };
        if let Err(text) = result {
            plan.warnings.push(PlanWarning {
                id,
                text,
                pos: SourcePos::default(),
            });
        }
    }
    plan
}

/// Appends `keys` to a part's track. A new behaviour cuts whatever the track still had
/// planned from its start on (a retraction interrupted by the next gesture), and starts
/// from the value the track holds there, so co-articulated gestures flow into each other.
fn splice(track: &mut Vec<PartKey>, start: f32, keys: Vec<PartKey>, rest: PartValue) {
    let held = value_at(track, start).unwrap_or(rest);
    track.retain(|k| k.time < start);
    let expressivity = keys.first().map(|k| k.expressivity).unwrap_or_default();
    track.push(PartKey {
        time: start,
        value: held,
        expressivity,
    });
    track.extend(keys);
}

/// The value of the last key at or before `t` (what a part holds then, before
/// interpolation).
fn value_at(track: &[PartKey], t: f32) -> Option<PartValue> {
    track
        .iter()
        .rev()
        .find(|k| k.time <= t)
        .map(|k| k.value.clone())
}
