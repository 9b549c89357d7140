//! A test voice for the server's audio: the rate model's timing, with a known signal as
//! audio. Include with `#[path = "support/ramp_voice.rs"] mod ramp_voice;`.

use std::sync::{Arc, Mutex};

use gestus::voice::{Audio, RateModel, Speech, Utterance, Voice, VoiceError};

/// Sample rate of [`Ramp`].
pub const RAMP_RATE: u32 = 16_000;

/// The rate model's timing with a known signal for audio (sample `i` of a speech is
/// `ramp(i)`), noting the thread each speech is synthesized on.
#[derive(Debug, Default)]
pub struct Ramp {
    /// The name of the thread of each `speak`, in order.
    pub threads: Mutex<Vec<String>>,
}

/// Sample `i` of every speech.
pub fn ramp(i: usize) -> i16 {
    (i % 2000) as i16 * 10 - 10_000
}

impl Voice for Ramp {
    fn name(&self) -> &'static str {
        "ramp"
    }

    fn speak(&self, utterance: &Utterance) -> Result<Arc<Speech>, VoiceError> {
        let thread = std::thread::current()
            .name()
            .unwrap_or("unnamed")
            .to_owned();
        self.threads.lock().unwrap().push(thread);
        let mut speech = (*RateModel::new(150.0).speak(utterance)?).clone();
        let n = (speech.duration * f64::from(RAMP_RATE)).round() as usize;
        speech.audio = Some(Audio {
            sample_rate: RAMP_RATE,
            samples: (0..n).map(ramp).collect(),
        });
        Ok(Arc::new(speech))
    }
}
