//! The sync solver: turns one block's sync specs and constraints into block-relative
//! times for every sync point of every behaviour.
//!
//! Equalities (sync attributes, `<synchronize>`, speech's fixed marker offsets) join sync
//! points into classes with a weighted union-find: each point is its class root plus an
//! offset, so references resolve in any order and a cycle is only a problem when its
//! offsets disagree. Absolute times join the block-start point. Classes then get times by
//! propagation: a behaviour with a timed point fills its other points from its default phase
//! durations (stretched between two timed points), which times further classes; speech goes
//! first, and a flexible behaviour whose defaults would decide another untimed behaviour's
//! point waits until nothing firmer is left. A group of behaviours with no absolute time is
//! placed so its earliest start is 0. A behaviour that defaults pushed before block start is
//! pinned at 0 and the block solved again (if its own timing forbids that, a speech is
//! dropped and a flexible behaviour clamped). `<before>`/`<after>` are checked afterwards;
//! a violated one is tightened into an equality. A behaviour that cannot be met is dropped
//! and the rest solved again.

use super::ast::{BehaviourKind, Block};
use super::feedback::{Feedback, WarningType};
use super::problem::{problem, Edge, OtherBlocks, Owner, Problem, Voiced};
use super::propagate::{Propagation, Workspace};
use super::timing_model::TimingModel;
use super::SourcePos;

/// Times closer than this are equal (seconds).
pub(super) const EPS: f64 = 1e-6;
/// The block-start point.
pub(super) const ZERO: usize = 0;

/// One block's solution: the times of every sync point, behaviour by behaviour.
pub(super) struct Solution {
    /// Times of all points; behaviour `b`'s are `times[first[b]..first[b + 1]]`.
    times: Vec<f64>,
    first: Vec<usize>,
    /// Behaviours scheduled (the others were dropped), in `Block::behaviours` order.
    scheduled: Vec<bool>,
    /// Behaviours the body can create; the others are timed (what is tied to them keeps
    /// its times) but not played.
    pub created: Vec<bool>,
    pub warnings: Vec<Feedback>,
    /// Why the whole block fails (a `<required>` part cannot be met, or it was refused).
    pub failed: Option<String>,
}

impl Solution {
    /// A block that fails without being solved.
    pub(super) fn failed(block: &Block, why: &str) -> Solution {
        Solution {
            times: Vec::new(),
            first: Vec::new(),
            scheduled: vec![false; block.behaviours.len()],
            created: vec![false; block.behaviours.len()],
            warnings: Vec::new(),
            failed: Some(why.to_string()),
        }
    }

    /// The times of behaviour `b`'s sync points, in sync order; `None` if it was dropped.
    pub(super) fn times(&self, b: usize) -> Option<&[f64]> {
        self.scheduled[b].then(|| &self.times[self.first[b]..self.first[b + 1]])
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
    /// A speech whose markers carry times has a `start`/`end` that contradicts them:
    /// the markers win, the attribute is ignored.
    SpeechTimes(usize),
    Drop {
        behaviour: usize,
        ty: WarningType,
        reason: String,
    },
    FailBlock(String),
}

/// One solve of the block with the behaviours in `active` and the extra equalities.
fn solve_once(
    p: &Problem,
    active: &[bool],
    may_clamp: &[bool],
    pinned: &[bool],
    ignored: &[bool],
    extra: [&[Edge]; 2],
    ws: &mut Workspace,
) -> Result<Vec<f64>, Conflict> {
    let classes = &mut ws.classes;
    classes.reset(p.owner_of.len());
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
    let edges = p.edges.iter().zip(ignored).filter(|(_, i)| !**i);
    for e in edges.map(|(e, _)| e).chain(extra[0]).chain(extra[1]) {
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
            if let Owner::Behaviour(b) = e.owner {
                if ignorable_speech_sync(p, ignored, b).is_some() {
                    return Err(Conflict::SpeechTimes(b));
                }
            }
            return Err(blame(
                p,
                e.owner,
                e.a,
                "contradicts the other timing of this behaviour",
            ));
        }
    }
    Propagation::new(p, active, may_clamp, pinned, ws).run()
}

/// For a speech whose markers carry times, the point (its `end`, else its `start`) whose
/// own sync attributes may be ignored, if any are not yet.
fn ignorable_speech_sync(p: &Problem, ignored: &[bool], b: usize) -> Option<usize> {
    let BehaviourKind::Speech(s) = &p.block.behaviours[b].kind else {
        return None;
    };
    if !s.has_timed_markers() {
        return None;
    }
    let points = p.points(b);
    let own_at = |point: usize| {
        p.edges
            .iter()
            .zip(ignored)
            .any(|(e, i)| !i && e.owner == Owner::Behaviour(b) && e.a == point)
    };
    [points.end - 1, points.start]
        .into_iter()
        .find(|&pt| own_at(pt))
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
    voiced: Voiced,
    other: OtherBlocks,
) -> Solution {
    let mut warnings = Vec::new();
    let p = problem(block, timing, voiced, other, &mut warnings);
    let mut s = Solver {
        p: &p,
        active: vec![true; block.behaviours.len()],
        pins: Vec::new(),
        is_pinned: vec![false; block.behaviours.len()],
        may_clamp: vec![false; block.behaviours.len()],
        ignored: vec![false; p.edges.len()],
        ws: Workspace::default(),
        warnings,
        failed: None,
    };
    for d in block.dropped.iter().filter(|d| d.required) {
        let id = format!("{}:{}", block.id, d.id);
        // At the warning that says why it could not be created.
        let pos = block
            .warnings
            .iter()
            .find(|w| w.id == id)
            .and_then(|w| {
                Some(SourcePos {
                    line: w.line?,
                    column: w.column?,
                })
            })
            .unwrap_or(block.pos);
        let reason = format!("required behaviour '{}' could not be created", d.id);
        s.warnings.push(Feedback::warning(
            WarningType::ImpossibleToSchedule,
            id,
            format!("{reason}; required: block fails"),
            pos,
        ));
        s.failed.get_or_insert(reason);
    }
    for (b, invalid) in p.invalid.iter().enumerate() {
        if let Some((ty, reason)) = invalid {
            s.drop(b, *ty, reason);
        }
    }
    let mut created = vec![true; block.behaviours.len()];
    for (b, beh) in block.behaviours.iter().enumerate() {
        let Some((ty, reason)) = timing.refusal(beh) else {
            continue;
        };
        created[b] = false;
        // Targeting warns about one that is not required when it plays the block.
        if beh.required && s.active[b] {
            s.drop(b, ty, &reason);
        }
    }
    let (times, scheduled) = match (s.solve_with_inequalities(), &s.failed) {
        (Some(t), None) => (t, s.active),
        _ => (Vec::new(), vec![false; block.behaviours.len()]),
    };
    let (warnings, failed) = (s.warnings, s.failed);
    Solution {
        times,
        first: p.first,
        scheduled,
        created,
        warnings,
        failed,
    }
}

struct Solver<'a> {
    p: &'a Problem<'a>,
    active: Vec<bool>,
    /// Starts pinned at block start (see [`Conflict::StartsEarly`]), and which are.
    pins: Vec<Edge>,
    is_pinned: Vec<bool>,
    /// Flexible behaviours that could not be pinned and are clamped instead.
    may_clamp: Vec<bool>,
    /// Edges left out: a timed speech's own `start`/`end` that contradicted its markers.
    ignored: Vec<bool>,
    ws: Workspace,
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

    /// Says that `b`'s times before block start are clamped to it: the constraints that
    /// put them there no longer hold, so the user hears of it.
    fn warn_clamped(&mut self, b: usize) {
        let beh = &self.p.block.behaviours[b];
        self.warnings.push(Feedback::warning(
            WarningType::ImpossibleToSchedule,
            format!("{}:{}", self.p.block.id, beh.id),
            "its timing puts its start before its block; its times before block start \
             are clamped to it"
                .to_string(),
            beh.pos,
        ));
    }

    /// Leaves out a timed speech's own `end` (else `start`), which contradicts its markers.
    fn ignore_speech_sync(&mut self, b: usize) {
        let Some(point) = ignorable_speech_sync(self.p, &self.ignored, b) else {
            return;
        };
        for (e, i) in self.p.edges.iter().zip(&mut self.ignored) {
            if e.owner == Owner::Behaviour(b) && e.a == point {
                *i = true;
            }
        }
        let beh = &self.p.block.behaviours[b];
        let sync = if point == self.p.first[b] {
            "start"
        } else {
            "end"
        };
        let pos = beh
            .syncs
            .iter()
            .find(|s| s.sync == sync)
            .map_or(beh.pos, |s| s.pos);
        self.warnings.push(Feedback::warning(
            WarningType::ImpossibleToSchedule,
            format!("{}:{}", self.p.block.id, beh.id),
            format!("'{sync}' contradicts the times of its markers, which win; '{sync}' ignored"),
            pos,
        ));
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
            Conflict::SpeechTimes(behaviour) => self.ignore_speech_sync(behaviour),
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
            let result = solve_once(
                self.p,
                &self.active,
                &self.may_clamp,
                &self.is_pinned,
                &self.ignored,
                [extra, &self.pins],
                &mut self.ws,
            );
            match result {
                Err(Conflict::StartsEarly { behaviour, .. }) if !self.is_pinned[behaviour] => {
                    let start = self.p.first[behaviour];
                    self.pins.push(Edge {
                        a: start,
                        b: ZERO,
                        delta: 0.0,
                        owner: Owner::Pin(behaviour),
                    });
                    self.is_pinned[behaviour] = true;
                }
                // A timed speech whose own `end` pulls it before block start: its
                // markers win over the attribute.
                Err(Conflict::PinFails(b))
                    if ignorable_speech_sync(self.p, &self.ignored, b).is_some() =>
                {
                    self.pins.retain(|e| e.owner != Owner::Pin(b));
                    self.is_pinned[b] = false;
                    self.ignore_speech_sync(b);
                }
                // Its own timing puts it before block start: a flexible behaviour is
                // clamped (pipeline.md §1), a speech cannot be.
                Err(Conflict::PinFails(b)) if !self.p.rigid[b] => {
                    self.pins.retain(|e| e.owner != Owner::Pin(b));
                    self.is_pinned[b] = false;
                    if !self.may_clamp[b] {
                        self.may_clamp[b] = true;
                        self.warn_clamped(b);
                    }
                }
                Err(e) => {
                    let keep = pinned.min(self.pins.len());
                    for e in self.pins.drain(keep..) {
                        if let Owner::Pin(b) = e.owner {
                            self.is_pinned[b] = false;
                        }
                    }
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

    /// The live inequalities not yet handled that `times` violate.
    fn violated(&self, times: &[f64], handled: &[bool]) -> Vec<usize> {
        let live = |pt: usize| pt == ZERO || self.active[self.p.owner_of[pt]];
        (0..self.p.inequalities.len())
            .filter(|&i| {
                let q = &self.p.inequalities[i];
                !handled[i] && live(q.x) && live(q.r) && q.violated(times)
            })
            .collect()
    }

    /// Solves, then tightens violated `<before>`/`<after>` constraints into equalities: all
    /// violated ones at once when that solves (one solve instead of one each), else one at a
    /// time; one that cannot hold drops its behaviour (or fails the block if required).
    /// Tightening may break one met before, so each is tightened once and all are checked
    /// again at the end.
    fn solve_with_inequalities(&mut self) -> Option<Vec<f64>> {
        let mut extra: Vec<Edge> = Vec::new();
        let mut times = self.solve_with_drops(&extra)?;
        let mut tightened = vec![false; self.p.inequalities.len()];
        loop {
            let batch = self.violated(&times, &tightened);
            let Some(&first) = batch.first() else { break };
            if batch.len() > 1 {
                let kept = extra.len();
                extra.extend(batch.iter().map(|&i| self.p.inequalities[i].as_edge()));
                if let Ok(t) = self.attempt(&extra) {
                    batch.iter().for_each(|&i| tightened[i] = true);
                    times = t;
                    continue;
                }
                extra.truncate(kept);
            }
            tightened[first] = true;
            let q = self.p.inequalities[first].as_edge();
            extra.push(q);
            match self.attempt(&extra) {
                Ok(t) => times = t,
                Err(_) => {
                    extra.pop();
                    self.settle(blame(self.p, q.owner, q.a, ""));
                    times = self.solve_with_drops(&extra)?;
                }
            }
        }
        let all = vec![false; tightened.len()];
        while let Some(&i) = self.violated(&times, &all).first() {
            let q = self.p.inequalities[i].as_edge();
            self.settle(blame(self.p, q.owner, q.a, ""));
            times = self.solve_with_drops(&extra)?;
        }
        Some(times)
    }
}
