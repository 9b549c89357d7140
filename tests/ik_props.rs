//! Continuity, openness, mirror symmetry and determinism of the arm solve.

use gestus::body::Pose;
use gestus::body::{Side, Skeleton};
use gestus::ik::{ArmChain, IkParams};
use glam::{Quat, Vec3};

const MIRROR: Vec3 = Vec3::new(-1.0, 1.0, 1.0);

fn shoulder(skel: &Skeleton, side: Side) -> Vec3 {
    Pose::rest(skel).world_positions(skel)[skel.joint_on(side, "shoulder").unwrap()]
}

/// Largest per-frame rotation change of any chain joint along a warm-started path.
fn path_jump(skel: &Skeleton, side: Side, path: impl Iterator<Item = Vec3>) -> f32 {
    let chain = ArmChain::new(skel, side).unwrap();
    let mut pose = Pose::rest(skel);
    let mut prev: Option<[Quat; 5]> = None;
    let mut worst: f32 = 0.0;
    for target in path {
        chain.solve(skel, &mut pose, target, &IkParams::default());
        let now = chain.rotations(&pose);
        if let Some(p) = prev {
            for (a, b) in p.iter().zip(&now) {
                worst = worst.max(a.angle_between(*b));
            }
        }
        prev = Some(now);
    }
    worst
}

/// 60 fps paths, warm-started: a circle in front of the shoulder (≈ 0.57 m/s, 2.6 mm per
/// frame) and a line from a bent arm out through the straight-arm region to beyond reach
/// and back (0.5 m/s, 4.2 mm per frame). Bounds per frame for any chain joint: 2° on the
/// circle; 15° on the line, where exact reaching makes the elbow angle grow as the square
/// root of the distance still to full extension (`Δθ ≈ √(2Δd·(L1+L2)/(L1·L2))` ≈ 13.5° for
/// the last 4 mm). A swivel flip would show as a jump of tens of degrees at the shoulder.
#[test]
fn moving_targets_give_no_jumps_also_through_the_straight_arm() {
    let skel = Skeleton::default_body();
    for side in Side::BOTH {
        let s = shoulder(&skel, side);
        let sx = side.sign();
        let circle = (0..360).map(|k| {
            let a = k as f32 * std::f32::consts::TAU / 360.0;
            s + Vec3::new(sx * (0.1 + 0.15 * a.cos()), -0.15 + 0.15 * a.sin(), 0.35)
        });
        let out = Vec3::new(sx * 0.3, -0.2, 0.6).normalize();
        let line = (0..=120)
            .chain((0..=120).rev())
            .map(|k| s + out * (0.3 + 0.5 * k as f32 / 120.0));
        let jumps = [path_jump(&skel, side, circle), path_jump(&skel, side, line)];
        println!(
            "{side:?}: max per-frame joint change {:.3}° / {:.3}°",
            jumps[0].to_degrees(),
            jumps[1].to_degrees()
        );
        assert!(jumps[0].to_degrees() < 2.0, "{side:?}: circle {jumps:?}");
        assert!(jumps[1].to_degrees() < 15.0, "{side:?}: line {jumps:?}");
    }
}

/// Elbow distance from the torso's vertical axis (through vl5 and vt1) grows with openness.
#[test]
fn openness_moves_the_elbow_away_from_the_body_and_mirrors() {
    let skel = Skeleton::default_body();
    let (vl5, vt1) = (skel.joint("vl5").unwrap(), skel.joint("vt1").unwrap());
    for side in Side::BOTH {
        let chain = ArmChain::new(&skel, side).unwrap();
        let s = shoulder(&skel, side);
        for (x, y, z) in [
            (0.1, -0.3, 0.3),
            (0.0, -0.2, 0.35),
            (0.2, 0.0, 0.3),
            (-0.1, -0.25, 0.3),
        ] {
            let target = s + Vec3::new(side.sign() * x, y, z);
            let mut last = 0.0;
            for k in 0..=10 {
                let params = IkParams {
                    openness: k as f32 / 10.0,
                    ..IkParams::default()
                };
                let mut pose = Pose::rest(&skel);
                let solve = chain.solve(&skel, &mut pose, target, &params);
                assert!(solve.reached);
                let w = pose.world_positions(&skel);
                let axis = (w[vt1] - w[vl5]).normalize();
                let e = w[chain.joints()[3]] - w[vl5];
                let dist = (e - e.dot(axis) * axis).length();
                assert!(
                    dist > last,
                    "{side:?} {target}: openness {k}/10 gives {dist} after {last}"
                );
                last = dist;
            }
        }
    }
}

#[test]
fn left_and_right_mirror() {
    let skel = Skeleton::default_body();
    let (left, right) = (
        ArmChain::new(&skel, Side::Left).unwrap(),
        ArmChain::new(&skel, Side::Right).unwrap(),
    );
    let s = shoulder(&skel, Side::Left);
    for k in 0..200 {
        let a = k as f32 * 0.37;
        let target = s + Vec3::new(
            0.3 * a.cos(),
            0.35 * (a * 0.7).sin(),
            0.2 + 0.3 * (a * 1.3).cos().abs(),
        );
        let params = IkParams {
            openness: (k % 5) as f32 / 4.0,
            power: 0.5,
            ..IkParams::default()
        };
        let (mut pl, mut pr) = (Pose::rest(&skel), Pose::rest(&skel));
        let sl = left.solve(&skel, &mut pl, target, &params);
        let sr = right.solve(&skel, &mut pr, target * MIRROR, &params);
        assert!((sl.error - sr.error).abs() < 1e-4);
        let (wl, wr) = (pl.world_positions(&skel), pr.world_positions(&skel));
        for (jl, jr) in left.joints().iter().zip(right.joints()) {
            assert!(
                wl[*jl].distance(wr[jr] * MIRROR) < 1e-4,
                "{target}: {}",
                skel.names()[*jl]
            );
        }
    }
}

#[test]
fn same_input_same_bits_on_one_or_two_threads() {
    let skel = Skeleton::default_body();
    let s = shoulder(&skel, Side::Right);
    let targets: Vec<Vec3> = (0..300)
        .map(|k| {
            let a = k as f32 * 0.61;
            s + Vec3::new(-0.4 * a.sin(), 0.5 * a.cos(), 0.4 * (a * 0.3).sin())
        })
        .collect();
    let run = |targets: &[Vec3]| -> Vec<[u32; 4]> {
        let skel = Skeleton::default_body();
        let chain = ArmChain::new(&skel, Side::Right).unwrap();
        let mut pose = Pose::rest(&skel);
        targets
            .iter()
            .flat_map(|&t| {
                chain.solve(&skel, &mut pose, t, &IkParams::default());
                chain
                    .rotations(&pose)
                    .map(|q| q.to_array().map(f32::to_bits))
            })
            .collect()
    };
    let one = run(&targets);
    let two = std::thread::scope(|sc| {
        let a = sc.spawn(|| run(&targets));
        let b = sc.spawn(|| run(&targets));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert!(one == two.0 && one == two.1);
}
