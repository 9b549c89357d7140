//! Speech audio on an animation's timeline, and WAV files (16-bit mono PCM, through
//! `hound`).

use std::io::{Seek, Write};

use super::Audio;

/// A cut audio clip fades out over this long before the cut (seconds), so an
/// interruption does not click.
pub(crate) const CUT_FADE: f64 = 0.005;

/// One speech's audio placed on a timeline.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Placed<'a> {
    /// When it starts (seconds on the timeline).
    pub start: f64,
    /// When an interruption stops it, if one does.
    pub cut: Option<f64>,
    /// The audio.
    pub audio: &'a Audio,
}

/// The sample index of time `t` (clamped to `0..=len`).
fn sample_at(t: f64, sample_rate: u32, len: usize) -> usize {
    let i = (t * f64::from(sample_rate)).round();
    if i.is_nan() || i <= 0.0 {
        0
    } else {
        (i as usize).min(len)
    }
}

/// A timeline of `seconds` at `sample_rate` with every clip mixed in where it starts
/// (silence elsewhere; overlapping clips add, saturating), each cut at its `cut` time
/// and at the timeline's end. Fails if a clip has another sample rate.
pub(crate) fn mix(sample_rate: u32, seconds: f64, clips: &[Placed]) -> Result<Audio, String> {
    if sample_rate == 0 {
        return Err("sample rate 0".into());
    }
    let len = sample_at(seconds, sample_rate, usize::MAX);
    let mut samples = vec![0i16; len];
    let fade = (CUT_FADE * f64::from(sample_rate)).round().max(1.0) as usize;
    for c in clips {
        if c.audio.sample_rate != sample_rate {
            return Err(format!(
                "audio at {} Hz on a {sample_rate} Hz timeline",
                c.audio.sample_rate
            ));
        }
        let start = sample_at(c.start, sample_rate, len);
        let mut end = (start + c.audio.samples.len()).min(len);
        if let Some(cut) = c.cut {
            end = end.min(sample_at(cut, sample_rate, len).max(start));
        }
        let cut_short = end < start + c.audio.samples.len();
        for (i, (out, &s)) in samples[start..end]
            .iter_mut()
            .zip(&c.audio.samples)
            .enumerate()
        {
            let left = end - start - i;
            let gain = if cut_short && left < fade {
                left as f32 / fade as f32
            } else {
                1.0
            };
            let s = (f32::from(s) * gain) as i16;
            *out = out.saturating_add(s);
        }
    }
    Ok(Audio {
        sample_rate,
        samples,
    })
}

/// Writes `audio` as a WAV file (RIFF, PCM, 16-bit, mono).
pub fn write<W: Write + Seek>(w: W, audio: &Audio) -> std::io::Result<()> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: audio.sample_rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let io = |e: hound::Error| match e {
        hound::Error::IoError(e) => e,
        e => std::io::Error::other(e),
    };
    let mut wav = hound::WavWriter::new(w, spec).map_err(io)?;
    let mut samples = wav.get_i16_writer(audio.samples.len() as u32);
    for &s in &audio.samples {
        samples.write_sample(s);
    }
    samples.flush().map_err(io)?;
    wav.finalize().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tone(n: usize, value: i16) -> Audio {
        Audio {
            sample_rate: 1000,
            samples: vec![value; n],
        }
    }

    #[test]
    fn clips_land_where_they_start_and_silence_is_between() {
        let (a, b) = (tone(100, 1000), tone(50, -2000));
        let placed = [
            Placed {
                start: 0.2,
                cut: None,
                audio: &a,
            },
            Placed {
                start: 0.25,
                cut: None,
                audio: &b,
            },
        ];
        let out = mix(1000, 0.5, &placed).unwrap();
        assert_eq!(out.samples.len(), 500);
        assert!(out.samples[..200].iter().all(|&s| s == 0));
        assert!(out.samples[200..250].iter().all(|&s| s == 1000));
        assert!(out.samples[250..300].iter().all(|&s| s == -1000));
        assert!(out.samples[300..].iter().all(|&s| s == 0));
    }

    #[test]
    fn a_cut_fades_and_silences_the_rest_and_the_end_trims() {
        let a = tone(400, 10_000);
        let cut = mix(
            1000,
            0.3,
            &[Placed {
                start: 0.1,
                cut: Some(0.2),
                audio: &a,
            }],
        )
        .unwrap();
        assert_eq!(cut.samples.len(), 300);
        assert!(cut.samples[..195].iter().skip(100).all(|&s| s == 10_000));
        // Five samples fade out before the cut, then nothing.
        assert!(cut.samples[195..200].windows(2).all(|w| w[1] < w[0]));
        assert!(cut.samples[200..].iter().all(|&s| s == 0));
        let other_rate = Audio {
            sample_rate: 8000,
            samples: vec![],
        };
        let placed = [Placed {
            start: 0.0,
            cut: None,
            audio: &other_rate,
        }];
        assert!(mix(1000, 1.0, &placed).is_err());
    }

    #[test]
    fn wav_files_read_back() {
        let audio = Audio {
            sample_rate: 22050,
            samples: (0..1000).map(|i| (i * 37 % 2000 - 1000) as i16).collect(),
        };
        let mut bytes = std::io::Cursor::new(Vec::new());
        write(&mut bytes, &audio).unwrap();
        let bytes = bytes.into_inner();
        // RIFF header, 44 bytes, then the samples little-endian.
        assert_eq!(&bytes[..4], b"RIFF");
        assert_eq!(&bytes[8..16], b"WAVEfmt ");
        assert_eq!(bytes.len(), 44 + 2 * audio.samples.len());
        assert_eq!(u32::from_le_bytes(bytes[24..28].try_into().unwrap()), 22050);
        let back: Vec<i16> = bytes[44..]
            .chunks_exact(2)
            .map(|c| i16::from_le_bytes([c[0], c[1]]))
            .collect();
        assert_eq!(back, audio.samples);
    }
}
