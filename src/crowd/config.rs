//! Crowd settings (`data/config/crowd.ron`): the per-frame budget, the planning share,
//! the IK rates and the level-of-detail ladder the budget degrades packs along.

use serde::Deserialize;

use crate::diag::{InputError, RonConfig, RonSource};
use crate::engine::Rate;
use crate::ik::IkParams;

/// The most levels a ladder may have.
pub(super) const MAX_LEVELS: usize = 16;

/// One rung of the level-of-detail ladder (`data/config/crowd.ron`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Level {
    /// Every frame, the reach pass at full iterations.
    Full,
    /// Every frame, the reach pass at most this many relaxation iterations (at least
    /// one) from the last frame's girdle, and every level below it too.
    FewerIk(u32),
    /// [`Rate::Interpolate`].
    Interpolate(u32),
    /// [`Rate::Hold`].
    Hold(u32),
}

impl Level {
    /// The engine rate this level plays at.
    pub fn rate(self) -> Rate {
        match self {
            Level::Full | Level::FewerIk(_) => Rate::Full,
            Level::Interpolate(n) => Rate::Interpolate(n),
            Level::Hold(n) => Rate::Hold(n),
        }
    }
}

/// Crowd settings (`data/config/crowd.ron` documents each field).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrowdConfig {
    /// Per-frame budget in milliseconds; `None`: full quality always.
    pub budget_ms: Option<f32>,
    /// The least fraction of the budget for planning newly arrived BML blocks (more
    /// when more are due, as far as the packs can degrade); the others wait.
    pub planning_share: f32,
    /// Path keys per second sampled from crowd agents' wrist paths into key postures.
    pub path_keys_per_second: f32,
    /// Whether agents solve their arms onto the wrist paths at every frame.
    pub per_frame_ik: bool,
    /// Samples per second of the wrist paths the reach pass interpolates, in (0, 1000].
    pub ik_samples_per_second: f32,
    /// The level-of-detail ladder, best first.
    pub levels: Vec<Level>,
    /// No pack keeps its pose longer than this many frames.
    pub max_hold_frames: u32,
    /// A pack keeps a level at least this many frames.
    pub min_frames_per_level: u32,
    /// A degraded pack is restored once the predicted frame with it restored stays under this fraction of the budget.
    pub restore_headroom: f32,
    /// Standard deviations of the frames' error against their prediction held back from the budget, in [0, 5].
    pub overrun_margin: f32,
    /// Weight of the newest measurement in the cost averages, in (0, 1].
    pub smoothing: f32,
    /// Memory the plan cache may hold, megabytes (least recently used plans dropped first).
    pub plan_cache_mb: f32,
}

/// The built-in settings (`data/config/crowd.ron`).
impl Default for CrowdConfig {
    fn default() -> Self {
        Self::builtin()
    }
}

/// Whether `levels` is a ladder: Full first, then fewer IK iterations (decreasing, fewer
/// than at full quality), then interpolating rates, then holding ones, each kind at
/// increasing intervals above 1.
fn is_ladder(levels: &[Level]) -> bool {
    let full_iterations = IkParams::default().max_iterations;
    let rank = |l: &Level| match *l {
        Level::Full => (0, 0),
        Level::FewerIk(n) => (1, -i64::from(n)),
        Level::Interpolate(n) => (2, i64::from(n)),
        Level::Hold(n) => (3, i64::from(n)),
    };
    let fits = |l: &Level| match *l {
        Level::Full => false,
        Level::FewerIk(n) => (1..full_iterations).contains(&n),
        Level::Interpolate(_) | Level::Hold(_) => l.rate().interval() > 1,
    };
    levels.first() == Some(&Level::Full)
        && levels[1..].iter().all(fits)
        && levels.windows(2).all(|w| rank(&w[0]) < rank(&w[1]))
}

/// The reach pass's iteration cap at each level: that of the last [`Level::FewerIk`] at
/// or above it (`None`: full).
pub(super) fn ik_caps(levels: &[Level]) -> Vec<Option<u32>> {
    let mut cap = None;
    levels
        .iter()
        .map(|l| {
            if let Level::FewerIk(n) = *l {
                cap = Some(n);
            }
            cap
        })
        .collect()
}

impl RonConfig for CrowdConfig {
    type File = CrowdConfig;
    const BUILTIN_NAME: &'static str = "crowd.ron";
    const BUILTIN_TEXT: &'static str = include_str!("../../data/config/crowd.ron");

    /// Range-checks every field and checks that the levels form a ladder.
    fn validate(c: CrowdConfig, src: &RonSource<'_>) -> Result<CrowdConfig, InputError> {
        let bad = |field: &str, msg: &str| Err(src.near(field, msg));
        if let Some(b) = c.budget_ms {
            if !(b.is_finite() && b > 0.0 && b <= 10_000.0) {
                return bad("budget_ms", "budget_ms must lie in (0, 10000]");
            }
        }
        if !(c.planning_share.is_finite() && (0.0..=1.0).contains(&c.planning_share)) {
            return bad("planning_share", "planning_share must lie in [0, 1]");
        }
        // A rate in (0, max].
        let rate_ok = |v: f32, max: f32| v.is_finite() && v > 0.0 && v <= max;
        if !rate_ok(c.path_keys_per_second, 200.0) {
            return bad(
                "path_keys_per_second",
                "path_keys_per_second must lie in (0, 200]",
            );
        }
        if !rate_ok(c.ik_samples_per_second, 1000.0) {
            return bad(
                "ik_samples_per_second",
                "ik_samples_per_second must lie in (0, 1000]",
            );
        }
        if !is_ladder(&c.levels) || c.levels.len() > MAX_LEVELS {
            return bad(
                "levels",
                "levels must start at Full, then FewerIk(n) at decreasing n in 1..32, then Interpolate(n) and Hold(n) at increasing n > 1 (16 levels at most)",
            );
        }
        let holds_too_long = |l: &Level| matches!(*l, Level::Hold(n) if n > c.max_hold_frames + 1);
        if c.levels.iter().any(holds_too_long) {
            return bad(
                "levels",
                "a Hold(n) above max_hold_frames + 1 would hold packs too long",
            );
        }
        if !(c.restore_headroom.is_finite() && (0.1..=1.0).contains(&c.restore_headroom)) {
            return bad("restore_headroom", "restore_headroom must lie in [0.1, 1]");
        }
        if !(c.overrun_margin.is_finite() && (0.0..=5.0).contains(&c.overrun_margin)) {
            return bad("overrun_margin", "overrun_margin must lie in [0, 5]");
        }
        if !(c.smoothing.is_finite() && c.smoothing > 0.0 && c.smoothing <= 1.0) {
            return bad("smoothing", "smoothing must lie in (0, 1]");
        }
        if !(c.plan_cache_mb.is_finite() && (0.0..=65536.0).contains(&c.plan_cache_mb)) {
            return bad("plan_cache_mb", "plan_cache_mb must lie in [0, 65536]");
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_ranges_are_checked() {
        let text = include_str!("../../data/config/crowd.ron");
        let levels = "levels: [Full, FewerIk(4), FewerIk(1), Interpolate(2), Interpolate(4), Hold(4), Hold(8), Hold(16), Hold(32)]";
        for (from, to) in [
            (levels, "levels: [Interpolate(2), Hold(4)]"),
            (levels, "levels: [Full, Interpolate(2), FewerIk(4)]"),
            (levels, "levels: [Full, FewerIk(4), FewerIk(8)]"),
            (levels, "levels: [Full, FewerIk(32)]"),
            (levels, "levels: [Full, FewerIk(0)]"),
            ("ik_samples_per_second: 30.0", "ik_samples_per_second: 0.0"),
            (levels, "levels: [Full, Hold(4), Interpolate(8)]"),
            (levels, "levels: [Full, Hold(4), Hold(2)]"),
            (levels, "levels: [Full, Interpolate(1)]"),
            ("smoothing: 0.1", "smoothing: 0"),
            ("overrun_margin: 3.0", "overrun_margin: -1.0"),
            ("budget_ms: None", "budget_ms: Some(-1)"),
            ("max_hold_frames: 31", "max_hold_frames: 2"),
            ("plan_cache_mb: 64.0", "plan_cache_mb: -1.0"),
            ("plan_cache_mb: 64.0", "plan_cache_mb: inf"),
        ] {
            assert!(text.contains(from), "{from}");
            let e = CrowdConfig::from_ron_str(&text.replace(from, to), "c.ron").unwrap_err();
            assert!(e.line > 1, "{from}: {e}");
        }
    }
}
