//! Gathering (paper §3.3): the per-part key tracks become one time-ordered list of
//! full-body keyframes.
//!
//! - **complex**: every keyframe gets every moving part; a part without a key at that
//!   time is interpolated between its previous and next keys (in target space, so the
//!   posture stage solves it like any key);
//! - **lazy**: a keyframe gets the parts that have a key there, plus missing parts whose
//!   priority reaches the threshold; the others are left to the posture stage, which
//!   slerps their joints between their own solved keyframes (no IK: less work).

mod config;

pub use config::{GatherConfig, Mode};

use crate::bml::Expressivity;
use crate::targeting::{BodyPart, MotionPlan, PartValue, PARTS};

/// What a keyframe holds for one part.
#[derive(Debug, Clone, PartialEq)]
pub enum Fill {
    /// The part has its own key here.
    Key(PartValue),
    /// Interpolated between the part's keys `a` and `b` at fraction `s` (complex, or lazy
    /// for important parts).
    Between {
        /// The part's key before.
        a: PartValue,
        /// The part's key after.
        b: PartValue,
        /// Fraction of the way from `a` to `b`, in [0, 1].
        s: f32,
    },
}

/// One part of one keyframe.
#[derive(Debug, Clone, PartialEq)]
pub struct Slot {
    /// What the part does at this keyframe.
    pub fill: Fill,
    /// The expressivity of the behaviour the part's key comes from.
    pub expressivity: Expressivity,
}

/// A full-body keyframe: a time and what each part does then (`None`: see module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyFrame {
    /// Seconds from the clip's start.
    pub time: f32,
    /// Per [`BodyPart`] (by [`BodyPart::index`]), `None` where the part is left free.
    pub parts: [Option<Slot>; PARTS],
    /// Every key here was sampled from a wrist path (no planned key of any part).
    pub path_only: bool,
}

/// Keyframes plus how much filling work gathering did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Gathered {
    /// The keyframes, in time order.
    pub frames: Vec<KeyFrame>,
    /// Part slots holding their own key.
    pub keys: usize,
    /// Part slots filled by interpolation.
    pub filled: usize,
    /// Part slots left empty for the posture stage to slerp.
    pub deferred: usize,
}

/// Merges the plan's tracks into keyframes as `cfg` says.
pub fn gather(plan: &MotionPlan, cfg: &GatherConfig) -> Gathered {
    let count = BodyPart::ALL.iter().map(|&p| plan.track(p).len()).sum();
    let mut events: Vec<(f32, BodyPart, usize)> = Vec::with_capacity(count);
    for p in BodyPart::ALL {
        events.extend(
            plan.track(p)
                .iter()
                .enumerate()
                .map(|(i, k)| (k.time, p, i)),
        );
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));

    let mut frames = 0;
    let mut i = 0;
    while i < events.len() {
        i = merged(plan, &events, i, cfg.merge_window);
        frames += 1;
    }
    let mut out = Gathered {
        frames: Vec::with_capacity(frames),
        ..Gathered::default()
    };
    let mut i = 0;
    while i < events.len() {
        let time = events[i].0;
        let mut own: [Option<usize>; PARTS] = [None; PARTS];
        let mut path_only = true;
        // Keys closer than the merge window fall into one keyframe (see `merged`).
        let end = merged(plan, &events, i, cfg.merge_window);
        for &(_, part, k) in &events[i..end] {
            own[part.index()] = Some(k);
            path_only &= plan.track(part)[k].path_key;
        }
        i = end;
        // Built in place: a keyframe's slots are large, and moving them costs copies.
        out.frames.push(KeyFrame {
            time,
            parts: Default::default(),
            path_only,
        });
        let last = out.frames.len() - 1;
        let parts = &mut out.frames[last].parts;
        for part in BodyPart::ALL {
            let track = plan.track(part);
            let slot = &mut parts[part.index()];
            if let Some(k) = own[part.index()] {
                out.keys += 1;
                *slot = Some(Slot {
                    fill: Fill::Key(track[k].value.clone()),
                    expressivity: track[k].expressivity,
                });
            } else if track.is_empty() {
                // The part never moves.
                continue;
            } else if cfg.mode == Mode::Lazy && cfg.priority(part) < cfg.threshold {
                out.deferred += 1;
            } else {
                out.filled += 1;
                *slot = Some(interpolate(track, time));
            }
        }
    }
    out
}

/// The end of the keyframe that starts at event `i`: keys closer than the merge `window`
/// to its first fall into it, up to a later planned key of a part already in it (a short
/// movement's keys, a quick head shake's, each keep a keyframe). A part keyed twice at
/// the keyframe's own time, or by samples of its wrist path, keeps its later key.
fn merged(plan: &MotionPlan, events: &[(f32, BodyPart, usize)], i: usize, window: f32) -> usize {
    let time = events[i].0;
    let mut seen = [false; PARTS];
    seen[events[i].1.index()] = true;
    let within = events[i + 1..].iter().take_while(|&&(t, part, k)| {
        let again = seen[part.index()] && t > time && !plan.track(part)[k].path_key;
        seen[part.index()] = true;
        t - time <= window && !again
    });
    i + 1 + within.count()
}

/// A part's value at `time` between its keys (held before the first and after the last).
fn interpolate(track: &[crate::targeting::PartKey], time: f32) -> Slot {
    let next = track.partition_point(|k| k.time <= time);
    let slot = |k: &crate::targeting::PartKey| Slot {
        fill: Fill::Key(k.value.clone()),
        expressivity: k.expressivity,
    };
    match (next.checked_sub(1).map(|p| &track[p]), track.get(next)) {
        (Some(a), Some(b)) => {
            let s = ((time - a.time) / (b.time - a.time).max(f32::EPSILON)).clamp(0.0, 1.0);
            Slot {
                fill: Fill::Between {
                    a: a.value.clone(),
                    b: b.value.clone(),
                    s,
                },
                expressivity: a.expressivity,
            }
        }
        (Some(a), None) => slot(a),
        (None, Some(b)) => slot(b),
        (None, None) => unreachable!("interpolate is only called on non-empty tracks"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::targeting::PartKey;
    use glam::Vec3;

    fn head_key(time: f32, tilt: f32) -> PartKey {
        PartKey {
            time,
            value: PartValue::Head(Vec3::new(tilt, 0.0, 0.0)),
            expressivity: Expressivity::default(),
            stroke: None,
            path_key: false,
            target: None,
        }
    }

    fn arm_key(time: f32) -> PartKey {
        PartKey {
            time,
            value: PartValue::Arm(crate::targeting::ArmTarget::Rest),
            expressivity: Expressivity::default(),
            stroke: None,
            path_key: false,
            target: None,
        }
    }

    fn plan() -> MotionPlan {
        let mut p = MotionPlan::default();
        p.tracks[BodyPart::Head.index()] =
            vec![head_key(0.0, 0.0), head_key(1.0, 1.0), head_key(2.0, 0.0)];
        p.tracks[BodyPart::RightArm.index()] = vec![arm_key(0.5), arm_key(0.52), arm_key(1.5)];
        p
    }

    #[test]
    fn complex_fills_every_moving_part_and_merges_close_keys_of_different_parts() {
        let cfg = GatherConfig {
            mode: Mode::Complex,
            ..GatherConfig::default()
        };
        let mut p = plan();
        p.tracks[BodyPart::Torso.index()] = vec![PartKey {
            value: PartValue::Torso(Vec3::ZERO),
            ..head_key(1.02, 0.0)
        }];
        let g = gather(&p, &cfg);
        let times: Vec<f32> = g.frames.iter().map(|f| f.time).collect();
        // The torso's key at 1.02 joins the head's at 1.0; the arm's at 0.5 and 0.52, one
        // part's, keep a keyframe each.
        assert_eq!(times, [0.0, 0.5, 0.52, 1.0, 1.5, 2.0]);
        // The left arm never moves: never filled.
        assert!(g
            .frames
            .iter()
            .all(|f| f.parts[BodyPart::LeftArm.index()].is_none()));
        let head = g.frames[1].parts[BodyPart::Head.index()].as_ref().unwrap();
        match &head.fill {
            Fill::Between { s, .. } => assert!((s - 0.5).abs() < 1e-6),
            other => panic!("{other:?}"),
        }
        // Seven keys; the head and the arm filled three times each, the torso five.
        assert_eq!(g.keys, 7);
        assert_eq!(g.filled, 11);
    }

    #[test]
    fn lazy_defers_low_priority_parts_and_priorities_decide_which() {
        let mut cfg = GatherConfig {
            mode: Mode::Lazy,
            ..GatherConfig::default()
        };
        cfg.priorities.insert(BodyPart::Head, 0.1);
        cfg.priorities.insert(BodyPart::RightArm, 0.9);
        let lazy = gather(&plan(), &cfg);
        let complex = GatherConfig {
            mode: Mode::Complex,
            ..cfg.clone()
        };
        assert!(lazy.filled < gather(&plan(), &complex).filled);
        assert!(lazy.deferred > 0);
        // The head is not filled where it has no key; the arm is.
        assert!(lazy.frames[1].parts[BodyPart::Head.index()].is_none());
        assert!(lazy.frames[3].parts[BodyPart::RightArm.index()].is_some());
        cfg.priorities.insert(BodyPart::Head, 0.9);
        cfg.priorities.insert(BodyPart::RightArm, 0.1);
        let swapped = gather(&plan(), &cfg);
        assert!(swapped.frames[1].parts[BodyPart::Head.index()].is_some());
        assert!(swapped.frames[3].parts[BodyPart::RightArm.index()].is_none());
    }
}
