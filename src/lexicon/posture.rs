//! Posture lexemes (BML `<pose part lexeme>`) by the part they pose: where the arms rest
//! (McNeill sectors, as gesture keys), how the head and the whole body hold (rotations),
//! how far the legs stand apart (`data/lexicon/posture.ron` documents the units).

use std::collections::HashMap;

use glam::Vec3;
use serde::Deserialize;

use super::HandKey;
use crate::body::Side;
use crate::diag::{InputError, RonConfig, RonSource};

/// Largest head or whole-body rotation accepted, degrees.
const MAX_DEGREES: f32 = 90.0;
/// Largest hip abduction accepted, degrees.
const MAX_SPREAD: f32 = 30.0;
/// Sector coordinates beyond this many arm lengths are surely a typo.
const MAX_ARM_LENGTHS: f32 = 3.0;

/// Where each arm rests in an arms pose; `None` hangs at the skeleton's rest.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmPose {
    /// The left hand, written for its own side (X toward the left).
    #[serde(default)]
    pub left: Option<HandKey>,
    /// The right hand, written for its own side (X toward the right).
    #[serde(default)]
    pub right: Option<HandKey>,
    /// Elbow openness (OPN, −1..=1) the arm IK solves the pose with: 1 puts the elbows
    /// out to the sides (hands on the hips), −1 close to the body.
    #[serde(default)]
    pub openness: f32,
}

impl ArmPose {
    /// The hand key of `side`.
    pub fn hand(&self, side: Side) -> Option<&HandKey> {
        match side {
            Side::Left => self.left.as_ref(),
            Side::Right => self.right.as_ref(),
        }
    }
}

/// Posture lexemes by part, upper-case names.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PostureLexicon {
    arms: HashMap<String, ArmPose>,
    /// (tilt + chin down, torsion + face left, roll + toward the right shoulder), radians.
    heads: HashMap<String, Vec3>,
    /// Torso (tilt + forward, torsion + turn left, roll + toward the right), radians.
    wholebody: HashMap<String, Vec3>,
    /// Hip abduction of each leg, radians.
    legs: HashMap<String, f32>,
}

/// A posture lexicon file as written (degrees, arm lengths), before [`RonConfig::validate`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostureFile {
    #[serde(deserialize_with = "crate::diag::unique_keys")]
    arms: HashMap<String, ArmPose>,
    #[serde(deserialize_with = "crate::diag::unique_keys")]
    head: HashMap<String, (f32, f32, f32)>,
    #[serde(deserialize_with = "crate::diag::unique_keys")]
    wholebody: HashMap<String, (f32, f32, f32)>,
    #[serde(deserialize_with = "crate::diag::unique_keys")]
    legs: HashMap<String, f32>,
}

impl RonConfig for PostureLexicon {
    type File = PostureFile;
    const BUILTIN_NAME: &'static str = "posture.ron";
    const BUILTIN_TEXT: &'static str = include_str!("../../data/lexicon/posture.ron");

    /// Checks the numbers and converts angles to radians.
    fn validate(file: PostureFile, src: &RonSource<'_>) -> Result<PostureLexicon, InputError> {
        let fail = |name: &str, msg: String| src.near(&format!("\"{name}\""), msg);
        let degrees = |name: &str, (a, b, c): (f32, f32, f32)| {
            if [a, b, c]
                .iter()
                .all(|v| v.is_finite() && v.abs() <= MAX_DEGREES)
            {
                Ok(Vec3::new(a, b, c).map(f32::to_radians))
            } else {
                Err(fail(
                    name,
                    format!("`{name}`: finite angles within ±{MAX_DEGREES}°"),
                ))
            }
        };
        let mut out = PostureLexicon::default();
        for (name, pose) in file.arms {
            let hands = pose.left.iter().chain(&pose.right);
            let bad_hand = hands.flat_map(|h| {
                let (x, y, z) = h.position;
                [x.value(), y.value(), z.value()]
            });
            if bad_hand
                .into_iter()
                .any(|v| !v.is_finite() || v.abs() > MAX_ARM_LENGTHS)
            {
                return Err(fail(
                    &name,
                    format!("`{name}`: positions finite within ±{MAX_ARM_LENGTHS} arm lengths"),
                ));
            }
            if !(pose.openness.is_finite() && pose.openness.abs() <= 1.0) {
                return Err(fail(&name, format!("`{name}`: openness lies in [-1, 1]")));
            }
            out.arms.insert(name.to_ascii_uppercase(), pose);
        }
        for (name, r) in file.head {
            let r = degrees(&name, r)?;
            out.heads.insert(name.to_ascii_uppercase(), r);
        }
        for (name, r) in file.wholebody {
            let r = degrees(&name, r)?;
            out.wholebody.insert(name.to_ascii_uppercase(), r);
        }
        for (name, spread) in file.legs {
            if !(spread.is_finite() && (0.0..=MAX_SPREAD).contains(&spread)) {
                return Err(fail(
                    &name,
                    format!("`{name}`: spread in [0, {MAX_SPREAD}]°"),
                ));
            }
            out.legs
                .insert(name.to_ascii_uppercase(), spread.to_radians());
        }
        Ok(out)
    }
}

impl PostureLexicon {
    /// An arms pose (`ARMS_CROSSED`), ignoring case.
    pub fn arms(&self, lexeme: &str) -> Option<&ArmPose> {
        self.arms.get(&lexeme.to_ascii_uppercase())
    }

    /// A head pose's rotation, radians.
    pub fn head(&self, lexeme: &str) -> Option<Vec3> {
        self.heads.get(&lexeme.to_ascii_uppercase()).copied()
    }

    /// A whole-body pose's torso rotation, radians.
    pub fn wholebody(&self, lexeme: &str) -> Option<Vec3> {
        self.wholebody.get(&lexeme.to_ascii_uppercase()).copied()
    }

    /// A legs pose's hip abduction, radians.
    pub fn legs(&self, lexeme: &str) -> Option<f32> {
        self.legs.get(&lexeme.to_ascii_uppercase()).copied()
    }

    /// Every lexeme by part group (`arms`, `head`, `wholebody`, `legs`), sorted.
    pub fn lexemes(&self) -> [(&'static str, Vec<&str>); 4] {
        fn sorted<V>(map: &HashMap<String, V>) -> Vec<&str> {
            let mut v: Vec<&str> = map.keys().map(String::as_str).collect();
            v.sort_unstable();
            v
        }
        [
            ("arms", sorted(&self.arms)),
            ("head", sorted(&self.heads)),
            ("wholebody", sorted(&self.wholebody)),
            ("legs", sorted(&self.legs)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BUILTIN: &str = include_str!("../../data/lexicon/posture.ron");

    #[test]
    fn the_builtin_lexicon_has_the_bml_core_poses() {
        let lex = PostureLexicon::from_ron_str(BUILTIN, "posture.ron").unwrap();
        for arms in ["ARMS_NEUTRAL", "ARMS_OPEN", "ARMS_CROSSED", "arms_akimbo"] {
            assert!(lex.arms(arms).is_some(), "{arms}");
        }
        assert!(lex.arms("ARMS_NEUTRAL").unwrap().hand(Side::Left).is_none());
        assert!(lex.arms("ARMS_AKIMBO").unwrap().hand(Side::Right).is_some());
        assert!(lex.head("HEAD_NEUTRAL").is_some());
        assert!(lex.wholebody("LEANING_FORWARD").unwrap().x > 0.0);
        assert!(lex.legs("LEGS_OPEN").unwrap() > 0.0);
    }

    #[test]
    fn bad_posture_lexicons_are_located() {
        let nan = BUILTIN.replacen("Value(0.33)", "Value(NaN)", 1);
        assert_ne!(nan, BUILTIN);
        assert!(PostureLexicon::from_ron_str(&nan, "p.ron").is_err());
        let far = "(arms: {}, head: {\"HEAD_X\": (0, 120, 0)}, wholebody: {}, legs: {})";
        let e = PostureLexicon::from_ron_str(far, "p.ron").unwrap_err();
        assert!(e.message.contains("HEAD_X"), "{e}");
        let open = "(arms: {\"A\": (openness: 2)}, head: {}, wholebody: {},\n legs: {})";
        assert!(PostureLexicon::from_ron_str(open, "p.ron").is_err());
        let legs = "(arms: {}, head: {}, wholebody: {},\n legs: {\"L\": -3})";
        let e = PostureLexicon::from_ron_str(legs, "p.ron").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        let syntax = PostureLexicon::from_ron_str("(arms: {\n \"A\": (left: 3)", "p.ron");
        assert_eq!(syntax.unwrap_err().line, 2);
    }
}
