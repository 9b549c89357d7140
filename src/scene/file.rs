//! Scene RON files: objects (world points, metres) and character placements (position in
//! metres, facing in degrees), checked and located (`file:line:col`).

use std::collections::BTreeMap;

use glam::Vec3;
use serde::Deserialize;

use super::{Placement, Scene};
use crate::diag::{InputError, RonConfig, RonSource};

/// Farthest coordinate accepted, metres: beyond this it is surely a unit mistake.
const MAX_METRES: f32 = 1000.0;
/// Longest target name, bytes (as long as a server character name).
const MAX_NAME: usize = 128;

/// A scene file as written (facing in degrees), before [`RonConfig::validate`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    #[serde(default, deserialize_with = "crate::diag::unique_keys")]
    objects: BTreeMap<String, (f32, f32, f32)>,
    #[serde(default, deserialize_with = "crate::diag::unique_keys")]
    characters: BTreeMap<String, PlacementFile>,
}

/// A character's placement as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlacementFile {
    position: (f32, f32, f32),
    /// Degrees about +Y; 0 faces +Z.
    #[serde(default)]
    facing: f32,
}

impl RonConfig for Scene {
    type File = SceneFile;
    /// The built-in scene is empty: no objects, no placed characters ([`Scene::default`]).
    const BUILTIN_NAME: &'static str = "empty scene";
    const BUILTIN_TEXT: &'static str = "()";

    /// Checks a scene: names of 1 to 128 bytes, no object named like a character, numbers
    /// finite and within ±1000 m.
    fn validate(file: SceneFile, src: &RonSource<'_>) -> Result<Scene, InputError> {
        let fail = |name: &str, msg: String| src.near(&format!("\"{name}\""), msg);
        let point = |name: &str, (x, y, z): (f32, f32, f32)| {
            let p = Vec3::new(x, y, z);
            if p.is_finite() && p.abs().max_element() <= MAX_METRES {
                Ok(p)
            } else {
                Err(fail(
                    name,
                    format!("`{name}`: coordinates must be finite metres within ±{MAX_METRES}"),
                ))
            }
        };
        let check_name = |name: &str| {
            if name.trim().is_empty() || name.len() > MAX_NAME || name.trim() != name {
                Err(fail(
                    name,
                    format!("`{name}`: names have 1..={MAX_NAME} bytes, no surrounding spaces"),
                ))
            } else {
                Ok(())
            }
        };
        let mut scene = Scene::default();
        for (name, p) in &file.characters {
            check_name(name)?;
            if !(p.facing.is_finite() && p.facing.abs() <= 360.0) {
                return Err(fail(
                    name,
                    format!("`{name}`: facing must be degrees within ±360"),
                ));
            }
            let placement = Placement {
                position: point(name, p.position)?,
                facing: p.facing.to_radians(),
            };
            scene.characters.insert(name.clone(), placement);
        }
        for (name, &p) in &file.objects {
            check_name(name)?;
            if scene.characters.contains_key(name) {
                return Err(fail(
                    name,
                    format!("object `{name}` has a character's name (its head is that target)"),
                ));
            }
            scene.objects.insert(name.clone(), point(name, p)?);
        }
        Ok(scene)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = include_str!("../../data/scene/example.ron");

    #[test]
    fn the_builtin_scene_is_empty() {
        assert_eq!(Scene::builtin(), Scene::default());
    }

    #[test]
    fn the_example_scene_loads() {
        let s = Scene::from_ron_str(EXAMPLE, "example.ron").unwrap();
        assert!(!s.objects.is_empty());
        assert!(s.characters.len() >= 2);
    }

    #[test]
    fn bad_scenes_are_located() {
        let e = Scene::from_ron_str("(objects: {\n \"lamp\": (0, NaN, 1)})", "s.ron").unwrap_err();
        assert_eq!((e.line, e.message.contains("finite")), (2, true), "{e}");
        let clash =
            "(characters: {\"anna\": (position: (0, 0, 0))},\n objects: {\"anna\": (1, 1, 1)})";
        let e = Scene::from_ron_str(clash, "s.ron").unwrap_err();
        assert!(e.message.contains("character's name"), "{e}");
        let e =
            Scene::from_ron_str("(objects: {\"x\": (0, 0, 0)}, props: {})", "s.ron").unwrap_err();
        assert_eq!(e.origin, "s.ron");
        let far = "(characters: {\"b\": (position: (0, 0, 1e6))})";
        assert!(Scene::from_ron_str(far, "s.ron").is_err());
        let turned = "(characters: {\"b\": (position: (0, 0, 0), facing: inf)})";
        assert!(Scene::from_ron_str(turned, "s.ron").is_err());
        assert!(Scene::from_ron_str("(objects: {\"\": (0, 0, 0)})", "s.ron").is_err());
        // A second entry of one name would replace the first.
        let twice = "(objects: {\"table\": (0, 0, 1),\n \"table\": (5, 0, 1)})";
        let e = Scene::from_ron_str(twice, "s.ron").unwrap_err();
        assert!(e.message.contains("\"table\" is written twice"), "{e}");
        assert_eq!(e.line, 2, "{e}");
    }
}
