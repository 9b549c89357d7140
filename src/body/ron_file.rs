//! The gestus skeleton file: RON with rest positions as fractions of stature.
//!
//! ```ron
//! (name: "body", stature: 1.75, joints: [
//!     (name: "HumanoidRoot", position: (0.0, 0.53, 0.0)),
//!     (name: "vl5", parent: "HumanoidRoot", position: (0.0, 0.565, -0.025),
//!      limits: ((-15, -12, -12), (15, 12, 12)), bap: (122, 121, 120), mass: 1.0),
//! ])
//! ```
//! Proportions, not lengths, are what anthropometric tables give, so a body of another
//! height is the same file with another `stature`.

use glam::Vec3;
use serde::Deserialize;

use super::{JointLimits, JointRecord, Skeleton};
use crate::diag::{InputError, RonConfig, RonSource};

/// Shortest and tallest stature accepted (metres): a guard against unit mistakes.
const STATURE_RANGE: std::ops::RangeInclusive<f32> = 0.3..=3.0;

/// A skeleton file as written (positions as fractions of stature, limits in degrees),
/// before [`RonConfig::validate`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkeletonFile {
    name: String,
    stature: f32,
    joints: Vec<JointEntry>,
}

type Triple = (f32, f32, f32);

/// One joint as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointEntry {
    name: String,
    #[serde(default)]
    parent: Option<String>,
    position: Triple,
    #[serde(default)]
    limits: Option<(Triple, Triple)>,
    #[serde(default)]
    bap: (u16, u16, u16),
    #[serde(default = "unit_mass")]
    mass: f32,
}

fn unit_mass() -> f32 {
    1.0
}

fn vec(t: Triple) -> Vec3 {
    Vec3::new(t.0, t.1, t.2)
}

impl RonConfig for Skeleton {
    type File = SkeletonFile;
    const BUILTIN_NAME: &'static str = "default.ron";
    const BUILTIN_TEXT: &'static str = include_str!("../../data/skeletons/default.ron");

    /// Checks the stature, scales the positions into offsets and builds the skeleton
    /// (names unique, parents known, no cycle, numbers finite).
    fn validate(file: SkeletonFile, src: &RonSource<'_>) -> Result<Skeleton, InputError> {
        if !file.stature.is_finite() || !STATURE_RANGE.contains(&file.stature) {
            return Err(src.near(
                "stature",
                format!(
                    "stature {} m is outside {:?} m",
                    file.stature, STATURE_RANGE
                ),
            ));
        }
        let positions: std::collections::HashMap<&str, Vec3> = file
            .joints
            .iter()
            .map(|j| (j.name.as_str(), vec(j.position)))
            .collect();
        let records = file
            .joints
            .iter()
            .map(|j| {
                let here = vec(j.position);
                let base = j
                    .parent
                    .as_deref()
                    .and_then(|p| positions.get(p).copied())
                    .unwrap_or(Vec3::ZERO);
                JointRecord {
                    name: j.name.clone(),
                    parent: j.parent.clone(),
                    offset: (here - base) * file.stature,
                    limits: j.limits.map_or(JointLimits::FREE, |(lo, hi)| JointLimits {
                        min: vec(lo).map(f32::to_radians),
                        max: vec(hi).map(f32::to_radians),
                    }),
                    bap: [j.bap.0, j.bap.1, j.bap.2],
                    mass: j.mass,
                }
            })
            .collect();
        Skeleton::from_joints(file.name, records)
            .map_err(|e| src.near(&format!("\"{}\"", e.joint), e.message))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = r#"#![enable(implicit_some)]
(name: "tiny", stature: 2.0, joints: [
    (name: "a", position: (0.0, 0.5, 0.0)),
    (name: "c", parent: "b", position: (0.0, 0.25, 0.0)),
    (name: "b", parent: "a", position: (0.1, 0.5, 0.0), limits: ((-90, 0, 0), (90, 0, 0))),
])"#;

    #[test]
    fn offsets_scale_with_stature_and_order_is_parents_first() {
        let s = Skeleton::from_ron_str(TINY, "tiny.ron").unwrap();
        assert_eq!(s.names(), ["a", "b", "c"]);
        assert_eq!(s.parents()[1], 0);
        assert_eq!(s.parents()[2], 1);
        assert!(s.offsets()[0].distance(Vec3::new(0.0, 1.0, 0.0)) < 1e-6);
        assert!(s.offsets()[2].distance(Vec3::new(-0.2, -0.5, 0.0)) < 1e-6);
        assert!((s.limits()[1].max.x - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
    }

    #[test]
    fn errors_name_line_and_column() {
        let bad_parent = TINY.replace("parent: \"b\"", "parent: \"zz\"");
        let e = Skeleton::from_ron_str(&bad_parent, "t.ron").unwrap_err();
        assert_eq!((e.line, e.origin.as_str()), (4, "t.ron"), "{e}");
        assert!(e.message.contains("unknown parent"), "{e}");

        let syntax = TINY.replace("0.25,", "0.25 ,,");
        let e = Skeleton::from_ron_str(&syntax, "t.ron").unwrap_err();
        assert_eq!(e.line, 4, "{e}");

        let unknown = TINY.replace("stature: 2.0", "stature: 2.0, height: 3");
        assert!(Skeleton::from_ron_str(&unknown, "t.ron").is_err());

        let cycle = TINY.replace(
            "(name: \"a\", position",
            "(name: \"a\", parent: \"c\", position",
        );
        assert!(Skeleton::from_ron_str(&cycle, "t.ron").is_err());

        let nan = TINY.replace("stature: 2.0", "stature: NaN");
        let e = Skeleton::from_ron_str(&nan, "t.ron").unwrap_err();
        assert!(e.message.contains("stature"), "{e}");

        let dup = TINY.replace("name: \"c\"", "name: \"b\"");
        assert!(Skeleton::from_ron_str(&dup, "t.ron")
            .unwrap_err()
            .message
            .contains("duplicate"));
    }

    /// Bones of another unit, and BAP ids out of MPEG-4's range or taken twice, are
    /// refused at their joint.
    #[test]
    fn bones_and_baps_out_of_range_are_refused_at_their_joint() {
        let long = TINY.replace("(0.0, 0.25, 0.0)", "(10000.0, 0.25, 0.0)");
        let e = Skeleton::from_ron_str(&long, "t.ron").unwrap_err();
        assert_eq!(e.line, 4, "{e}");
        assert!(e.message.contains("longer than a bone"), "{e}");
        // 2.4 m at stature 2 is a long bone, not another unit.
        let tall = TINY.replace("(0.1, 0.5, 0.0)", "(0.0, 1.7, 0.0)");
        assert!(Skeleton::from_ron_str(&tall, "t.ron").is_ok());
        let far = TINY.replace("(0.0, 0.5, 0.0)),", "(0.0, 1000.0, 0.0)),");
        let e = Skeleton::from_ron_str(&far, "t.ron").unwrap_err();
        assert!(e.message.contains("root"), "{e}");

        let baps = |a: &str, b: &str| {
            TINY.replace(
                "(name: \"a\", position: (0.0, 0.5, 0.0))",
                &format!("(name: \"a\", position: (0.0, 0.5, 0.0), bap: {a})"),
            )
            .replace(
                "limits: ((-90, 0, 0), (90, 0, 0))",
                &format!("limits: ((-90, 0, 0), (90, 0, 0)), bap: {b}"),
            )
        };
        assert!(Skeleton::from_ron_str(&baps("(1, 2, 3)", "(4, 0, 186)"), "t.ron").is_ok());
        let e = Skeleton::from_ron_str(&baps("(1, 2, 3)", "(187, 0, 0)"), "t.ron").unwrap_err();
        assert!(e.message.contains("BAP 187"), "{e}");
        assert_eq!(e.line, 5, "{e}");
        let e = Skeleton::from_ron_str(&baps("(1, 2, 3)", "(4, 2, 0)"), "t.ron").unwrap_err();
        assert!(
            e.message.contains("BAP 2") && e.message.contains("`a`"),
            "{e}"
        );
    }
}
