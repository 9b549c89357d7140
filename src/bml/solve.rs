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
use super::limits::{MAX_REFERENCE_CHAIN, MAX_TIME};
use super::speech::speech_timeline;
use super::time::TimeRef;
use super::timing::TimingModel;
use super::SourcePos;
use std::collections::{HashMap, VecDeque};

/// Times closer than this are equal (seconds).
const EPS: f64 = 1e-6;
/// The block-start point.
const ZERO: usize = 0;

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
enum Conflict {
    Drop {
        behaviour: usize,
        ty: WarningType,
        reason: String,
    },
    FailBlock(String),
}

/// The fixed description of one block's timing problem.
struct Problem<'b> {
    block: &'b Block,
    /// First point of each behaviour; its points are `first[b]..first[b + 1]`.
    first: Vec<usize>,
    /// Behaviour of each point (`usize::MAX` for ZERO).
    owner_of: Vec<usize>,
    /// Default duration of the phase from each point to the next of its behaviour
    /// (speech: the fixed gaps between its markers).
    phases: Vec<f64>,
    rigid: Vec<bool>,
    edges: Vec<Edge>,
    inequalities: Vec<Inequality>,
    /// Behaviours that cannot be scheduled whatever the rest does (bad references).
    invalid: Vec<Option<(WarningType, String)>>,
}

impl Problem<'_> {
    fn points(&self, b: usize) -> std::ops::Range<usize> {
        self.first[b]..self.first[b + 1]
    }
}

/// A reference resolved to a point, or why it cannot be.
fn resolve(
    index: &HashMap<(&str, &str), usize>,
    block: &Block,
    t: &TimeRef,
) -> Result<(usize, f64), (WarningType, String)> {
    match t {
        TimeRef::Absolute(v) => Ok((ZERO, *v)),
        TimeRef::Sync(r) => match index.get(&(r.behaviour.as_str(), r.sync.as_str())) {
            Some(&p) => Ok((p, r.offset)),
            None if block.dropped.iter().any(|d| d.id == r.behaviour) => Err((
                WarningType::ImpossibleToSchedule,
                format!("refers to '{}', which could not be created", r.behaviour),
            )),
            None if index.keys().any(|(b, _)| *b == r.behaviour) => Err((
                WarningType::NoSuchTarget,
                format!("'{}' has no sync point '{}'", r.behaviour, r.sync),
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
    let mut index = HashMap::new();
    for (bi, b) in block.behaviours.iter().enumerate() {
        p.first.push(p.owner_of.len());
        for name in b.sync_points() {
            index.insert((b.id.as_str(), name), p.owner_of.len());
            p.owner_of.push(bi);
        }
        let count = p.owner_of.len() - p.first[bi];
        let (phases, rigid) = default_phases(b, count, timing, words_per_minute);
        p.phases.extend(phases);
        p.phases.push(0.0); // the last point has no phase after it
        p.rigid.push(rigid);
    }
    p.first.push(p.owner_of.len());
    for (bi, b) in block.behaviours.iter().enumerate() {
        for s in &b.syncs {
            let a = index[&(b.id.as_str(), s.sync.as_str())];
            match resolve(&index, block, &s.time) {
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
            match resolve(&index, block, t) {
                Ok(x) => points.push((x, t.behaviour().map(|_| p.owner_of[x.0]))),
                Err(e) => warn(*pos, e),
            }
        }
        let reference = match c.reference.as_ref().map(|r| resolve(&index, block, r)) {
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
                for ((x, ox), blame) in points {
                    let before = kind == ConstraintKind::Before;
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

/// Weighted union-find: `t(i) = t(parent) + offset`.
struct Classes {
    parent: Vec<usize>,
    offset: Vec<f64>,
}

impl Classes {
    fn new(n: usize) -> Classes {
        Classes {
            parent: (0..n).collect(),
            offset: vec![0.0; n],
        }
    }

    /// Root of `i` and `t(i) - t(root)`, compressing the path.
    fn find(&mut self, i: usize) -> (usize, f64) {
        let mut root = i;
        let mut total = 0.0;
        while self.parent[root] != root {
            total += self.offset[root];
            root = self.parent[root];
        }
        // Second pass: point every node on the path straight at the root.
        let mut node = i;
        let mut remaining = total;
        while self.parent[node] != root && node != root {
            let next = self.parent[node];
            let own = self.offset[node];
            self.parent[node] = root;
            self.offset[node] = remaining;
            remaining -= own;
            node = next;
        }
        (root, total)
    }

    /// Joins `t(a) = t(b) + delta`; false if the classes already disagree.
    fn union(&mut self, a: usize, b: usize, delta: f64) -> bool {
        let (ra, da) = self.find(a);
        let (rb, db) = self.find(b);
        if ra == rb {
            return (da - (db + delta)).abs() <= EPS;
        }
        // t(ra) = t(a) - da = t(b) + delta - da = t(rb) + db + delta - da
        self.parent[ra] = rb;
        self.offset[ra] = db + delta - da;
        true
    }
}

/// One solve of the block with the behaviours in `active` and the extra equalities.
fn solve_once(p: &Problem, active: &[bool], extra: &[Edge]) -> Result<Vec<f64>, Conflict> {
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
    Propagation::new(p, active, classes).run()
}

/// The conflict an unsatisfiable equality or inequality causes.
fn blame(p: &Problem, owner: Owner, point: usize, why: &str) -> Conflict {
    match owner {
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

/// Gives classes times, behaviour by behaviour, from the timed classes outwards.
struct Propagation<'a> {
    p: &'a Problem<'a>,
    active: &'a [bool],
    classes: Classes,
    /// Time of each class root, once known.
    value: Vec<Option<f64>>,
    /// Group of each class root: 0 is anchored to block start, others float.
    group: Vec<usize>,
    members: HashMap<usize, Vec<usize>>,
    resolved: Vec<bool>,
    depth: Vec<usize>,
    queue: VecDeque<(usize, usize)>,
}

impl<'a> Propagation<'a> {
    fn new(p: &'a Problem<'a>, active: &'a [bool], mut classes: Classes) -> Self {
        let mut members: HashMap<usize, Vec<usize>> = HashMap::new();
        for b in (0..active.len()).filter(|&b| active[b]) {
            for i in p.points(b) {
                let root = classes.find(i).0;
                let m = members.entry(root).or_default();
                if m.last() != Some(&b) {
                    m.push(b);
                }
            }
        }
        let n = p.owner_of.len();
        let mut s = Propagation {
            p,
            active,
            classes,
            value: vec![None; n],
            group: vec![0; n],
            members,
            resolved: vec![false; active.len()],
            depth: vec![0; active.len()],
            queue: VecDeque::new(),
        };
        let (root, d) = s.classes.find(ZERO);
        s.set(root, -d, 0, 0);
        s
    }

    /// Times class `root` at `v` in `group`, queueing its behaviours (rigid ones first).
    fn set(&mut self, root: usize, v: f64, group: usize, depth: usize) {
        self.value[root] = Some(v);
        self.group[root] = group;
        for &b in self.members.get(&root).map_or(&[][..], Vec::as_slice) {
            if !self.resolved[b] {
                self.depth[b] = depth;
                if self.p.rigid[b] {
                    self.queue.push_front((b, group))
                } else {
                    self.queue.push_back((b, group))
                }
            }
        }
    }

    fn time(&mut self, point: usize) -> Option<f64> {
        let (root, d) = self.classes.find(point);
        self.value[root].map(|v| v + d)
    }

    /// The next behaviour to time: a queued one, else the first untimed one, which starts
    /// a new floating group.
    fn next_behaviour(
        &mut self,
        next_free: &mut usize,
        groups: &mut usize,
    ) -> Option<(usize, usize)> {
        if let Some(next) = self.queue.pop_front() {
            return Some(next);
        }
        while *next_free < self.active.len()
            && (!self.active[*next_free] || self.resolved[*next_free])
        {
            *next_free += 1;
        }
        (*next_free < self.active.len()).then(|| {
            *groups += 1;
            (*next_free, *groups - 1)
        })
    }

    fn run(mut self) -> Result<Vec<f64>, Conflict> {
        let mut group_of = vec![0usize; self.active.len()];
        let mut groups = 1;
        let mut next_free = 0;
        while let Some((b, group)) = self.next_behaviour(&mut next_free, &mut groups) {
            if self.resolved[b] {
                continue;
            }
            if self.depth[b] > MAX_REFERENCE_CHAIN {
                return Err(Conflict::Drop {
                    behaviour: b,
                    ty: WarningType::ImpossibleToSchedule,
                    reason: format!(
                        "timing depends on a chain of more than {MAX_REFERENCE_CHAIN} behaviours"
                    ),
                });
            }
            self.resolved[b] = true;
            group_of[b] = group;
            self.fill(b, group)?;
        }
        // Place each floating group so that its earliest point is at block start.
        let mut shift = vec![f64::NEG_INFINITY; groups];
        shift[0] = 0.0;
        let mut t = vec![0.0; self.p.owner_of.len()];
        for b in (0..self.active.len()).filter(|&b| self.active[b]) {
            for i in self.p.points(b) {
                t[i] = self.time(i).unwrap_or(0.0);
            }
            let g = group_of[b];
            if g > 0 {
                shift[g] = shift[g].max(-t[self.p.first[b]]);
            }
        }
        for b in (0..self.active.len()).filter(|&b| self.active[b]) {
            let pts = self.p.points(b);
            let g = group_of[b];
            for i in pts.clone() {
                t[i] += shift[g];
            }
            let span = &mut t[pts];
            if self.p.rigid[b] && span[0] < -EPS {
                return Err(Conflict::Drop {
                    behaviour: b,
                    ty: WarningType::ImpossibleToSchedule,
                    reason: format!("would have to start {:.3} s before its block", -span[0]),
                });
            }
            if span.windows(2).any(|w| w[1] < w[0] - EPS) {
                return Err(Conflict::Drop {
                    behaviour: b,
                    ty: WarningType::ImpossibleToSchedule,
                    reason: "its sync points would be out of order".into(),
                });
            }
            // Negative start times clamp to block start (pipeline.md §1).
            let mut prev = 0.0f64;
            for v in span.iter_mut() {
                *v = v.max(prev);
                prev = *v;
            }
        }
        Ok(t)
    }

    /// Times every point of behaviour `b` from its timed points and default phases.
    fn fill(&mut self, b: usize, group: usize) -> Result<(), Conflict> {
        let pts = self.p.points(b);
        let phases = &self.p.phases[pts.start..pts.end - 1];
        let mut t: Vec<Option<f64>> = pts.clone().map(|i| self.time(i)).collect();
        if t.iter().all(Option::is_none) {
            t[0] = Some(0.0); // the first behaviour of a floating group
        }
        let pinned: Vec<usize> = (0..t.len()).filter(|&k| t[k].is_some()).collect();
        let out_of_order = || Conflict::Drop {
            behaviour: b,
            ty: WarningType::ImpossibleToSchedule,
            reason: "its sync points would be out of order".into(),
        };
        let mut times: Vec<f64> = vec![0.0; t.len()];
        for w in pinned.windows(2) {
            let (k0, k1) = (w[0], w[1]);
            let (t0, t1) = (t[k0].unwrap_or(0.0), t[k1].unwrap_or(0.0));
            if t1 < t0 - EPS {
                return Err(out_of_order());
            }
            // Stretch or squeeze the default phases between two timed points.
            let total: f64 = phases[k0..k1].iter().sum();
            let mut acc = 0.0;
            for k in k0..=k1 {
                let frac = if total > 0.0 {
                    acc / total
                } else {
                    (k - k0) as f64 / (k1 - k0) as f64
                };
                times[k] = t0 + (t1 - t0) * frac;
                if k < k1 {
                    acc += phases[k];
                }
            }
        }
        let (first, last) = (pinned[0], pinned[pinned.len() - 1]);
        times[first] = t[first].unwrap_or(0.0);
        times[last] = t[last].unwrap_or(0.0);
        for k in (0..first).rev() {
            times[k] = times[k + 1] - phases[k];
        }
        // Anchored to the block: start no earlier than 0, squeezing the phases before.
        if group == 0 && first > 0 && times[0] < 0.0 && times[first] >= 0.0 {
            let total: f64 = phases[..first].iter().sum();
            let mut acc = 0.0;
            for k in 0..first {
                times[k] = times[first] * acc / total;
                acc += phases[k];
            }
        }
        for k in last + 1..times.len() {
            times[k] = times[k - 1] + phases[k - 1];
        }
        let depth = self.depth[b] + 1;
        for (k, i) in pts.enumerate() {
            let (root, d) = self.classes.find(i);
            match self.value[root] {
                Some(v) if (v + d - times[k]).abs() > EPS => return Err(out_of_order()),
                Some(_) => {}
                None => self.set(root, times[k] - d, group, depth),
            }
        }
        Ok(())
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

    /// Solves with the accepted extra equalities, dropping behaviours until it succeeds.
    fn solve_with_drops(&mut self, extra: &[Edge]) -> Option<Vec<f64>> {
        while self.failed.is_none() {
            match solve_once(self.p, &self.active, extra) {
                Ok(t) => return Some(t),
                Err(Conflict::Drop {
                    behaviour,
                    ty,
                    reason,
                }) => self.drop(behaviour, ty, &reason),
                Err(Conflict::FailBlock(reason)) => {
                    self.warnings.push(Feedback::warning(
                        WarningType::ImpossibleToSchedule,
                        self.p.block.id.clone(),
                        format!("{reason}; required: block fails"),
                        self.p.block.pos,
                    ));
                    self.failed = Some(reason);
                }
            }
        }
        None
    }

    /// Solves, then tightens violated `<before>`/`<after>` constraints into equalities one
    /// at a time; one that cannot hold drops its behaviour (or fails the block if required).
    fn solve_with_inequalities(&mut self) -> Option<Vec<f64>> {
        let mut extra: Vec<Edge> = Vec::new();
        let mut times = self.solve_with_drops(&extra)?;
        let mut done = vec![false; self.p.inequalities.len()];
        while let Some(i) = (0..done.len()).find(|&i| {
            let q = &self.p.inequalities[i];
            let live = |pt: usize| pt == ZERO || self.active[self.p.owner_of[pt]];
            !done[i] && live(q.x) && live(q.r) && q.violated(&times)
        }) {
            done[i] = true;
            let q = self.p.inequalities[i];
            extra.push(q.as_edge());
            match solve_once(self.p, &self.active, &extra) {
                Ok(t) => times = t,
                Err(_) => {
                    extra.pop();
                    match blame(self.p, q.as_edge().owner, q.x, "") {
                        Conflict::Drop {
                            behaviour,
                            ty,
                            reason,
                        } => self.drop(behaviour, ty, &reason),
                        Conflict::FailBlock(reason) => {
                            self.warnings.push(Feedback::warning(
                                WarningType::ImpossibleToSchedule,
                                self.p.block.id.clone(),
                                format!("{reason}; required: block fails"),
                                self.p.block.pos,
                            ));
                            self.failed = Some(reason);
                        }
                    }
                    times = self.solve_with_drops(&extra)?;
                }
            }
        }
        // Tightening one inequality may break an earlier one that was then met.
        let broken = self.p.inequalities.iter().find(|q| {
            let live = |pt: usize| pt == ZERO || self.active[self.p.owner_of[pt]];
            live(q.x) && live(q.r) && q.violated(&times)
        });
        if let Some(q) = broken {
            if let Conflict::Drop {
                behaviour,
                ty,
                reason,
            } = blame(self.p, q.as_edge().owner, q.x, "")
            {
                self.drop(behaviour, ty, &reason);
                return self.solve_with_drops(&extra);
            }
        }
        Some(times)
    }
}
