//! The scene: named points that BML targets name (`<gaze target="door"/>`,
//! `<pointing target="anna"/>`), and where characters stand and face.
//!
//! A scene is data (`--scene F`, RON; see `data/scene/example.ron`): objects at world
//! points and character placements. Every agent also sees two built-in targets in front
//! of it at its eye height, [`USER`] and [`CAMERA`] (a scene object of the same name
//! replaces them), and every other placed character's head ([`Scene::heads`]: at rest,
//! or where the server's characters' heads are now). [`Targets`] is one agent's view:
//! each name resolved to a point in that agent's own frame, the frame its motion is
//! planned in.
//!
//! World and agent frames follow H-ANIM (+Y up, +Z forward, +X the character's left);
//! a [`Placement`] turns an agent's frame into the world's.

mod file;

use std::collections::BTreeMap;

use glam::{Quat, Vec3};

/// The built-in target a conversational agent talks to: in front of it at eye height.
pub const USER: &str = "user";
/// The built-in camera: farther in front, at eye height (the viewer's eye).
pub const CAMERA: &str = "camera";
/// Distance of [`USER`] in front of the agent's eyes, metres (a conversational distance).
pub const USER_DISTANCE: f32 = 1.2;
/// Distance of [`CAMERA`] in front of the agent's eyes, metres.
pub const CAMERA_DISTANCE: f32 = 3.0;

/// Where a character stands: its body's frame in the world.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Placement {
    /// Translation of the body (metres; the rest pose's root keeps its height above it).
    pub position: Vec3,
    /// Turn about +Y, radians: 0 faces +Z, π/2 faces +X.
    pub facing: f32,
}

impl Placement {
    /// The rotation of the body's frame in the world.
    pub fn rotation(&self) -> Quat {
        Quat::from_rotation_y(self.facing)
    }

    /// A point of the body's frame in the world.
    pub fn to_world(&self, local: Vec3) -> Vec3 {
        self.position + self.rotation() * local
    }

    /// A world point in the body's frame.
    pub fn to_local(&self, world: Vec3) -> Vec3 {
        self.rotation().inverse() * (world - self.position)
    }
}

/// Named points and placed characters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// Objects by name, world points (metres).
    pub objects: BTreeMap<String, Vec3>,
    /// Characters by name (`characterId`); unnamed characters stand at the origin facing +Z.
    pub characters: BTreeMap<String, Placement>,
    /// Characters' heads by name, world points (the midpoint of the eyes): the targets a
    /// character's name resolves to. [`Scene::place_heads`] fills them in at rest; the
    /// server moves them with its characters.
    pub heads: BTreeMap<String, Vec3>,
}

impl Scene {
    /// Whether the scene names nothing (no objects, characters or heads).
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty() && self.characters.is_empty() && self.heads.is_empty()
    }

    /// Where `character` stands (the origin, facing +Z, if the scene does not place it).
    pub fn placement(&self, character: Option<&str>) -> Placement {
        character
            .and_then(|c| self.characters.get(c))
            .copied()
            .unwrap_or_default()
    }

    /// Puts each placed character's head where its rest pose has it: `eyes` is the
    /// midpoint of the eyes in the body's own frame at rest.
    pub fn place_heads(&mut self, eyes: Vec3) {
        for (name, p) in &self.characters {
            self.heads.insert(name.clone(), p.to_world(eyes));
        }
    }

    /// The view of `character`, whose eyes are at `eyes` in its own frame at rest.
    pub fn targets<'a>(&'a self, character: Option<&'a str>, eyes: Vec3) -> Targets<'a> {
        Targets {
            scene: self,
            me: character,
            placement: self.placement(character),
            eyes,
        }
    }
}

/// One agent's view of the scene: names resolved into its own frame.
#[derive(Debug, Clone, Copy)]
pub struct Targets<'a> {
    scene: &'a Scene,
    me: Option<&'a str>,
    placement: Placement,
    eyes: Vec3,
}

impl Targets<'_> {
    /// The point `name` stands for, in the agent's frame: another character's head, a
    /// scene object, or a built-in ([`USER`], [`CAMERA`], matched without case). `None`:
    /// no such target (the agent's own name included: it cannot look at its own head).
    pub fn get(&self, name: &str) -> Option<Vec3> {
        let name = name.trim();
        if self.me == Some(name) {
            return None;
        }
        if let Some(&p) = self.scene.heads.get(name) {
            return Some(self.placement.to_local(p));
        }
        if let Some(&p) = self.scene.objects.get(name) {
            return Some(self.placement.to_local(p));
        }
        let ahead = |d: f32| self.eyes + Vec3::new(0.0, 0.0, d);
        if name.eq_ignore_ascii_case(USER) {
            Some(ahead(USER_DISTANCE))
        } else if name.eq_ignore_ascii_case(CAMERA) {
            Some(ahead(CAMERA_DISTANCE))
        } else {
            None
        }
    }

    /// The midpoint of the agent's eyes at rest, in its frame.
    pub fn eyes(&self) -> Vec3 {
        self.eyes
    }

    /// Where the agent stands.
    pub fn placement(&self) -> Placement {
        self.placement
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        let mut s = Scene::default();
        s.objects.insert("door".into(), Vec3::new(-2.0, 1.0, 0.0));
        s.characters.insert(
            "anna".into(),
            Placement {
                position: Vec3::ZERO,
                facing: 0.0,
            },
        );
        s.characters.insert(
            "bob".into(),
            Placement {
                position: Vec3::new(0.0, 0.0, 2.0),
                facing: std::f32::consts::PI,
            },
        );
        s.place_heads(Vec3::new(0.0, 1.6, 0.1));
        s
    }

    #[test]
    fn placements_round_trip_and_turn_about_the_vertical() {
        let p = Placement {
            position: Vec3::new(1.0, 0.0, 2.0),
            facing: std::f32::consts::FRAC_PI_2,
        };
        let local = Vec3::new(0.0, 1.5, 1.0);
        // Facing +X: one metre ahead of it is one metre along +X.
        assert!((p.to_world(local) - Vec3::new(2.0, 1.5, 2.0)).length() < 1e-6);
        assert!((p.to_local(p.to_world(local)) - local).length() < 1e-6);
    }

    #[test]
    fn characters_see_each_other_objects_and_the_built_ins_in_their_own_frame() {
        let s = scene();
        let eyes = Vec3::new(0.0, 1.6, 0.1);
        let anna = s.targets(Some("anna"), eyes);
        let bob = s.targets(Some("bob"), eyes);
        // Face to face: each sees the other's eyes straight ahead, 1.8 m from its own.
        assert!((anna.get("bob").unwrap() - Vec3::new(0.0, 1.6, 1.9)).length() < 1e-5);
        assert!((bob.get("anna").unwrap() - Vec3::new(0.0, 1.6, 1.9)).length() < 1e-5);
        // The door is on anna's right and on bob's left.
        assert!(anna.get("door").unwrap().x < 0.0);
        assert!(bob.get("door").unwrap().x > 0.0);
        // The built-ins are in front of each at eye height, whatever the case.
        assert_eq!(anna.get("USER"), Some(eyes + Vec3::Z * USER_DISTANCE));
        assert_eq!(bob.get("camera"), Some(eyes + Vec3::Z * CAMERA_DISTANCE));
        assert_eq!(anna.get("anna"), None);
        assert_eq!(anna.get("nobody"), None);
    }

    #[test]
    fn a_scene_object_replaces_a_built_in() {
        let mut s = scene();
        s.objects.insert(CAMERA.into(), Vec3::new(3.0, 1.7, 3.0));
        let t = s.targets(None, Vec3::new(0.0, 1.6, 0.1));
        assert_eq!(t.get(CAMERA), Some(Vec3::new(3.0, 1.7, 3.0)));
    }
}
