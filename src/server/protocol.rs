//! The wire format (README "Realizer server protocol"): length-prefixed messages, JSON
//! requests from clients; feedback, info, and frames from the server.
//!
//! Every message is `u32 length (big-endian) | u8 type | payload`, where `length` counts
//! the type byte and the payload. Client messages have type `J` (a JSON request). Server
//! messages: `F` feedback (BML 1.0 XML element or JSON object, the client's choice), `I`
//! info (JSON: welcome, subscribed, pong, visemes, error context), `P` a BAP text frame,
//! `R` a binary frame ([`FrameHeader`] then rotations and root), `A` a frame's speech
//! audio ([`AudioHeader`] then PCM samples).

use std::io::{self, Read};

use serde::Deserialize;

/// Client request (JSON).
pub const TYPE_REQUEST: u8 = b'J';
/// Server: one feedback message.
pub const TYPE_FEEDBACK: u8 = b'F';
/// Server: information (JSON).
pub const TYPE_INFO: u8 = b'I';
/// Server: a frame as BAP text.
pub const TYPE_BAP: u8 = b'P';
/// Server: a frame as binary.
pub const TYPE_BINARY: u8 = b'R';
/// Server: the speech audio of one frame ([`AudioHeader`]), to clients that asked.
pub const TYPE_AUDIO: u8 = b'A';
/// Server (`gestus crowd --http`): world positions of a crowd's joints ([`CrowdHeader`]).
pub const TYPE_CROWD: u8 = b'W';

/// Largest message accepted from a client, type byte included: a BML document at its
/// limit ([`crate::bml::input_limits::MAX_DOCUMENT_BYTES`]) inside JSON, with room for escapes.
pub const MAX_MESSAGE_BYTES: usize = 2 * crate::bml::input_limits::MAX_DOCUMENT_BYTES;

/// Bytes of the length prefix.
pub const PREFIX: usize = 4;

/// Header of a binary frame (`R`), followed by `joints` local rotations as `[x, y, z, w]`
/// f32 and the root's world position as `[x, y, z]` f32, all little-endian.
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct FrameHeader {
    /// The character's handle (from the `subscribed` info).
    pub handle: u32,
    /// Global frame number.
    pub frame: u32,
    /// Global time, seconds.
    pub time: f32,
    /// Joint rotations that follow the header.
    pub joints: u32,
}

/// Header of an audio chunk (`A`), followed by `samples` signed 16-bit mono PCM samples,
/// all little-endian. The chunk is what the character says during frame `frame`: samples
/// `first_sample..first_sample + samples` of the server's timeline (sample `i` sounds at
/// `i / sample_rate` seconds), so consecutive chunks join exactly. No chunk for a frame
/// means silence.
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct AudioHeader {
    /// The character's handle (from the `subscribed` info).
    pub handle: u32,
    /// Global frame number, as in the frames.
    pub frame: u32,
    /// Samples per second.
    pub sample_rate: u32,
    /// Index of the chunk's first sample on the global timeline.
    pub first_sample: u32,
    /// Samples that follow the header.
    pub samples: u32,
}

/// Header of a crowd frame (`W`), followed by `agents` × `joints` world positions as
/// `[x, y, z]` f32, agent-major, little-endian (joints as listed in the `crowd` info).
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct CrowdHeader {
    /// The crowd's frame number.
    pub frame: u32,
    /// Simulated time, seconds.
    pub time: f32,
    /// Agents in the frame.
    pub agents: u32,
    /// Streamed joints per agent.
    pub joints: u32,
}

/// Feedback encoding a client asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FeedbackFormat {
    /// BML 1.0 feedback XML.
    #[default]
    Xml,
    /// The same feedback as JSON objects.
    Json,
}

/// Frame encoding of a subscription.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameFormat {
    /// Feedback only.
    None,
    /// BAP text frames (type `P`).
    Bap,
    /// Binary frames (type `R`).
    Binary,
}

/// A client request.
#[derive(Debug, Deserialize)]
#[serde(tag = "op", rename_all = "lowercase", deny_unknown_fields)]
pub enum Request {
    /// Choose the feedback encoding; present the server's token (where it has one: then
    /// this must be the connection's first request).
    Hello {
        /// `xml` (the default) or `json`.
        #[serde(default)]
        feedback: FeedbackFormat,
        /// The server's token.
        #[serde(default)]
        token: Option<String>,
    },
    /// Realize a BML document (one or more blocks), for `character` if given, else each
    /// block's `characterId`, else `default`.
    Bml {
        /// The BML text.
        xml: String,
        /// The character to drive.
        #[serde(default)]
        character: Option<String>,
    },
    /// Receive `character`'s feedback and, unless `none`, its frames.
    Subscribe {
        /// The character.
        character: String,
        /// Which frames to stream (none when absent).
        #[serde(default = "no_frames")]
        frames: FrameFormat,
        /// Whether to stream its speech audio (`A`) and mouth tracks (`visemes` info).
        #[serde(default)]
        audio: bool,
    },
    /// Stop block `block` of `character` now.
    Interrupt {
        /// The block's id.
        block: String,
        /// The character (`default` when absent).
        #[serde(default)]
        character: Option<String>,
    },
    /// Adds the scene object `name` at `position` (world, metres), or moves it there:
    /// gazes that look at it follow it from the next frame on.
    Target {
        /// The object's name, as BML `target` attributes write it.
        name: String,
        /// World position, metres (H-ANIM axes: y up, z forward).
        position: [f64; 3],
    },
    /// Answered with a `pong` info once everything sent before it was handled.
    Ping {
        /// Any JSON value, echoed in the `pong`.
        #[serde(default)]
        token: serde_json::Value,
    },
    /// Answered with a `stats` info: the engine's frame intervals and work times (over
    /// the frames after frame `since`, at most the last [`STATS_FRAMES`]), clients,
    /// characters, the memory budget.
    Stats {
        /// The last frame already reported (none: every frame kept).
        #[serde(default)]
        since: Option<u64>,
    },
}

/// Most recent frames whose times the engine keeps for `stats`.
pub const STATS_FRAMES: usize = 4096;

fn no_frames() -> FrameFormat {
    FrameFormat::None
}

/// What reading one message gave.
#[derive(Debug)]
pub enum Incoming {
    /// A message of type `kind`, its payload in the buffer given.
    Message {
        /// Its type byte.
        kind: u8,
    },
    /// An empty message (a length of 0).
    Empty,
    /// A message read past without keeping it (see [`read_message`]).
    Skipped {
        /// The length the message announced.
        length: u64,
    },
    /// A length over [`MAX_MESSAGE_BYTES`]: nothing after it was read, and the stream
    /// cannot be trusted to be in step any more.
    TooLong {
        /// The length the message announced.
        length: u64,
    },
    /// The peer closed the connection between messages.
    Closed,
}

/// Reads one message, its payload into `payload` (whose allocation is reused).
/// `reserve` is asked, with the message's length, before the payload is read: if it
/// says no, the payload is read past and dropped ([`Incoming::Skipped`]).
pub fn read_message(
    r: &mut impl Read,
    payload: &mut Vec<u8>,
    reserve: impl FnOnce(usize) -> bool,
) -> io::Result<Incoming> {
    let mut prefix = [0u8; PREFIX];
    match r.read_exact(&mut prefix) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(Incoming::Closed),
        Err(e) => return Err(e),
    }
    let length = u32::from_be_bytes(prefix) as usize;
    if length == 0 {
        return Ok(Incoming::Empty);
    }
    if length > MAX_MESSAGE_BYTES {
        return Ok(Incoming::TooLong {
            length: length as u64,
        });
    }
    if !reserve(length) {
        let skipped = io::copy(&mut r.take(length as u64), &mut io::sink())?;
        if skipped < length as u64 {
            return Ok(Incoming::Closed);
        }
        return Ok(Incoming::Skipped {
            length: length as u64,
        });
    }
    let mut kind = [0u8; 1];
    r.read_exact(&mut kind)?;
    payload.clear();
    payload.resize(length - 1, 0);
    r.read_exact(payload)?;
    Ok(Incoming::Message { kind: kind[0] })
}

/// Starts a message of `kind` in `buf` (cleared); [`finish`] fills in the length.
pub fn begin(buf: &mut Vec<u8>, kind: u8) {
    buf.clear();
    buf.extend_from_slice(&[0; PREFIX]);
    buf.push(kind);
}

/// Writes the length prefix of a message built with [`begin`].
pub fn finish(buf: &mut [u8]) {
    let length = (buf.len() - PREFIX) as u32;
    buf[..PREFIX].copy_from_slice(&length.to_be_bytes());
}

/// A whole message of `kind` with `payload`.
pub fn message(kind: u8, payload: &[u8]) -> Vec<u8> {
    let mut buf = Vec::with_capacity(PREFIX + 1 + payload.len());
    begin(&mut buf, kind);
    buf.extend_from_slice(payload);
    finish(&mut buf);
    buf
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_round_trip_and_an_oversized_length_stops_reading() {
        let mut wire = message(TYPE_REQUEST, br#"{"op":"ping"}"#);
        wire.extend_from_slice(&0u32.to_be_bytes());
        wire.extend(message(TYPE_REQUEST, b"{}"));
        wire.extend_from_slice(&((MAX_MESSAGE_BYTES + 1) as u32).to_be_bytes());
        wire.extend(message(TYPE_REQUEST, b"{}"));
        let mut r = &wire[..];
        let mut payload = Vec::new();
        let mut lengths = Vec::new();
        let mut next = |r: &mut &[u8], payload: &mut Vec<u8>| {
            read_message(r, payload, |n| {
                lengths.push(n);
                true
            })
            .unwrap()
        };
        assert!(matches!(
            next(&mut r, &mut payload),
            Incoming::Message { kind: TYPE_REQUEST }
        ));
        assert_eq!(payload, br#"{"op":"ping"}"#);
        assert!(matches!(next(&mut r, &mut payload), Incoming::Empty));
        assert!(matches!(
            next(&mut r, &mut payload),
            Incoming::Message { .. }
        ));
        assert_eq!(payload, b"{}");
        assert!(matches!(
            next(&mut r, &mut payload),
            Incoming::TooLong { length } if length == MAX_MESSAGE_BYTES as u64 + 1
        ));
        // Nothing after the bad length was taken.
        assert_eq!(r.len(), message(TYPE_REQUEST, b"{}").len());
        assert_eq!(lengths, [14, 3]);
        let mut two = message(TYPE_REQUEST, b"{1}");
        two.extend(message(TYPE_REQUEST, b"{2}"));
        let mut r = &two[..];
        let skipped = read_message(&mut r, &mut payload, |_| false).unwrap();
        assert!(matches!(skipped, Incoming::Skipped { length: 4 }));
        assert!(matches!(
            read_message(&mut r, &mut payload, |_| true).unwrap(),
            Incoming::Message { .. }
        ));
        assert_eq!(payload, b"{2}");
        assert!(matches!(
            read_message(&mut &[][..], &mut payload, |_| true).unwrap(),
            Incoming::Closed
        ));
    }

    #[test]
    fn requests_parse_and_unknown_fields_are_refused() {
        let r: Request = serde_json::from_str(r#"{"op":"bml","xml":"<bml/>"}"#).unwrap();
        assert!(matches!(
            r,
            Request::Bml {
                character: None,
                ..
            }
        ));
        let r: Request = serde_json::from_str(r#"{"op":"subscribe","character":"a"}"#).unwrap();
        assert!(matches!(
            r,
            Request::Subscribe {
                frames: FrameFormat::None,
                ..
            }
        ));
        assert!(serde_json::from_str::<Request>(r#"{"op":"bml","xml":"","x":1}"#).is_err());
        assert!(serde_json::from_str::<Request>(r#"{"op":"fly"}"#).is_err());
        let r: Request = serde_json::from_str(r#"{"op":"hello","token":"t"}"#).unwrap();
        assert!(matches!(
            r,
            Request::Hello {
                feedback: FeedbackFormat::Xml,
                token: Some(_)
            }
        ));
        assert_eq!(std::mem::size_of::<FrameHeader>(), 16);
    }
}
