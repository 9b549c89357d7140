//! XML text → [`Document`]: checks the text's size and form, finds the `<bml>` blocks
//! and their dialects; each block is read by `block`.

use super::ast::{Dialect, Document};
use super::block::BlockCtx;
use super::dialect;
use super::feedback::{Feedback, WarningType};
use super::input_limits::{MAX_BLOCKS, MAX_DOCUMENT_BYTES, MAX_NESTING_DEPTH, MAX_XML_NODES};
use super::Id;
use super::{BmlError, SourcePos};
use compact_str::format_compact;
use roxmltree::{Node, ParsingOptions};
use std::collections::BTreeSet;

/// The synthetic root that lets a text hold several top-level blocks and declares
/// namespace prefixes a sender forgot to declare (names with such a prefix land in a private
/// namespace, so they are reported as custom attributes or elements).
const WRAPPER: &str = "gestus-document";
/// Most undeclared namespace prefixes we declare on the sender's behalf.
const MAX_UNDECLARED_PREFIXES: usize = 16;

/// Parses BML text. `origin` names the source (a file name) in errors. The text may hold
/// several `<bml>` blocks, one after another or inside any wrapper (SmartBody `<act>`).
pub fn parse(text: &str, origin: &str) -> Result<Document, BmlError> {
    let error = |pos: SourcePos, message: String| BmlError {
        origin: origin.to_string(),
        pos,
        message,
    };
    if text.len() > MAX_DOCUMENT_BYTES {
        return Err(error(
            SourcePos { line: 1, column: 1 },
            format!(
                "document of {} bytes exceeds the limit of {MAX_DOCUMENT_BYTES}",
                text.len()
            ),
        ));
    }
    let text = &normalize_line_ends(text);
    if let Some(at) = find_dtd(text) {
        return Err(error(
            pos_of_byte(text, at),
            "DTDs and entity declarations are not accepted".into(),
        ));
    }
    let mut prefixes: Vec<String> = Vec::new();
    loop {
        // One buffer: wrapper head, the sender's text, wrapper end.
        let mut wrapped = String::with_capacity(text.len() + 2 * WRAPPER.len() + 5);
        wrapped.push('<');
        wrapped.push_str(WRAPPER);
        for p in &prefixes {
            wrapped.push_str(&format!(" xmlns:{p}=\"urn:gestus:undeclared:{p}\""));
        }
        wrapped.push('>');
        let shift = wrapped.len() as u32;
        push_blanking_xml_declaration(&mut wrapped, text);
        wrapped.push_str("</");
        wrapped.push_str(WRAPPER);
        wrapped.push('>');
        let opts = ParsingOptions {
            allow_dtd: false,
            nodes_limit: MAX_XML_NODES,
            ..Default::default()
        };
        match roxmltree::Document::parse_with_options(&wrapped, opts) {
            Ok(doc) => return read_document(&doc, shift).map_err(|(p, m)| error(p, m)),
            Err(roxmltree::Error::UnknownNamespace(prefix, _))
                if prefixes.len() < MAX_UNDECLARED_PREFIXES && !prefixes.contains(&prefix) =>
            {
                prefixes.push(prefix);
            }
            Err(roxmltree::Error::UnknownNamespace(prefix, p)) if !prefixes.contains(&prefix) => {
                let pos = unshift(
                    SourcePos {
                        line: p.row,
                        column: p.col,
                    },
                    shift,
                );
                let message = format!(
                    "undeclared namespace prefix '{prefix}': at most \
                     {MAX_UNDECLARED_PREFIXES} undeclared prefixes in a document are read \
                     (as custom namespaces, warned); declare it with xmlns:{prefix}=\"…\""
                );
                return Err(error(pos, message));
            }
            Err(e) => {
                let p = e.pos();
                let pos = unshift(
                    SourcePos {
                        line: p.row,
                        column: p.col,
                    },
                    shift,
                );
                let message = match e {
                    roxmltree::Error::UnknownToken(_) | roxmltree::Error::UnexpectedEndOfStream => {
                        "malformed XML".to_string()
                    }
                    // The XML parser does not say where it stopped counting.
                    roxmltree::Error::NodesLimitReached => format!(
                        "the document has more than {MAX_XML_NODES} XML nodes (elements, \
                         texts, comments), the limit for one document; where it was passed \
                         is not known"
                    ),
                    // roxmltree appends its own position, which counts the wrapper.
                    other => {
                        let text = other.to_string();
                        let text = text.rsplit_once(" at ").map_or(text.as_str(), |(m, _)| m);
                        format!("malformed XML: {text}")
                    }
                };
                return Err(error(pos, message));
            }
        }
    }
}

/// Byte offset of a DOCTYPE or ENTITY declaration, if any.
fn find_dtd(text: &str) -> Option<usize> {
    let upper = text.as_bytes();
    // Most documents hold no `!` at all: one byte search says so (a block is parsed
    // whenever it arrives).
    if !upper.contains(&b'!') {
        return None;
    }
    (0..upper.len()).find(|&i| {
        upper[i] == b'<'
            && upper.get(i + 1) == Some(&b'!')
            && [b"DOCTYPE".as_slice(), b"ENTITY".as_slice()]
                .iter()
                .any(|k| {
                    upper
                        .get(i + 2..i + 2 + k.len())
                        .is_some_and(|s| s.eq_ignore_ascii_case(k))
                })
    })
}

/// `text` with CRLF and lone CR line ends as LF, as XML reads them, so that every line
/// counts: a CR dropped before an LF ends its line, and one turned into an LF keeps the
/// offsets, so positions stay those of the sender's text.
fn normalize_line_ends(text: &str) -> std::borrow::Cow<'_, str> {
    if !text.contains('\r') {
        return text.into();
    }
    text.replace("\r\n", "\n").replace('\r', "\n").into()
}

/// Appends `text` with a leading byte-order mark dropped and a `<?xml …?>` replaced by
/// spaces (keeping positions, which editors count without the mark), so that it can be
/// wrapped.
fn push_blanking_xml_declaration(out: &mut String, text: &str) {
    let trimmed = text.trim_start_matches('\u{feff}');
    if trimmed.starts_with("<?xml") {
        if let Some(end) = trimmed.find("?>") {
            out.extend(
                trimmed[..end + 2]
                    .chars()
                    .map(|c| if c == '\n' { '\n' } else { ' ' }),
            );
            out.push_str(&trimmed[end + 2..]);
            return;
        }
    }
    out.push_str(trimmed);
}

fn pos_of_byte(text: &str, at: usize) -> SourcePos {
    let before = &text[..at];
    let line = before.matches('\n').count() as u32 + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) as u32 + 1;
    SourcePos { line, column }
}

/// Maps a position in the wrapped text back to the sender's text.
fn unshift(p: SourcePos, shift: u32) -> SourcePos {
    if p.line == 1 {
        SourcePos {
            line: 1,
            column: p.column.saturating_sub(shift).max(1),
        }
    } else {
        p
    }
}

type ReadError = (SourcePos, String);

fn read_document(doc: &roxmltree::Document, shift: u32) -> Result<Document, ReadError> {
    let text = doc.input_text();
    // Start of each line, so positions cost a binary search, not a scan from the top.
    let line_starts: Vec<usize> = std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect();
    // In ASCII text a column is a byte count: no count of characters along the line (a
    // generated block is one long line).
    let ascii = text.is_ascii();
    let pos = |n: usize| {
        let line = line_starts.partition_point(|&s| s <= n);
        let start = line_starts[line - 1];
        let column = if ascii && n <= text.len() {
            n - start
        } else {
            text.get(start..n).map_or(0, |l| l.chars().count())
        } as u32
            + 1;
        unshift(
            SourcePos {
                line: line as u32,
                column,
            },
            shift,
        )
    };
    check_depth(doc).map_err(|n| {
        (
            pos(n.range().start),
            format!("elements nested deeper than {MAX_NESTING_DEPTH}"),
        )
    })?;
    let mut out = Document::default();
    let blocks: Vec<Node> = doc
        .descendants()
        .filter(|n| n.is_element() && dialect::is_block(*n))
        .filter(|n| !n.ancestors().skip(1).any(dialect::is_block))
        .collect();
    if blocks.is_empty() {
        // BML 1.0 names are case-sensitive: say so when that is why nothing was found.
        let miscased = doc.descendants().find(|n| {
            n.tag_name().namespace() == Some(dialect::BML1_NS)
                && n.tag_name().name().eq_ignore_ascii_case("bml")
        });
        return Err(match miscased {
            Some(n) => (
                pos(n.range().start),
                format!(
                    "no <bml> block: <{}> in the BML 1.0 namespace is not <bml> (BML 1.0 names are case-sensitive)",
                    n.tag_name().name()
                ),
            ),
            None => (SourcePos { line: 1, column: 1 }, "no <bml> block".into()),
        });
    }
    if blocks.len() > MAX_BLOCKS {
        return Err((
            pos(blocks[MAX_BLOCKS].range().start),
            format!("more than {MAX_BLOCKS} blocks"),
        ));
    }
    let mut seen = BTreeSet::new();
    for (index, node) in blocks.iter().enumerate() {
        let dialect = dialect::detect(*node);
        let at = pos(node.range().start);
        let id = match node
            .attribute("id")
            .map(str::trim)
            .filter(|s| !s.is_empty())
        {
            Some(id) if seen.contains(id) => {
                out.warnings.push(Feedback::warning(
                    WarningType::ParsingFailure,
                    id,
                    format!("block id '{id}' is used by an earlier block; block ignored"),
                    at,
                ));
                continue;
            }
            Some(id) => Id::from(id),
            // BML 1.0 requires the id; Greta's planner sometimes leaves it out.
            None if dialect != Dialect::Bml1 => {
                let id = format_compact!("bml{}", index + 1);
                out.warnings.push(Feedback::warning(
                    WarningType::ParsingFailure,
                    id.clone(),
                    format!("block without id, named '{id}'"),
                    at,
                ));
                id
            }
            None => {
                out.warnings.push(Feedback::warning(
                    WarningType::ParsingFailure,
                    "",
                    "block without id: block ignored",
                    at,
                ));
                continue;
            }
        };
        seen.insert(id.clone());
        let mut cx = BlockCtx::new(id, dialect, node.tag_name().namespace(), &pos);
        out.blocks.push(cx.read_block(*node));
    }
    Ok(out)
}

/// The first element nested deeper than the limit, if any.
fn check_depth<'a, 'i>(doc: &'a roxmltree::Document<'i>) -> Result<(), Node<'a, 'i>> {
    let mut depth = vec![0usize; doc.descendants().count() + 1];
    for n in doc.descendants() {
        let d = n.parent().map_or(0, |p| depth[p.id().get_usize()] + 1);
        depth[n.id().get_usize()] = d;
        if n.is_element() && d > MAX_NESTING_DEPTH + 1 {
            return Err(n);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn several_blocks_and_wrappers_are_found() {
        let doc = parse(
            "<?xml version=\"1.0\"?>\n<bml id=\"a\"/>\n<act><bml id=\"b\"><head id=\"h\" type=\"NOD\"/></bml></act>",
            "t",
        )
        .unwrap();
        let ids: Vec<_> = doc.blocks.iter().map(|b| b.id.as_str()).collect();
        assert_eq!(ids, ["a", "b"]);
        assert_eq!(doc.blocks[1].dialect, Dialect::SmartBody);
    }

    #[test]
    fn errors_name_origin_line_and_column() {
        let e = parse("<bml id=\"a\">\n  <head id=\"h\">\n</bml>", "f.xml").unwrap_err();
        assert_eq!(e.origin, "f.xml");
        assert_eq!(e.pos.line, 3);
        assert!(e.to_string().starts_with("f.xml:3:"), "{e}");
        assert!(!e.message.contains(" at "), "wrapped position leaked: {e}");
        let e = parse("<bml id=\"a\"></x>", "f").unwrap_err();
        assert_eq!(
            e.pos,
            SourcePos {
                line: 1,
                column: 13
            }
        );
    }

    #[test]
    fn lone_cr_and_crlf_end_lines() {
        for nl in ["\r", "\r\n"] {
            let text = format!("<bml id=\"a\">{nl}  <head id=\"h\" lexeme=\"NOD\"/>{nl}</bml>");
            let doc = parse(&text, "f").unwrap();
            let pos = doc.blocks[0].behaviours[0].pos;
            assert_eq!((pos.line, pos.column), (2, 3), "{nl:?}");
            let e = parse(&text.replace("/>", ">"), "f").unwrap_err();
            assert_eq!(e.pos.line, 3, "{nl:?}: {e}");
        }
    }

    #[test]
    fn a_byte_order_mark_takes_no_column() {
        for decl in ["", "<?xml version=\"1.0\"?>"] {
            let text = format!("{decl}<bml id=\"a\"></x>");
            let plain = parse(&text, "f").unwrap_err().pos;
            let marked = parse(&format!("\u{feff}{text}"), "f").unwrap_err().pos;
            assert_eq!(marked, plain, "{decl}");
            assert_eq!(plain.column as usize, decl.len() + 13);
        }
    }

    #[test]
    fn limits_passed_are_named() {
        let many = format!(
            "<bml id=\"x\">{}</bml>",
            "<a/>".repeat(MAX_XML_NODES as usize)
        );
        let e = parse(&many, "d").unwrap_err();
        assert!(e.message.contains(&MAX_XML_NODES.to_string()), "{e}");
        assert!(e.message.contains("limit"), "{e}");

        let attrs: String = (0..=MAX_UNDECLARED_PREFIXES)
            .map(|i| format!(" p{i}:x=\"1\""))
            .collect();
        let e = parse(
            &format!("<bml id=\"a\">\n<head id=\"h\"{attrs}/></bml>"),
            "d",
        )
        .unwrap_err();
        let last = format!("p{MAX_UNDECLARED_PREFIXES}");
        assert!(e.message.contains(&last), "{e}");
        assert!(
            e.message.contains(&MAX_UNDECLARED_PREFIXES.to_string()),
            "{e}"
        );
        assert_eq!(e.pos.line, 2, "{e}");
        let fewer = attrs.replace(&format!(" {last}:x=\"1\""), "");
        let doc = parse(
            &format!("<bml id=\"a\"><head id=\"h\" lexeme=\"NOD\"{fewer}/></bml>"),
            "d",
        )
        .unwrap();
        assert_eq!(doc.blocks[0].behaviours.len(), 1);
    }

    #[test]
    fn dtds_entities_and_deep_nesting_are_rejected() {
        let dtd = "<?xml version=\"1.0\"?>\n<!DOCTYPE bml [<!ENTITY a \"aaaa\">]>\n<bml id=\"x\">&a;</bml>";
        assert_eq!(parse(dtd, "d").unwrap_err().pos.line, 2);
        let deep = format!("{}<bml id=\"x\"/>{}", "<a>".repeat(200), "</a>".repeat(200));
        assert!(parse(&deep, "d").unwrap_err().message.contains("nested"));
        assert!(parse("<x/>", "d").unwrap_err().message.contains("no <bml>"));
        let big = format!("<bml id=\"x\">{}</bml>", " ".repeat(MAX_DOCUMENT_BYTES));
        assert!(parse(&big, "d").unwrap_err().message.contains("limit"));
    }

    #[test]
    fn undeclared_prefixes_give_custom_attribute_warnings() {
        let doc = parse(
            "<bml id=\"a\"><head id=\"h\" lexeme=\"NOD\" u:x=\"1\"/></bml>",
            "t",
        )
        .unwrap();
        assert_eq!(doc.blocks[0].behaviours.len(), 1);
        assert!(doc.blocks[0]
            .warnings
            .iter()
            .any(|w| w.warning == Some(WarningType::CustomAttributeNotSupported)));
        assert!(doc.warnings.is_empty());
    }

    #[test]
    fn duplicate_and_missing_ids() {
        let doc = parse(
            "<bml id=\"a\"><head id=\"h\" lexeme=\"NOD\"/><head id=\"h\" lexeme=\"SHAKE\"/></bml><bml id=\"a\"/>",
            "t",
        )
        .unwrap();
        let ids: Vec<_> = doc.blocks[0]
            .behaviours
            .iter()
            .map(|b| b.id.as_str())
            .collect();
        assert_eq!(ids, ["h", "h#2"]);
        assert_eq!(doc.blocks.len(), 1);
        let bml1 = parse(
            "<bml xmlns=\"http://www.bml-initiative.org/bml/bml-1.0\"/>",
            "t",
        )
        .unwrap();
        assert!(bml1.blocks.is_empty() && bml1.warnings.len() == 1);
    }
}
