//! How varied the blocks a crowd planned were: distinct blocks per thousand arrivals
//! (by plan key, so ids and agents do not count), and the spread of the gestures'
//! expressivity, start times and the blocks' lengths. A plan cache's hit rate means
//! something only beside these figures: a feed made easier would show here.

use std::collections::HashSet;

use crate::bml::{BehaviourKind, Document, Expressivity, TimeRef};

/// Arrivals per window over which distinct blocks are counted.
pub const WINDOW: usize = 1000;

/// Count, mean, standard deviation, minimum and maximum of a series (Welford's update).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Values counted.
    pub n: u64,
    /// Their mean.
    pub mean: f64,
    m2: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
}

impl Default for Spread {
    fn default() -> Self {
        Spread {
            n: 0,
            mean: 0.0,
            m2: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl Spread {
    /// Counts `x`.
    pub fn add(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// The population standard deviation (0 for fewer than two values).
    pub fn sd(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            (self.m2 / self.n as f64).sqrt()
        }
    }
}

/// Names of the expressivity parameters, in the order of [`Variety::expressivity`].
pub const PARAMETERS: [&str; 7] = ["spc", "tmp", "fld", "pwr", "rep", "opn", "ten"];

/// The parameters of `e` in [`PARAMETERS`] order.
fn expressivity_values(e: &Expressivity) -> [f32; 7] {
    [e.spc, e.tmp, e.fld, e.pwr, e.rep, e.opn, e.ten]
}

/// What one arriving block brings to the figures (taken while it is planned).
#[derive(Debug, Clone, Default)]
pub struct BlockSample {
    /// The block's plan key digest ([`super::PlanKey::digest`]).
    pub digest: u64,
    /// Each gesture's expressivity as written and its start, when given in seconds.
    pub gestures: Vec<(Expressivity, Option<f64>)>,
}

impl BlockSample {
    /// The sample of `doc`, whose plan key digest is `digest`.
    pub fn of(doc: &Document, digest: u64) -> BlockSample {
        let gestures = doc
            .blocks
            .iter()
            .flat_map(|b| &b.behaviours)
            .filter(|b| matches!(b.kind, BehaviourKind::Gesture(_)))
            .map(|b| {
                let start = b
                    .syncs
                    .iter()
                    .find(|s| s.sync == "start")
                    .and_then(|s| match s.time {
                        TimeRef::Absolute(t) => Some(t),
                        TimeRef::Sync(_) => None,
                    });
                (b.expressivity, start)
            })
            .collect();
        BlockSample { digest, gestures }
    }
}

/// The figures over every block planned so far.
#[derive(Debug, Clone)]
pub struct Variety {
    blocks: u64,
    window: HashSet<u64>,
    in_window: usize,
    /// Distinct blocks in each full window of [`WINDOW`] arrivals.
    pub distinct: Spread,
    /// Gestures per block.
    pub gestures_per_block: Spread,
    /// Per parameter ([`PARAMETERS`] order), over every gesture.
    pub expressivity: [Spread; 7],
    /// Gesture starts within their block, seconds.
    pub gesture_start: Spread,
    /// Blocks' lengths (when each ends after its start), seconds.
    pub block_length: Spread,
}

impl Default for Variety {
    /// No blocks yet; the window holds a full one already, so that counting a block
    /// (in a crowd frame) never allocates.
    fn default() -> Variety {
        Variety {
            blocks: 0,
            window: HashSet::with_capacity(WINDOW),
            in_window: 0,
            distinct: Spread::default(),
            gestures_per_block: Spread::default(),
            expressivity: Default::default(),
            gesture_start: Spread::default(),
            block_length: Spread::default(),
        }
    }
}

impl Variety {
    /// Counts a planned block that lasts `length` seconds.
    pub fn add(&mut self, sample: &BlockSample, length: f32) {
        self.blocks += 1;
        self.window.insert(sample.digest);
        self.in_window += 1;
        if self.in_window == WINDOW {
            self.distinct.add(self.window.len() as f64);
            self.window.clear();
            self.in_window = 0;
        }
        self.gestures_per_block.add(sample.gestures.len() as f64);
        for (e, start) in &sample.gestures {
            for (s, v) in self.expressivity.iter_mut().zip(expressivity_values(e)) {
                s.add(f64::from(v));
            }
            if let Some(t) = start {
                self.gesture_start.add(*t);
            }
        }
        self.block_length.add(f64::from(length));
    }

    /// Blocks counted.
    pub fn blocks(&self) -> u64 {
        self.blocks
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads_and_distinct_windows_count_what_they_see() {
        let mut s = Spread::default();
        for x in [1.0, 2.0, 3.0, 4.0] {
            s.add(x);
        }
        assert_eq!((s.n, s.mean, s.min, s.max), (4, 2.5, 1.0, 4.0));
        assert!((s.sd() - 1.25f64.sqrt()).abs() < 1e-12);
        // Two full windows: every block distinct, then every block one of ten.
        let mut v = Variety::default();
        for i in 0..2 * WINDOW as u64 {
            let digest = if i < WINDOW as u64 { i } else { i % 10 };
            let sample = BlockSample {
                digest,
                gestures: vec![(Expressivity::default(), Some(0.5))],
            };
            v.add(&sample, 2.0);
        }
        assert_eq!(v.blocks(), 2000);
        assert_eq!(
            (v.distinct.n, v.distinct.max, v.distinct.min),
            (2, 1000.0, 10.0)
        );
        assert_eq!(v.gesture_start.mean, 0.5);
        assert_eq!(v.block_length.sd(), 0.0);
    }
}
