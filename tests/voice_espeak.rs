//! The espeak-ng voice, measured on its own output: times from its events against the
//! audio's samples. Every test prints `skipped:` and passes in a build without the
//! `voice-espeak` feature.

#[path = "support/audio.rs"]
mod audio;
use audio::rms;
#[path = "support/espeak.rs"]
mod espeak;
use espeak::espeak;

use std::sync::Arc;

use gestus::diag::RonConfig;
use gestus::voice::{
    viseme, Break, ProsodyChange, Speech, Utterance, Voice, VoiceConfig, VoiceKind,
};

/// Byte offsets of the words that follow `|` in `marked`, and the text without the bars.
fn marked(marked: &str) -> (String, Vec<usize>) {
    let mut text = String::new();
    let mut marks = Vec::new();
    for (i, part) in marked.split('|').enumerate() {
        if i > 0 {
            marks.push(text.len());
        }
        text.push_str(part);
    }
    (text, marks)
}

const TALK: &str = "|Hello there, |my name is |gestus. I move my hands |when I speak, \
                    and |my gestures land |on the words |that they go with.";

fn speak(voice: &dyn Voice, text: &str, marks: &[usize]) -> Arc<Speech> {
    voice
        .speak(&Utterance {
            text,
            marks,
            ..Utterance::default()
        })
        .expect("espeak-ng speaks")
}

#[test]
fn marks_words_and_phonemes_come_in_order() {
    let Some(voice) = espeak() else { return };
    let (text, marks) = marked(TALK);
    let s = speak(&*voice, &text, &marks);
    assert_eq!(s.marks.len(), marks.len());
    assert!(
        s.marks.windows(2).all(|w| w[1] > w[0]),
        "marks strictly increase: {:?}",
        s.marks
    );
    assert_eq!(s.words.len(), text.split_whitespace().count());
    for w in s.words.windows(2) {
        assert!(
            w[0].start < w[1].start && w[0].end <= w[1].start + 1e-9,
            "{w:?}"
        );
    }
    assert!(
        s.words.iter().all(|w| w.end > w.start),
        "every word is voiced"
    );
    assert!(s
        .phonemes
        .windows(2)
        .all(|p| p[0].end == p[1].start && p[0].start <= p[1].start));
    let audio = s.audio.as_ref().expect("audio");
    assert!((audio.seconds() - s.duration).abs() < 1e-9);
    assert!(s.duration > s.words.last().unwrap().end);
    // A mark before a word is that word's start (espeak-ng reports both at one place).
    for (m, &offset) in marks.iter().enumerate() {
        let w = s.words.iter().find(|w| w.text.0 == offset).unwrap();
        assert!(
            (s.marks[m] - w.start).abs() <= 0.011,
            "mark {m}: {} vs {}",
            s.marks[m],
            w.start
        );
    }
}

#[test]
fn the_audio_sounds_within_60_ms_of_each_word_start() {
    let Some(voice) = espeak() else { return };
    let (text, marks) = marked(TALK);
    let s = speak(&*voice, &text, &marks);
    let audio = s.audio.as_ref().unwrap();
    let rate = audio.sample_rate;
    let window = 0.01;
    let loudest = (0..(s.duration / window) as usize)
        .map(|i| {
            rms(
                &audio.samples,
                rate,
                i as f64 * window,
                (i + 1) as f64 * window,
            )
        })
        .fold(0.0, f64::max);
    // Speech is sounding above 3% of the loudest 10 ms (pauses measure about 0.5%,
    // a soft `h` 3-8%).
    let threshold = 0.03 * loudest;
    let mut after_silence = 0;
    for (i, w) in s.words.iter().enumerate() {
        let rises = (0..6).any(|k| {
            let t = w.start + k as f64 * window;
            rms(&audio.samples, rate, t, t + window) >= threshold
        });
        assert!(
            rises,
            "word {i} ({:?}) is silent for 60 ms from {:.3} s",
            &text[w.text.0..w.text.1],
            w.start
        );
        // After a pause, the 50 ms before the word are quiet: the rise is the word's.
        let pause_before = i > 0 && w.start - s.words[i - 1].end > 0.1;
        if pause_before {
            after_silence += 1;
            let before = rms(&audio.samples, rate, w.start - 0.05, w.start);
            assert!(
                before < threshold,
                "word {i}: loud before its start ({before} >= {threshold})"
            );
        }
    }
    assert!(
        after_silence >= 2,
        "the text has clause pauses to check onsets at"
    );
}

#[test]
fn a_break_adds_its_pause_and_prosody_rate_shortens_words() {
    let Some(voice) = espeak() else { return };
    let text = "One two three four five six";
    let plain = speak(&*voice, text, &[8]);
    let gap = |s: &Speech| s.words[2].start - s.words[1].end;
    let breaks = [Break {
        offset: 8,
        marks_before: 0,
        seconds: 0.4,
    }];
    let paused = voice
        .speak(&Utterance {
            text,
            marks: &[8],
            breaks: &breaks,
            prosody: &[],
        })
        .unwrap();
    // The pause between the words is the break's; espeak-ng also ends a clause there
    // (the word before it lengthens), so the whole speech grows by a little more.
    let pause = gap(&paused) - gap(&plain);
    assert!(
        (pause - 0.4).abs() < 0.03,
        "the break pauses {pause} s, not 0.4 s"
    );
    let longer = paused.duration - plain.duration;
    assert!((0.4..0.6).contains(&longer), "the break adds {longer} s");
    assert!(paused.marks[0] - plain.marks[0] >= 0.4);
    let fast = [ProsodyChange {
        offset: 0,
        marks_before: 0,
        rate: 2.0,
        pitch: 1.0,
    }];
    let quick = voice
        .speak(&Utterance {
            text,
            marks: &[],
            breaks: &[],
            prosody: &fast,
        })
        .unwrap();
    let spoken = |s: &Speech| s.words.last().unwrap().end - s.words[0].start;
    let ratio = spoken(&quick) / spoken(&plain);
    assert!(
        (0.4..0.75).contains(&ratio),
        "rate 200% takes {ratio} of the time"
    );
}

#[test]
fn escaped_and_non_ascii_text_keeps_its_words_apart() {
    let Some(voice) = espeak() else { return };
    let text = "Fish & chips, très bien <now> for José.";
    let s = speak(&*voice, text, &[]);
    let words: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(s.words.len(), words.len());
    // Each word that espeak-ng voices starts after the one before it.
    let voiced: Vec<_> = s.words.iter().filter(|w| w.end > w.start).collect();
    assert!(voiced.len() >= words.len() - 2, "{:?}", s.words);
    assert!(
        voiced.windows(2).all(|w| w[0].start < w[1].start),
        "{:?}",
        s.words
    );
}

#[test]
fn english_phonemes_all_have_visemes() {
    let Some(voice) = espeak() else { return };
    let text = "The quick brown fox jumps over the lazy dog; she sells sea shells by the \
                shore, and judges the church's rhythm with thought and joy.";
    let s = speak(&*voice, text, &[]);
    assert!(s.phonemes.len() > 60);
    let unknown: Vec<_> = s
        .phonemes
        .iter()
        .filter(|p| viseme::classes(&p.ipa).is_none())
        .map(|p| p.ipa.as_str())
        .collect();
    assert!(unknown.is_empty(), "phonemes without a viseme: {unknown:?}");
    let track = viseme::visemes(&s.phonemes);
    let classes: std::collections::BTreeSet<u8> = track.iter().map(|v| v.viseme).collect();
    assert!(
        classes.len() >= 13,
        "a pangram shows most classes: {classes:?}"
    );
    assert!(track.windows(2).all(|v| v[0].end <= v[1].start + 1e-9));
}

#[test]
fn one_text_is_timed_the_same_twice_and_threads_share_the_engine() {
    let Some(voice) = espeak() else { return };
    let (text, marks) = marked(TALK);
    let a = speak(&*voice, &text, &marks);
    let b = speak(&*voice, &text, &marks);
    assert_eq!(a.marks, b.marks);
    let results: Vec<Arc<Speech>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|i| {
                let voice = &voice;
                scope.spawn(move || {
                    let t = format!("Thread number {i} speaks its own sentence now.");
                    speak(&**voice, &t, &[7])
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for s in results {
        assert!(s.marks[0] > 0.1 && s.marks[0] < s.duration);
        assert!(s
            .audio
            .as_ref()
            .unwrap()
            .samples
            .iter()
            .any(|&x| x.abs() > 1000));
    }
}

/// Rate model against espeak-ng on the shared BML files with speech: every speech's marker
/// times from its start, each file in its own language (`language="french"` with the `fr`
/// voice). The voice's marks keep the text's order; the mean and largest difference are
/// printed (the README quotes them).
#[test]
fn the_rate_model_against_the_voice_on_the_shared_files() {
    let dirs = [
        "../shared/data/bml/greta",
        "../shared/data/bml/openbmlparser",
    ];
    if !dirs.iter().all(|d| std::path::Path::new(d).is_dir()) {
        println!("skipped: ../shared/data/bml not found");
        return;
    }
    let Some(english) = espeak() else { return };
    let french = VoiceKind::Espeak
        .open(&VoiceConfig {
            voice: "fr".into(),
            ..VoiceConfig::builtin()
        })
        .expect("espeak-ng has French");
    let rate = gestus::voice::RateModel::new(VoiceConfig::builtin().words_per_minute);
    let (mut all, mut speeches) = (Vec::new(), 0);
    let figure = |what: &str, diffs: &[f64]| {
        let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
        let max = diffs.iter().copied().fold(0.0, f64::max);
        println!(
            "rate model vs espeak-ng, {what}: {} markers, mean |difference| {mean:.3} s, max {max:.3} s",
            diffs.len()
        );
    };
    for dir in dirs {
        let mut diffs = Vec::new();
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "xml"))
            .collect();
        paths.sort();
        for path in paths {
            let text = std::fs::read_to_string(&path).unwrap();
            let Ok(doc) = gestus::bml::parse(&text, &path.display().to_string()) else {
                continue;
            };
            let voice = if text.contains("language=\"french\"") {
                &french
            } else {
                &english
            };
            for b in doc.blocks.iter().flat_map(|b| &b.behaviours) {
                let gestus::bml::BehaviourKind::Speech(spec) = &b.kind else {
                    continue;
                };
                let marks: Vec<usize> = spec.markers.iter().map(|m| m.offset).collect();
                let u = Utterance {
                    text: &spec.text,
                    marks: &marks,
                    breaks: &spec.breaks,
                    prosody: &spec.prosody,
                };
                if spec.text.trim().is_empty() {
                    continue;
                }
                let (r, v) = (rate.speak(&u).unwrap(), voice.speak(&u).unwrap());
                assert_eq!(r.marks.len(), v.marks.len());
                assert!(
                    v.marks.windows(2).all(|w| w[1] >= w[0]),
                    "{}: {:?}",
                    path.display(),
                    v.marks
                );
                diffs.extend(r.marks.iter().zip(&v.marks).map(|(a, b)| (a - b).abs()));
                speeches += 1;
            }
        }
        assert!(!diffs.is_empty(), "{dir}: no speech markers");
        figure(dir, &diffs);
        all.extend(diffs);
    }
    figure(&format!("all {speeches} speeches"), &all);
}
