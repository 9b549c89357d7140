//! Checks against the shared reference data (`../shared/data`): skipped, with a message,
//! where that folder is absent.

use gestus::body::{self, Skeleton};

#[path = "support/shared_data.rs"]
mod shared_data;
use shared_data::shared;

#[test]
fn bap_ids_of_the_default_body_name_the_right_dofs() {
    let Some(path) = shared("mpeg4/bap-ids.tsv") else {
        return;
    };
    let table = std::fs::read_to_string(path).unwrap();
    let names: std::collections::HashMap<u16, &str> = table
        .lines()
        .skip(1)
        .filter_map(|l| {
            let (id, name) = l.split_once('\t')?;
            Some((id.trim().parse().ok()?, name.trim()))
        })
        .collect();
    assert_eq!(names.len(), 186);
    // Each local Euler axis drives BAPs of its kind (pipeline.md §8).
    let axis_words: [&[&str]; 3] = [
        &["flexion", "tilt", "pivot"],
        &["twisting", "torsion", "rotate", "turn"],
        &["abduct", "roll", "flexion"],
    ];
    let skel = Skeleton::default_body();
    let mut checked = 0;
    for (j, ids) in skel.bap().iter().enumerate() {
        for (axis, &id) in ids.iter().enumerate() {
            if id == 0 {
                continue;
            }
            let name = names[&id];
            let joint = &skel.names()[j];
            let dof = name
                .strip_prefix(&format!("{joint}_"))
                .unwrap_or_else(|| panic!("BAP {id} `{name}` is not a dof of {joint}"));
            let dof = dof.strip_prefix("rt_body_").unwrap_or(dof);
            assert!(
                axis_words[axis].contains(&dof),
                "{joint} axis {axis} drives `{name}`"
            );
            checked += 1;
        }
    }
    assert!(checked >= 150, "only {checked} BAPs mapped");
}

#[test]
fn greta_skeleton_imports_in_metres() {
    let Some(path) = shared("greta/greta_skeleton.xml") else {
        return;
    };
    let text = std::fs::read_to_string(&path).unwrap();
    let s = body::from_greta_xml(&text, &path.display().to_string()).unwrap();
    assert_eq!(s.names()[0], "HumanoidRoot");
    assert!(s.len() >= 90, "{} joints", s.len());
    for j in 1..s.len() {
        assert!((s.parents()[j] as usize) < j);
    }
    // Greta's upper arm: l_elbow offset (0.42, -30.19, -2.95) cm.
    let elbow = s.joint("l_elbow").unwrap();
    assert!((s.offsets()[elbow].y + 0.3019).abs() < 1e-5);
    let shoulder = s.joint("l_shoulder").unwrap();
    assert_eq!(s.mass()[shoulder], 100.0);
    assert!((s.limits()[shoulder].max.x - 1.14).abs() < 1e-6);
    assert_eq!(s.bap()[shoulder], [32, 36, 34]);
    let arm = s.arm_length(body::Side::Left).unwrap();
    assert!((0.5..0.65).contains(&arm), "arm length {arm} m");
}
