//! Gathering settings, from RON (`data/config/gathering.ron` documents every field).

use serde::Deserialize;
use std::collections::BTreeMap;

use crate::diag::{InputError, RonConfig, RonSource};
use crate::targeting::BodyPart;

/// How keyframes are completed (paper Fig. 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Mode {
    /// A keyframe gets the parts with a key there, and missing parts whose priority reaches
    /// the threshold.
    Lazy,
    /// Every keyframe gets every moving part, interpolated between its own keys.
    Complex,
}

/// Largest merge window accepted, seconds.
const MAX_MERGE_WINDOW: f32 = 1.0;

/// Every field is required: a config file states all its choices.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GatherConfig {
    /// Lazy or complex.
    pub mode: Mode,
    /// Keys of different parts closer than this (seconds) share one keyframe.
    pub merge_window: f32,
    /// In lazy mode, missing parts with priority ≥ threshold are still filled.
    pub threshold: f32,
    /// Importance of each part in [0, 1]; parts not listed have priority 0.
    #[serde(deserialize_with = "crate::diag::unique_keys")]
    pub priorities: BTreeMap<BodyPart, f32>,
}

/// The built-in settings (`data/config/gathering.ron`).
impl Default for GatherConfig {
    fn default() -> Self {
        Self::builtin()
    }
}

impl GatherConfig {
    /// The importance of `part` (0 when not listed).
    pub fn priority(&self, part: BodyPart) -> f32 {
        self.priorities.get(&part).copied().unwrap_or(0.0)
    }
}

impl RonConfig for GatherConfig {
    type File = GatherConfig;
    const BUILTIN_NAME: &'static str = "gathering.ron";
    const BUILTIN_TEXT: &'static str = include_str!("../../data/config/gathering.ron");

    /// Range-checks the window, the threshold and every priority.
    fn validate(cfg: GatherConfig, src: &RonSource<'_>) -> Result<GatherConfig, InputError> {
        if !(cfg.merge_window.is_finite() && (0.0..=MAX_MERGE_WINDOW).contains(&cfg.merge_window)) {
            return Err(src.near(
                "merge_window",
                format!("merge_window must lie in [0, {MAX_MERGE_WINDOW}] s"),
            ));
        }
        if !(cfg.threshold.is_finite() && (0.0..=1.0).contains(&cfg.threshold)) {
            return Err(src.near("threshold", "threshold must lie in [0, 1]"));
        }
        if let Some((part, p)) = cfg
            .priorities
            .iter()
            .find(|(_, p)| !(p.is_finite() && (0.0..=1.0).contains(*p)))
        {
            return Err(src.near(
                &format!("{part:?}"),
                format!("priority of {part:?} is {p}, must lie in [0, 1]"),
            ));
        }
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_parses_and_bad_values_are_located() {
        let cfg = GatherConfig::builtin();
        assert!(cfg.priority(BodyPart::RightArm) > 0.0);
        let text = include_str!("../../data/config/gathering.ron");
        let e =
            GatherConfig::from_ron_str(&text.replace("threshold: 0.5", "threshold: 7"), "g.ron")
                .unwrap_err();
        assert!(e.message.contains("threshold") && e.line > 1, "{e}");
        let e = GatherConfig::from_ron_str(&text.replace("mode:", "mood:"), "g.ron").unwrap_err();
        assert!(e.line > 1, "{e}");
        let e = GatherConfig::from_ron_str(&text.replace("Head: 0.3", "Head: NaN"), "g.ron")
            .unwrap_err();
        assert!(e.message.contains("Head"), "{e}");
    }
}
