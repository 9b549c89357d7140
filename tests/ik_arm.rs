//! Arm IK properties over many random cases from a fixed seed (issue 4).
//!
//! Reachable targets are made by forward kinematics of random joint angles inside the
//! skeleton's limits (uniform in each joint's Euler box, kept when the skeleton's own
//! `contains` accepts them and they keep 5° from the Euler gimbal lock), which guarantees
//! that a solution within limits exists.

use gestus::body::Pose;
use gestus::body::{JointLimits, Side, Skeleton};
use gestus::ik::{ArmChain, IkParams};
use glam::{EulerRot, Quat, Vec3};
use proptest::prelude::RngExt;
use proptest::test_runner::{RngAlgorithm, TestRng};

fn rng(seed: u8) -> TestRng {
    TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32])
}

/// Euler Y beyond which a draw is rejected: near ±90° (gimbal lock) the X/Z split of an
/// XYZ Euler box is arbitrary, so the box itself is ill-defined there.
const GIMBAL_MARGIN: f32 = 85.0 * std::f32::consts::PI / 180.0;

/// A random rotation inside `limits`: uniform in the Euler box, kept only when the
/// skeleton's own test accepts it (boxes past ±90° in Y alias other angles) and it is not
/// within 5° of the gimbal lock.
fn in_limits(rng: &mut TestRng, lim: &JointLimits) -> Quat {
    loop {
        let e = Vec3::new(
            rng.random_range(lim.min.x..=lim.max.x),
            rng.random_range(lim.min.y..=lim.max.y),
            rng.random_range(lim.min.z..=lim.max.z),
        );
        let q = Quat::from_euler(EulerRot::XYZ, e.x, e.y, e.z);
        if lim.contains(q, 0.0) && e.y.abs() < GIMBAL_MARGIN {
            return q;
        }
    }
}

/// Reachable targets: the wrist of random in-limit shoulder and elbow angles (girdle at rest).
fn reachable_targets(skel: &Skeleton, chain: &ArmChain, count: usize, seed: u8) -> Vec<Vec3> {
    let ids = chain.joints();
    let mut r = rng(seed);
    (0..count)
        .map(|_| {
            let mut sample = Pose::rest(skel);
            for &j in &ids[2..4] {
                sample.local[j] = in_limits(&mut r, &skel.limits()[j]);
            }
            sample.world_positions(skel)[ids[4]]
        })
        .collect()
}

fn bone_lengths(skel: &Skeleton, chain: &ArmChain, pose: &Pose) -> [f32; 4] {
    let ids = chain.joints();
    let w = pose.world_positions(skel);
    [0, 1, 2, 3].map(|k| w[ids[k]].distance(w[ids[k + 1]]))
}

#[test]
fn reachable_targets_are_reached_within_limits_with_exact_bones() {
    let skel = Skeleton::default_body();
    let count = if cfg!(debug_assertions) {
        2_000
    } else {
        10_000
    };
    for side in Side::BOTH {
        let chain = ArmChain::new(&skel, side).unwrap();
        let rest_bones = bone_lengths(&skel, &chain, &Pose::rest(&skel));
        let mut errors = Vec::with_capacity(count);
        for target in reachable_targets(&skel, &chain, count, 7) {
            let mut pose = Pose::rest(&skel);
            let solve = chain.solve(&skel, &mut pose, target, &IkParams::default());
            let wrist = pose.world_positions(&skel)[chain.joints()[4]];
            let error = wrist.distance(target);
            assert!(
                (solve.error - error).abs() < 1e-5,
                "reported error is the FK error"
            );
            errors.push(error);
            for (a, b) in bone_lengths(&skel, &chain, &pose).iter().zip(rest_bones) {
                assert!((a - b).abs() < 1e-5, "bone length changed: {a} vs {b}");
            }
            for &j in &chain.joints() {
                assert!(
                    skel.limits()[j].contains(pose.local[j], 1e-4),
                    "{} out of limits for {target}",
                    skel.names()[j]
                );
            }
        }
        let within = |tol: f32| errors.iter().filter(|&&e| e <= tol).count() as f64 / count as f64;
        let max = errors.iter().copied().fold(0.0, f32::max);
        println!(
            "{side:?}: {:.4} within 1 mm, {:.4} within 5 mm, max {max:.5} m",
            within(1e-3),
            within(5e-3)
        );
        assert!(
            within(1e-3) >= 0.995,
            "{side:?}: {} within 1 mm",
            within(1e-3)
        );
    }
}
