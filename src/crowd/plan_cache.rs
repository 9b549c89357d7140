//! The plan cache: blocks planned once and shared by every agent that receives the same
//! block again. A plan is a pure function of the block's content and of what it is
//! planned on (assets, crowd planning settings), so the key holds both and a hit returns
//! the clip planned before, by reference, to the bit.
//!
//! The key is complete: the block's content is written out field by field
//! ([`super::plan_key`]: behaviours, their kinds, expressivity, sync times as written,
//! constraints, dropped behaviours, composition and dialect), leaving out only what no
//! plan reads: source positions and parse warnings, and, in a one-block document whose
//! references name no block, the block's own id and character (kept where the assets'
//! scene places anything: the character then says where the agent stands and what it
//! sees). The rest posture the block starts from (what the agent's earlier shifts left)
//! is part of the key. The planning inputs are registered once per planner and compared
//! whole ([`PlanInputs`]), so two planners share entries only when their assets and
//! settings are equal. Memory is bounded: the least recently used plans go
//! once their clips' bytes exceed the capacity.

use std::sync::{Arc, Mutex, MutexGuard};

use lru::LruCache;

use super::plan::BlockPlan;
use crate::bml::Document;
use crate::realize::Assets;
use crate::targeting::RestPosture;

/// Everything besides the block a crowd plan depends on.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanInputs {
    /// Body, lexicons and settings (the crowd's path-key rate in their expressivity).
    pub assets: Assets,
    /// Samples per second of the wrist paths for per-frame IK (`None`: no wrist paths).
    pub reach_hz: Option<f32>,
}

/// What a cache did since it was made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CacheStats {
    /// Lookups that found a plan.
    pub hits: u64,
    /// Lookups that did not.
    pub misses: u64,
    /// Plans dropped to stay within the capacity.
    pub evictions: u64,
    /// Plans held now.
    pub entries: usize,
    /// Bytes the held plans take.
    pub bytes: usize,
}

impl CacheStats {
    /// Hits over lookups (0 before the first lookup).
    pub fn hit_rate(&self) -> f64 {
        let lookups = self.hits + self.misses;
        if lookups == 0 {
            0.0
        } else {
            self.hits as f64 / lookups as f64
        }
    }
}

/// A block's key: the planning inputs it was planned on and its content.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct PlanKey {
    inputs: u32,
    content: Box<[u8]>,
}

impl PlanKey {
    /// A 64-bit digest of the key (equal keys, equal digests), for counting distinct
    /// blocks without keeping them.
    pub fn digest(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.hash(&mut h);
        h.finish()
    }
}

/// Planned blocks by key, least recently used dropped first beyond a byte capacity.
/// Shared by the threads that plan (a short lock per lookup and per insert).
#[derive(Debug)]
pub struct PlanCache {
    capacity: usize,
    state: Mutex<State>,
}

#[derive(Debug)]
struct State {
    plans: LruCache<PlanKey, (BlockPlan, usize)>,
    inputs: Vec<Arc<PlanInputs>>,
    stats: CacheStats,
}

impl PlanCache {
    /// A cache holding at most `capacity` bytes of plans (0: nothing is kept).
    pub fn new(capacity: usize) -> PlanCache {
        PlanCache {
            capacity,
            state: Mutex::new(State {
                plans: LruCache::unbounded(),
                inputs: Vec::new(),
                stats: CacheStats::default(),
            }),
        }
    }

    /// The capacity in bytes.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    fn state(&self) -> MutexGuard<'_, State> {
        // A panic while holding the lock leaves the map consistent (every change is one
        // call), so a poisoned lock is still usable.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The id under which plans made on `inputs` are kept: that of equal inputs
    /// registered before, or a new one.
    pub fn register(&self, inputs: &PlanInputs) -> u32 {
        let mut state = self.state();
        if let Some(i) = state.inputs.iter().position(|r| **r == *inputs) {
            return i as u32;
        }
        state.inputs.push(Arc::new(inputs.clone()));
        (state.inputs.len() - 1) as u32
    }

    /// The key of `doc` planned on the inputs registered as `inputs`.
    /// `rest` is the rest posture the block starts from; `in_scene`: the assets' scene
    /// places characters or objects, so the block's character (where it stands, what it
    /// sees) is part of the content.
    pub fn key(inputs: u32, doc: &Document, rest: &RestPosture, in_scene: bool) -> PlanKey {
        PlanKey {
            inputs,
            content: super::plan_key::content(doc, rest, in_scene).into_boxed_slice(),
        }
    }

    /// The plan kept under `key`, if any (it becomes the most recently used).
    pub fn get(&self, key: &PlanKey) -> Option<BlockPlan> {
        let mut state = self.state();
        let found = state.plans.get(key).map(|(plan, _)| plan.clone());
        match found {
            Some(_) => state.stats.hits += 1,
            None => state.stats.misses += 1,
        }
        found
    }

    /// Keeps `plan` under `key`, dropping the least recently used plans beyond the
    /// capacity (a plan larger than the capacity is not kept).
    pub fn insert(&self, key: PlanKey, plan: &BlockPlan) {
        let bytes = plan.clip.heap_bytes() + key.content.len() + std::mem::size_of::<PlanKey>();
        if bytes > self.capacity {
            return;
        }
        let mut state = self.state();
        if let Some((_, old)) = state.plans.put(key, (plan.clone(), bytes)) {
            state.stats.bytes -= old;
        }
        state.stats.bytes += bytes;
        while state.stats.bytes > self.capacity {
            let Some((_, (_, dropped))) = state.plans.pop_lru() else {
                break;
            };
            state.stats.bytes -= dropped;
            state.stats.evictions += 1;
        }
        state.stats.entries = state.plans.len();
    }

    /// What the cache did so far.
    pub fn stats(&self) -> CacheStats {
        self.state().stats
    }
}
