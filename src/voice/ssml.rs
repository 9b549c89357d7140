//! An [`Utterance`] as SSML, the form synthesizers read: the text escaped, marks as
//! `<mark name="m0"/>` (numbered in mark order), breaks as `<break time="300ms"/>`, and
//! prosody changes as non-nested `<prosody rate="150%" pitch="110%">` spans. What it
//! records lets a synthesizer's events, which give character positions in this SSML, be
//! mapped back to the utterance's words.

use super::{word_spans, Inline, Utterance};

/// The SSML text of an utterance and where its words start in it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Ssml {
    /// The SSML document.
    pub text: String,
    /// For each word of the utterance, in order: the index (in characters, from 0) of its
    /// first character in [`Ssml::text`].
    pub word_chars: Vec<usize>,
}

impl Ssml {
    /// The word a character position (from 0) falls in or follows, if any word starts at
    /// or before it.
    pub(crate) fn word_at(&self, char_index: usize) -> Option<usize> {
        self.word_chars
            .partition_point(|&c| c <= char_index)
            .checked_sub(1)
    }
}

/// `<prosody rate>` as a factor of the voice's rate: the SSML keywords as espeak-ng
/// reads them (`x-slow` 0.6, `slow` 0.8, `medium` and `default` 1, `fast` 1.25, `x-fast`
/// 1.6), a percentage (`150%`), a relative one (`+20%`, `-10%`) or a multiplier (`1.5`).
/// `None` when it is none of these or not above 0.
pub(crate) fn rate_factor(text: &str) -> Option<f64> {
    keyword_or_percent(
        text,
        &[
            ("x-slow", 0.6),
            ("slow", 0.8),
            ("medium", 1.0),
            ("default", 1.0),
            ("fast", 1.25),
            ("x-fast", 1.6),
        ],
    )
    .or_else(|| number(text))
    .filter(|f| *f > 0.0)
}

/// `<prosody pitch>` as a factor of the voice's pitch setting, as espeak-ng reads it: the
/// keywords (`x-low` 0.7, `low` 0.85, `medium` and `default` 1, `high` 1.1, `x-high`
/// 1.2), a percentage or a relative one, or semitones (`+2st`). Hertz are not accepted.
pub(crate) fn pitch_factor(text: &str) -> Option<f64> {
    let t = text.trim();
    if let Some(st) = t.strip_suffix("st") {
        return number(st).map(|n| 2f64.powf(n / 12.0));
    }
    keyword_or_percent(
        t,
        &[
            ("x-low", 0.7),
            ("low", 0.85),
            ("medium", 1.0),
            ("default", 1.0),
            ("high", 1.1),
            ("x-high", 1.2),
        ],
    )
    .filter(|f| *f > 0.0)
}

/// `<break>`'s pause in seconds: its `time` (`300ms`, `0.3s`), else its `strength` with
/// espeak-ng's durations (`none` 0, `x-weak` 0.07, `weak` 0.14, `medium` 0.21, `strong`
/// 0.4, `x-strong` 0.8), else `medium`. `None` for a value that is none of these.
pub(crate) fn break_seconds(time: Option<&str>, strength: Option<&str>) -> Option<f64> {
    if let Some(t) = time.map(str::trim) {
        let (n, scale) = match t.strip_suffix("ms") {
            Some(ms) => (ms, 1e-3),
            None => (t.strip_suffix('s')?, 1.0),
        };
        return number(n).filter(|v| *v >= 0.0).map(|v| v * scale);
    }
    let strengths = [
        ("none", 0.0),
        ("x-weak", 0.07),
        ("weak", 0.14),
        ("medium", 0.21),
        ("strong", 0.4),
        ("x-strong", 0.8),
    ];
    match strength.map(str::trim) {
        None => Some(0.21),
        Some(s) => strengths
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(s))
            .map(|(_, v)| *v),
    }
}

/// A finite plain number (digits, sign, point: no `inf` or `NaN`).
fn number(text: &str) -> Option<f64> {
    let t = text.trim();
    let plain = !t.is_empty()
        && t.chars()
            .all(|c| c.is_ascii_digit() || matches!(c, '.' | '+' | '-'));
    t.parse::<f64>().ok().filter(|v| plain && v.is_finite())
}

/// A keyword of `table`, `N%` (N / 100) or `+N%` / `-N%` (1 ± N / 100).
fn keyword_or_percent(text: &str, table: &[(&str, f64)]) -> Option<f64> {
    let t = text.trim();
    if let Some(&(_, v)) = table.iter().find(|(k, _)| k.eq_ignore_ascii_case(t)) {
        return Some(v);
    }
    let n = number(t.strip_suffix('%')?)?;
    Some(if t.starts_with(['+', '-']) {
        1.0 + n / 100.0
    } else {
        n / 100.0
    })
}

/// The name of mark `index` in the SSML.
pub(crate) fn mark_name(index: usize) -> String {
    format!("m{index}")
}

/// Builds the SSML text, counting characters as it goes.
struct Writer {
    out: Ssml,
    chars: usize,
    /// Whether nothing was written since `<speak>` (no separating space needed).
    first: bool,
}

impl Writer {
    fn push(&mut self, s: &str) {
        self.out.text.push_str(s);
        self.chars += s.chars().count();
    }

    /// Starts an item (a word or a tag): a space separates it from the one before.
    fn item(&mut self) {
        if !std::mem::take(&mut self.first) {
            self.push(" ");
        }
    }

    fn word(&mut self, word: &str) {
        self.item();
        self.out.word_chars.push(self.chars);
        for c in word.chars() {
            let mut buf = [0; 4];
            self.push(match c {
                '&' => "&amp;",
                '<' => "&lt;",
                '>' => "&gt;",
                c => c.encode_utf8(&mut buf),
            });
        }
    }

    fn tag(&mut self, tag: std::fmt::Arguments) {
        self.item();
        self.push(&tag.to_string());
    }
}

/// Writes `u` as SSML.
pub(crate) fn ssml(u: &Utterance) -> Ssml {
    let mut w = Writer {
        out: Ssml {
            text: String::with_capacity(u.text.len() + 20 * (u.marks.len() + 1)),
            word_chars: Vec::new(),
        },
        chars: 0,
        first: true,
    };
    w.push("<speak>");
    let mut open = false;
    let mut spans = word_spans(u.text).peekable();
    for (offset, inline) in u.inlines() {
        while let Some(&(start, end)) = spans.peek().filter(|s| s.1 <= offset) {
            w.word(&u.text[start..end]);
            spans.next();
        }
        match inline {
            Inline::Mark(i) => w.tag(format_args!("<mark name=\"{}\"/>", mark_name(i))),
            Inline::Break(seconds) => w.tag(format_args!(
                "<break time=\"{}ms\"/>",
                (seconds * 1e3).round()
            )),
            Inline::Prosody { rate, pitch } => {
                if open {
                    w.push("</prosody>");
                }
                open = (rate, pitch) != (1.0, 1.0);
                if open {
                    w.tag(format_args!(
                        "<prosody rate=\"{:.0}%\" pitch=\"{:.0}%\">",
                        rate * 100.0,
                        pitch * 100.0
                    ));
                }
            }
        }
    }
    for (start, end) in spans {
        w.word(&u.text[start..end]);
    }
    if open {
        w.push("</prosody>");
    }
    w.push("</speak>");
    w.out
}

#[cfg(test)]
mod tests {
    use super::super::{Break, ProsodyChange};
    use super::*;

    #[test]
    fn ssml_values_read_as_espeak_reads_them() {
        assert_eq!(rate_factor("fast"), Some(1.25));
        assert_eq!(rate_factor(" X-SLOW "), Some(0.6));
        assert_eq!(rate_factor("150%"), Some(1.5));
        assert_eq!(rate_factor("+20%"), Some(1.2));
        assert_eq!(rate_factor("-10%"), Some(0.9));
        assert_eq!(rate_factor("0.5"), Some(0.5));
        assert_eq!(rate_factor("-100%"), None);
        assert_eq!(rate_factor("inf"), None);
        assert_eq!(rate_factor("quick"), None);
        assert_eq!(pitch_factor("high"), Some(1.1));
        assert_eq!(pitch_factor("+12st"), Some(2.0));
        assert_eq!(pitch_factor("120Hz"), None);
        assert_eq!(break_seconds(Some("300ms"), None), Some(0.3));
        assert_eq!(break_seconds(Some("1.5s"), Some("weak")), Some(1.5));
        assert_eq!(break_seconds(None, Some("strong")), Some(0.4));
        assert_eq!(break_seconds(None, None), Some(0.21));
        assert_eq!(break_seconds(Some("-1s"), None), None);
        assert_eq!(break_seconds(Some("3 minutes"), None), None);
        assert_eq!(break_seconds(None, Some("loud")), None);
    }

    #[test]
    fn marks_breaks_and_prosody_are_tags_between_words() {
        let u = Utterance {
            text: "Fish & chips, très <vite> now",
            marks: &[0, 14],
            breaks: &[Break {
                offset: 14,
                marks_before: 2,
                seconds: 0.3,
            }],
            prosody: &[
                ProsodyChange {
                    offset: 20,
                    marks_before: 2,
                    rate: 1.5,
                    pitch: 1.1,
                },
                ProsodyChange {
                    offset: 27,
                    marks_before: 2,
                    rate: 1.0,
                    pitch: 1.0,
                },
            ],
        };
        let s = ssml(&u);
        assert_eq!(
            s.text,
            "<speak><mark name=\"m0\"/> Fish &amp; chips, <mark name=\"m1\"/> \
             <break time=\"300ms\"/> très <prosody rate=\"150%\" pitch=\"110%\"> \
             &lt;vite&gt;</prosody> now</speak>"
        );
        // Every recorded position is where its word's first character is.
        let chars: Vec<char> = s.text.chars().collect();
        let firsts: String = s.word_chars.iter().map(|&i| chars[i]).collect();
        assert_eq!(firsts, "F&ct&n");
        assert_eq!(s.word_at(0), None);
        assert_eq!(s.word_at(s.word_chars[2] + 3), Some(2));
        assert_eq!(s.word_at(usize::MAX), Some(5));
    }
}
