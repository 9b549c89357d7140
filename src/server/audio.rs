//! A character's voice on the server's timeline: the audio of its scheduled speeches,
//! cut where their blocks are interrupted, read out frame by frame as PCM chunks (`A`
//! messages, [`AudioHeader`]) for the clients that asked for audio.
//!
//! The control thread takes a block's speeches from its schedule ([`spoken`]); the frame
//! thread keeps them in a [`SpeechTrack`] and mixes each frame's chunk. The audio itself
//! was synthesized by the client's reader before the block was scheduled.

use std::sync::Arc;

use super::protocol::{self, AudioHeader};
use crate::bml::{Id, ScheduledBehaviour};
use crate::voice::{wav::CUT_FADE, Speech, Viseme};

/// One speech's audio on the global timeline.
pub(crate) struct Spoken {
    block: Id,
    /// Global start, seconds.
    start: f64,
    /// Global time it stops: its end, or the interruption of its block.
    stop: f64,
    speech: Arc<Speech>,
}

/// The speeches with audio of block `block` among `behaviours` (scheduled, global times).
pub(crate) fn spoken<'a>(
    behaviours: impl IntoIterator<Item = &'a ScheduledBehaviour>,
    block: &str,
) -> Vec<Spoken> {
    behaviours
        .into_iter()
        .filter(|b| b.block == block)
        .filter_map(|b| {
            let speech = b.speech.as_ref().filter(|s| s.audio.is_some())?;
            let start = b.start();
            Some(Spoken {
                block: b.block.clone(),
                start,
                stop: b
                    .interrupted_at
                    .unwrap_or(f64::INFINITY)
                    .min(start + speech.duration),
                speech: Arc::clone(speech),
            })
        })
        .collect()
}

/// The speeches a character says, in the order they were scheduled.
#[derive(Default)]
pub(crate) struct SpeechTrack {
    clips: Vec<Spoken>,
}

impl SpeechTrack {
    /// Adds speeches (of one block, from [`spoken`]).
    pub(crate) fn add(&mut self, spoken: Vec<Spoken>) {
        self.clips.extend(spoken);
    }

    /// Block `block` was interrupted at `at`: its speech stops there.
    pub(crate) fn cut(&mut self, block: &str, at: f64) {
        for c in self.clips.iter_mut().filter(|c| c.block == block) {
            c.stop = c.stop.min(at);
        }
    }

    /// Whether nothing is left to say after `now`.
    pub(crate) fn is_silent_after(&mut self, now: f64) -> bool {
        self.clips.retain(|c| c.stop > now);
        self.clips.is_empty()
    }

    /// Mixes the audio of frame `frame` (global time `[t0, t1)`) into `buf` as a whole
    /// `A` message for character `handle`; false (and `buf` untouched) when nothing
    /// sounds then. Samples are numbered on the global timeline (`round(t × rate)`), so
    /// consecutive frames' chunks join without a gap or an overlap.
    pub(crate) fn chunk(
        &self,
        handle: u32,
        frame: u32,
        t0: f64,
        t1: f64,
        buf: &mut Vec<u8>,
    ) -> bool {
        let mut sounding = self.clips.iter().filter(|c| c.start < t1 && c.stop > t0);
        let Some(first) = sounding.next() else {
            return false;
        };
        let rate = first.speech.audio.as_ref().map_or(0, |a| a.sample_rate);
        let index = |t: f64| (t * f64::from(rate)).round() as i64;
        let (i0, i1) = (index(t0), index(t1));
        protocol::begin(buf, protocol::TYPE_AUDIO);
        let header = AudioHeader {
            handle,
            frame,
            sample_rate: rate,
            first_sample: i0.max(0) as u32,
            samples: (i1 - i0).max(0) as u32,
        };
        buf.extend_from_slice(bytemuck::bytes_of(&header));
        let body = buf.len();
        buf.resize(body + 2 * header.samples as usize, 0);
        let fade = (CUT_FADE * f64::from(rate)).round().max(1.0);
        for c in self.clips.iter().filter(|c| c.start < t1 && c.stop > t0) {
            let Some(audio) = c.speech.audio.as_ref().filter(|a| a.sample_rate == rate) else {
                continue;
            };
            let (start, stop) = (index(c.start), index(c.stop));
            let cut = c.stop < c.start + c.speech.duration;
            for i in i0.max(start)..i1.min(stop) {
                let Some(&s) = audio.samples.get((i - start) as usize) else {
                    break;
                };
                // A cut speech fades out over its last CUT_FADE, as in a WAV.
                let gain = if cut {
                    ((stop - i) as f64 / fade).min(1.0)
                } else {
                    1.0
                };
                let at = body + 2 * (i - i0) as usize;
                let mixed = i16::from_le_bytes([buf[at], buf[at + 1]])
                    .saturating_add((f64::from(s) * gain) as i16);
                buf[at..at + 2].copy_from_slice(&mixed.to_le_bytes());
            }
        }
        protocol::finish(buf);
        true
    }
}

/// The mouth tracks of block `block`'s speeches among `behaviours`, on the global timeline.
pub(crate) fn visemes<'a>(
    behaviours: impl IntoIterator<Item = &'a ScheduledBehaviour>,
    block: &str,
) -> Vec<Viseme> {
    behaviours
        .into_iter()
        .filter(|b| b.block == block)
        .flat_map(|b| b.visemes())
        .collect()
}
