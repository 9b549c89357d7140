//! Bytes of a text file → text. XML files may be written in any encoding their declaration
//! names (Greta's and older tools' files are often ISO-8859-1), or UTF-16 with a byte-order
//! mark; everything read from users is decoded here, and what cannot be decoded is an
//! error at the first bad byte's line and column.

use super::{line_col, InputError};

/// Encodings named in an XML declaration that [`decode_text`] reads, for its messages.
const KNOWN: &str = "UTF-8, UTF-16 (with a byte-order mark), ISO-8859-1, US-ASCII, windows-1252";

/// windows-1252's characters for bytes 0x80..=0x9F (the rest is ISO-8859-1); `'\0'` where
/// it defines none.
const CP1252_HIGH: [char; 32] = [
    '€', '\0', '‚', 'ƒ', '„', '…', '†', '‡', 'ˆ', '‰', 'Š', '‹', 'Œ', '\0', 'Ž', '\0', '\0', '‘',
    '’', '“', '”', '•', '–', '—', '˜', '™', 'š', '›', 'œ', '\0', 'ž', 'Ÿ',
];

/// A single-byte encoding: the character of each byte, `None` for a byte it lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SingleByte {
    Ascii,
    Latin1,
    Windows1252,
}

impl SingleByte {
    fn name(self) -> &'static str {
        match self {
            SingleByte::Ascii => "US-ASCII",
            SingleByte::Latin1 => "ISO-8859-1",
            SingleByte::Windows1252 => "windows-1252",
        }
    }

    fn char(self, b: u8) -> Option<char> {
        match (self, b) {
            (_, 0..=0x7f) => Some(char::from(b)),
            (SingleByte::Ascii, _) => None,
            (SingleByte::Windows1252, 0x80..=0x9f) => {
                Some(CP1252_HIGH[usize::from(b - 0x80)]).filter(|&c| c != '\0')
            }
            _ => Some(char::from(b)),
        }
    }
}

/// Decodes a text file's bytes: UTF-16 by its byte-order mark, UTF-8 (a byte-order mark
/// dropped), or the single-byte encoding an XML declaration names. `origin` names the
/// file (or `<stdin>`) in errors.
pub fn decode_text(bytes: &[u8], origin: &str) -> Result<String, InputError> {
    match bytes {
        [0xff, 0xfe, rest @ ..] => return utf16(rest, u16::from_le_bytes, "UTF-16LE", origin),
        [0xfe, 0xff, rest @ ..] => return utf16(rest, u16::from_be_bytes, "UTF-16BE", origin),
        [0xef, 0xbb, 0xbf, rest @ ..] => return utf8(rest, origin),
        _ => {}
    }
    let Some((name, (line, column))) = declared_encoding(bytes) else {
        return utf8(bytes, origin);
    };
    let single = match name.to_ascii_lowercase().as_str() {
        "utf-8" | "utf8" => return utf8(bytes, origin),
        "iso-8859-1" | "iso8859-1" | "iso_8859-1" | "latin-1" | "latin1" | "l1" => {
            SingleByte::Latin1
        }
        "us-ascii" | "ascii" => SingleByte::Ascii,
        "windows-1252" | "cp1252" => SingleByte::Windows1252,
        _ => {
            return Err(InputError::at(
                origin,
                line,
                column,
                format!("encoding \"{name}\" is not supported (only {KNOWN})"),
            ));
        }
    };
    let mut text = String::with_capacity(bytes.len());
    for &b in bytes {
        match single.char(b) {
            Some(c) => text.push(c),
            None => return Err(bad_byte(origin, &text, b, single.name())),
        }
    }
    Ok(text)
}

fn utf8(bytes: &[u8], origin: &str) -> Result<String, InputError> {
    match std::str::from_utf8(bytes) {
        Ok(text) => Ok(text.to_owned()),
        Err(e) => {
            let good = &bytes[..e.valid_up_to()];
            let good = std::str::from_utf8(good).unwrap_or_default();
            Err(bad_byte(origin, good, bytes[e.valid_up_to()], "UTF-8"))
        }
    }
}

fn utf16(
    bytes: &[u8],
    unit: fn([u8; 2]) -> u16,
    name: &str,
    origin: &str,
) -> Result<String, InputError> {
    let units = bytes.chunks_exact(2).map(|p| unit([p[0], p[1]]));
    let mut text = String::with_capacity(bytes.len() / 2);
    for c in char::decode_utf16(units) {
        match c {
            Ok(c) => text.push(c),
            Err(e) => {
                let (line, column) = line_col(&text, text.len());
                return Err(InputError::at(
                    origin,
                    line,
                    column,
                    format!(
                        "unpaired surrogate 0x{:04X}: not valid {name}",
                        e.unpaired_surrogate()
                    ),
                ));
            }
        }
    }
    if bytes.len() % 2 == 1 {
        return Err(bad_byte(origin, &text, bytes[bytes.len() - 1], name));
    }
    Ok(text)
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
    fn the_declared_single_byte_encodings() {
        let latin1 = b"<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>\n<a>tr\xe8s</a>";
        assert!(decode_text(latin1, "f").unwrap().ends_with("<a>très</a>"));
        let cp1252 = b"<?xml version='1.0' encoding='windows-1252'?><a>\x93ok\x94 \x80</a>";
        assert!(decode_text(cp1252, "f").unwrap().ends_with("<a>“ok” €</a>"));
        let e = decode_text(
            b"<?xml version=\"1.0\" encoding=\"cp1252\"?>\n\n  \x81",
            "f",
        )
        .unwrap_err();
        assert_eq!((e.line, e.column), (3, 3), "{e}");
        assert!(
            e.message.contains("0x81") && e.message.contains("windows-1252"),
            "{e}"
        );
        let e = decode_text(
            b"<?xml version=\"1.0\" encoding=\"US-ASCII\"?><a>\xe8</a>",
            "f",
        )
        .unwrap_err();
        assert!(e.message.contains("US-ASCII"), "{e}");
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
            e.message.contains("EBCDIC-US") && e.message.contains("ISO-8859-1"),
            "{e}"
        );
        let e = decode_text(b"<a>\n  tr\xe8s</a>", "f.xml").unwrap_err();
        assert_eq!(e.to_string(), "f.xml:2:5: byte 0xE8 is not valid UTF-8");
    }
}
