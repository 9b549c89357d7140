//! Voice settings, from RON (`data/config/voice.ron` documents each field and its unit).

use serde::Deserialize;

use crate::diag::{InputError, RonConfig, RonSource};

/// Every field is required: a config file states all its choices.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VoiceConfig {
    /// espeak-ng voice name (`en`, `en-us`, `fr`, …); 1 to 64 bytes of `[A-Za-z0-9+_-]`.
    pub voice: String,
    /// Speaking rate in words per minute, within [`WORDS_PER_MINUTE`].
    pub words_per_minute: f64,
    /// Base pitch in semitones from the voice's own, within ±12.
    pub pitch_semitones: f64,
    /// Intonation range as a factor of the voice's own, within 0..=2.
    pub pitch_range: f64,
}

/// Speaking rates accepted (words per minute): espeak-ng's range.
pub const WORDS_PER_MINUTE: (f64, f64) = (80.0, 450.0);

/// The built-in settings (`data/config/voice.ron`).
impl Default for VoiceConfig {
    fn default() -> Self {
        Self::builtin()
    }
}

impl RonConfig for VoiceConfig {
    type File = VoiceConfig;
    const BUILTIN_NAME: &'static str = "voice.ron";
    const BUILTIN_TEXT: &'static str = include_str!("../../data/config/voice.ron");

    /// Checks the voice name and range-checks the rate and the pitch.
    fn validate(cfg: VoiceConfig, src: &RonSource<'_>) -> Result<VoiceConfig, InputError> {
        let bad = |field: &str, msg: String| {
            let (line, column) = field_position(src.text, field);
            InputError::at(src.origin, line, column, msg)
        };
        let name_ok = (1..=64).contains(&cfg.voice.len())
            && cfg
                .voice
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'+' | b'-' | b'_'));
        if !name_ok {
            return Err(bad(
                "voice",
                format!(
                    "voice {:?}: 1 to 64 letters, digits, '+', '-' or '_'",
                    cfg.voice
                ),
            ));
        }
        let (lo, hi) = WORDS_PER_MINUTE;
        let checks = [
            (
                "words_per_minute",
                cfg.words_per_minute,
                lo,
                hi,
                "words per minute",
            ),
            (
                "pitch_semitones",
                cfg.pitch_semitones,
                -12.0,
                12.0,
                "semitones",
            ),
            (
                "pitch_range",
                cfg.pitch_range,
                0.0,
                2.0,
                "times the voice's own",
            ),
        ];
        for (field, v, lo, hi, unit) in checks {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(bad(
                    field,
                    format!("{field} is {v}, must lie in {lo}..={hi} ({unit})"),
                ));
            }
        }
        Ok(cfg)
    }
}

/// Line and column of `field:` outside `//` comments (the header documents every field
/// by name), or 1:1 if absent.
fn field_position(text: &str, field: &str) -> (u32, u32) {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split("//").next().unwrap_or("");
        if let Some(at) = code.find(field) {
            if code[at + field.len()..].trim_start().starts_with(':') {
                return crate::diag::line_col(text, offset + at);
            }
        }
        offset += line.len();
    }
    (1, 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = include_str!("../../data/config/voice.ron");

    #[test]
    fn builtin_parses_and_bad_values_are_located() {
        let cfg = VoiceConfig::builtin();
        assert_eq!(cfg.voice, "en");
        assert_eq!(cfg.words_per_minute, 150.0);
        let e = VoiceConfig::from_ron_str(
            &TEXT.replace("words_per_minute: 150.0", "words_per_minute: 20.0"),
            "v.ron",
        )
        .unwrap_err();
        assert!(e.message.contains("80..=450"), "{e}");
        assert!(e.line > 10, "located on the field's line, got {e}");
        let e = VoiceConfig::from_ron_str(
            &TEXT.replace("pitch_semitones: 0.0", "pitch_semitones: NaN"),
            "v.ron",
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("v.ron:"), "{e}");
        assert!(e.line > 10, "{e}");
        let e =
            VoiceConfig::from_ron_str(&TEXT.replace("\"en\"", "\"en; rm\""), "v.ron").unwrap_err();
        assert!(e.message.contains("voice") && e.line > 10, "{e}");
        let e =
            VoiceConfig::from_ron_str(&TEXT.replace("pitch_range", "range"), "v.ron").unwrap_err();
        assert!(e.line > 1, "{e}");
    }
}
