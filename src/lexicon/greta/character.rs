//! A Greta character's `.ini` (`Camille.ini`): `KEY = value` lines naming the character's
//! own files. gestus reads the ones that shape its body and gestures: `GESTUARY`,
//! `HANDSHAPE_REPOSITORY` (`HandShape_camille.xml`), `RESTPOSE_REPOSITORY`
//! (`RestPosePoppy.xml`), `HEADGESTURES`, `HEAD_INTERVALS`, `TORSOGESTURES`,
//! `TORSO_INTERVALS` and `IK_SKELETON`. As in Greta, a key the character leaves out is
//! taken from the `default.ini` beside it. A path is found relative to the `.ini`'s
//! folder, then to the folder above it (Greta keeps characters in `characters/` beside
//! the data folders their paths start from).

use std::path::{Path, PathBuf};

use super::{GretaSources, Source};
use crate::diag::{line_col, read_text, InputError};

/// The file Greta takes missing keys from.
const DEFAULT_INI: &str = "default.ini";

/// The files a character names.
#[derive(Debug, Clone)]
pub struct Character {
    /// Its gestuary and the lexicons beside it.
    pub sources: GretaSources,
    /// Its skeleton (`IK_SKELETON`, Greta's skeleton XML), if it names one.
    pub skeleton: Option<Source>,
}

/// One `.ini` file: its `KEY = value` entries (keys upper case) with their positions.
struct Ini {
    origin: String,
    dir: PathBuf,
    text: String,
    entries: Vec<(String, String, usize)>,
}

impl Ini {
    fn read(path: &Path) -> Result<Ini, InputError> {
        let (origin, text) = read_text(path)?;
        let mut entries = Vec::new();
        let mut offset = 0;
        for line in text.split_inclusive('\n') {
            let start = offset;
            offset += line.len();
            let trimmed = line.trim();
            if trimmed.is_empty() || trimmed.starts_with(['#', ';', '[']) {
                continue;
            }
            if let Some((key, value)) = trimmed.split_once('=') {
                let value = value.trim();
                let at = start + line.find(value).unwrap_or(0);
                entries.push((key.trim().to_ascii_uppercase(), value.into(), at));
            }
        }
        Ok(Ini {
            origin,
            dir: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
            text,
            entries,
        })
    }

    /// The value of `key` (the last one given) and its byte offset.
    fn get(&self, key: &str) -> Option<(&str, usize)> {
        self.entries
            .iter()
            .rev()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, at)| (v.as_str(), *at))
    }

    /// The file `key` names, read; `None` when the key is absent or empty.
    fn file(&self, key: &str) -> Result<Option<Source>, InputError> {
        let Some((value, at)) = self.get(key).filter(|(v, _)| !v.is_empty()) else {
            return Ok(None);
        };
        let error = |msg: String| {
            let (line, column) = line_col(&self.text, at);
            InputError::at(&self.origin, line, column, msg)
        };
        // Greta writes `./Folder/file.xml` (or `.\Folder\file.xml`).
        let rel: PathBuf = Path::new(&value.replace('\\', "/"))
            .components()
            .filter(|c| !matches!(c, std::path::Component::CurDir))
            .collect();
        let candidates = [
            Some(self.dir.join(&rel)),
            self.dir.parent().map(|p| p.join(&rel)),
        ];
        let Some(path) = candidates.into_iter().flatten().find(|p| p.is_file()) else {
            return Err(error(format!(
                "{key} names `{value}`, found neither beside the .ini nor in the folder above"
            )));
        };
        let (origin, text) = read_text(&path).map_err(|e| error(format!("{key}: {e}")))?;
        Ok(Some(Source { origin, text }))
    }
}

impl Character {
    /// Reads the character `.ini` at `path` and the files it names.
    pub fn load(path: &Path) -> Result<Character, InputError> {
        let own = Ini::read(path)?;
        let default_path = own.dir.join(DEFAULT_INI);
        let is_default = path.file_name().is_some_and(|n| n == DEFAULT_INI);
        let fallback = if !is_default && default_path.is_file() {
            Some(Ini::read(&default_path)?)
        } else {
            None
        };
        // The character's value, else the default character's.
        let file = |key: &str| -> Result<Option<Source>, InputError> {
            match (&fallback, own.get(key)) {
                (Some(d), None) => d.file(key),
                _ => own.file(key),
            }
        };
        let Some(gestuary) = file("GESTUARY")? else {
            return Err(InputError::at(
                &own.origin,
                1,
                1,
                "the character names no GESTUARY (nor does a default.ini beside it)",
            ));
        };
        Ok(Character {
            sources: GretaSources {
                gestuary,
                hand_shapes: file("HANDSHAPE_REPOSITORY")?,
                rest_poses: file("RESTPOSE_REPOSITORY")?,
                head_gestures: file("HEADGESTURES")?,
                head_intervals: file("HEAD_INTERVALS")?,
                torso_gestures: file("TORSOGESTURES")?,
                torso_intervals: file("TORSO_INTERVALS")?,
            },
            skeleton: file("IK_SKELETON")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder laid out as Greta's: `characters/` beside the data it names.
    fn layout(name: &str, files: &[(&str, &str)]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("gestus-ini-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for (rel, text) in files {
            let p = dir.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        dir
    }

    #[test]
    fn paths_resolve_beside_or_above_and_defaults_fill_in() {
        let dir = layout(
            "ok",
            &[
                (
                    "characters/Ann.ini",
                    "# Ann\nGESTUARY = ./Lexicon/gestuary_ann.xml\nHANDSHAPE_REPOSITORY=HandShape_ann.xml\nASPECT = ann\n",
                ),
                ("characters/default.ini", "HEADGESTURES=.\\Lexicon\\Heads.xml\nGESTUARY=nope.xml\n"),
                ("characters/HandShape_ann.xml", "<HandShapes/>"),
                ("Lexicon/gestuary_ann.xml", "<gestuary/>"),
                ("Lexicon/Heads.xml", "<heads/>"),
            ],
        );
        let c = Character::load(&dir.join("characters/Ann.ini")).unwrap();
        assert!(c.sources.gestuary.origin.ends_with("gestuary_ann.xml"));
        assert_eq!(c.sources.hand_shapes.unwrap().text, "<HandShapes/>");
        // Left out by Ann, named by default.ini (with Windows separators).
        assert_eq!(c.sources.head_gestures.unwrap().text, "<heads/>");
        assert!(c.sources.rest_poses.is_none() && c.skeleton.is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_missing_file_is_located_in_the_ini() {
        let dir = layout(
            "bad",
            &[("Bob.ini", "ASPECT=bob\n\nGESTUARY = missing.xml\n")],
        );
        let e = Character::load(&dir.join("Bob.ini")).unwrap_err();
        assert_eq!((e.line, e.column), (3, 12), "{e}");
        assert!(e.message.contains("missing.xml"), "{e}");
        let none = layout("none", &[("Cy.ini", "ASPECT=cy\n")]);
        assert!(Character::load(&none.join("Cy.ini"))
            .unwrap_err()
            .message
            .contains("GESTUARY"));
        for d in [dir, none] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}
