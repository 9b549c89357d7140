//! Giving sync points times: a weighted union-find joins points that must be equal, and
//! propagation times the classes behaviour by behaviour from the timed ones outwards.

use super::feedback::WarningType;
use super::limits::MAX_REFERENCE_CHAIN;
use super::solve::{Conflict, Problem, EPS, ZERO};
use std::collections::VecDeque;

/// Weighted union-find: `t(i) = t(parent) + offset`.
pub(super) struct Classes {
    parent: Vec<usize>,
    offset: Vec<f64>,
}

impl Classes {
    pub fn new(n: usize) -> Classes {
        Classes {
            parent: (0..n).collect(),
            offset: vec![0.0; n],
        }
    }

    /// Root of `i` and `t(i) - t(root)`, compressing the path.
    pub fn find(&mut self, i: usize) -> (usize, f64) {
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
    pub fn union(&mut self, a: usize, b: usize, delta: f64) -> bool {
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

/// Gives classes times, behaviour by behaviour, from the timed classes outwards.
pub(super) struct Propagation<'a> {
    p: &'a Problem<'a>,
    active: &'a [bool],
    /// Flexible behaviours whose start may be clamped to block start (pinning it failed).
    may_clamp: &'a [bool],
    /// Behaviours whose start is pinned at block start: timed before other flexible ones.
    pinned: &'a [bool],
    classes: Classes,
    /// Time of each class root, once known.
    value: Vec<Option<f64>>,
    /// The behaviours with a point in class `r` are `members[member_start[r]..member_start[r + 1]]`.
    members: Vec<usize>,
    member_start: Vec<usize>,
    resolved: Vec<bool>,
    depth: Vec<usize>,
    /// Behaviours to time, with their group, by priority: speech (fixed timing), pinned,
    /// flexible, and flexible ones whose defaults would decide points of untimed others.
    queues: [VecDeque<(usize, usize)>; 4],
    /// Reused by `fill`: known times, indices of known points, filled times.
    scratch: (Vec<Option<f64>>, Vec<usize>, Vec<f64>),
}

impl<'a> Propagation<'a> {
    pub fn new(
        p: &'a Problem<'a>,
        active: &'a [bool],
        may_clamp: &'a [bool],
        pinned: &'a [bool],
        mut classes: Classes,
    ) -> Self {
        // Bucket (class root, behaviour) pairs by root.
        let n = p.owner_of.len();
        let mut roots = Vec::with_capacity(n);
        let mut member_start = vec![0usize; n + 1];
        for b in (0..active.len()).filter(|&b| active[b]) {
            for i in p.points(b) {
                let root = classes.find(i).0;
                roots.push((root, b));
                member_start[root + 1] += 1;
            }
        }
        for r in 0..n {
            member_start[r + 1] += member_start[r];
        }
        let mut fill = member_start.clone();
        let mut members = vec![0; roots.len()];
        for (root, b) in roots {
            members[fill[root]] = b;
            fill[root] += 1;
        }
        let mut s = Propagation {
            p,
            active,
            may_clamp,
            pinned,
            classes,
            value: vec![None; n],
            members,
            member_start,
            resolved: vec![false; active.len()],
            depth: vec![0; active.len()],
            queues: Default::default(),
            scratch: Default::default(),
        };
        let (root, d) = s.classes.find(ZERO);
        s.set(root, -d, 0, 0);
        s
    }

    /// Times class `root` at `v` in `group`, queueing its behaviours.
    fn set(&mut self, root: usize, v: f64, group: usize, depth: usize) {
        self.value[root] = Some(v);
        for k in self.member_start[root]..self.member_start[root + 1] {
            let b = self.members[k];
            if !self.resolved[b] {
                self.depth[b] = depth;
                let level = if self.p.rigid[b] {
                    0
                } else if self.pinned[b] {
                    1
                } else {
                    2
                };
                self.queues[level].push_back((b, group));
            }
        }
    }

    /// Whether timing `b` now would give an untimed class, shared with another untimed
    /// behaviour, a time from `b`'s default durations.
    fn imposes(&mut self, b: usize) -> bool {
        self.p.points(b).any(|i| {
            let root = self.classes.find(i).0;
            if self.value[root].is_some() {
                return false;
            }
            self.members[self.member_start[root]..self.member_start[root + 1]]
                .iter()
                .any(|&o| o != b && !self.resolved[o])
        })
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
        for level in 0..self.queues.len() {
            while let Some((b, group)) = self.queues[level].pop_front() {
                if level == 2 && self.imposes(b) {
                    self.queues[3].push_back((b, group));
                    continue;
                }
                return Some((b, group));
            }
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

    pub fn run(mut self) -> Result<Vec<f64>, Conflict> {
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
            if span[0] < -EPS && (self.p.rigid[b] || !self.may_clamp[b]) {
                return Err(Conflict::StartsEarly {
                    behaviour: b,
                    by: -span[0],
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
        // Scratch buffers reused across behaviours (taken, so `self` stays borrowable).
        let (mut t, mut pinned, mut times) = std::mem::take(&mut self.scratch);
        t.clear();
        for i in pts.clone() {
            let v = self.time(i);
            t.push(v);
        }
        if t.iter().all(Option::is_none) {
            t[0] = Some(0.0); // the first behaviour of a floating group
        }
        pinned.clear();
        pinned.extend((0..t.len()).filter(|&k| t[k].is_some()));
        let out_of_order = || Conflict::Drop {
            behaviour: b,
            ty: WarningType::ImpossibleToSchedule,
            reason: "its sync points would be out of order".into(),
        };
        times.clear();
        times.resize(t.len(), 0.0);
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
        self.scratch = (t, pinned, times);
        Ok(())
    }
}
