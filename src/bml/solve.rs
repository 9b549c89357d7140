//! The sync solver: turns one block's sync specs and constraints into block-relative
//! times for every sync point of every behaviour.
//!
//! Equalities (sync attributes, `<synchronize>`, speech's fixed marker offsets) join sync
//! points into classes with a weighted union-find: each point is its class root plus an
//! offset, so references resolve in any order and a cycle is only a problem when its
//! offsets disagree. Absolute times join the block-start point. Classes then get times by
//! propagation: a behaviour with a timed point fills its other points from its default phase
//! durations (stretched between two timed points), which times further classes. A group of
//! behaviours with no absolute time is placed so its earliest start is 0. `<before>`/
//! `<after>` are checked afterwards; a violated one is tightened into an equality. A
//! behaviour that cannot be met is dropped and the rest solved again.

use super::ast::{Behaviour, BehaviourKind, Block, ConstraintKind};
use super::feedback::{Feedback, WarningType};
use super::limits::MAX_TIME;
use super::propagate::{Classes, Propagation};
use super::speech::speech_timeline;
use super::time::TimeRef;
use super::timing::TimingModel;
use super::SourcePos;
use std::collections::HashMap;

/// Times closer than this are equal (seconds).
pub(super) const EPS: f64 = 1e-6;
/// The block-start point.
pub(super) const ZERO: usize = 0;

/// One block's solution: times per behaviour (`None`: dropped), in `Block::behaviours` order.
pub(super) struct Solution {
    pub times: Vec<Option<Vec<f64>>>,
    pub warnings: Vec<Feedback>,
    /// Why a `<required>` part failed, failing the whole block.
    pub failed: Option<String>,
}

/// `t(a) = t(b) + delta`, stated by `owner`.
#[derive(Clone, Copy, Debug)]
struct Edge {
    a: usize,
    b: usize,
    delta: f64,
    owner: Owner,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Owner {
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
struct Inequality {
    x: usize,
    r: usize,
    delta: f64,
    before: bool,
    constraint: usize,
    blame: Option<usize>,
}

impl Inequality {
    fn violated(&self, t: &[f64]) -> bool {
        let (lhs, rhs) = (t[self.x], t[self.r] + self.delta);
        if self.before {
            lhs > rhs + EPS
        } else {
            lhs < rhs - EPS
        }
    }

    fn as_edge(&self) -> Edge {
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

/// Why a solve attempt failed.
pub(super) enum Conflict {
    /// A behaviour would start before its block because a default duration placed it
    /// there: pin its start at block start and solve again (a speech that cannot be
    /// pinned is dropped, a flexible behaviour is clamped).
    StartsEarly {
        behaviour: usize,
        by: f64,
    },
    /// Pinning this behaviour's start contradicts its own timing.
    PinFails(usize),
    Drop {
        behaviour: usize,
        ty: WarningType,
        reason: String,
    },
    FailBlock(String),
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
    edges: Vec<Edge>,
    inequalities: Vec<Inequality>,
    /// Behaviours that cannot be scheduled whatever the rest does (bad references).
    invalid: Vec<Option<(WarningType, String)>>,
}

impl Problem<'_> {
    pub fn points(&self, b: usize) -> std::ops::Range<usize> {
        self.first[b]..self.first[b + 1]
    }
}

/// A reference resolved to a point, or why it cannot be.
fn resolve(
    p: &Problem,
    index: &HashMap<&str, usize>,
    t: &TimeRef,
) -> Result<(usize, f64), (WarningType, String)> {
    let block = p.block;
    match t {
        // Negative start times clamp to block start (pipeline.md §1), before solving, so
        // that what refers to them stays consistent.
        TimeRef::Absolute(v) => Ok((ZERO, v.max(0.0))),
        TimeRef::Sync(r) => match index.get(r.behaviour.as_str()) {
            Some(&b) => match block.behaviours[b].sync_index(&r.sync) {
                Some(k) => Ok((p.first[b] + k, r.offset)),
                None => Err((
                    WarningType::NoSuchTarget,
                    format!("'{}' has no sync point '{}'", r.behaviour, r.sync),
                )),
            },
            None if block.dropped.iter().any(|d| d.id == r.behaviour) => Err((
                WarningType::ImpossibleToSchedule,
                format!("refers to '{}', which could not be created", r.behaviour),
            )),
            None => Err((
                WarningType::NoSuchTarget,
                format!("no behaviour '{}'", r.behaviour),
            )),
        },
    }
}

fn problem<'b>(
    block: &'b Block,
    timing: &dyn TimingModel,
    words_per_minute: f64,
    warnings: &mut Vec<Feedback>,
) -> Problem<'b> {
    let n = block.behaviours.len();
    let mut p = Problem {
        block,
        first: Vec::with_capacity(n + 1),
        owner_of: vec![usize::MAX],
        phases: vec![0.0],
        rigid: Vec::with_capacity(n),
        edges: Vec::new(),
        inequalities: Vec::new(),
        invalid: vec![None; n],
    };
    let index: HashMap<&str, usize> = block
        .behaviours
        .iter()
        .enumerate()
        .map(|(i, b)| (b.id.as_str(), i))
        .collect();
    for (bi, b) in block.behaviours.iter().enumerate() {
        p.first.push(p.owner_of.len());
        let count = b.sync_points().count();
        p.owner_of.extend(std::iter::repeat_n(bi, count));
        let (phases, rigid) = default_phases(b, count, timing, words_per_minute);
        p.phases.extend(phases);
        p.phases.push(0.0); // the last point has no phase after it
        p.rigid.push(rigid);
    }
    p.first.push(p.owner_of.len());
    for (bi, b) in block.behaviours.iter().enumerate() {
        for s in &b.syncs {
            // The parser only keeps sync attributes this kind has.
            let a = p.first[bi] + b.sync_index(&s.sync).unwrap_or(0);
            match resolve(&p, &index, &s.time) {
                Ok((target, delta)) => p.edges.push(Edge {
                    a,
                    b: target,
                    delta,
                    owner: Owner::Behaviour(bi),
                }),
                Err(e) => p.invalid[bi] = Some(e),
            }
        }
    }
    for (ci, c) in block.constraints.iter().enumerate() {
        let id = format!("{}:{}", block.id, c.id);
        let mut warn = |pos: SourcePos, (ty, text): (WarningType, String)| {
            warnings.push(Feedback::warning(
                ty,
                id.clone(),
                format!("{text}; sync ignored"),
                pos,
            ));
        };
        let mut points = Vec::new();
        for (t, pos) in &c.syncs {
            match resolve(&p, &index, t) {
                Ok(x) => points.push((x, t.behaviour().map(|_| p.owner_of[x.0]))),
                Err(e) => warn(*pos, e),
            }
        }
        let reference = match c.reference.as_ref().map(|r| resolve(&p, &index, r)) {
            Some(Ok(r)) => Some(r),
            Some(Err(e)) => {
                warn(c.pos, e);
                continue;
            }
            None => None,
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

/// Phase durations of a behaviour with `count` sync points, and whether they are fixed
/// (speech: its text sets the times). Durations are made finite and non-negative.
fn default_phases(
    b: &Behaviour,
    count: usize,
    timing: &dyn TimingModel,
    words_per_minute: f64,
) -> (Vec<f64>, bool) {
    let (mut phases, rigid) = match &b.kind {
        BehaviourKind::Speech(s) => {
            let tl = speech_timeline(s, words_per_minute);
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

/// One solve of the block with the behaviours in `active` and the extra equalities.
fn solve_once(
    p: &Problem,
    active: &[bool],
    may_clamp: &[bool],
    pinned: &[bool],
    extra: &[Edge],
) -> Result<Vec<f64>, Conflict> {
    let n_points = p.owner_of.len();
    let mut classes = Classes::new(n_points);
    let live = |point: usize| point == ZERO || active[p.owner_of[point]];
    for (bi, _) in p
        .block
        .behaviours
        .iter()
        .enumerate()
        .filter(|(b, _)| active[*b] && p.rigid[*b])
    {
        let pts = p.points(bi);
        for i in pts.start + 1..pts.end {
            classes.union(i, i - 1, p.phases[i - 1]);
        }
    }
    for e in p.edges.iter().chain(extra) {
        match e.owner {
            Owner::Behaviour(b) if !active[b] => continue,
            Owner::Behaviour(b) if !live(e.b) => {
                let target = &p.block.behaviours[p.owner_of[e.b]].id;
                return Err(Conflict::Drop {
                    behaviour: b,
                    ty: WarningType::ImpossibleToSchedule,
                    reason: format!("refers to '{target}', which could not be scheduled"),
                });
            }
            Owner::Constraint { .. } if !live(e.a) || !live(e.b) => continue,
            _ => {}
        }
        if !classes.union(e.a, e.b, e.delta) {
            return Err(blame(
                p,
                e.owner,
                e.a,
                "contradicts the other timing of this behaviour",
            ));
        }
    }
    Propagation::new(p, active, may_clamp, pinned, classes).run()
}

/// The conflict an unsatisfiable equality or inequality causes.
fn blame(p: &Problem, owner: Owner, point: usize, why: &str) -> Conflict {
    match owner {
        Owner::Pin(b) => Conflict::PinFails(b),
        Owner::Behaviour(b) => Conflict::Drop {
            behaviour: b,
            ty: WarningType::ImpossibleToSchedule,
            reason: why.into(),
        },
        Owner::Constraint { constraint, blame } => {
            let c = &p.block.constraints[constraint];
            let behaviour = blame.or((point != ZERO).then(|| p.owner_of[point]));
            match behaviour {
                Some(b) if !c.required => Conflict::Drop {
                    behaviour: b,
                    ty: WarningType::ImpossibleToSchedule,
                    reason: format!("constraint '{}' cannot be met", c.id),
                },
                _ => Conflict::FailBlock(format!("constraint '{}' cannot be met", c.id)),
            }
        }
    }
}

/// Solves a block: drops what cannot be met (with warnings) until the rest is consistent.
pub(super) fn solve_block(
    block: &Block,
    timing: &dyn TimingModel,
    words_per_minute: f64,
) -> Solution {
    let mut warnings = Vec::new();
    let p = problem(block, timing, words_per_minute, &mut warnings);
    let mut s = Solver {
        p: &p,
        active: vec![true; block.behaviours.len()],
        pins: Vec::new(),
        may_clamp: vec![false; block.behaviours.len()],
        warnings,
        failed: None,
    };
    for d in block.dropped.iter().filter(|d| d.required) {
        s.failed = Some(format!(
            "required behaviour '{}' could not be created",
            d.id
        ));
    }
    for (b, invalid) in p.invalid.iter().enumerate() {
        if let Some((ty, reason)) = invalid {
            s.drop(b, *ty, reason);
        }
    }
    let times = s.solve_with_inequalities();
    let times = match (&s.failed, times) {
        (None, Some(t)) => block
            .behaviours
            .iter()
            .enumerate()
            .map(|(b, _)| s.active[b].then(|| t[p.points(b)].to_vec()))
            .collect(),
        _ => vec![None; block.behaviours.len()],
    };
    Solution {
        times,
        warnings: s.warnings,
        failed: s.failed,
    }
}

struct Solver<'a> {
    p: &'a Problem<'a>,
    active: Vec<bool>,
    /// Starts pinned at block start (see [`Conflict::StartsEarly`]).
    pins: Vec<Edge>,
    /// Flexible behaviours that could not be pinned and are clamped instead.
    may_clamp: Vec<bool>,
    warnings: Vec<Feedback>,
    failed: Option<String>,
}

impl Solver<'_> {
    fn drop(&mut self, b: usize, ty: WarningType, reason: &str) {
        let beh = &self.p.block.behaviours[b];
        self.active[b] = false;
        let verdict = if beh.required {
            "required: block fails"
        } else {
            "behaviour dropped"
        };
        self.warnings.push(Feedback::warning(
            ty,
            format!("{}:{}", self.p.block.id, beh.id),
            format!("{reason}; {verdict}"),
            beh.pos,
        ));
        if beh.required && self.failed.is_none() {
            self.failed = Some(format!(
                "required behaviour '{}' cannot be scheduled",
                beh.id
            ));
        }
    }

    /// Acts on a conflict: drops its behaviour or fails the block.
    fn settle(&mut self, conflict: Conflict) {
        match conflict {
            Conflict::Drop {
                behaviour,
                ty,
                reason,
            } => self.drop(behaviour, ty, &reason),
            Conflict::StartsEarly { behaviour, by } => self.drop(
                behaviour,
                WarningType::ImpossibleToSchedule,
                &format!("would have to start {by:.3} s before its block"),
            ),
            Conflict::PinFails(behaviour) => self.drop(
                behaviour,
                WarningType::ImpossibleToSchedule,
                "its timing puts its start before its block",
            ),
            Conflict::FailBlock(reason) => {
                let text = format!("{reason}; required: block fails");
                self.warnings.push(Feedback::warning(
                    WarningType::ImpossibleToSchedule,
                    self.p.block.id.clone(),
                    text,
                    self.p.block.pos,
                ));
                self.failed = Some(reason);
            }
        }
    }

    /// One solve with `extra` equalities; a speech placed before block start by soft
    /// (default-duration) timing is pinned at block start and the block solved again.
    fn attempt(&mut self, extra: &[Edge]) -> Result<Vec<f64>, Conflict> {
        let pinned = self.pins.len();
        loop {
            let edges: Vec<Edge> = extra.iter().chain(&self.pins).copied().collect();
            let mut is_pinned = vec![false; self.active.len()];
            for e in &self.pins {
                if let Owner::Pin(b) = e.owner {
                    is_pinned[b] = true;
                }
            }
            let result = solve_once(self.p, &self.active, &self.may_clamp, &is_pinned, &edges);
            match result {
                Err(Conflict::StartsEarly { behaviour, .. }) if !is_pinned[behaviour] => {
                    let start = self.p.first[behaviour];
                    self.pins.push(Edge {
                        a: start,
                        b: ZERO,
                        delta: 0.0,
                        owner: Owner::Pin(behaviour),
                    });
                }
                // Its own timing puts it before block start: a flexible behaviour is
                // clamped (pipeline.md §1), a speech cannot be.
                Err(Conflict::PinFails(b)) if !self.p.rigid[b] => {
                    self.pins.retain(|e| e.owner != Owner::Pin(b));
                    self.may_clamp[b] = true;
                }
                Err(e) => {
                    self.pins.truncate(pinned);
                    return Err(e);
                }
                ok => return ok,
            }
        }
    }

    /// Solves with `extra` equalities, dropping behaviours until it succeeds.
    fn solve_with_drops(&mut self, extra: &[Edge]) -> Option<Vec<f64>> {
        while self.failed.is_none() {
            match self.attempt(extra) {
                Ok(t) => return Some(t),
                Err(c) => self.settle(c),
            }
        }
        None
    }

    /// The first live inequality not yet handled that `times` violate.
    fn violated(&self, times: &[f64], handled: &[bool]) -> Option<usize> {
        let live = |pt: usize| pt == ZERO || self.active[self.p.owner_of[pt]];
        (0..self.p.inequalities.len()).find(|&i| {
            let q = &self.p.inequalities[i];
            !handled[i] && live(q.x) && live(q.r) && q.violated(times)
        })
    }

    /// Solves, then tightens violated `<before>`/`<after>` constraints into equalities one
    /// at a time; one that cannot hold drops its behaviour (or fails the block if required).
    /// Tightening one may break one met before, so each gets one tightening and is then
    /// checked again at the end.
    fn solve_with_inequalities(&mut self) -> Option<Vec<f64>> {
        let mut extra: Vec<Edge> = Vec::new();
        let mut times = self.solve_with_drops(&extra)?;
        let mut tightened = vec![false; self.p.inequalities.len()];
        while let Some(i) = self.violated(&times, &tightened) {
            tightened[i] = true;
            extra.push(self.p.inequalities[i].as_edge());
            match self.attempt(&extra) {
                Ok(t) => times = t,
                Err(_) => {
                    let q = extra.pop().map_or(self.p.inequalities[i].as_edge(), |e| e);
                    self.settle(blame(self.p, q.owner, q.a, ""));
                    times = self.solve_with_drops(&extra)?;
                }
            }
        }
        let all = vec![false; tightened.len()];
        while let Some(i) = self.violated(&times, &all) {
            let q = self.p.inequalities[i].as_edge();
            self.settle(blame(self.p, q.owner, q.a, ""));
            times = self.solve_with_drops(&extra)?;
        }
        Some(times)
    }
}
