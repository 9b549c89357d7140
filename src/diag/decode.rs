//! Bytes of a text file → text. XML files may be written in any encoding their declaration
//! names (Greta's and older tools' files are often ISO-8859-1), or UTF-16 with a byte-order
//! mark; everything read from users is decoded here (by `encoding_rs`, the WHATWG
//! encodings and their labels), and what cannot be decoded is an error at the first bad
//! byte's line and column.

use encoding_rs::{DecoderResult, Encoding, REPLACEMENT, UTF_16BE, UTF_16LE, UTF_8};

use super::{line_col, InputError};

/// Decodes a text file's bytes: by its byte-order mark (UTF-8, UTF-16), as UTF-16 by its
/// first characters where an XML declaration starts it without a mark, else in the
/// encoding its XML declaration names (UTF-8 without one). `origin` names the file (or
/// `<stdin>`) in errors.
pub fn decode_text(bytes: &[u8], origin: &str) -> Result<String, InputError> {
    if let Some((encoding, bom)) = Encoding::for_bom(bytes) {
        return decode(&bytes[bom..], encoding, origin);
    }
    // XML 1.0 appendix F: `<?` in UTF-16 without a byte-order mark.
    match bytes {
        [b'<', 0, b'?', 0, ..] => return decode(bytes, UTF_16LE, origin),
        [0, b'<', 0, b'?', ..] => return decode(bytes, UTF_16BE, origin),
        _ => {}
    }
    let Some((name, (line, column))) = declared_encoding(bytes) else {
        return decode(bytes, UTF_8, origin);
    };
    match Encoding::for_label(name.as_bytes()) {
        // A declaration read as ASCII is not in UTF-16, whatever it says (tools that
        // serialise to a string write "utf-16" into UTF-8 files).
        Some(e) if e == UTF_16LE || e == UTF_16BE => decode(bytes, UTF_8, origin),
        Some(e) if e != REPLACEMENT => decode(bytes, e, origin),
        _ => Err(InputError::at(
            origin,
            line,
            column,
            format!("encoding \"{name}\" is not one gestus reads (the WHATWG encodings)"),
        )),
    }
}

/// `bytes` in `encoding`, or the error at the first sequence that is not valid in it.
fn decode(bytes: &[u8], encoding: &'static Encoding, origin: &str) -> Result<String, InputError> {
    let mut decoder = encoding.new_decoder_without_bom_handling();
    let capacity = decoder
        .max_utf8_buffer_length_without_replacement(bytes.len())
        .unwrap_or(usize::MAX);
    let mut text = String::new();
    if text.try_reserve_exact(capacity).is_err() {
        return Err(InputError::at(origin, 1, 1, "too large to decode"));
    }
    let (result, read) = decoder.decode_to_string_without_replacement(bytes, &mut text, true);
    match result {
        DecoderResult::InputEmpty => Ok(text),
        DecoderResult::Malformed(bad, after) => {
            let at = read - usize::from(after) - usize::from(bad);
            Err(bad_byte(origin, &text, bytes[at], encoding.name()))
        }
        DecoderResult::OutputFull => Err(InputError::at(origin, 1, 1, "too large to decode")),
    }
}

/// The error for byte `b`, met after decoding `before`.
fn bad_byte(origin: &str, before: &str, b: u8, encoding: &str) -> InputError {
    let (line, column) = line_col(before, before.len());
    InputError::at(
        origin,
        line,
        column,
        format!("byte 0x{b:02X} is not valid {encoding}"),
    )
}

/// The `encoding` a `<?xml …?>` declaration at the very start names, with the line and
/// column of the name.
fn declared_encoding(bytes: &[u8]) -> Option<(String, (u32, u32))> {
    if !bytes.starts_with(b"<?xml") {
        return None;
    }
    let end = bytes.windows(2).position(|w| w == b"?>")?;
    let decl = std::str::from_utf8(&bytes[..end]).ok()?;
    let key = decl.find("encoding")?;
    let rest = decl[key + "encoding".len()..]
        .trim_start()
        .strip_prefix('=')?;
    let rest = rest.trim_start();
    let quote = rest.chars().next().filter(|q| *q == '"' || *q == '\'')?;
    let name = rest[1..].split(quote).next()?;
    Some((name.to_owned(), line_col(decl, decl.len() - rest.len() + 1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utf8_with_or_without_a_byte_order_mark() {
        assert_eq!(decode_text("très".as_bytes(), "f").unwrap(), "très");
        assert_eq!(decode_text(b"\xef\xbb\xbf<a/>", "f").unwrap(), "<a/>");
    }

    #[test]
    fn utf16_by_its_byte_order_mark() {
        let text = "<?xml version=\"1.0\" encoding=\"UTF-16\"?>\n<a>très</a>";
        let le: Vec<u8> = [0xff, 0xfe]
            .into_iter()
            .chain(text.encode_utf16().flat_map(u16::to_le_bytes))
            .collect();
        let be: Vec<u8> = [0xfe, 0xff]
            .into_iter()
            .chain(text.encode_utf16().flat_map(u16::to_be_bytes))
            .collect();
        assert_eq!(decode_text(&le, "f").unwrap(), text);
        assert_eq!(decode_text(&be, "f").unwrap(), text);
        let mut bad = le.clone();
        bad.extend([0x00, 0xd8, b'x', 0]);
        let e = decode_text(&bad, "f").unwrap_err();
        assert_eq!((e.line, e.column), (2, 12), "{e}");
        assert!(e.message.contains("UTF-16LE"), "{e}");
    }

    #[test]
    fn the_encoding_the_declaration_names() {
        let latin1 = b"<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>\n<a>tr\xe8s</a>";
        assert!(decode_text(latin1, "f")
            .unwrap()
            .ends_with("<a>tr\u{e8}s</a>"));
        let cp1252 = b"<?xml version='1.0' encoding='windows-1252'?><a>\x93ok\x94 \x80</a>";
        assert!(decode_text(cp1252, "f")
            .unwrap()
            .ends_with("<a>\u{201c}ok\u{201d} \u{20ac}</a>"));
        let cyrillic = b"<?xml version=\"1.0\" encoding=\"windows-1251\"?><a>\xe4\xe0</a>";
        assert!(decode_text(cyrillic, "f")
            .unwrap()
            .ends_with("<a>\u{434}\u{430}</a>"));
        // A UTF-8 file whose declaration says UTF-16 (a string's serialisation) is UTF-8.
        let said = "<?xml version=\"1.0\" encoding=\"utf-16\"?><a>tr\u{e8}s</a>";
        assert_eq!(decode_text(said.as_bytes(), "f").unwrap(), said);
        // Shift_JIS: a lead byte without its trail byte, on line 3.
        let e = decode_text(
            b"<?xml version=\"1.0\" encoding=\"Shift_JIS\"?>\n\n  \x82",
            "f",
        )
        .unwrap_err();
        assert_eq!((e.line, e.column), (3, 3), "{e}");
        assert!(
            e.message.contains("0x82") && e.message.contains("Shift_JIS"),
            "{e}"
        );
    }

    #[test]
    fn utf16_without_a_byte_order_mark_by_its_declaration() {
        let text = "<?xml version=\"1.0\" encoding=\"UTF-16\"?><a>tr\u{e8}s</a>";
        let le: Vec<u8> = text.encode_utf16().flat_map(u16::to_le_bytes).collect();
        let be: Vec<u8> = text.encode_utf16().flat_map(u16::to_be_bytes).collect();
        assert_eq!(decode_text(&le, "f").unwrap(), text);
        assert_eq!(decode_text(&be, "f").unwrap(), text);
    }

    #[test]
    fn other_encodings_and_bad_bytes_are_located() {
        let e = decode_text(
            b"<?xml version=\"1.0\" encoding=\"EBCDIC-US\"?><a/>",
            "f.xml",
        )
        .unwrap_err();
        assert_eq!((e.line, e.column), (1, 31), "{e}");
        assert!(
            e.message.contains("EBCDIC-US") && e.message.contains("WHATWG"),
            "{e}"
        );
        let e = decode_text(b"<a>\n  tr\xe8s</a>", "f.xml").unwrap_err();
        assert_eq!(e.to_string(), "f.xml:2:5: byte 0xE8 is not valid UTF-8");
    }
}
