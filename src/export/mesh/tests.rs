use std::collections::HashMap;

use glam::{Vec2, Vec3};

use super::*;
use crate::body::{JointRecord, Skeleton};

fn greta() -> Option<Skeleton> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/greta/greta_skeleton.xml"
    );
    match std::fs::read_to_string(path) {
        Ok(text) => Some(crate::body::from_greta_xml(&text, path).unwrap()),
        Err(_) => {
            println!("skipped: {path} not found");
            None
        }
    }
}

/// The connected parts of a surface: the triangles of each, by shared vertices.
fn parts(s: &Surface) -> Vec<Vec<[u32; 3]>> {
    let mut root: Vec<u32> = (0..s.positions.len() as u32).collect();
    fn find(root: &mut [u32], mut i: u32) -> u32 {
        while root[i as usize] != i {
            root[i as usize] = root[root[i as usize] as usize];
            i = root[i as usize];
        }
        i
    }
    for t in &s.triangles {
        let a = find(&mut root, t[0]);
        for &v in &t[1..] {
            let b = find(&mut root, v);
            root[b as usize] = a;
        }
    }
    let mut by_root: HashMap<u32, Vec<[u32; 3]>> = HashMap::new();
    for t in &s.triangles {
        by_root.entry(find(&mut root, t[0])).or_default().push(*t);
    }
    by_root.into_values().collect()
}

/// Enclosed volume (divergence theorem): positive when the faces wind outward.
fn volume(positions: &[Vec3], tris: &[[u32; 3]]) -> f32 {
    tris.iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// Every part is closed (each edge is shared by exactly two faces, once each way) and
/// winds outward, its normals are unit and point out (pushing every vertex along its
/// normal grows the volume), and every vertex's weights are at most four, heaviest first,
/// summing to 1. Returns the number of parts.
fn check_closed_and_bound(skel: &Skeleton, body: &BodyMesh) -> usize {
    let mut count = 0;
    for s in &body.surfaces {
        assert_eq!(s.positions.len(), s.normals.len());
        assert_eq!(s.positions.len(), s.influences.len());
        for inf in &s.influences {
            let sum: f32 = inf.weights.iter().sum();
            assert!((sum - 1.0).abs() < 1e-6, "{inf:?}");
            assert!(inf.weights.windows(2).all(|w| w[0] >= w[1]), "{inf:?}");
            assert!(inf.joints.iter().all(|&j| (j as usize) < skel.len()));
        }
        for n in &s.normals {
            assert!((n.length() - 1.0).abs() < 1e-5, "normal {n}");
        }
        for tris in parts(s) {
            count += 1;
            let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
            for t in &tris {
                for k in 0..3 {
                    *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
                }
            }
            for (&(a, b), &n) in &edges {
                assert_eq!(
                    n, 1,
                    "{:?}: edge {a}-{b} used {n} times one way",
                    s.material
                );
                assert_eq!(
                    edges.get(&(b, a)),
                    Some(&1),
                    "{:?}: edge {a}-{b} is open",
                    s.material
                );
            }
            let v = volume(&s.positions, &tris);
            assert!(v > 0.0, "{:?}: a part winds inward ({v} m³)", s.material);
            let pushed: Vec<Vec3> = s
                .positions
                .iter()
                .zip(&s.normals)
                .map(|(p, n)| *p + *n * 1e-3)
                .collect();
            assert!(
                volume(&pushed, &tris) > v,
                "{:?}: normals point in",
                s.material
            );
        }
    }
    count
}

/// Parts of a body with every H-ANIM part: the torso (trousers and shirt), neck, skull,
/// hair, nose, two ears and two eyes; per side a sleeve, a palm, four fingers, a thumb,
/// a trouser leg and a shoe.
const HUMANOID_PARTS: usize = 10 + 2 * 9;

#[test]
fn the_default_body_is_closed_parts_with_normalised_weights() {
    let skel = Skeleton::default_body();
    let body = humanoid(&skel);
    assert_eq!(check_closed_and_bound(&skel, &body), HUMANOID_PARTS);
}

#[test]
fn gretas_body_is_closed_parts_with_normalised_weights() {
    let Some(skel) = greta() else { return };
    let body = humanoid(&skel);
    assert_eq!(check_closed_and_bound(&skel, &body), HUMANOID_PARTS);
}

#[test]
fn a_body_without_hanim_names_gets_a_capsule_per_bone() {
    let skel = Skeleton::from_joints(
        "stick",
        vec![
            JointRecord::new("a", None, Vec3::new(0.0, 1.0, 0.0)),
            JointRecord::new("b", Some("a"), Vec3::new(0.0, 0.4, 0.0)),
            JointRecord::new("c", Some("b"), Vec3::new(0.3, 0.0, 0.0)),
            JointRecord::new("d", Some("b"), Vec3::ZERO),
        ],
    )
    .unwrap();
    let body = humanoid(&skel);
    // Bones a→b and b→c; b→d has no length.
    assert_eq!(check_closed_and_bound(&skel, &body), 2);
    let s = &body.surfaces[0];
    let rest = skel.rest_positions();
    for (p, inf) in s.positions.iter().zip(&s.influences) {
        assert_eq!(inf.weights, [1.0, 0.0, 0.0, 0.0]);
        let j = inf.joints[0] as usize;
        // Bound to the bone's parent, and on that bone.
        let child = if j == 0 { 1 } else { 2 };
        let (a, b) = (rest[j], rest[child]);
        let t = ((*p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
        assert!(p.distance(a + (b - a) * t) < 0.07, "{p} far from bone {j}");
    }
}

#[test]
fn blend_keeps_the_four_heaviest_normalised() {
    let inf = Influence::blend(&[(3, 0.1), (5, 0.4), (3, 0.2), (7, 0.05), (9, 0.2), (2, 0.02)]);
    assert_eq!(inf.joints, [5, 3, 9, 7]);
    let want = [0.4, 0.3, 0.2, 0.05].map(|w| w / 0.95);
    for (got, want) in inf.weights.iter().zip(want) {
        assert!((got - want).abs() < 1e-6, "{inf:?}");
    }
    assert_eq!(inf.weights.iter().sum::<f32>(), 1.0);
    // Negligible and negative shares are dropped; nothing at all binds rigidly.
    let inf = Influence::blend(&[(4, 1.0), (6, 1e-5), (8, -0.5)]);
    assert_eq!(inf, Influence::rigid(4));
    assert_eq!(Influence::blend(&[(4, 0.0)]), Influence::rigid(4));
    let half = Influence::rigid(1).mix(&Influence::rigid(2), 0.25);
    assert_eq!((half.joints[0], half.joints[1]), (1, 2));
    assert!((half.weights[1] - 0.25).abs() < 1e-6);
}

#[test]
fn chain_weights_are_a_partition_blended_at_each_joint() {
    let chain = Chain::new(1).then(2, 0.3, 0.03).then(3, 0.55, 0.02);
    let weight = |inf: &Influence, j: u16| {
        (0..INFLUENCES)
            .find(|&k| inf.joints[k] == j)
            .map_or(0.0, |k| inf.weights[k])
    };
    assert_eq!(chain.at(-1.0), Influence::rigid(1));
    assert_eq!(chain.at(0.2), Influence::rigid(1));
    assert_eq!(chain.at(0.4), Influence::rigid(2));
    assert_eq!(chain.at(2.0), Influence::rigid(3));
    let at_elbow = chain.at(0.3);
    assert!((weight(&at_elbow, 1) - 0.5).abs() < 1e-6 && (weight(&at_elbow, 2) - 0.5).abs() < 1e-6);
    // The distal joint's share grows steadily through the blend.
    let mut last = 0.0;
    for i in 0..=60 {
        let w = weight(&chain.at(0.27 + 0.001 * i as f32), 2);
        assert!(w >= last - 1e-6, "not monotone at {i}");
        last = w;
    }
    assert!(last > 0.999);
}

#[test]
fn profiles_pass_through_their_keys_and_hold_beyond() {
    let p = Profile::new([
        (0.0, Vec3::splat(1.0)),
        (1.0, Vec3::splat(2.0)),
        (0.5, Vec3::splat(9.0)), // out of order: dropped
        (3.0, Vec3::splat(0.0)),
    ]);
    assert_eq!(p.span(), (0.0, 3.0));
    assert_eq!(p.at(-5.0), Vec3::splat(1.0));
    assert_eq!(p.at(1.0), Vec3::splat(2.0));
    assert_eq!(p.at(7.0), Vec3::ZERO);
    let mid = p.at(0.5).x;
    assert!(mid > 1.0 && mid < 2.2, "{mid}");
}

#[test]
fn rings_face_along_the_tube() {
    let path = [
        Vec3::ZERO,
        Vec3::new(0.0, -0.3, 0.0),
        Vec3::new(0.0, -0.3, 0.25),
    ];
    let rings = tube(&path, 0.05, Vec3::Z, |a| Vec2::new(0.04, 0.03) * (1.0 + a));
    assert_eq!(rings.first().unwrap().arc, 0.0);
    assert!((rings.last().unwrap().arc - 0.55).abs() < 1e-6);
    for r in &rings {
        assert!((r.u.length() - 1.0).abs() < 1e-5 && r.u.dot(r.v).abs() < 1e-5);
        assert!((r.radii.x - 0.04 * (1.0 + r.arc)).abs() < 1e-6);
        let along = r.along();
        if r.arc < 0.3 - 1e-4 {
            assert!(along.dot(Vec3::NEG_Y) > 0.999, "{along}");
        } else if r.arc > 0.3 + 1e-4 {
            assert!(along.dot(Vec3::Z) > 0.999, "{along}");
        } else {
            // The corner ring faces between both segments.
            assert!(along.dot(Vec3::NEG_Y) > 0.6 && along.dot(Vec3::Z) > 0.6);
        }
    }
}
