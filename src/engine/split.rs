//! The engine's parallel split: one frame's packs cut into chunks that the threads of
//! the pool claim one at a time.
//!
//! Each thread slot owns a run of consecutive chunks and claims its own first (the
//! same packs every frame: warm caches), then what is left of the others' runs (the
//! stealable tail), so a thread that falls behind or is descheduled never stalls the
//! frame, and a thread that joins late (busy with other work of the caller, such as
//! planning) takes over the rest. Claims are atomic increments: no lock, no allocation.
//! Rayon's own adaptive split of a parallel iterator only splits where work is stolen,
//! so a range that one thread started stays with it; claims keep every chunk free to
//! move until it starts.

use std::marker::PhantomData;
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use glam::Vec3;

use super::context::SamplingContext;
use super::pack::{Agent, Pack, ReachWork, StepCtx, Work};
use super::reach::POOLED;
use super::{FrameStats, LANES};

/// The most thread slots; threads beyond share slots.
const MAX_SLOTS: usize = 64;
/// Chunks per slot: small enough for an even finish, large enough to amortise claims.
const CHUNKS_PER_SLOT: usize = 8;
/// The longest a slot task spins at the end for the others to finish.
const LINGER: std::time::Duration = std::time::Duration::from_micros(300);

/// One frame's sample + FK pass (and output copy) over borrowed packs.
pub(super) struct SharedStep<'e> {
    packs: *mut Pack,
    pack_count: usize,
    agents: *mut Agent,
    agent_count: usize,
    /// The output buffer, `agent_count * joints` long.
    world: Option<*mut Vec3>,
    /// One sampling context per slot (at least `slots`).
    contexts: *mut SamplingContext,
    /// Packs per chunk.
    chunk: usize,
    chunks: usize,
    slots: usize,
    /// The next chunk of each slot's run.
    next: [AtomicUsize; MAX_SLOTS],
    /// Slot tasks started and finished (see [`SharedStep::linger`]).
    started: AtomicUsize,
    finished: AtomicUsize,
    ctx: StepCtx<'e>,
    frame: u32,
    dt: f32,
    _borrow: PhantomData<&'e mut [Pack]>,
}

// SAFETY: the raw pointers come from `&'e mut` borrows that the step holds for its
// lifetime; threads reach packs, agents and output only through `claim`, which hands out
// each chunk index at most once, and chunks are disjoint ranges of them; a context only
// through its slot's task, which runs once per step.
unsafe impl Sync for SharedStep<'_> {}

/// What [`SharedStep::new`] borrows.
pub(super) struct StepInput<'e> {
    pub packs: &'e mut [Pack],
    pub agents: &'e mut [Agent],
    pub world: Option<&'e mut [Vec3]>,
    /// At least one per slot: [`SharedStep::slots_for`] of the pool's threads.
    pub contexts: &'e mut [SamplingContext],
    pub ctx: StepCtx<'e>,
    pub frame: u32,
    pub dt: f32,
}

impl<'e> SharedStep<'e> {
    /// Cuts the packs into chunks for `threads` threads.
    pub(super) fn new(input: StepInput<'e>, threads: usize) -> SharedStep<'e> {
        let pack_count = input.packs.len();
        let slots = Self::slots_for(threads);
        assert!(input.contexts.len() >= slots, "a sampling context per slot");
        let chunk = pack_count.div_ceil(slots * CHUNKS_PER_SLOT).max(1);
        let chunks = pack_count.div_ceil(chunk);
        let step = SharedStep {
            packs: input.packs.as_mut_ptr(),
            pack_count,
            agents: input.agents.as_mut_ptr(),
            agent_count: input.agents.len(),
            world: input.world.map(|w| w.as_mut_ptr()),
            contexts: input.contexts.as_mut_ptr(),
            chunk,
            chunks,
            slots,
            next: std::array::from_fn(|_| AtomicUsize::new(0)),
            started: AtomicUsize::new(0),
            finished: AtomicUsize::new(0),
            ctx: input.ctx,
            frame: input.frame,
            dt: input.dt,
            _borrow: PhantomData,
        };
        for s in 0..slots {
            step.next[s].store(step.run_of(s).start, Ordering::Relaxed);
        }
        step
    }

    /// The slots a step on `threads` threads runs.
    pub(super) fn slots_for(threads: usize) -> usize {
        threads.clamp(1, MAX_SLOTS)
    }

    /// Runs the whole pass on the current pool: one task per slot, the first on this
    /// thread, the others for idle workers to take; each runs `before` first and
    /// `after` once no chunk is left to claim.
    pub(super) fn run_all(
        &self,
        before: &(impl Fn() + Sync),
        after: &(impl Fn() + Sync),
    ) -> FrameStats {
        self.fan_out(0..self.slots, before, after)
    }

    fn fan_out(
        &self,
        slots: Range<usize>,
        before: &(impl Fn() + Sync),
        after: &(impl Fn() + Sync),
    ) -> FrameStats {
        if slots.len() <= 1 {
            self.started.fetch_add(1, Ordering::AcqRel);
            before();
            let stats = self.run(slots.start);
            after();
            self.finished.fetch_add(1, Ordering::AcqRel);
            self.linger();
            return stats;
        }
        let mid = slots.start + slots.len() / 2;
        let (a, b) = rayon::join(
            || self.fan_out(slots.start..mid, before, after),
            || self.fan_out(mid..slots.end, before, after),
        );
        a.merge(b)
    }

    /// Slot `slot`'s share: its own run of chunks, then whatever the others left, in
    /// the slot's sampling context.
    fn run(&self, slot: usize) -> FrameStats {
        // SAFETY: `slot < slots <= contexts.len()` (`new`), and `fan_out` runs the task
        // of each slot once, so no other thread holds this context.
        let sc = unsafe { &mut *self.contexts.add(slot) };
        let mut stats = FrameStats::default();
        for k in 0..self.slots {
            let s = (slot + k) % self.slots;
            while let Some(c) = self.claim(s) {
                stats = stats.merge(self.run_chunk(c, sc));
            }
        }
        stats
    }

    /// Waits, spinning, while another slot task still runs (at most [`LINGER`]): a
    /// worker that went idle here would soon fall asleep, and waking it for the next
    /// frame costs more than the frame's tail (50–100 µs on a 2-core VM). A slot task
    /// not started yet is never waited for: this thread may have to run it itself.
    fn linger(&self) {
        let start = Instant::now();
        while self.started.load(Ordering::Acquire) > self.finished.load(Ordering::Acquire)
            && start.elapsed() < LINGER
        {
            std::hint::spin_loop();
        }
    }

    /// The chunks slot `s` owns.
    fn run_of(&self, s: usize) -> Range<usize> {
        s * self.chunks / self.slots..(s + 1) * self.chunks / self.slots
    }

    /// The next unclaimed chunk of slot `s`'s run, if any; each chunk is returned once.
    fn claim(&self, s: usize) -> Option<usize> {
        let c = self.next[s].fetch_add(1, Ordering::Relaxed);
        (c < self.run_of(s).end).then_some(c)
    }

    fn run_chunk(&self, c: usize, sc: &mut SamplingContext) -> FrameStats {
        let packs = c * self.chunk..((c + 1) * self.chunk).min(self.pack_count);
        let agents = packs.start * LANES..(packs.end * LANES).min(self.agent_count);
        let joints = self.ctx.skel.len();
        // SAFETY: chunk `c` was claimed once (`claim`) and its ranges, within the borrowed
        // slices' bounds, overlap no other chunk's.
        let (packs, agents, mut world) = unsafe {
            (
                std::slice::from_raw_parts_mut(self.packs.add(packs.start), packs.len()),
                std::slice::from_raw_parts_mut(self.agents.add(agents.start), agents.len()),
                self.world.map(|w| {
                    std::slice::from_raw_parts_mut(
                        w.add(agents.start * joints),
                        agents.len() * joints,
                    )
                }),
            )
        };
        let mut stats = FrameStats::default();
        let count = agents.len();
        let lanes = |i: usize| (i * LANES).min(count)..((i + 1) * LANES).min(count);
        // Packs go in twos, so that their arms can share solver batches (`Pack::step_pair`).
        let mut i = 0;
        while i < packs.len() {
            let pair = (packs.len() - i).min(POOLED);
            for k in i..i + pair {
                self.prefetch(packs, agents, lanes, k);
            }
            let (first, second) = agents[lanes(i).start..].split_at_mut(lanes(i).len());
            let second = &mut second[..lanes(i + 1).len()];
            let rows = |n: usize| n * joints;
            let (out_first, out_second) = match world.as_deref_mut() {
                Some(w) => {
                    let w = &mut w[rows(lanes(i).start)..rows(lanes(i + 1).end)];
                    let (a, b) = w.split_at_mut(rows(first.len()));
                    (Some(a), Some(b))
                }
                None => (None, None),
            };
            stats = stats.merge(match &mut packs[i..] {
                // Only packs that both sample can share solves; stepped together, each is
                // charged half their time, so a held pack beside a sampling one would be
                // charged half a sample.
                [a, b, ..] if a.samples_next() && b.samples_next() => {
                    self.step_pair([a, b], [first, second], sc, [out_first, out_second])
                }
                [a, b, ..] => self
                    .step_pack(a, first, sc, out_first)
                    .merge(self.step_pack(b, second, sc, out_second)),
                [pack] => self.step_pack(pack, first, sc, out_first),
                [] => unreachable!("i < packs.len()"),
            });
            i += pair;
        }
        stats
    }

    /// Prefetches for pack `i` of a chunk's `agents` (`lanes(i)` its agents' range):
    /// the clips lie behind chains of pointers, away from the packs, so each pack ahead
    /// fetches one more link, which the pack before fetched the pointer to (three ahead
    /// the headers, two ahead the playback data, one ahead the IK parameters the reach
    /// samples index and the key postures of a segment the step enters). Packs that
    /// hold or blend this frame read no clip and are skipped: under a budget most packs
    /// hold, and the playback and parameter prefetches load through the clip header, one
    /// cache miss per agent for nothing.
    fn prefetch(
        &self,
        packs: &[Pack],
        agents: &[Agent],
        lanes: impl Fn(usize) -> Range<usize>,
        i: usize,
    ) {
        let samples = |k: usize| packs.get(k).is_some_and(Pack::samples_next);
        if samples(i + 3) {
            agents[lanes(i + 3)].iter().for_each(Agent::prefetch_clip);
        }
        if samples(i + 2) {
            for a in &agents[lanes(i + 2)] {
                a.prefetch_playback(self.dt);
            }
        }
        if samples(i + 1) {
            for a in &agents[lanes(i + 1)] {
                a.prefetch_params(self.dt);
            }
        }
    }

    fn step_pack(
        &self,
        pack: &mut Pack,
        agents: &mut [Agent],
        sc: &mut SamplingContext,
        world: Option<&mut [Vec3]>,
    ) -> FrameStats {
        crate::profile::zone!("pack");
        let start = self.ctx.timed.then(Instant::now);
        let (work, reach) = pack.step(agents, self.frame, self.dt, &self.ctx, sc, world);
        let busy = start.map(|s| s.elapsed().as_nanos() as u64);
        self.stats(pack, work, reach, busy)
    }

    /// Two packs stepped together ([`Pack::step_pair`]); each is charged half the time.
    fn step_pair(
        &self,
        packs: [&mut Pack; POOLED],
        agents: [&mut [Agent]; POOLED],
        sc: &mut SamplingContext,
        world: [Option<&mut [Vec3]>; POOLED],
    ) -> FrameStats {
        crate::profile::zone!("pack pair");
        let start = self.ctx.timed.then(Instant::now);
        let [a, b] = packs;
        let done = Pack::step_pair(
            [&mut *a, &mut *b],
            agents,
            self.frame,
            self.dt,
            &self.ctx,
            sc,
            world,
        );
        let busy = start.map(|s| s.elapsed().as_nanos() as u64 / POOLED as u64);
        let [(work_a, reach_a), (work_b, reach_b)] = done;
        self.stats(a, work_a, reach_a, busy)
            .merge(self.stats(b, work_b, reach_b, busy))
    }

    /// A pack's statistics for one frame of `work` whose thread time was `busy`
    /// nanoseconds (timed engines), the reach pass's included.
    fn stats(
        &self,
        pack: &mut Pack,
        work: Work,
        reach: ReachWork,
        busy: Option<u64>,
    ) -> FrameStats {
        let mut stats = FrameStats::default();
        stats.packs[work as usize] = 1;
        stats.ik_solves = reach.solves as usize;
        if let Some(busy) = busy {
            stats.busy_ns[work as usize] = busy.saturating_sub(reach.ns);
        }
        if reach.arms > 0 {
            let fewer = self
                .ctx
                .rig
                .is_some_and(|r| pack.ik_iterations < r.iterations);
            stats.ik_arms = reach.arms as usize;
            stats.ik_packs[usize::from(fewer)] = 1;
            stats.ik_ns[usize::from(fewer)] = reach.ns;
        }
        if work != Work::Hold {
            let thread = rayon::current_thread_index().unwrap_or(usize::MAX);
            stats.migrated =
                usize::from(pack.last_thread != thread && pack.last_thread != usize::MAX);
            pack.last_thread = thread;
        }
        stats.max_held = pack.held;
        stats
    }
}
