//! Fixed per-frame time budgets: measure, smooth, predict, and degrade the least
//! significant packs first when a frame would overrun; restore them when there is room.
//!
//! Costs are exponential moving averages of measured seconds: per pack update (the
//! sample + FK pass), per planned block arrival, and the rest of the frame. The
//! prediction for the next frame is `rest + Σ_packs pack_cost / interval`. Level changes
//! are throttled per pack (`min_frames_per_level`) so quality does not flicker.

use std::path::Path;

use serde::Deserialize;

use crate::diag::{from_ron, InputError};
use crate::engine::Engine;

/// Crowd settings (`data/config/crowd.ron` documents each field).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrowdConfig {
    pub budget_ms: Option<f32>,
    pub planning_share: f32,
    pub path_keys_per_second: f32,
    pub intervals: Vec<u32>,
    pub max_hold_frames: u32,
    pub min_frames_per_level: u32,
    pub restore_headroom: f32,
    pub smoothing: f32,
}

impl Default for CrowdConfig {
    fn default() -> Self {
        Self::from_ron_str(
            include_str!("../../data/config/crowd.ron"),
            "<builtin crowd.ron>",
        )
        .expect("the built-in crowd config is valid (checked by tests)")
    }
}

impl CrowdConfig {
    pub fn load(path: &Path) -> Result<CrowdConfig, InputError> {
        let (origin, text) = crate::diag::read_text(path)?;
        Self::from_ron_str(&text, &origin)
    }

    /// Parses and checks ranges.
    pub fn from_ron_str(text: &str, origin: &str) -> Result<CrowdConfig, InputError> {
        let c: CrowdConfig = from_ron(text, origin)?;
        let bad = |field: &str, msg: &str| Err(InputError::near(origin, text, field, msg));
        if let Some(b) = c.budget_ms {
            if !(b.is_finite() && b > 0.0 && b <= 10_000.0) {
                return bad("budget_ms", "budget_ms must lie in (0, 10000]");
            }
        }
        if !(c.planning_share.is_finite() && (0.0..=1.0).contains(&c.planning_share)) {
            return bad("planning_share", "planning_share must lie in [0, 1]");
        }
        if !(c.path_keys_per_second.is_finite()
            && c.path_keys_per_second > 0.0
            && c.path_keys_per_second <= 200.0)
        {
            return bad(
                "path_keys_per_second",
                "path_keys_per_second must lie in (0, 200]",
            );
        }
        if c.intervals.first() != Some(&1) || c.intervals.windows(2).any(|w| w[1] <= w[0]) {
            return bad("intervals", "intervals must start at 1 and increase");
        }
        if c.intervals.iter().any(|&i| i > c.max_hold_frames + 1) {
            return bad(
                "intervals",
                "an interval above max_hold_frames + 1 would hold packs too long",
            );
        }
        if !(c.restore_headroom.is_finite() && (0.1..=1.0).contains(&c.restore_headroom)) {
            return bad("restore_headroom", "restore_headroom must lie in [0.1, 1]");
        }
        if !(c.smoothing.is_finite() && c.smoothing > 0.0 && c.smoothing <= 1.0) {
            return bad("smoothing", "smoothing must lie in (0, 1]");
        }
        Ok(c)
    }
}

/// An exponential moving average that starts at its first sample.
#[derive(Debug, Clone, Copy, Default)]
struct Ema(Option<f64>);

impl Ema {
    fn add(&mut self, x: f64, weight: f64) {
        self.0 = Some(self.0.map_or(x, |m| m + weight * (x - m)));
    }

    fn get(&self) -> f64 {
        self.0.unwrap_or(0.0)
    }
}

/// Per-pack levels of detail under a budget.
#[derive(Debug, Clone)]
pub struct Budget {
    cfg: CrowdConfig,
    /// Level per pack (index into `cfg.intervals`).
    level: Vec<u8>,
    /// Frame of each pack's last level change (None: never changed).
    changed: Vec<Option<u32>>,
    /// Packs from least to most significant.
    order: Vec<usize>,
    pack_cost: Ema,
    arrival_cost: Ema,
    rest_cost: Ema,
}

impl Budget {
    /// `significance[p]` ranks pack p (higher matters more).
    pub fn new(cfg: CrowdConfig, significance: &[f32]) -> Budget {
        let mut order: Vec<usize> = (0..significance.len()).collect();
        order.sort_by(|&a, &b| significance[a].total_cmp(&significance[b]));
        Budget {
            level: vec![0; significance.len()],
            changed: vec![None; significance.len()],
            order,
            cfg,
            pack_cost: Ema::default(),
            arrival_cost: Ema::default(),
            rest_cost: Ema::default(),
        }
    }

    /// Re-ranks the packs (e.g. after the camera moved); levels stay as they are.
    pub fn set_significance(&mut self, significance: &[f32]) {
        self.order
            .sort_by(|&a, &b| significance[a].total_cmp(&significance[b]));
    }

    pub fn config(&self) -> &CrowdConfig {
        &self.cfg
    }

    fn budget_s(&self) -> Option<f64> {
        self.cfg.budget_ms.map(|b| f64::from(b) / 1e3)
    }

    /// Records a frame: the sample+FK pass took `pass_s` for `updated` packs, planning
    /// took `plan_s` for `arrivals` blocks, and everything else `rest_s`.
    pub fn observe(
        &mut self,
        pass_s: f64,
        updated: usize,
        plan_s: f64,
        arrivals: usize,
        rest_s: f64,
    ) {
        let w = f64::from(self.cfg.smoothing);
        if updated > 0 {
            self.pack_cost.add(pass_s / updated as f64, w);
        }
        if arrivals > 0 {
            self.arrival_cost.add(plan_s / arrivals as f64, w);
        }
        self.rest_cost.add(rest_s, w);
    }

    /// How many block arrivals fit into the planning share this frame (all without a
    /// budget; at least one so planning never starves).
    pub fn arrival_allowance(&self) -> usize {
        match (self.budget_s(), self.arrival_cost.0) {
            (Some(b), Some(c)) if c > 0.0 => {
                ((b * f64::from(self.cfg.planning_share) / c) as usize).max(1)
            }
            _ => usize::MAX,
        }
    }

    /// Predicted seconds of the sample+FK pass and the rest at the current levels.
    pub fn predicted_s(&self) -> f64 {
        let per_frame: f64 = self
            .level
            .iter()
            .map(|&l| 1.0 / f64::from(self.cfg.intervals[l as usize]))
            .sum();
        self.rest_cost.get() + self.pack_cost.get() * per_frame
    }

    /// Adjusts levels for the next frame and applies them to `engine`; returns the
    /// number of packs whose level changed.
    pub fn adjust(&mut self, frame: u32, engine: &mut Engine) -> usize {
        let Some(frame_budget) = self.budget_s() else {
            return 0;
        };
        // Planning has its own share (see `arrival_allowance`); the packs and the rest of
        // the frame get what is left.
        let budget = frame_budget * f64::from(1.0 - self.cfg.planning_share);
        let top = (self.cfg.intervals.len() - 1) as u8;
        let mut predicted = self.predicted_s();
        let cost = self.pack_cost.get();
        let rate = |l: u8| 1.0 / f64::from(self.cfg.intervals[l as usize]);
        let may_change = |p: usize, changed: &[Option<u32>]| {
            changed[p].is_none_or(|c| frame.wrapping_sub(c) >= self.cfg.min_frames_per_level)
        };
        let mut changes = 0;
        if predicted > budget {
            // Least significant first, each pack down the whole ladder before the next
            // one is touched, so the most significant keep full quality as long as
            // possible; an overrun is fixed at once, only restoring waits out the throttle.
            for &p in &self.order {
                if predicted <= budget {
                    break;
                }
                while predicted > budget
                    && self.level[p] < top
                    && (self.changed[p] == Some(frame) || may_change(p, &self.changed))
                {
                    predicted -= cost * (rate(self.level[p]) - rate(self.level[p] + 1));
                    self.level[p] += 1;
                    self.changed[p] = Some(frame);
                    changes += 1;
                }
            }
        } else {
            // Most significant first, while the frame stays under the headroom.
            let room = budget * f64::from(self.cfg.restore_headroom);
            for &p in self.order.iter().rev() {
                if self.level[p] == 0 || !may_change(p, &self.changed) {
                    continue;
                }
                let next = predicted + cost * (rate(self.level[p] - 1) - rate(self.level[p]));
                if next > room {
                    break;
                }
                predicted = next;
                self.level[p] -= 1;
                self.changed[p] = Some(frame);
                changes += 1;
            }
        }
        if changes > 0 {
            for (p, &l) in self.level.iter().enumerate() {
                engine.set_interval(p, self.cfg.intervals[l as usize]);
            }
        }
        changes
    }

    /// Packs below full quality now.
    pub fn degraded_packs(&self) -> usize {
        self.level.iter().filter(|&&l| l > 0).count()
    }

    pub fn level(&self, pack: usize) -> u8 {
        self.level[pack]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{Clip, Engine};
    use crate::pose::Pose;
    use crate::skeleton::Skeleton;
    use std::sync::Arc;

    fn engine(packs: usize) -> Engine {
        let skel = Arc::new(Skeleton::default_body());
        let clip = Arc::new(Clip::hold(&Pose::rest(&skel)));
        let mut e = Engine::new(skel);
        for _ in 0..packs * crate::engine::LANES {
            e.add_agent(Arc::clone(&clip));
        }
        e
    }

    fn config(budget_ms: Option<f32>) -> CrowdConfig {
        CrowdConfig {
            budget_ms,
            min_frames_per_level: 5,
            ..CrowdConfig::default()
        }
    }

    #[test]
    fn overruns_degrade_least_significant_first_and_room_restores() {
        let mut e = engine(10);
        let significance: Vec<f32> = (0..10).map(|p| p as f32).collect();
        let cfg = CrowdConfig {
            smoothing: 1.0,
            planning_share: 0.0,
            ..config(Some(6.0))
        };
        // With half the frame reserved for planning the packs get 3 ms: all ten degrade.
        let mut shared = Budget::new(
            CrowdConfig {
                planning_share: 0.5,
                ..cfg.clone()
            },
            &significance,
        );
        shared.observe(0.010, 10, 0.0, 0, 0.0);
        assert!(
            shared.adjust(100, &mut engine(10)) > 10,
            "packs drop several levels at once"
        );
        assert!(shared.predicted_s() <= 0.003 + 1e-9);
        // 10 packs at 1 ms each against a 6 ms budget.
        let mut b = Budget::new(cfg, &significance);
        b.observe(0.010, 10, 0.0, 0, 0.0);
        // The least significant packs go down the whole ladder (1 → 1/8 saves 0.875 ms
        // each) before the next is touched: four of them, then one level of pack 4.
        assert_eq!(b.adjust(100, &mut e), 13);
        assert!((b.predicted_s() - 0.006).abs() < 1e-9);
        let levels: Vec<u8> = (0..10).map(|p| b.level(p)).collect();
        assert_eq!(levels, [3, 3, 3, 3, 1, 0, 0, 0, 0, 0]);
        assert_eq!((e.interval(0), e.interval(4), e.interval(9)), (8, 2, 1));
        // Cheaper packs (0.7 ms): there is room, but changes are throttled at first.
        b.observe(0.0007 * 6.0, 6, 0.0, 0, 0.0);
        assert_eq!(b.adjust(102, &mut e), 0);
        // Then the most significant degraded packs come back a level each while the
        // prediction stays under the headroom (4.2 → 4.55 → 4.64 → 4.73 ms ≤ 4.8 ms).
        assert_eq!(b.adjust(200, &mut e), 3);
        let levels: Vec<u8> = (0..10).map(|p| b.level(p)).collect();
        assert_eq!(levels, [3, 3, 2, 2, 0, 0, 0, 0, 0, 0]);
        assert_eq!(b.degraded_packs(), 4);
        // The camera moves: pack 0 now matters most and is restored first.
        let mut moved = significance.clone();
        moved[0] = 100.0;
        b.set_significance(&moved);
        b.observe(0.0006 * 6.0, 6, 0.0, 0, 0.0);
        assert_eq!(b.adjust(300, &mut e), 4);
        assert_eq!(b.level(0), 2);
    }

    #[test]
    fn without_a_budget_nothing_degrades() {
        let mut e = engine(4);
        let mut b = Budget::new(config(None), &[0.0; 4]);
        b.observe(10.0, 4, 10.0, 3, 10.0);
        assert_eq!(b.adjust(1000, &mut e), 0);
        assert_eq!(b.degraded_packs(), 0);
        assert_eq!(b.arrival_allowance(), usize::MAX);
    }

    #[test]
    fn config_ranges_are_checked() {
        let text = include_str!("../../data/config/crowd.ron");
        for (from, to) in [
            ("intervals: [1, 2, 4, 8]", "intervals: [2, 4]"),
            ("smoothing: 0.1", "smoothing: 0"),
            ("budget_ms: None", "budget_ms: Some(-1)"),
            ("max_hold_frames: 7", "max_hold_frames: 2"),
        ] {
            let e = CrowdConfig::from_ron_str(&text.replace(from, to), "c.ron").unwrap_err();
            assert!(e.line > 1, "{from}: {e}");
        }
    }
}
