//! The voice in a realisation: strokes on the words as the audio has them, the audio on the
//! animation's timeline (WAV), the mouth track, and the command line's `--voice`. The
//! espeak-ng tests print `skipped:` and pass in a build without the `voice-espeak`
//! feature; the rate-model ones run in every build.

#[path = "support/audio.rs"]
mod audio;
#[path = "support/espeak.rs"]
mod espeak;
use audio::rms;
use espeak::espeak;

use std::path::Path;
use std::sync::Arc;

use gestus::bml::{self, ScheduledBehaviour};
use gestus::realize::{realize, Assets, Realization};
use gestus::voice::{Speech, VoiceKind};

#[path = "support/cli.rs"]
mod cli;
use cli::{gestus, stderr, temp_dir};

const FPS: f32 = 25.0;

fn fixture(name: &str) -> String {
    format!(
        "{}/tests/fixtures/speech/{name}",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// The built-in assets speaking with espeak-ng, or `None` (after `skipped:`) without it.
fn espeak_assets() -> Option<Assets> {
    let mut assets = Assets::builtin();
    assets.schedule.voice = Some(espeak()?);
    Some(assets)
}

fn realized(name: &str, assets: &Assets) -> Realization {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    let doc = bml::parse(&text, name).unwrap_or_else(|e| panic!("{e}"));
    realize(&doc, assets, FPS).unwrap()
}

fn behaviour<'a>(r: &'a Realization, id: &str) -> &'a ScheduledBehaviour {
    r.schedule
        .behaviours
        .iter()
        .find(|b| b.id == id)
        .unwrap_or_else(|| panic!("{id} not scheduled: {:#?}", r.schedule.feedback))
}

/// A speech and what its voice made of it.
fn spoken<'a>(r: &'a Realization, id: &str) -> (&'a ScheduledBehaviour, &'a Arc<Speech>) {
    let b = behaviour(r, id);
    (b, b.speech.as_ref().expect("a spoken speech"))
}

/// Global start of the word that follows marker `marker` of speech `id`, from the voice's
/// word events (not its marks).
fn word_after(r: &Realization, id: &str, marker: &str) -> f64 {
    let (b, speech) = spoken(r, id);
    let bml::BehaviourKind::Speech(spec) = &b.kind else {
        unreachable!()
    };
    let offset = spec.markers.iter().find(|m| m.id == marker).unwrap().offset;
    let word = speech.words.iter().find(|w| w.text.0 >= offset).unwrap();
    b.start() + word.start
}

/// Largest joint angle between two poses, in degrees.
fn pose_distance(a: &[glam::Quat], b: &[glam::Quat]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.angle_between(*y).to_degrees())
        .fold(0.0, f32::max)
}

#[test]
fn a_stroke_tied_to_a_word_lands_on_that_word_within_one_frame() {
    let Some(assets) = espeak_assets() else {
        return;
    };
    let r = realized("greta_spoken.xml", &assets);
    let frame = 1.0 / f64::from(FPS);
    for (gesture, marker) in [("g1", "tm1"), ("g3", "tm3")] {
        let word = word_after(&r, "s1", marker);
        let stroke = behaviour(&r, gesture).sync("stroke").unwrap();
        assert!(
            (stroke - word).abs() <= frame,
            "{gesture}: stroke at {stroke:.3} s, word at {word:.3} s"
        );
        // In the frames: the first frame at the stroke's key posture is the word's frame.
        let (_, key) = r
            .postures
            .keys
            .iter()
            .min_by(|a, b| {
                (f64::from(a.0) - stroke)
                    .abs()
                    .total_cmp(&(f64::from(b.0) - stroke).abs())
            })
            .unwrap();
        let rec = &r.recording;
        let lo = ((word - 0.5) * f64::from(FPS)).max(0.0) as usize;
        let reached = (lo..rec.frames())
            .find(|&f| pose_distance(rec.local_at(f), &key.local) < 2.0)
            .expect("the stroke pose is reached");
        let at = f64::from(rec.time(reached));
        assert!(
            (at - word).abs() <= frame,
            "{gesture}: stroke pose first at {at:.3} s, word at {word:.3} s"
        );
    }
    // The voice, not the rate model, placed it: the two disagree by more than a frame.
    let rate = realized("greta_spoken.xml", &Assets::builtin());
    let (v, m) = (
        behaviour(&r, "g3").sync("stroke").unwrap(),
        behaviour(&rate, "g3").sync("stroke").unwrap(),
    );
    assert!((v - m).abs() > frame, "voice {v}, rate model {m}");
}

#[test]
fn the_audio_lies_on_the_timeline_silent_between_speeches_and_sounding_at_each_word() {
    let Some(assets) = espeak_assets() else {
        return;
    };
    let r = realized("greta_spoken.xml", &assets);
    let audio = r.audio().unwrap();
    let rate = audio.sample_rate;
    let frame = 1.0 / f64::from(FPS);
    // As long as the speech: the second speech ends the document.
    let end = behaviour(&r, "s2").end();
    assert!(
        (audio.seconds() - end).abs() <= frame,
        "audio {:.3} s, speech end {end:.3} s",
        audio.seconds()
    );
    // Silence between the speeches (one second of it).
    let (s1, _) = spoken(&r, "s1");
    let (s2, speech2) = spoken(&r, "s2");
    let gap = rms(&audio.samples, rate, s1.end() + 0.05, s2.start() - 0.05);
    assert_eq!(gap, 0.0, "nothing plays between the speeches");
    assert!((s2.start() - s1.end() - 1.0).abs() < 1e-9);
    // Sounding within 60 ms of every word start, on the timeline's samples.
    let loudest = (0..(audio.seconds() / 0.01) as usize)
        .map(|i| rms(&audio.samples, rate, i as f64 * 0.01, (i + 1) as f64 * 0.01))
        .fold(0.0, f64::max);
    for id in ["s1", "s2"] {
        let (b, speech) = spoken(&r, id);
        for w in &speech.words {
            let t = b.start() + w.start;
            let heard = (0..6).any(|k| {
                let t0 = t + f64::from(k) * 0.01;
                rms(&audio.samples, rate, t0, t0 + 0.01) > 0.03 * loudest
            });
            assert!(
                heard,
                "{id}: nothing sounds within 60 ms of the word at {t:.3} s"
            );
        }
    }
    // The second speech's own audio, where it starts on the timeline.
    let own = speech2.audio.as_ref().unwrap();
    let at = (s2.start() * f64::from(rate)).round() as usize;
    assert_eq!(&audio.samples[at..at + 1000], &own.samples[..1000]);
}

#[test]
fn the_mouth_track_follows_the_speech_on_the_timeline() {
    let Some(assets) = espeak_assets() else {
        return;
    };
    let r = realized("greta_spoken.xml", &assets);
    let visemes = r.visemes();
    let (s1, _) = spoken(&r, "s1");
    let (s2, _) = spoken(&r, "s2");
    assert!(visemes.len() > 20, "{} visemes", visemes.len());
    assert!(visemes.windows(2).all(|w| w[0].end <= w[1].start + 1e-9));
    assert!(visemes.iter().all(|v| v.viseme <= 14 && v.start < v.end));
    // Each speech's mouth moves inside its span, and not between the speeches.
    let inside = |t: f64| {
        (s1.start() - 1e-9..=s1.end() + 1e-9).contains(&t)
            || (s2.start() - 1e-9..=s2.end() + 1e-9).contains(&t)
    };
    assert!(visemes.iter().all(|v| inside(v.start) && inside(v.end)));
    assert!(visemes
        .iter()
        .any(|v| v.start >= s2.start() && v.viseme != 0));
    // The rate model has no phonemes: no track.
    assert!(realized("greta_spoken.xml", &Assets::builtin())
        .visemes()
        .is_empty());
}

#[test]
fn realize_writes_the_wav_with_the_voice_and_nothing_without_audio() {
    let dir = temp_dir("voice_wav");
    let input = fixture("greta_spoken.xml");
    // The rate model synthesizes nothing: a clear error, and no file at all.
    let wav = dir.join("rate.wav");
    let bvh = dir.join("rate.bvh");
    let out = gestus(&[
        "realize",
        &input,
        "-o",
        bvh.to_str().unwrap(),
        "-o",
        wav.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("--voice espeak"), "{}", stderr(&out));
    assert!(!wav.exists() && !bvh.exists(), "nothing written");
    // espeak-ng: refused with how to build it in, or the WAV as long as the animation.
    let wav = dir.join("talk.wav");
    let out = gestus(&[
        "realize",
        &input,
        "--voice",
        "espeak",
        "-o",
        wav.to_str().unwrap(),
        "--json",
    ]);
    if !VoiceKind::Espeak.is_built() {
        assert!(!out.status.success());
        assert!(
            stderr(&out).contains("--features voice-espeak"),
            "{}",
            stderr(&out)
        );
        println!("skipped: espeak-ng is not built in");
        return;
    }
    assert!(out.status.success(), "{}", stderr(&out));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let reader = hound::WavReader::open(Path::new(&wav)).unwrap();
    let spec = reader.spec();
    assert_eq!((spec.channels, spec.bits_per_sample), (1, 16));
    let seconds = f64::from(reader.duration()) / f64::from(spec.sample_rate);
    let duration = summary["duration"].as_f64().unwrap();
    assert!(
        (seconds - duration).abs() <= 1.0 / f64::from(FPS),
        "WAV {seconds:.3} s, animation {duration:.3} s"
    );
    let visemes = summary["visemes"].as_array().unwrap();
    assert!(!visemes.is_empty());
    assert!(visemes[0]["viseme"].as_u64().unwrap() <= 14);
}

#[test]
fn schedule_json_times_the_speech_with_the_chosen_voice() {
    let input = fixture("greta_spoken.xml");
    let stroke = |voice: &str| -> Option<f64> {
        let out = gestus(&["schedule", &input, "--json", "--voice", voice]);
        if !out.status.success() {
            assert!(
                stderr(&out).contains("--features voice-espeak"),
                "{}",
                stderr(&out)
            );
            return None;
        }
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let g3 = v["behaviours"]
            .as_array()
            .unwrap()
            .iter()
            .find(|b| b["id"] == "g3")
            .unwrap();
        Some(g3["syncs"]["stroke"].as_f64().unwrap())
    };
    let rate = stroke("rate").expect("the rate model is always built in");
    let lib = bml::schedule(
        &bml::parse(&std::fs::read_to_string(&input).unwrap(), "x").unwrap(),
        &bml::DefaultTiming,
        &bml::ScheduleConfig::default(),
    );
    let g3 = lib.behaviours.iter().find(|b| b.id == "g3").unwrap();
    assert!((g3.sync("stroke").unwrap() - rate).abs() < 1e-9);
    let Some(espeak) = stroke("espeak") else {
        println!("skipped: espeak-ng is not built in");
        return;
    };
    let Some(assets) = espeak_assets() else {
        return;
    };
    let r = realized("greta_spoken.xml", &assets);
    let word = word_after(&r, "s1", "tm3");
    assert!(
        (espeak - word).abs() <= 1.0 / f64::from(FPS),
        "{espeak} vs {word}"
    );
    assert!((espeak - rate).abs() > 0.1, "{espeak} vs {rate}");
}
