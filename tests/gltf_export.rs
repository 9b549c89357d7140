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
        assert_eq!(node.name(), Some(skel.names()[j].as_str()));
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
                skel.names()[j],
                pos[j],
                rec.world_at(f)[j]
            );
        }
    }
}

/// The body's vertices as the file holds them: bind position, joints and weights.
struct Body {
    positions: Vec<Vec3>,
    joints: Vec<[u16; 4]>,
    weights: Vec<[f32; 4]>,
    materials: Vec<String>,
}

fn body_of(bytes: &[u8]) -> Body {
    let doc = ::gltf::Gltf::from_slice(bytes).unwrap();
    let blob = doc.blob.as_deref().unwrap();
    let mesh = doc.meshes().next().expect("a body mesh");
    let mut body = Body {
        positions: Vec::new(),
        joints: Vec::new(),
        weights: Vec::new(),
        materials: Vec::new(),
    };
    for prim in mesh.primitives() {
        let reader = prim.reader(|_| Some(blob));
        let before = body.positions.len();
        body.positions
            .extend(reader.read_positions().unwrap().map(Vec3::from));
        body.joints
            .extend(reader.read_joints(0).unwrap().into_u16());
        body.weights
            .extend(reader.read_weights(0).unwrap().into_f32());
        assert_eq!(body.joints.len(), body.positions.len());
        assert_eq!(body.weights.len(), body.positions.len());
        assert!(body.positions.len() > before, "an empty primitive");
        body.materials
            .push(prim.material().name().unwrap_or("").to_owned());
    }
    body
}

/// World rotation and position of every joint at frame `f`, through the file's node
/// hierarchy (rest translations) and the recording's local rotations.
fn pose_at(
    doc: &::gltf::Gltf,
    rec: &gestus::engine::Recording,
    f: usize,
) -> (Vec<Quat>, Vec<Vec3>) {
    let nodes: Vec<_> = doc.skins().next().unwrap().joints().collect();
    let mut parent = vec![None; doc.nodes().count()];
    for n in doc.nodes() {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    let mut rot = vec![Quat::IDENTITY; nodes.len()];
    let mut pos = vec![Vec3::ZERO; nodes.len()];
    for (j, node) in nodes.iter().enumerate() {
        let local = rec.local_at(f)[j].normalize();
        match parent[node.index()] {
            None => {
                rot[j] = local;
                pos[j] = rec.world_at(f)[0];
            }
            Some(p) => {
                let (t, _, _) = node.transform().decomposed();
                rot[j] = rot[p] * local;
                pos[j] = pos[p] + rot[p] * Vec3::from(t);
            }
        }
    }
    (rot, pos)
}

/// Distance from `p` to the bones of joint `j` (segments to each child, or the joint
/// itself when it has none).
fn bone_distance(p: Vec3, j: usize, children: &[Vec<usize>], pos: &[Vec3]) -> f32 {
    let seg = |a: Vec3, b: Vec3| {
        let ab = b - a;
        let t = ((p - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
        p.distance(a + ab * t)
    };
    children[j]
        .iter()
        .map(|&c| seg(pos[j], pos[c]))
        .fold(p.distance(pos[j]), f32::min)
}

#[test]
fn body_skin_weights_sum_to_one_over_at_most_four_joints() {
    let (assets, r) = demo();
    let skel = &assets.skeleton;
    let body = body_of(&glb(&assets, &r));
    assert!(
        body.positions.len() > 3000,
        "{} vertices",
        body.positions.len()
    );
    for want in ["skin", "hair", "eyes", "shirt", "trousers", "shoes"] {
        assert!(
            body.materials.iter().any(|m| m == want),
            "no {want} primitive"
        );
    }
    let mut blended = 0;
    for (i, (j, w)) in body.joints.iter().zip(&body.weights).enumerate() {
        let sum: f32 = w.iter().sum();
        assert!(
            (sum - 1.0).abs() < 1e-6,
            "vertex {i}: weights {w:?} sum to {sum}"
        );
        assert!(
            w.iter().all(|&x| (0.0..=1.0).contains(&x)),
            "vertex {i}: {w:?}"
        );
        for k in 0..4 {
            assert!((j[k] as usize) < skel.len(), "vertex {i}: joint {}", j[k]);
            for l in 0..k {
                assert!(
                    w[k] == 0.0 || w[l] == 0.0 || j[k] != j[l],
                    "vertex {i}: joint {} twice",
                    j[k]
                );
            }
        }
        blended += (w.iter().filter(|&&x| x > 0.0).count() > 1) as usize;
    }
    // Smooth skinning: a good share of the body bends across joints.
    assert!(
        blended * 5 > body.positions.len(),
        "{blended} of {} vertices blended",
        body.positions.len()
    );
    // Every finger joint of both hands carries its own part of the mesh.
    for side in ["l_", "r_"] {
        for finger in ["thumb", "index", "middle", "ring", "pinky"] {
            for k in 1..=3 {
                let name = format!("{side}{finger}{k}");
                let id = skel.joint(&name).unwrap() as u16;
                let owned = body
                    .joints
                    .iter()
                    .zip(&body.weights)
                    .filter(|(j, w)| j[0] == id && w[0] > 0.5)
                    .count();
                assert!(owned >= 10, "{name} moves {owned} vertices");
            }
        }
    }
}

/// How far a blended vertex may stray from its rest distance to its dominant bones: a
/// share of that distance, plus metres.
const SLACK: f32 = 0.25;
const SLACK_M: f32 = 0.002;

/// Linear blend skinning of the file's body at frames of the recording: every vertex
/// keeps its distance to its dominant joint's bones, exactly where it is bound to one
/// joint and within the bend of the joints where it is blended.
fn assert_body_follows_bones(name: &str, assets: &Assets, r: &Realization) {
    let skel = &assets.skeleton;
    let rec = &r.recording;
    let bytes = glb(assets, r);
    let doc = ::gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = doc.blob.as_deref().unwrap();
    let skin = doc.skins().next().unwrap();
    let ibm: Vec<glam::Mat4> = skin
        .reader(|_| Some(blob))
        .read_inverse_bind_matrices()
        .unwrap()
        .map(|m| glam::Mat4::from_cols_array_2d(&m))
        .collect();
    let body = body_of(&bytes);
    let mut children = vec![Vec::new(); skel.len()];
    for j in 1..skel.len() {
        children[skel.parents()[j] as usize].push(j);
    }
    let rest = skel.rest_positions();
    let dominant: Vec<usize> = body.joints.iter().map(|j| j[0] as usize).collect();
    let d0: Vec<f32> = (0..body.positions.len())
        .map(|i| bone_distance(body.positions[i], dominant[i], &children, &rest))
        .collect();
    // Nothing is bound to a far-off joint: every vertex lies near its dominant bones.
    for (i, d) in d0.iter().enumerate() {
        assert!(
            *d < 0.2,
            "{name}: vertex {i} at {} is {d} m from {}",
            body.positions[i],
            skel.names()[dominant[i]]
        );
    }
    let (mut worst_rigid, mut moved) = (0.0f32, 0.0f32);
    let (mut shrink, mut growth) = (f32::MIN, f32::MIN);
    let step = (rec.frames() / 40).max(1);
    for f in (0..rec.frames()).step_by(step) {
        let (rot, pos) = pose_at(&doc, rec, f);
        let joint_m: Vec<glam::Mat4> = (0..skel.len())
            .map(|j| glam::Mat4::from_rotation_translation(rot[j], pos[j]) * ibm[j])
            .collect();
        for j in 0..skel.len() {
            moved = moved.max(pos[j].distance(rest[j] + pos[0] - rest[0]));
        }
        for i in 0..body.positions.len() {
            let (js, ws) = (body.joints[i], body.weights[i]);
            let p: Vec3 = (0..4)
                .map(|k| joint_m[js[k] as usize].transform_point3(body.positions[i]) * ws[k])
                .sum();
            let d = bone_distance(p, dominant[i], &children, &pos);
            if ws[0] == 1.0 {
                worst_rigid = worst_rigid.max((d - d0[i]).abs());
                continue;
            }
            // Blending two rotations that differ by θ about a joint pulls a vertex in,
            // at worst to cos²(θ/2) of its distance (the inside of a bent elbow); beyond
            // that, and outward, a blended vertex keeps its distance within `SLACK`.
            let bend = (0..4)
                .filter(|&k| ws[k] > 0.0)
                .map(|k| rot[js[0] as usize].angle_between(rot[js[k] as usize]))
                .fold(0.0f32, f32::max);
            let low = d0[i] * (bend * 0.5).cos().powi(2).min(1.0 - SLACK) - SLACK_M;
            let high = d0[i] * (1.0 + SLACK) + SLACK_M;
            shrink = shrink.max((low - d) / d0[i]);
            growth = growth.max((d - high) / d0[i]);
        }
    }
    println!(
        "{name}: rigid vertices within {worst_rigid} m of their rest distance; blended ones \
         at most {shrink} of it under and {growth} over the bounds; joints moved {moved} m"
    );
    assert!(moved > 0.3, "{name}: the arms hardly moved ({moved} m)");
    assert!(
        worst_rigid < 1e-4,
        "{name}: a rigid vertex drifted {worst_rigid} m"
    );
    assert!(
        shrink <= 0.0,
        "{name}: a blended vertex fell {shrink} of its distance short"
    );
    assert!(
        growth <= 0.0,
        "{name}: a blended vertex moved {growth} of its distance out"
    );
}

#[test]
fn body_vertices_follow_their_bones_under_linear_blend_skinning() {
    let (assets, r) = demo();
    assert_body_follows_bones("demo", &assets, &r);
}

#[test]
fn greta_body_follows_its_bones() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/greta/greta_skeleton.xml"
    );
    let Ok(text) = std::fs::read_to_string(path) else {
        println!("skipped: {path} not found");
        return;
    };
    let mut assets = Assets::builtin();
    assets.skeleton = std::sync::Arc::new(gestus::body::from_greta_xml(&text, path).unwrap());
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/bml/demo.xml")).unwrap();
    let doc = bml::parse(&text, "demo.xml").unwrap();
    let r = realize(&doc, &assets, 25.0).unwrap();
    assert_body_follows_bones("greta", &assets, &r);
}

#[test]
fn body_is_shaped_like_the_skeleton() {
    let (assets, r) = demo();
    let skel = &assets.skeleton;
    let body = body_of(&glb(&assets, &r));
    let rest = skel.rest_positions();
    let at = |n: &str| rest[skel.joint(n).unwrap()];
    let of = |pred: &dyn Fn(&str) -> bool| -> Vec<Vec3> {
        body.positions
            .iter()
            .zip(&body.joints)
            .filter(|(_, j)| pred(&skel.names()[j[0] as usize]))
            .map(|(p, _)| *p)
            .collect()
    };
    let width = |ps: &[Vec3]| {
        ps.iter().map(|p| p.x).fold(f32::MIN, f32::max)
            - ps.iter().map(|p| p.x).fold(f32::MAX, f32::min)
    };
    // The chest is about as wide as the shoulders, a forearm slim.
    let span = at("l_shoulder").distance(at("r_shoulder"));
    let chest = width(&of(&|n| n.starts_with("vt")));
    assert!(
        chest > 0.5 * span && chest < 1.3 * span,
        "chest {chest} m for shoulders {span} m"
    );
    let forearm = width(&of(&|n| n == "l_elbow"));
    assert!(forearm < 0.12, "forearm {forearm} m wide");
    // Left-side joints move the left side of the body (+X), right-side the right.
    for (i, p) in body.positions.iter().enumerate() {
        let n = &skel.names()[body.joints[i][0] as usize];
        if n.starts_with("l_") {
            assert!(p.x > 0.0, "{n} vertex at {p}");
        } else if n.starts_with("r_") {
            assert!(p.x < 0.0, "{n} vertex at {p}");
        }
    }
    // The figure stands about as tall as a person of its eye height, soles on the floor.
    let top = body.positions.iter().map(|p| p.y).fold(f32::MIN, f32::max);
    let bottom = body.positions.iter().map(|p| p.y).fold(f32::MAX, f32::min);
    let stature = at("l_eyeball_joint").y / 0.936;
    assert!(
        (top - stature).abs() < 0.05,
        "top {top} m for stature {stature} m"
    );
    assert!(bottom.abs() < 0.02, "soles at {bottom} m");
    // The face looks forward: the head's most forward point is the nose, on the midline
    // below the eyes and ahead of them.
    let head = of(&|n| n == "skullbase");
    let nose = head
        .iter()
        .copied()
        .max_by(|a, b| a.z.total_cmp(&b.z))
        .unwrap();
    let eye = at("l_eyeball_joint");
    assert!(
        nose.x.abs() < 0.005 && nose.y < eye.y && nose.z > eye.z + 0.03,
        "nose at {nose}"
    );
    // Fingertips reach past the last finger joint.
    let tip = of(&|n| n == "r_middle3")
        .iter()
        .map(|p| p.y)
        .fold(f32::MAX, f32::min);
    assert!(tip < at("r_middle3").y - 0.01, "fingertip at {tip}");
}
