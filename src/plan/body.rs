//! Torso, shoulder and gaze movements: rotations keyed at their behaviours' sync points.
//! Torso and shoulder lexemes come from a [`TorsoLexicon`] (`data/lexicon/torso.ron`, or
//! Greta's `TorsoGestures.xml` through the importer); gaze directions from the BML
//! `offsetDirection`/`offsetAngle` and `influence` (named targets need a scene, which
//! gestus does not have yet: the offset is taken from straight ahead).

use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;
use serde::Deserialize;

use super::{splice, BodyPart, MotionPlan, PartKey, PartValue};
use crate::bml::{GazeInfluence, GazeSpec, OffsetDirection, ScheduledBehaviour};
use crate::diag::{from_ron, InputError};
use crate::pose::gaze::Influence;

/// Largest torso or shoulder rotation accepted, degrees.
const MAX_DEGREES: f32 = 90.0;

/// Torso movements (patterns of rotations) and shoulder movements by lexeme.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TorsoLexicon {
    /// Per lexeme (upper case), rotations (tilt, torsion, roll) in radians spread evenly
    /// from strokeStart to strokeEnd; the torso is at the first at `ready`, holds the last
    /// until `relax`, and is upright at `end`.
    pub torso: HashMap<String, Vec<Vec3>>,
    /// Per lexeme (upper case), elevation of the (left, right) shoulder in radians.
    pub shoulders: HashMap<String, (f32, f32)>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TorsoFile {
    torso: HashMap<String, Vec<(f32, f32, f32)>>,
    shoulders: HashMap<String, (f32, f32)>,
}

impl TorsoLexicon {
    /// The built-in table (`data/lexicon/torso.ron`).
    pub fn builtin() -> TorsoLexicon {
        Self::from_ron_str(
            include_str!("../../data/lexicon/torso.ron"),
            "<builtin torso.ron>",
        )
        .expect("the built-in torso lexicon is valid (checked by tests)")
    }

    pub fn load(path: &Path) -> Result<TorsoLexicon, InputError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| InputError::at(&origin, 1, 1, format!("cannot read: {e}")))?;
        Self::from_ron_str(&text, &origin)
    }

    /// Parses a torso table (degrees) and checks its numbers.
    pub fn from_ron_str(text: &str, origin: &str) -> Result<TorsoLexicon, InputError> {
        let file: TorsoFile = from_ron(text, origin)?;
        let ok = |v: f32| v.is_finite() && v.abs() <= MAX_DEGREES;
        let mut out = TorsoLexicon::default();
        for (name, pattern) in file.torso {
            if pattern.is_empty() || pattern.iter().any(|&(a, b, c)| !(ok(a) && ok(b) && ok(c))) {
                return Err(InputError::near(origin, text, &format!("\"{name}\""), format!("torso `{name}`: a non-empty pattern of finite angles within ±{MAX_DEGREES}°")));
            }
            let rad = pattern
                .iter()
                .map(|&(a, b, c)| Vec3::new(a, b, c) * (std::f32::consts::PI / 180.0));
            out.torso.insert(name.to_ascii_uppercase(), rad.collect());
        }
        for (name, (l, r)) in file.shoulders {
            if !(ok(l) && ok(r)) {
                return Err(InputError::near(
                    origin,
                    text,
                    &format!("\"{name}\""),
                    format!("shoulders `{name}`: finite angles within ±{MAX_DEGREES}°"),
                ));
            }
            out.shoulders
                .insert(name.to_ascii_uppercase(), (l.to_radians(), r.to_radians()));
        }
        Ok(out)
    }

    /// Adds (or replaces) the entries of `other`.
    pub fn extend(&mut self, other: TorsoLexicon) {
        self.torso.extend(other.torso);
        self.shoulders.extend(other.shoulders);
    }
}

fn key(b: &ScheduledBehaviour, time: f32, value: PartValue) -> PartKey {
    PartKey {
        time,
        value,
        expressivity: b.expressivity,
        stroke: None,
        path_key: false,
    }
}

/// Keys of a pattern: first value at ready, the pattern over the stroke, last held to
/// relax, `neutral` at end.
fn pattern_keys(
    b: &ScheduledBehaviour,
    pattern: &[Vec3],
    wrap: fn(Vec3) -> PartValue,
) -> Result<Vec<PartKey>, String> {
    let [start, ready, s0, _, s1, relax, end] = super::gesture_syncs(b)?;
    let mut keys = vec![key(b, ready, wrap(pattern[0]))];
    let steps = (pattern.len() - 1).max(1) as f32;
    for (i, &v) in pattern.iter().enumerate() {
        keys.push(key(b, s0 + (s1 - s0) * i as f32 / steps, wrap(v)));
    }
    keys.push(key(b, relax, wrap(pattern[pattern.len() - 1])));
    keys.push(key(b, end, wrap(Vec3::ZERO)));
    keys.retain(|k| k.time >= start);
    Ok(keys)
}

pub(super) fn torso(
    plan: &mut MotionPlan,
    b: &ScheduledBehaviour,
    lexeme: &str,
    lex: &TorsoLexicon,
) -> Result<(), String> {
    let pattern = lex
        .torso
        .get(&lexeme.to_ascii_uppercase())
        .ok_or_else(|| format!("torso lexeme `{lexeme}` is not in the torso lexicon"))?;
    let keys = pattern_keys(b, pattern, PartValue::Torso)?;
    let start = b.start() as f32;
    splice(
        &mut plan.tracks[BodyPart::Torso.index()],
        start,
        keys,
        PartValue::Torso(Vec3::ZERO),
    );
    Ok(())
}

pub(super) fn shoulders(
    plan: &mut MotionPlan,
    b: &ScheduledBehaviour,
    lexeme: &str,
    lex: &TorsoLexicon,
) -> Result<(), String> {
    let &(l, r) = lex
        .shoulders
        .get(&lexeme.to_ascii_uppercase())
        .ok_or_else(|| format!("shoulder lexeme `{lexeme}` is not in the torso lexicon"))?;
    let keys = pattern_keys(b, &[Vec3::new(l, r, 0.0)], PartValue::Shoulders)?;
    let start = b.start() as f32;
    splice(
        &mut plan.tracks[BodyPart::Shoulders.index()],
        start,
        keys,
        PartValue::Shoulders(Vec3::ZERO),
    );
    Ok(())
}

/// Gaze: the eyes turn by the offset; a `gaze` returns at `end`, a `gazeShift` stays.
pub(super) fn gaze(
    plan: &mut MotionPlan,
    b: &ScheduledBehaviour,
    g: &GazeSpec,
) -> Result<(), String> {
    let a = g.offset_angle.to_radians();
    if !a.is_finite() {
        return Err("gaze offsetAngle must be finite".into());
    }
    let d = std::f32::consts::FRAC_1_SQRT_2 * a;
    // (pitch + down, yaw + left)
    let (pitch, yaw) = match g.offset_direction {
        Some(OffsetDirection::Right) => (0.0, -a),
        Some(OffsetDirection::Left) => (0.0, a),
        Some(OffsetDirection::Up) => (-a, 0.0),
        Some(OffsetDirection::Down) => (a, 0.0),
        Some(OffsetDirection::UpRight) => (-d, -d),
        Some(OffsetDirection::UpLeft) => (-d, d),
        Some(OffsetDirection::DownRight) => (d, -d),
        Some(OffsetDirection::DownLeft) => (d, d),
        Some(OffsetDirection::Polar) | None => (0.0, 0.0),
    };
    // BML's default influence turns the head too.
    let influence = match g.influence {
        Some(GazeInfluence::Eyes) => Influence::Eyes,
        Some(GazeInfluence::Head | GazeInfluence::Neck) | None => Influence::Head,
        Some(GazeInfluence::Shoulder) => Influence::Shoulder,
        Some(GazeInfluence::Waist) => Influence::Waist,
        Some(GazeInfluence::Whole) => Influence::Whole,
    };
    let v = PartValue::Gaze(Vec3::new(pitch, yaw, 0.0), influence);
    let start = b.start() as f32;
    let keys = match (b.sync("ready"), b.sync("relax")) {
        (Some(ready), Some(relax)) => vec![
            key(b, ready as f32, v.clone()),
            key(b, relax as f32, v),
            key(b, b.end() as f32, PartValue::Gaze(Vec3::ZERO, influence)),
        ],
        _ => vec![key(b, b.end() as f32, v)],
    };
    splice(
        &mut plan.tracks[BodyPart::Gaze.index()],
        start,
        keys,
        PartValue::Gaze(Vec3::ZERO, Influence::Eyes),
    );
    Ok(())
}
