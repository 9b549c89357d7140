//! Timing one speech: the rate model against espeak-ng synthesizing it (with the
//! `voice-espeak` feature), for a sentence with BML markers between its words.

use criterion::{criterion_group, criterion_main, Criterion};

#[path = "support/bench.rs"]
mod bench;
#[path = "support/tail.rs"]
mod tail;
use bench::timed;
use gestus::diag::RonConfig;
use gestus::voice::{RateModel, Utterance, VoiceConfig};
use std::hint::black_box;

/// A two-sentence co-speech line (23 words) with a marker before every third word.
fn utterance_parts() -> (String, Vec<usize>) {
    let text = "Hello there, my name is gestus and I move my hands when I speak, \
                so that every gesture lands on the word it goes with.";
    let marks = text
        .match_indices(' ')
        .step_by(3)
        .map(|(i, _)| i + 1)
        .collect();
    (text.to_string(), marks)
}

fn bench(c: &mut Criterion) {
    let (text, marks) = utterance_parts();
    let u = Utterance {
        text: &text,
        marks: &marks,
        ..Utterance::default()
    };
    let cfg = VoiceConfig::builtin();
    let mut group = c.benchmark_group("voice_one_speech");
    let rate = RateModel::new(cfg.words_per_minute);
    timed(&mut group, "voice_one_speech", "rate_model", || {
        rate.time(black_box(&u))
    });
    #[cfg(feature = "voice-espeak")]
    {
        let espeak = gestus::voice::espeak::Espeak::new(&cfg).expect("espeak-ng starts");
        // Uncached: each iteration synthesizes the audio and its events anew.
        timed(&mut group, "voice_one_speech", "espeak", || {
            espeak.synthesize(black_box(&u)).expect("speaks")
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
