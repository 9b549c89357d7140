//! Voices: what times a speech and, when it can, speaks it.
//!
//! A [`Voice`] takes an [`Utterance`] (plain text with SSML-style marks, breaks and prosody
//! changes at byte offsets) and returns a [`Speech`]: the time of every word, every mark
//! (a BML sync marker), every phoneme, and the audio samples. Two back ends:
//! - [`RateModel`]: a speaking-rate estimate, deterministic, no system library; it has no
//!   phonemes and no audio (nothing is synthesized), only word and mark times;
//! - `espeak::Espeak` (cargo feature `voice-espeak`): espeak-ng through its C library,
//!   whose word, mark and phoneme events carry their audio position. espeak-ng is GPL-3,
//!   so a binary built with the feature is bound by the GPL-3.
//!
//! The module stands below the BML front end, which turns a `<speech>` into an
//! [`Utterance`] and fits the BML's explicit marker times onto the voice's.

pub mod config;
#[cfg(feature = "voice-espeak")]
pub mod espeak;
pub mod rate;
// The SSML writer serves the espeak-ng voice only; its parsing helpers serve `bml`.
#[cfg_attr(not(feature = "voice-espeak"), allow(dead_code))]
pub(crate) mod ssml;
pub mod viseme;
pub mod wav;

use std::fmt;
use std::sync::Arc;

pub use config::VoiceConfig;
pub use rate::RateModel;
pub use viseme::{visemes, Viseme};

/// Longest text a voice synthesizes, in bytes (about 5 000 words, half an hour of speech):
/// BML arrives from the network, and audio grows with the text.
pub const MAX_UTTERANCE_BYTES: usize = 32 * 1024;

/// A pause inside the text (SSML `<break time>`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Break {
    /// Byte offset in [`Utterance::text`].
    pub offset: usize,
    /// How many marks come before it in document order (a mark at the same offset is
    /// before the break when its index is below this).
    pub marks_before: usize,
    /// Length of the pause, in seconds (finite, >= 0).
    pub seconds: f64,
}

/// From [`ProsodyChange::offset`] on (until the next change), the text is spoken at these
/// factors of the voice's configured rate and pitch (SSML `<prosody rate pitch>`, nested
/// elements multiplied out).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProsodyChange {
    /// Byte offset in [`Utterance::text`].
    pub offset: usize,
    /// As [`Break::marks_before`].
    pub marks_before: usize,
    /// Speaking rate factor (1 = the configured rate), finite and > 0.
    pub rate: f64,
    /// Pitch factor on espeak-ng's pitch scale (1 = the configured pitch; SSML keywords
    /// and percentages as espeak-ng reads them), finite and > 0.
    pub pitch: f64,
}

/// What a voice speaks: plain text (words separated by single spaces) with marks, breaks
/// and prosody changes at byte offsets, each list in document order.
#[derive(Clone, Copy, Debug, Default)]
pub struct Utterance<'a> {
    /// The words, separated by single spaces.
    pub text: &'a str,
    /// Byte offsets of the marks (BML sync markers), non-decreasing.
    pub marks: &'a [usize],
    /// Pauses, at byte offsets of `text`.
    pub breaks: &'a [Break],
    /// Rate and pitch changes, at byte offsets of `text`.
    pub prosody: &'a [ProsodyChange],
}

/// A word and when it is spoken (seconds from the start of the speech).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Word {
    /// Byte range of the word in [`Utterance::text`].
    pub text: (usize, usize),
    /// When it starts.
    pub start: f64,
    /// When it ends.
    pub end: f64,
}

/// A phoneme (IPA) and when it sounds; an empty symbol is a pause.
#[derive(Clone, Debug, PartialEq)]
pub struct Phoneme {
    /// The phoneme in IPA; empty for a pause.
    pub ipa: compact_str::CompactString,
    /// When it starts.
    pub start: f64,
    /// When it ends.
    pub end: f64,
}

/// Mono 16-bit PCM audio.
#[derive(Clone, Debug, PartialEq)]
pub struct Audio {
    /// Samples per second.
    pub sample_rate: u32,
    /// The samples, in time order.
    pub samples: Vec<i16>,
}

impl Audio {
    /// Length in seconds.
    pub fn seconds(&self) -> f64 {
        self.samples.len() as f64 / f64::from(self.sample_rate)
    }
}

/// A spoken utterance: times in seconds from its start, in text order.
#[derive(Clone, Debug, PartialEq)]
pub struct Speech {
    /// Every word of the text, in order (a word the voice did not voice, such as a lone
    /// dash, gets zero length where it stands).
    pub words: Vec<Word>,
    /// One time per [`Utterance::marks`] entry, non-decreasing.
    pub marks: Vec<f64>,
    /// Phonemes with pauses, in order; empty for a voice that has none.
    pub phonemes: Vec<Phoneme>,
    /// When the speech ends (with a synthesizer: the end of its audio).
    pub duration: f64,
    /// The audio, `None` for a voice that synthesizes nothing.
    pub audio: Option<Audio>,
}

/// Why a voice could not speak.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum VoiceError {
    /// The back end is not part of this build.
    #[error("the {0} voice is not built in: rebuild with `cargo build --release --features voice-espeak` (needs libespeak-ng-dev)")]
    NotBuilt(&'static str),
    /// The synthesizer failed (no data, unknown voice, an internal error).
    #[error("{0}")]
    Synth(String),
    /// The text is over [`MAX_UTTERANCE_BYTES`].
    #[error("speech of {0} bytes is over the {MAX_UTTERANCE_BYTES}-byte limit of the voice")]
    TooLong(usize),
}

/// A speech timer and synthesizer. Implementations are shared between threads.
pub trait Voice: Send + Sync + fmt::Debug {
    /// The back end's name (`rate`, `espeak`), as `--voice` spells it.
    fn name(&self) -> &'static str;

    /// Times (and synthesizes, if it can) one utterance.
    fn speak(&self, utterance: &Utterance) -> Result<Arc<Speech>, VoiceError>;
}

/// The back ends `--voice` chooses from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VoiceKind {
    /// [`RateModel`].
    Rate,
    /// espeak-ng (cargo feature `voice-espeak`).
    Espeak,
}

impl VoiceKind {
    /// Whether this build has the back end.
    pub fn is_built(self) -> bool {
        match self {
            VoiceKind::Rate => true,
            VoiceKind::Espeak => cfg!(feature = "voice-espeak"),
        }
    }

    /// The best voice of this build: espeak-ng when built in, else the rate model.
    pub fn best() -> VoiceKind {
        if VoiceKind::Espeak.is_built() {
            VoiceKind::Espeak
        } else {
            VoiceKind::Rate
        }
    }

    /// Opens the back end with `config`; espeak-ng fails when it is not built in or
    /// cannot start (no data, unknown voice).
    pub fn open(self, config: &VoiceConfig) -> Result<Arc<dyn Voice>, VoiceError> {
        match self {
            VoiceKind::Rate => Ok(Arc::new(RateModel::new(config.words_per_minute))),
            #[cfg(feature = "voice-espeak")]
            VoiceKind::Espeak => Ok(Arc::new(espeak::Espeak::new(config)?)),
            #[cfg(not(feature = "voice-espeak"))]
            VoiceKind::Espeak => Err(VoiceError::NotBuilt("espeak-ng")),
        }
    }
}

/// The words of a text: byte ranges of its whitespace-separated runs.
pub(crate) fn word_spans(text: &str) -> impl Iterator<Item = (usize, usize)> + '_ {
    text.split_whitespace().map(move |w| {
        let start = w.as_ptr() as usize - text.as_ptr() as usize;
        (start, start + w.len())
    })
}

/// One thing that happens between words, in document order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Inline {
    /// Mark number `index`.
    Mark(usize),
    Break(f64),
    Prosody {
        rate: f64,
        pitch: f64,
    },
}

impl Utterance<'_> {
    /// Marks, breaks and prosody changes merged in document order, with their offsets.
    pub(crate) fn inlines(&self) -> Vec<(usize, Inline)> {
        // Sort key: offset, then position among the marks; at equal keys a break or a
        // change (which precedes mark `marks_before`) comes before the mark.
        let mut all: Vec<((usize, usize, u8), Inline)> =
            Vec::with_capacity(self.marks.len() + self.breaks.len() + self.prosody.len());
        all.extend(
            self.marks
                .iter()
                .enumerate()
                .map(|(i, &o)| ((o, i, 1), Inline::Mark(i))),
        );
        all.extend(
            self.breaks
                .iter()
                .map(|b| ((b.offset, b.marks_before, 0), Inline::Break(b.seconds))),
        );
        all.extend(self.prosody.iter().map(|p| {
            (
                (p.offset, p.marks_before, 0),
                Inline::Prosody {
                    rate: p.rate,
                    pitch: p.pitch,
                },
            )
        }));
        // Stable: breaks and changes at one key keep their document order.
        all.sort_by_key(|(k, _)| *k);
        all.into_iter().map(|((o, _, _), i)| (o, i)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::RonConfig;

    #[test]
    fn inlines_follow_document_order() {
        // "a b": mark 0 at 2, then a break, then mark 1 at 2, then a change at 3.
        let u = Utterance {
            text: "a b",
            marks: &[2, 2],
            breaks: &[Break {
                offset: 2,
                marks_before: 1,
                seconds: 0.3,
            }],
            prosody: &[ProsodyChange {
                offset: 3,
                marks_before: 2,
                rate: 2.0,
                pitch: 1.0,
            }],
        };
        let kinds: Vec<Inline> = u.inlines().into_iter().map(|(_, i)| i).collect();
        assert_eq!(
            kinds,
            vec![
                Inline::Mark(0),
                Inline::Break(0.3),
                Inline::Mark(1),
                Inline::Prosody {
                    rate: 2.0,
                    pitch: 1.0
                }
            ]
        );
    }

    #[test]
    fn word_spans_are_byte_ranges() {
        let spans: Vec<_> = word_spans(" héllo  you").collect();
        assert_eq!(spans, vec![(1, 7), (9, 12)]);
    }

    #[test]
    fn espeak_is_refused_clearly_when_not_built() {
        let r = VoiceKind::Espeak.open(&VoiceConfig::builtin());
        if cfg!(feature = "voice-espeak") {
            println!("skipped: espeak-ng is built in; the refusal is for builds without it");
            return;
        }
        let e = r.unwrap_err();
        assert!(e.to_string().contains("--features voice-espeak"), "{e}");
        assert_eq!(VoiceKind::best(), VoiceKind::Rate);
    }
}
