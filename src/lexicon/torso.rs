//! Torso and shoulder movements by lexeme (`data/lexicon/torso.ron`, or Greta's
//! `TorsoGestures.xml` through the importer).

use std::collections::HashMap;

use glam::Vec3;
use serde::Deserialize;

use crate::diag::{InputError, RonConfig, RonSource};

/// Largest torso or shoulder rotation accepted, degrees.
const MAX_DEGREES: f32 = 90.0;

/// Torso movements (patterns of rotations) and shoulder movements by lexeme.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TorsoLexicon {
    /// Per lexeme (upper case), rotations (tilt, torsion, roll) in radians spread evenly
    /// from strokeStart to strokeEnd; the torso is at the first at `ready`, holds the last
    /// until `relax`, and is upright at `end`.
    pub torso: HashMap<String, Vec<Vec3>>,
    /// Per lexeme (upper case), elevation of the (left, right) shoulder in radians.
    pub shoulders: HashMap<String, (f32, f32)>,
}

/// A torso lexicon file as written (degrees), before [`RonConfig::validate`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorsoFile {
    #[serde(deserialize_with = "crate::diag::unique_keys")]
    torso: HashMap<String, Vec<(f32, f32, f32)>>,
    #[serde(deserialize_with = "crate::diag::unique_keys")]
    shoulders: HashMap<String, (f32, f32)>,
}

impl RonConfig for TorsoLexicon {
    type File = TorsoFile;
    const BUILTIN_NAME: &'static str = "torso.ron";
    const BUILTIN_TEXT: &'static str = include_str!("../../data/lexicon/torso.ron");

    /// Checks the angles (degrees) and converts them to radians.
    fn validate(file: TorsoFile, src: &RonSource<'_>) -> Result<TorsoLexicon, InputError> {
        let ok = |v: f32| v.is_finite() && v.abs() <= MAX_DEGREES;
        let mut out = TorsoLexicon::default();
        for (name, pattern) in file.torso {
            if pattern.is_empty() || pattern.iter().any(|&(a, b, c)| !(ok(a) && ok(b) && ok(c))) {
                return Err(src.near(&format!("\"{name}\""), format!("torso `{name}`: a non-empty pattern of finite angles within ±{MAX_DEGREES}°")));
            }
            let rad = pattern
                .iter()
                .map(|&(a, b, c)| Vec3::new(a, b, c) * (std::f32::consts::PI / 180.0));
            out.torso.insert(name.to_ascii_uppercase(), rad.collect());
        }
        for (name, (l, r)) in file.shoulders {
            if !(ok(l) && ok(r)) {
                return Err(src.near(
                    &format!("\"{name}\""),
                    format!("shoulders `{name}`: finite angles within ±{MAX_DEGREES}°"),
                ));
            }
            out.shoulders
                .insert(name.to_ascii_uppercase(), (l.to_radians(), r.to_radians()));
        }
        Ok(out)
    }
}

impl TorsoLexicon {
    /// Adds (or replaces) the entries of `other`.
    pub fn extend(&mut self, other: TorsoLexicon) {
        self.torso.extend(other.torso);
        self.shoulders.extend(other.shoulders);
    }
}
