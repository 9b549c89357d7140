//! A speech element's content: text and markers in document order, SSML breaks and
//! prosody, each checked against the input limits.

use std::collections::BTreeSet;

use roxmltree::Node;

use super::Reader;
use crate::bml::ast::*;
use crate::bml::dialect;
use crate::bml::feedback::WarningType;
use crate::bml::input_limits::{MAX_BREAK, MAX_SPEECH_MARKERS};
use crate::bml::time_ref::parse_seconds;
use crate::voice::{ssml, Break, ProsodyChange};

impl Reader<'_, '_> {
    /// Collects speech text and markers in document order (BML `<text>`/`<sync>`, Greta
    /// text with `<tm>`, SSML `<mark>`), collapsing whitespace.
    pub(super) fn speech(&mut self, node: Node) -> SpeechSpec {
        let mut spec = SpeechSpec::default();
        self.speech_content(node, &mut spec, &mut BTreeSet::new());
        spec
    }

    /// `ids`: marker ids so far (a set: a long speech has hundreds).
    fn speech_content<'a>(
        &mut self,
        node: Node<'a, '_>,
        spec: &mut SpeechSpec,
        ids: &mut BTreeSet<&'a str>,
    ) {
        for c in node.children() {
            if c.is_text() {
                push_words(spec, c.text().unwrap_or(""));
                continue;
            }
            if !c.is_element() {
                continue;
            }
            match self.cx.tag(c) {
                // SSML's root, inside a SmartBody speech of type application/ssml+xml.
                "text" | "speak" => self.speech_content(c, spec, ids),
                "sync" | "tm" | "mark" => self.marker(c, spec, ids),
                "break" => self.speech_break(c, spec),
                "prosody" => self.prosody(c, spec, ids),
                // SSML's containers that leave the words and their timing as written.
                "emphasis" | "say-as" | "p" | "s" | "voice" | "lang" | "w" | "token"
                | "phoneme" => self.speech_content(c, spec, ids),
                // SSML's substitution: the alias is what is spoken.
                "sub" => match c.attribute("alias") {
                    Some(alias) => push_words(spec, alias),
                    None => self.speech_content(c, spec, ids),
                },
                n if dialect::is_speech_annotation(n) => {}
                _ => self.cx.unknown_element(c, Some(self.id)),
            }
        }
    }

    /// SSML `<break time strength>`: a pause where it stands.
    fn speech_break(&mut self, c: Node, spec: &mut SpeechSpec) {
        let at = c.range().start;
        let (time, strength) = (c.attribute("time"), c.attribute("strength"));
        let Some(seconds) = ssml::break_seconds(time, strength) else {
            return self.warn(
                WarningType::ParsingFailure,
                format!(
                    "<break> time {:?} or strength {:?} is not an SSML pause; ignored",
                    time.unwrap_or(""),
                    strength.unwrap_or("")
                ),
                at,
            );
        };
        if seconds > MAX_BREAK {
            self.warn(
                WarningType::ParsingFailure,
                format!("<break> of {seconds} s is over {MAX_BREAK} s; {MAX_BREAK} s instead"),
                at,
            );
        }
        spec.breaks.push(Break {
            offset: spec.text.len(),
            marks_before: spec.markers.len(),
            seconds: seconds.min(MAX_BREAK),
        });
    }

    /// SSML `<prosody rate pitch>`: its content at the rate and pitch factors, relative to
    /// the enclosing ones (the rest of its attributes change no timing and are ignored).
    fn prosody<'a>(&mut self, c: Node<'a, '_>, spec: &mut SpeechSpec, ids: &mut BTreeSet<&'a str>) {
        let outer = spec
            .prosody
            .last()
            .map_or((1.0, 1.0), |p| (p.rate, p.pitch));
        let mut factor = |name: &str, read: fn(&str) -> Option<f64>| {
            let Some(text) = c.attribute(name) else {
                return 1.0;
            };
            match read(text) {
                Some(f) if (PROSODY_FACTORS.0..=PROSODY_FACTORS.1).contains(&f) => f,
                Some(f) => {
                    let clamped = f.clamp(PROSODY_FACTORS.0, PROSODY_FACTORS.1);
                    self.warn(
                        WarningType::ParsingFailure,
                        format!("<prosody> {name} {text:?} is a factor of {f}; {clamped} instead"),
                        c.range().start,
                    );
                    clamped
                }
                None => {
                    self.warn(
                        WarningType::ParsingFailure,
                        format!("<prosody> {name} {text:?} is not an SSML {name}; ignored"),
                        c.range().start,
                    );
                    1.0
                }
            }
        };
        let inner = (
            outer.0 * factor("rate", ssml::rate_factor),
            outer.1 * factor("pitch", ssml::pitch_factor),
        );
        change_prosody(spec, inner);
        self.speech_content(c, spec, ids);
        change_prosody(spec, outer);
    }

    fn marker<'a>(&mut self, c: Node<'a, '_>, spec: &mut SpeechSpec, ids: &mut BTreeSet<&'a str>) {
        let at = c.range().start;
        let id = c
            .attribute(if self.cx.tag(c) == "mark" {
                "name"
            } else {
                "id"
            })
            .map(str::trim);
        let Some(id) = id.filter(|i| !i.is_empty()) else {
            return self.warn(
                WarningType::ParsingFailure,
                "speech marker without id ignored".into(),
                at,
            );
        };
        if matches!(id, "start" | "end") || ids.contains(id) {
            return self.warn(
                WarningType::ParsingFailure,
                format!("speech marker '{id}' duplicates a sync point; ignored"),
                at,
            );
        }
        if spec.markers.len() >= MAX_SPEECH_MARKERS {
            return self.warn(
                WarningType::ParsingFailure,
                format!("more than {MAX_SPEECH_MARKERS} markers; '{id}' ignored"),
                at,
            );
        }
        let time = match c.attribute("time").map(parse_seconds) {
            Some(Ok(t)) if t >= 0.0 => Some(t),
            Some(_) => {
                self.warn(
                    WarningType::ParsingFailure,
                    format!("marker '{id}': time must be a number >= 0; estimated instead"),
                    at,
                );
                None
            }
            None => None,
        };
        ids.insert(id);
        spec.markers.push(SpeechMarker {
            id: id.into(),
            offset: spec.text.len(),
            time,
        });
    }
}

/// Appends the words of `text`, whitespace collapsed.
fn push_words(spec: &mut SpeechSpec, text: &str) {
    for word in text.split_whitespace() {
        if !spec.text.is_empty() {
            spec.text.push(' ');
        }
        spec.text.push_str(word);
    }
}

/// Rate and pitch factors a `<prosody>` may set; others are clamped.
const PROSODY_FACTORS: (f64, f64) = (0.25, 4.0);

/// From here on the speech is spoken at `(rate, pitch)`; a change at the same place as
/// the one before replaces it.
fn change_prosody(spec: &mut SpeechSpec, (rate, pitch): (f64, f64)) {
    let change = ProsodyChange {
        offset: spec.text.len(),
        marks_before: spec.markers.len(),
        rate,
        pitch,
    };
    match spec.prosody.last_mut() {
        Some(last) if (last.offset, last.marks_before) == (change.offset, change.marks_before) => {
            *last = change;
        }
        _ => spec.prosody.push(change),
    }
}
