//! The crate's layers (docs/architecture.md, "Layers"): every module of `src/` may import
//! only modules of a strictly lower layer, so no two folders import each other and a new
//! back-edge fails here, naming its file and edge.
//!
//! The checker reads the source with comments and string literals blanked, then every
//! path that starts at `crate::`, `gestus::` (the binary's name for the library) or a
//! chain of `super::`, including grouped imports (`use crate::{a, b::c}`) and paths
//! written in code (`crate::x::y(…)`); `super` is resolved against the file's module and
//! any inline `mod` it sits in, so a climb out of a folder is seen.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The layers, bottom first: a module may import only modules of a lower layer. The
/// binary's command line (`src/main.rs`, `src/cli/`) is the top. The same table is in
/// docs/architecture.md ([`architecture_lists_the_same_layers`] keeps them equal).
const LAYERS: &[&[&str]] = &[
    &["diag", "host", "lanes", "profile"],
    &["body", "voice"],
    &["ik", "scene"],
    &["bml"],
    &["lexicon"],
    &["expressivity"],
    &["targeting"],
    &["gather"],
    &["pose"],
    &["engine"],
    &["realize"],
    &["crowd"],
    &["export"],
    &["server"],
    &["cli"],
];

/// Fewer distinct module-to-module edges than this in `src/` means the scanner stopped
/// seeing imports (the tree has more; lower it only when imports really go away).
const MIN_EDGES: usize = 60;

fn rank(module: &str) -> Option<usize> {
    LAYERS.iter().position(|layer| layer.contains(&module))
}

/// One import of another module: the importing file, its module and the imported one.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Edge {
    file: String,
    from: String,
    to: String,
}

/// `text` with comments, string and character literals replaced by spaces (newlines
/// kept), so that paths in docs and messages are not read as imports.
fn blank_comments_and_strings(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let blank = |out: &mut Vec<u8>, from: usize, to: usize| {
        for c in &mut out[from..to] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
    };
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let mut i = 0;
    while i < b.len() {
        let rest = &b[i..];
        if rest.starts_with(b"//") {
            let end = rest
                .iter()
                .position(|&c| c == b'\n')
                .map_or(b.len(), |n| i + n);
            blank(&mut out, i, end);
            i = end;
        } else if rest.starts_with(b"/*") {
            let (mut depth, mut j) = (0usize, i);
            while j < b.len() {
                if b[j..].starts_with(b"/*") {
                    depth += 1;
                    j += 2;
                } else if b[j..].starts_with(b"*/") {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += 1;
                }
            }
            blank(&mut out, i, j);
            i = j;
        } else if (rest.starts_with(b"r\"") || rest.starts_with(b"r#"))
            && (i == 0 || !ident(b[i - 1]) || (b[i - 1] == b'b' && (i < 2 || !ident(b[i - 2]))))
        {
            let hashes = rest[1..].iter().take_while(|&&c| c == b'#').count();
            if rest.get(1 + hashes) != Some(&b'"') {
                i += 1;
                continue;
            }
            let close: Vec<u8> = std::iter::once(b'"')
                .chain(std::iter::repeat_n(b'#', hashes))
                .collect();
            let body = i + 2 + hashes;
            let end = b[body..]
                .windows(close.len())
                .position(|w| w == close.as_slice())
                .map_or(b.len(), |n| body + n + close.len());
            blank(&mut out, i, end);
            i = end;
        } else if rest[0] == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(b.len());
            blank(&mut out, i, end);
            i = end;
        } else if rest[0] == b'\'' {
            // A character literal ('x', '\n', '\u{1F600}'), not a lifetime ('a).
            let lit = if rest.get(1) == Some(&b'\\') {
                rest.iter().skip(2).position(|&c| c == b'\'').map(|n| n + 3)
            } else {
                let len = std::str::from_utf8(&rest[1..rest.len().min(5)])
                    .map_or(1, |s| s.chars().next().map_or(1, char::len_utf8));
                (rest.get(1 + len) == Some(&b'\'')).then_some(len + 2)
            };
            match lit {
                Some(n) => {
                    blank(&mut out, i, i + n);
                    i += n;
                }
                None => i += 1,
            }
        } else {
            i += 1;
        }
    }
    String::from_utf8(out).expect("only ASCII was replaced")
}

/// The module path of a source file relative to `src/` and the module it belongs to
/// (its top folder or file; the binary's files belong to `cli`). `None` for the crate
/// root, which only declares modules.
fn module_of(rel: &Path) -> Option<(Vec<String>, String)> {
    let parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_owned())
        .collect();
    match parts.as_slice() {
        [root] if root == "lib" => None,
        [root] if root == "main" => Some((Vec::new(), "cli".to_owned())),
        _ => {
            let mut path = parts.clone();
            if path.last().is_some_and(|p| p == "mod") {
                path.pop();
            }
            Some((path, parts[0].clone()))
        }
    }
}

/// A path's segments from `at` (an identifier, `super`, `crate`, `self`), expanding
/// groups: `a::{b, c::d}` gives `[a, b]` and `[a, c, d]`.
fn read_paths(code: &[u8], mut at: usize) -> Vec<Vec<String>> {
    let skip_space = |code: &[u8], mut i: usize| {
        while i < code.len() && code[i].is_ascii_whitespace() {
            i += 1;
        }
        i
    };
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let mut prefix = Vec::new();
    loop {
        at = skip_space(code, at);
        if code.get(at) == Some(&b'{') {
            let mut out = Vec::new();
            let mut i = at + 1;
            loop {
                i = skip_space(code, i);
                match code.get(i) {
                    None | Some(b'}') => break,
                    Some(b',') => i += 1,
                    _ => {
                        for tail in read_paths(code, i) {
                            out.push([prefix.clone(), tail].concat());
                        }
                        // Past this item: to the comma or brace that closes it.
                        let mut depth = 0;
                        while let Some(&c) = code.get(i) {
                            match c {
                                b'{' => depth += 1,
                                b'}' if depth == 0 => break,
                                b'}' => depth -= 1,
                                b',' if depth == 0 => break,
                                _ => {}
                            }
                            i += 1;
                        }
                    }
                }
            }
            return out;
        }
        let start = at;
        while at < code.len() && (ident(code[at]) || code[at] == b'*') {
            at += 1;
        }
        if at == start {
            break;
        }
        prefix.push(String::from_utf8_lossy(&code[start..at]).into_owned());
        let next = skip_space(code, at);
        if code[next..].starts_with(b"::") {
            at = next + 2;
        } else {
            break;
        }
    }
    vec![prefix]
}

/// The name of the inline module whose body opens at `brace` (`mod name {`), if any.
fn inline_mod_before(code: &[u8], brace: usize) -> Option<String> {
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let back_over = |mut i: usize, keep: &dyn Fn(u8) -> bool| {
        while i > 0 && keep(code[i - 1]) {
            i -= 1;
        }
        i
    };
    let name_end = back_over(brace, &|c| c.is_ascii_whitespace());
    let name_start = back_over(name_end, &ident);
    let kw_end = back_over(name_start, &|c| c.is_ascii_whitespace());
    let kw_start = back_over(kw_end, &ident);
    let is_mod = name_start < name_end && kw_end < name_start && &code[kw_start..kw_end] == b"mod";
    is_mod.then(|| String::from_utf8_lossy(&code[name_start..name_end]).into_owned())
}

/// The modules imported by one file (`rel`: its path under `src/`), after blanking
/// comments and strings. An import of a module the table does not know is an edge to it
/// too (so that a new module must be ranked before it is used).
fn edges_of(rel: &Path, text: &str) -> Vec<Edge> {
    let Some((file_path, own)) = module_of(rel) else {
        return Vec::new();
    };
    let code = blank_comments_and_strings(text);
    let code = code.as_bytes();
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    // Inline modules open at a brace depth: `super` in them climbs from there.
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let mut edges = Vec::new();
    let mut i = 0;
    while i < code.len() {
        let c = code[i];
        if c == b'{' {
            depth += 1;
            if let Some(name) = inline_mod_before(code, i) {
                inline.push((name, depth));
            }
        } else if c == b'}' {
            if inline.last().is_some_and(|(_, d)| *d == depth) {
                inline.pop();
            }
            depth = depth.saturating_sub(1);
        } else if ident(c) && (i == 0 || !(ident(code[i - 1]) || code[i - 1] == b':')) {
            let word_end = (i..code.len())
                .find(|&j| !ident(code[j]))
                .unwrap_or(code.len());
            let word = &code[i..word_end];
            if matches!(word, b"crate" | b"super" | b"gestus") {
                let scope: Vec<String> = file_path
                    .iter()
                    .cloned()
                    .chain(inline.iter().map(|(n, _)| n.clone()))
                    .collect();
                for path in read_paths(code, i) {
                    if path.len() < 2 {
                        continue;
                    }
                    let resolved: Vec<String> = if path[0] == "super" {
                        let climbs = path.iter().take_while(|s| *s == "super").count();
                        let Some(keep) = scope.len().checked_sub(climbs) else {
                            edges.push(Edge {
                                file: rel.display().to_string(),
                                from: own.clone(),
                                to: "<above the crate root>".to_owned(),
                            });
                            continue;
                        };
                        scope[..keep]
                            .iter()
                            .chain(&path[climbs..])
                            .cloned()
                            .collect()
                    } else {
                        path[1..].to_vec()
                    };
                    let Some(to) = resolved.first() else { continue };
                    if to != &own && to != "self" && to != "*" {
                        edges.push(Edge {
                            file: rel.display().to_string(),
                            from: own.clone(),
                            to: to.clone(),
                        });
                    }
                }
            }
            i = word_end;
            continue;
        }
        i += 1;
    }
    edges
}

/// The edges that break the layers: to a module of the same or a higher layer, or to
/// one the table does not rank, with the file that makes each.
fn violations(edges: &[Edge]) -> Vec<String> {
    let mut bad: Vec<String> = edges
        .iter()
        .filter(|e| match (rank(&e.from), rank(&e.to)) {
            (Some(from), Some(to)) => to >= from,
            _ => true,
        })
        .map(|e| {
            let why = match (rank(&e.from), rank(&e.to)) {
                (None, _) => format!("`{}` has no layer in LAYERS", e.from),
                (_, None) => format!("`{}` has no layer in LAYERS", e.to),
                _ => "not a lower layer".to_owned(),
            };
            format!("src/{}: {} -> {} ({why})", e.file, e.from, e.to)
        })
        .collect();
    bad.sort();
    bad.dedup();
    bad
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src/ is readable") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn crate_edges() -> Vec<Edge> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    assert!(files.len() > 50, "{} source files found", files.len());
    let mut edges = Vec::new();
    for path in files {
        let text = std::fs::read_to_string(&path).expect("source is UTF-8");
        let rel = path.strip_prefix(&src).expect("under src/");
        edges.extend(edges_of(rel, &text));
    }
    edges
}

#[test]
fn every_import_points_down_the_layers() {
    let edges = crate_edges();
    let bad = violations(&edges);
    assert!(
        bad.is_empty(),
        "imports against the layers (docs/architecture.md, Layers):\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_scanner_sees_the_crate_imports() {
    let edges = crate_edges();
    let distinct: BTreeSet<(&str, &str)> = edges
        .iter()
        .map(|e| (e.from.as_str(), e.to.as_str()))
        .collect();
    assert!(
        distinct.len() >= MIN_EDGES,
        "{} distinct edges: {distinct:?}",
        distinct.len()
    );
    // Each syntax the crate uses is seen: a plain `use`, a group, a path in code, and
    // the binary's `gestus::` paths.
    for (from, to) in [
        ("engine", "ik"),
        ("targeting", "lexicon"),
        ("engine", "profile"),
        ("cli", "realize"),
    ] {
        assert!(distinct.contains(&(from, to)), "{from} -> {to} not seen");
    }
}

#[test]
fn every_module_of_the_crate_has_a_layer() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut seen = BTreeSet::new();
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        let rel = path.strip_prefix(&src).unwrap();
        let mut inside = Vec::new();
        if path.is_dir() {
            rust_files(&path, &mut inside);
        }
        let is_module = !inside.is_empty() || path.extension().is_some_and(|e| e == "rs");
        if let Some((_, module)) = module_of(rel).filter(|_| is_module) {
            assert!(
                rank(&module).is_some(),
                "src/{} has no layer",
                rel.display()
            );
            seen.insert(module);
        }
    }
    for m in LAYERS.iter().flat_map(|l| l.iter()) {
        assert!(seen.contains(*m), "LAYERS names `{m}`, which src/ lacks");
    }
}

#[test]
fn a_back_edge_fails_and_names_its_file() {
    let text = "use crate::lanes::LANES;\nuse crate::engine::Engine;\n";
    let edges = edges_of(Path::new("body/pose.rs"), text);
    assert_eq!(edges.len(), 2);
    let bad = violations(&edges);
    assert_eq!(
        bad,
        ["src/body/pose.rs: body -> engine (not a lower layer)"]
    );
    // The same layer is not below either, and an unranked module is flagged.
    let sideways = edges_of(Path::new("diag.rs"), "fn f() { crate::lanes::prefetch(p) }");
    assert_eq!(violations(&sideways).len(), 1);
    let unknown = edges_of(Path::new("server/mod.rs"), "use crate::render::Gpu;");
    assert_eq!(
        violations(&unknown),
        ["src/server/mod.rs: server -> render (`render` has no layer in LAYERS)"]
    );
}

#[test]
fn groups_code_paths_and_super_climbs_are_read() {
    let edge_set = |rel: &str, text: &str| -> BTreeSet<String> {
        edges_of(Path::new(rel), text)
            .into_iter()
            .map(|e| format!("{}->{}", e.from, e.to))
            .collect()
    };
    let grouped = "use crate::{\n    body::{fk, Pose},\n    ik::IkParams, lanes,\n};";
    assert_eq!(
        edge_set("pose/keypose.rs", grouped),
        ["pose->body", "pose->ik", "pose->lanes"]
            .map(String::from)
            .into()
    );
    let in_code = "fn f() -> f32 { let n = crate :: lanes::LANES; crate::engine::Engine::new(s) }";
    assert_eq!(
        edge_set("export/bvh.rs", in_code),
        ["export->engine", "export->lanes"].map(String::from).into()
    );
    // From src/pose/ik_report.rs, `super::` is pose itself and `super::super::` the root.
    assert!(edge_set("pose/ik_report.rs", "use super::torso::solve_body;").is_empty());
    assert_eq!(
        edge_set("pose/ik_report.rs", "use super::super::engine::Engine;"),
        ["pose->engine"].map(String::from).into()
    );
    // An inline module is one more level to climb.
    let nested = "mod tests {\n    use super::super::super::crowd::Crowd;\n}";
    assert_eq!(
        edge_set("realize/follow.rs", nested),
        ["realize->crowd"].map(String::from).into()
    );
    // After the inline module closes, `super` climbs from the file again.
    let closed = "mod tests { fn f() {} }\nuse super::super::export::bvh;";
    assert_eq!(
        edge_set("realize/follow.rs", closed),
        ["realize->export"].map(String::from).into()
    );
    // The binary names the library `gestus`; its own `crate::cli` is not an edge.
    assert_eq!(
        edge_set(
            "cli/mod.rs",
            "use gestus::{bml, body};\nuse crate::cli::Cli;"
        ),
        ["cli->bml", "cli->body"].map(String::from).into()
    );
}

#[test]
fn comments_and_strings_are_not_imports() {
    let text = r##"
//! See [`crate::server::Server`].
/* crate::crowd::Crowd /* nested crate::export */ still a comment */
const A: &str = "crate::realize::Realization";
const B: &str = r#"use crate::server;"#;
const C: char = '"';
fn f<'a>(x: &'a str) -> &'a str { x }
use crate::lanes::LANES;
"##;
    let edges = edges_of(Path::new("body/pose.rs"), text);
    let to: Vec<&str> = edges.iter().map(|e| e.to.as_str()).collect();
    assert_eq!(to, ["lanes"]);
}

/// The rows of docs/architecture.md's layer table: `| rank | `a`, `b` | … |`.
fn documented_layers() -> Vec<Vec<String>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/architecture.md");
    let text = std::fs::read_to_string(path).expect("docs/architecture.md");
    let section = text
        .split("\n## ")
        .find(|s| s.starts_with("Layers"))
        .expect("a \"## Layers\" section");
    let mut rows: Vec<(usize, Vec<String>)> = Vec::new();
    for line in section.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let (Some(rank), Some(modules)) = (
            cells.get(1).and_then(|c| c.parse::<usize>().ok()),
            cells.get(2),
        ) else {
            continue;
        };
        let names = modules
            .split('`')
            .skip(1)
            .step_by(2)
            .map(|n| n.trim_end_matches('/').to_owned())
            .collect();
        rows.push((rank, names));
    }
    rows.sort();
    rows.into_iter().map(|(_, names)| names).collect()
}

#[test]
fn architecture_lists_the_same_layers() {
    let documented = documented_layers();
    let mut ours: Vec<Vec<String>> = LAYERS
        .iter()
        .map(|l| l.iter().map(|m| m.to_string()).collect())
        .collect();
    let mut documented_sorted = documented.clone();
    for l in ours.iter_mut().chain(documented_sorted.iter_mut()) {
        l.sort();
    }
    assert_eq!(documented_sorted, ours, "docs/architecture.md, Layers");
}
