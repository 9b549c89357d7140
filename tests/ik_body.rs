//! Dependent movements: out-of-reach pointing, torso lean from the hands, the `gestus ik`
//! report, and bad input.

use gestus::body::Pose;
use gestus::body::{Side, Skeleton};
use gestus::ik::{ArmChain, IkParams};
use gestus::pose::solve_report;
use gestus::pose::{solve_body, spine_joints};
use glam::{EulerRot, Quat, Vec3};
use proptest::prelude::RngExt;
use proptest::test_runner::{RngAlgorithm, TestRng};

fn random_direction(r: &mut TestRng) -> Vec3 {
    // Rejection sampling in the unit ball: uniform directions.
    loop {
        let v = Vec3::new(
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
        );
        if (0.01..=1.0).contains(&v.length_squared()) {
            return v.normalize();
        }
    }
}

/// Unreachable targets in directions a straight arm can point within the shoulder's limits
/// (the direction of a random in-limit shoulder rotation), 0.8 to 5 m from the shoulder.
#[test]
fn unreachable_targets_are_pointed_at_with_a_straight_arm() {
    let skel = Skeleton::default_body();
    let mut r = TestRng::from_seed(RngAlgorithm::ChaCha, &[3; 32]);
    let count = if cfg!(debug_assertions) { 500 } else { 3000 };
    let rest = Pose::rest(&skel).world_positions(&skel);
    for side in Side::BOTH {
        let chain = ArmChain::new(&skel, side).unwrap();
        let [_, _, sh, el, wr] = chain.joints();
        let lim = skel.limits()[sh];
        let mut worst = (0.0f32, 0.0f32);
        for _ in 0..count {
            let q = loop {
                let e = Vec3::new(
                    r.random_range(lim.min.x..=lim.max.x),
                    r.random_range(lim.min.y..=lim.max.y),
                    r.random_range(lim.min.z..=lim.max.z),
                );
                let q = Quat::from_euler(EulerRot::XYZ, e.x, e.y, e.z);
                if lim.contains(q, 0.0) && e.y.abs() < 85f32.to_radians() {
                    break q;
                }
            };
            let target = rest[sh] + q * Vec3::NEG_Y * r.random_range(0.8..5.0);
            let mut pose = Pose::rest(&skel);
            let solve = chain.solve(&skel, &mut pose, target, &IkParams::default());
            assert!(!solve.reached && !solve.invalid_input);
            let w = pose.world_positions(&skel);
            let along = (w[wr] - w[sh]).angle_between(target - w[sh]).to_degrees();
            let bend = (w[el] - w[sh]).angle_between(w[wr] - w[el]).to_degrees();
            worst = (worst.0.max(along), worst.1.max(bend));
        }
        println!(
            "{side:?}: wrist off the target line {:.4}°, elbow bend {:.4}°",
            worst.0, worst.1
        );
        assert!(worst.0 < 1.0 && worst.1 < 2.0, "{side:?}: {worst:?}");
    }
}

#[test]
fn torso_stays_for_targets_the_arm_reaches_alone() {
    let skel = Skeleton::default_body();
    let rest = Pose::rest(&skel).world_positions(&skel);
    let sh = skel.joint("l_shoulder").unwrap();
    let mut r = TestRng::from_seed(RngAlgorithm::ChaCha, &[4; 32]);
    let reach = skel.arm_length(Side::Left).unwrap();
    for _ in 0..200 {
        let target = rest[sh] + random_direction(&mut r) * r.random_range(0.2..reach * 0.99);
        let mut pose = Pose::rest(&skel);
        let body = solve_body(&skel, &mut pose, Some(target), None, &IkParams::default());
        assert!(!body.torso_moved);
        for j in spine_joints(&skel) {
            assert_eq!(pose.local[j], Quat::IDENTITY, "{}", skel.names()[j]);
        }
    }
}

#[test]
fn far_targets_lean_the_torso_and_get_nearer() {
    let skel = Skeleton::default_body();
    let rest = Pose::rest(&skel).world_positions(&skel);
    let sh = skel.joint("l_shoulder").unwrap();
    let params = IkParams::default();
    for target in [
        rest[sh] + Vec3::new(0.1, -0.1, 0.75),
        rest[sh] + Vec3::new(0.3, -0.3, 0.6),
    ] {
        let chain = ArmChain::new(&skel, Side::Left).unwrap();
        let mut alone = Pose::rest(&skel);
        let arm_only = chain.solve(&skel, &mut alone, target, &params);
        let mut pose = Pose::rest(&skel);
        let body = solve_body(&skel, &mut pose, Some(target), None, &params);
        assert!(body.torso_moved);
        let with_torso = body.left.unwrap();
        assert!(
            with_torso.error < 0.5 * arm_only.error,
            "{with_torso:?} vs {arm_only:?}"
        );
        for j in spine_joints(&skel) {
            assert!(skel.limits()[j].contains(pose.local[j], 1e-4));
        }
    }
}

#[test]
fn report_holds_the_chain_and_bad_input_is_rejected() {
    let skel = Skeleton::default_body();
    let rest = Pose::rest(&skel).world_positions(&skel);
    let target = rest[skel.joint("r_shoulder").unwrap()] + Vec3::new(-0.1, -0.2, 0.3);
    let report = solve_report(&skel, Side::Right, target, &IkParams::default(), false).unwrap();
    assert!(report.reached && report.error < 1e-3);
    assert_eq!(report.joints.len(), 5);
    let wrist = report.joints["r_wrist"];
    assert!(Vec3::from(wrist).distance(target) < 1e-3);
    assert!(solve_report(&skel, Side::Right, Vec3::NAN, &IkParams::default(), true).is_err());
    // A NaN target or NaN params never make a NaN pose.
    let chain = ArmChain::new(&skel, Side::Left).unwrap();
    let mut pose = Pose::rest(&skel);
    let bad = IkParams {
        openness: f32::NAN,
        power: f32::INFINITY,
        tolerance: f32::NAN,
        wrist_orientation: Some(Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0)),
        ..IkParams::default()
    };
    for t in [
        Vec3::NAN,
        Vec3::splat(f32::INFINITY),
        Vec3::new(1e30, 0.0, 0.0),
        target,
    ] {
        let s = chain.solve(&skel, &mut pose, t, &bad);
        assert!(pose.local.iter().all(|q| q.is_finite()), "{t}: {s:?}");
    }
    assert!(chain.solve(&skel, &mut pose, Vec3::NAN, &bad).invalid_input);
}
