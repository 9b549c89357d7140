//! The `.glb` read back with the `gltf` crate: the joints, frames and rotations we wrote,
//! a skin over every joint, and node transforms that reproduce the recorded world positions.

use glam::{Quat, Vec3};

use gestus::bml;
use gestus::export::gltf;
use gestus::realize::{realize, Assets, Realization};

fn demo() -> (Assets, Realization) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/bml/demo.xml"))
        .expect("demo BML");
    let doc = bml::parse(&text, "demo.xml").expect("demo parses");
    let assets = Assets::builtin();
    let r = realize(&doc, &assets, 25.0).expect("demo realizes");
    (assets, r)
}

fn glb(assets: &Assets, r: &Realization) -> Vec<u8> {
    let mut bytes = Vec::new();
    gltf::write(&mut bytes, &assets.skeleton, &r.recording).unwrap();
    bytes
}

#[test]
fn joints_frames_and_rotations_round_trip() {
    let (assets, r) = demo();
    let skel = &assets.skeleton;
    let rec = &r.recording;
    let bytes = glb(&assets, &r);
    let doc = ::gltf::Gltf::from_slice(&bytes).expect("a valid glb");
    let blob = doc.blob.as_deref().expect("binary chunk");
    let buffers = |_: ::gltf::Buffer| Some(blob);

    let skin = doc.skins().next().expect("one skin");
    let joints: Vec<_> = skin.joints().collect();
    assert_eq!(joints.len(), skel.len());
    for (j, node) in joints.iter().enumerate() {
        assert_eq!(node.name(), Some(skel.names[j].as_str()));
    }

    let anim = doc.animations().next().expect("one animation");
    let mut rotated = vec![false; skel.len()];
    let mut translated = 0;
    for channel in anim.channels() {
        let reader = channel.reader(buffers);
        let times: Vec<f32> = reader.read_inputs().unwrap().collect();
        assert_eq!(times.len(), rec.frames());
        assert!(times.windows(2).all(|w| w[0] < w[1]));
        let node = channel.target().node().index();
        match reader.read_outputs().unwrap() {
            ::gltf::animation::util::ReadOutputs::Rotations(rot) => {
                let rot: Vec<[f32; 4]> = rot.into_f32().collect();
                assert_eq!(rot.len(), rec.frames());
                for (f, q) in rot.iter().enumerate() {
                    let want = rec.local_at(f)[node].normalize();
                    let got = Quat::from_array(*q);
                    assert!(
                        got.dot(want).abs() > 1.0 - 1e-6,
                        "joint {node} frame {f}: {got} vs {want}"
                    );
                }
                rotated[node] = true;
            }
            ::gltf::animation::util::ReadOutputs::Translations(tr) => {
                assert_eq!(node, 0, "only the root translates");
                for (f, t) in tr.enumerate() {
                    assert!(Vec3::from(t).distance(rec.world_at(f)[0]) < 1e-6);
                }
                translated += 1;
            }
            _ => panic!("unexpected channel"),
        }
    }
    assert!(
        rotated.iter().all(|&r| r),
        "every joint has a rotation channel"
    );
    assert_eq!(translated, 1);
}

#[test]
fn node_hierarchy_reproduces_recorded_world_positions() {
    let (assets, r) = demo();
    let skel = &assets.skeleton;
    let rec = &r.recording;
    let bytes = glb(&assets, &r);
    let doc = ::gltf::Gltf::from_slice(&bytes).unwrap();
    let nodes: Vec<_> = doc.nodes().collect();
    // Parent of each node from the children lists, and rest translations.
    let mut parent = vec![None; nodes.len()];
    for n in &nodes {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    for f in [0, rec.frames() / 3, rec.frames() / 2, rec.frames() - 1] {
        let mut rot = vec![Quat::IDENTITY; skel.len()];
        let mut pos = vec![Vec3::ZERO; skel.len()];
        for j in 0..skel.len() {
            let (t, _, _) = nodes[j].transform().decomposed();
            let local = rec.local_at(f)[j].normalize();
            match parent[j] {
                None => {
                    rot[j] = local;
                    pos[j] = rec.world_at(f)[0];
                }
                Some(p) => {
                    assert!(p < j, "parents first");
                    rot[j] = rot[p] * local;
                    pos[j] = pos[p] + rot[p] * Vec3::from(t);
                }
            }
            assert!(
                pos[j].distance(rec.world_at(f)[j]) < 1e-4,
                "frame {f} joint {}: {} vs {}",
                skel.names[j],
                pos[j],
                rec.world_at(f)[j]
            );
        }
    }
}

#[test]
fn body_mesh_is_rigidly_skinned_to_real_joints() {
    let (assets, r) = demo();
    let bytes = glb(&assets, &r);
    let doc = ::gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = doc.blob.as_deref().unwrap();
    let mesh = doc.meshes().next().expect("a body mesh");
    let prim = mesh.primitives().next().unwrap();
    let reader = prim.reader(|_| Some(blob));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
    let weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
    assert!(positions.len() >= 24 * 20, "{} vertices", positions.len());
    assert_eq!(joints.len(), positions.len());
    let skel = &assets.skeleton;
    let mut bound = std::collections::HashSet::new();
    for (j, w) in joints.iter().zip(&weights) {
        assert!((j[0] as usize) < skel.len());
        assert_eq!(*w, [1.0, 0.0, 0.0, 0.0]);
        bound.insert(j[0]);
    }
    // Spine, both arms, both legs and the head each carry boxes.
    for name in [
        "sacroiliac",
        "l_shoulder",
        "r_elbow",
        "l_hip",
        "r_knee",
        "skullbase",
    ] {
        let j = skel.joint(name).unwrap() as u16;
        assert!(bound.contains(&j), "{name} carries no box");
    }
    // The vertebrae make a torso about as wide as the shoulders, limbs stay slim.
    let width_of = |pred: &dyn Fn(&str) -> bool| {
        let xs: Vec<f32> = positions
            .iter()
            .zip(&joints)
            .filter(|(_, j)| pred(&skel.names[j[0] as usize]))
            .map(|(p, _)| p[0])
            .collect();
        xs.iter().copied().fold(f32::MIN, f32::max) - xs.iter().copied().fold(f32::MAX, f32::min)
    };
    let torso = width_of(&|n| n.starts_with("vt"));
    let forearm = width_of(&|n| n == "l_elbow");
    let rest = skel.rest_positions();
    let span =
        rest[skel.joint("l_shoulder").unwrap()].distance(rest[skel.joint("r_shoulder").unwrap()]);
    assert!(
        torso > 0.5 * span && torso < 1.2 * span,
        "torso {torso} m for shoulders {span} m"
    );
    assert!(forearm < 0.12, "forearm box {forearm} m wide");
    // The figure stands: about as tall as the skeleton.
    let top = positions.iter().map(|p| p[1]).fold(f32::MIN, f32::max);
    let bottom = positions.iter().map(|p| p[1]).fold(f32::MAX, f32::min);
    let height = skel
        .rest_positions()
        .iter()
        .map(|p| p.y)
        .fold(f32::MIN, f32::max);
    assert!(top - bottom > 0.9 * height, "{bottom}..{top} for {height}");
}
