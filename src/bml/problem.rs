//! One block's timing problem as the solver sees it: sync points numbered per behaviour,
//! default phase durations, equalities (with who stated them) and inequalities.

use super::ast::{Behaviour, BehaviourKind, Block, ConstraintKind, SyncSpec};
use super::feedback::{Feedback, WarningType};
use super::input_limits::MAX_TIME;
use super::solve::{EPS, ZERO};
use super::speech::{rate_timeline, speech_timeline};
use super::time_ref::{SyncRef, TimeRef};
use super::timing_model::TimingModel;
use super::SourcePos;
use crate::voice::rate::DEFAULT_WORDS_PER_MINUTE;
use crate::voice::Speech;
use std::sync::Arc;

/// What the voice made of each behaviour of a block (in `Block::behaviours` order; `None`
/// for all but speech).
pub(super) type Voiced<'a> = &'a [Option<Arc<Speech>>];

/// The block-relative time of a sync point of another, already scheduled block
/// (`block:behaviour:sync±offset`, offset included) with what to warn about how the
/// reference was read, or why it cannot be used.
pub(super) type OtherBlocks<'a> =
    &'a dyn Fn(&SyncRef) -> Result<(f64, Option<String>), (WarningType, String)>;

/// Something to warn about a reference that still resolved.
type Note = (WarningType, String);

/// `t(a) = t(b) + delta`, stated by `owner`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Edge {
    pub a: usize,
    pub b: usize,
    pub delta: f64,
    pub owner: Owner,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Owner {
    /// A sync attribute of this behaviour.
    Behaviour(usize),
    /// The start of this behaviour pinned at block start (see [`Conflict::StartsEarly`]).
    Pin(usize),
    /// Entry `sync` of constraint `constraint`, blamed on `blame` (a behaviour) if it fails.
    Constraint {
        constraint: usize,
        blame: Option<usize>,
    },
}

/// `t(x) <= t(r) + delta` (`before`) or `>=` (after).
#[derive(Clone, Copy, Debug)]
pub(super) struct Inequality {
    pub x: usize,
    pub r: usize,
    pub delta: f64,
    pub before: bool,
    pub constraint: usize,
    pub blame: Option<usize>,
}

impl Inequality {
    pub(super) fn violated(&self, t: &[f64]) -> bool {
        let (lhs, rhs) = (t[self.x], t[self.r] + self.delta);
        if self.before {
            lhs > rhs + EPS
        } else {
            lhs < rhs - EPS
        }
    }

    pub(super) fn as_edge(&self) -> Edge {
        Edge {
            a: self.x,
            b: self.r,
            delta: self.delta,
            owner: Owner::Constraint {
                constraint: self.constraint,
                blame: self.blame,
            },
        }
    }
}

/// The fixed description of one block's timing problem.
pub(super) struct Problem<'b> {
    pub block: &'b Block,
    /// First point of each behaviour; its points are `first[b]..first[b + 1]`.
    pub first: Vec<usize>,
    /// Behaviour of each point (`usize::MAX` for ZERO).
    pub owner_of: Vec<usize>,
    /// Default duration of the phase from each point to the next of its behaviour
    /// (speech: the fixed gaps between its markers).
    pub phases: Vec<f64>,
    pub rigid: Vec<bool>,
    pub edges: Vec<Edge>,
    pub inequalities: Vec<Inequality>,
    /// Behaviours that cannot be scheduled whatever the rest does (bad references).
    pub invalid: Vec<Option<(WarningType, String)>>,
}

impl Problem<'_> {
    pub(super) fn points(&self, b: usize) -> std::ops::Range<usize> {
        self.first[b]..self.first[b + 1]
    }
}

/// How many speech markers `b` has (they sit between its `start` and `end`).
fn markers(b: &Behaviour) -> usize {
    b.kind.markers().len()
}

/// Finds sync points by behaviour id and sync name, with sorted indices built once per
/// block (references are looked up many times; a long speech has hundreds of markers).
struct Points<'b> {
    block: &'b Block,
    other: OtherBlocks<'b>,
    /// `(id, behaviour)`, sorted.
    ids: Vec<(&'b str, usize)>,
    /// `(behaviour, marker id, index among its sync points)`, sorted.
    markers: Vec<(usize, &'b str, usize)>,
}

impl<'b> Points<'b> {
    fn new(block: &'b Block, other: OtherBlocks<'b>) -> Self {
        let mut ids: Vec<(&str, usize)> = block
            .behaviours
            .iter()
            .enumerate()
            .map(|(i, b)| (b.id.as_str(), i))
            .collect();
        ids.sort_unstable();
        let mut markers = Vec::new();
        for (bi, b) in block.behaviours.iter().enumerate() {
            if let BehaviourKind::Speech(s) = &b.kind {
                markers.extend(
                    s.markers
                        .iter()
                        .enumerate()
                        .map(|(k, m)| (bi, m.id.as_str(), k + 1)),
                );
            }
        }
        markers.sort_unstable();
        Points {
            block,
            other,
            ids,
            markers,
        }
    }

    /// Index of sync point `name` of behaviour `b` (as [`Behaviour::sync_index`]).
    fn sync_index(&self, b: usize, name: &str) -> Option<usize> {
        let behaviour = &self.block.behaviours[b];
        let names = behaviour.kind.sync_names();
        if name == names[0] {
            return Some(0);
        }
        let markers = markers(behaviour);
        if markers > 0 {
            let at = self
                .markers
                .partition_point(|&(mb, id, _)| (mb, id) < (b, name));
            match self.markers.get(at) {
                Some(&(mb, id, k)) if mb == b && id == name => return Some(k),
                _ => {}
            }
        }
        names[1..]
            .iter()
            .position(|n| *n == name)
            .map(|k| markers + 1 + k)
    }

    /// A reference resolved to a point, or why it cannot be; `notes` gets what the user
    /// should hear about one that resolved (a time before block start, clamped to it; a
    /// name that two sync points could claim).
    fn resolve(
        &self,
        first: &[usize],
        t: &TimeRef,
        notes: &mut Vec<Note>,
    ) -> Result<(usize, f64), (WarningType, String)> {
        match t {
            // Negative times clamp to block start (pipeline.md §1), before solving, so
            // that what refers to them stays consistent.
            TimeRef::Absolute(v) => {
                if *v < 0.0 {
                    notes.push((
                        WarningType::ImpossibleToSchedule,
                        format!("{v} s is before its block; clamped to block start"),
                    ));
                }
                Ok((ZERO, v.max(0.0)))
            }
            // Another block's point is a fixed time, which must not have passed.
            TimeRef::Sync(r @ SyncRef { block: Some(b), .. }) => {
                let (t, ambiguity) = (self.other)(r)?;
                if t < -EPS {
                    return Err((
                        WarningType::ImpossibleToSchedule,
                        format!(
                            "'{b}:{}:{}' is {:.3} s before this block starts",
                            r.behaviour, r.sync, -t
                        ),
                    ));
                }
                notes.extend(ambiguity.map(|a| (WarningType::ParsingFailure, a)));
                Ok((ZERO, t))
            }
            TimeRef::Sync(r) => {
                match self
                    .ids
                    .binary_search_by(|(id, _)| (*id).cmp(r.behaviour.as_str()))
                {
                    Ok(found) => {
                        let b = self.ids[found].1;
                        let Some(read) = r.reading(|name| self.sync_index(b, name)) else {
                            return Err((
                                WarningType::NoSuchTarget,
                                format!("'{}' has no sync point {}", r.behaviour, r.tried()),
                            ));
                        };
                        notes.extend(read.ambiguity(r).map(|a| (WarningType::ParsingFailure, a)));
                        Ok((first[b] + read.found, read.offset))
                    }
                    Err(_) if self.block.dropped.iter().any(|d| d.id == r.behaviour) => Err((
                        WarningType::ImpossibleToSchedule,
                        format!("refers to '{}', which could not be created", r.behaviour),
                    )),
                    Err(_) => Err((
                        WarningType::NoSuchTarget,
                        format!("no behaviour '{}'", r.behaviour),
                    )),
                }
            }
        }
    }
}

pub(super) fn problem<'b>(
    block: &'b Block,
    timing: &dyn TimingModel,
    voiced: Voiced,
    other: OtherBlocks<'b>,
    warnings: &mut Vec<Feedback>,
) -> Problem<'b> {
    let n = block.behaviours.len();
    let points = 1 + block
        .behaviours
        .iter()
        .map(|b| b.kind.sync_names().len() + markers(b))
        .sum::<usize>();
    let mut p = Problem {
        block,
        first: Vec::with_capacity(n + 1),
        owner_of: Vec::with_capacity(points),
        phases: Vec::with_capacity(points),
        rigid: Vec::with_capacity(n),
        edges: Vec::with_capacity(block.behaviours.iter().map(|b| b.syncs.len()).sum()),
        inequalities: Vec::new(),
        invalid: vec![None; n],
    };
    p.owner_of.push(usize::MAX);
    p.phases.push(0.0);
    let index = Points::new(block, other);
    for (bi, b) in block.behaviours.iter().enumerate() {
        p.first.push(p.owner_of.len());
        let count = b.kind.sync_names().len() + markers(b);
        p.owner_of.extend(std::iter::repeat_n(bi, count));
        let spoken = voiced.get(bi).and_then(Option::as_deref);
        let (phases, rigid) = default_phases(b, count, timing, spoken);
        p.phases.extend(phases);
        p.phases.push(0.0); // the last point has no phase after it
        p.rigid.push(rigid);
    }
    p.first.push(p.owner_of.len());
    let mut notes = Vec::new();
    for (bi, b) in block.behaviours.iter().enumerate() {
        let id = || format!("{}:{}", block.id, b.id);
        if let Some(why) = before_block(b) {
            p.invalid[bi] = Some((WarningType::ImpossibleToSchedule, why));
            continue;
        }
        for s in &b.syncs {
            // The parser only keeps sync attributes this kind has.
            let a = p.first[bi] + index.sync_index(bi, &s.sync).unwrap_or(0);
            match index.resolve(&p.first, &s.time, &mut notes) {
                Ok((target, delta)) => p.edges.push(Edge {
                    a,
                    b: target,
                    delta,
                    owner: Owner::Behaviour(bi),
                }),
                Err(e) => p.invalid[bi] = Some(e),
            }
            for (ty, text) in notes.drain(..) {
                let text = format!("{}: {text}", s.sync);
                warnings.push(Feedback::warning(ty, id(), text, s.pos));
            }
        }
    }
    for (ci, c) in block.constraints.iter().enumerate() {
        let id = format!("{}:{}", block.id, c.id);
        let mut resolve = |t: &TimeRef, pos: SourcePos| {
            let resolved = index.resolve(&p.first, t, &mut notes);
            let ignored = resolved
                .as_ref()
                .err()
                .map(|(ty, text)| (*ty, format!("{text}; sync ignored")));
            for (ty, text) in notes.drain(..).chain(ignored) {
                warnings.push(Feedback::warning(ty, id.clone(), text, pos));
            }
            resolved.ok()
        };
        let mut points = Vec::new();
        for (t, pos) in &c.syncs {
            if let Some(x) = resolve(t, *pos) {
                points.push((x, t.behaviour().map(|_| p.owner_of[x.0])));
            }
        }
        let reference = match &c.reference {
            Some(r) => match resolve(r, c.pos) {
                Some(r) => Some(r),
                None => continue,
            },
            None => None,
        };
        let mut warn = |pos: SourcePos, (ty, text): (WarningType, String)| {
            warnings.push(Feedback::warning(
                ty,
                id.clone(),
                format!("{text}; sync ignored"),
                pos,
            ));
        };
        match c.kind {
            ConstraintKind::Synchronize => {
                // A synchronize `ref` is one more point to make equal.
                let anchor = reference.map(|r| {
                    (
                        r,
                        c.reference
                            .as_ref()
                            .and_then(TimeRef::behaviour)
                            .map(|_| p.owner_of[r.0]),
                    )
                });
                let mut all = anchor.into_iter().chain(points);
                let Some(((p0, o0), blame0)) = all.next() else {
                    continue;
                };
                for ((pi, oi), blame) in all {
                    if pi == ZERO && p0 == ZERO {
                        if (o0 - oi).abs() > EPS {
                            warn(
                                c.pos,
                                (
                                    WarningType::ImpossibleToSchedule,
                                    "two different fixed times made equal".into(),
                                ),
                            );
                        }
                        continue;
                    }
                    let owner = Owner::Constraint {
                        constraint: ci,
                        blame: blame.or(blame0),
                    };
                    p.edges.push(Edge {
                        a: pi,
                        b: p0,
                        delta: o0 - oi,
                        owner,
                    });
                }
            }
            kind => {
                let Some((r, or)) = reference else { continue };
                let ref_blame = (r != ZERO).then(|| p.owner_of[r]);
                for ((x, ox), blame) in points {
                    let before = kind == ConstraintKind::Before;
                    if x == ZERO && r == ZERO {
                        if (before && ox > or + EPS) || (!before && ox < or - EPS) {
                            warn(
                                c.pos,
                                (
                                    WarningType::ImpossibleToSchedule,
                                    "fixed times in the wrong order".into(),
                                ),
                            );
                        }
                        continue;
                    }
                    let blame = blame.or(ref_blame);
                    p.inequalities.push(Inequality {
                        x,
                        r,
                        delta: or - ox,
                        before,
                        constraint: ci,
                        blame,
                    });
                }
            }
        }
    }
    p
}

/// Why nothing of `b` would play, if its times put all of it before its block: a time
/// before block start and an `end` no later than it (clamped, it would last no time).
fn before_block(b: &Behaviour) -> Option<String> {
    fn absolute(s: &SyncSpec) -> Option<(&str, f64)> {
        match s.time {
            TimeRef::Absolute(v) => Some((&s.sync, v)),
            _ => None,
        }
    }
    let (_, end) = b
        .syncs
        .iter()
        .filter_map(absolute)
        .find(|(s, _)| *s == "end")?;
    let (early, v) = b
        .syncs
        .iter()
        .filter_map(absolute)
        .find(|&(_, v)| v < 0.0)?;
    let why = if end < 0.0 {
        format!("end: {end} s is before its block")
    } else {
        format!("{early}: {v} s and end: {end} s leave it no time in its block")
    };
    (end <= 0.0).then(|| format!("{why}, so nothing of it would play"))
}

/// Phase durations of a behaviour with `count` sync points, and whether they are fixed
/// (speech: the voice's times, `spoken`, with the explicit marker times; a speech nobody
/// voiced is timed by the rate model). Durations are made finite and non-negative.
fn default_phases(
    b: &Behaviour,
    count: usize,
    timing: &dyn TimingModel,
    spoken: Option<&Speech>,
) -> (Vec<f64>, bool) {
    let (mut phases, rigid) = match &b.kind {
        BehaviourKind::Speech(s) => {
            let tl = match spoken {
                Some(spoken) => speech_timeline(s, spoken),
                None => rate_timeline(s, DEFAULT_WORDS_PER_MINUTE),
            };
            let offsets: Vec<f64> = std::iter::once(0.0)
                .chain(tl.marker_times)
                .chain([tl.duration])
                .collect();
            (offsets.windows(2).map(|w| w[1] - w[0]).collect(), true)
        }
        _ => (timing.phase_durations(b), false),
    };
    phases.resize(count.saturating_sub(1), 0.0);
    for d in &mut phases {
        if !d.is_finite() {
            *d = 0.0;
        }
        // Speech offsets may run backwards (explicit marker times); others may not.
        *d = d.clamp(if rigid { -MAX_TIME } else { 0.0 }, MAX_TIME);
    }
    (phases, rigid)
}
