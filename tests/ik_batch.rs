//! The batched arm solver against the scalar reference, lane by lane: same targets, same
//! base frames, same warm starts, same parameters (issue 4).
//!
//! Targets are uniform in a ball of 1.3 arm reaches around the shoulder (reachable,
//! out-of-limits and out-of-reach ones alike) under randomly leaned base frames; packs mix
//! left and right arms, and some are partial.

use gestus::body::{JointLimits, Side, Skeleton};
use gestus::engine::Kernel;
use gestus::engine::LANES;
use gestus::ik::{ArmBatch, ArmChain, ArmSolve, ChainBase, IkParams};
use glam::{Quat, Vec3};
use proptest::prelude::RngExt;
use proptest::test_runner::{RngAlgorithm, TestRng};
use std::f32::consts::TAU;

/// Largest wrist position difference accepted between batch and scalar (metres).
const WRIST_TOLERANCE: f32 = 1e-4;
/// The elbow of a nearly straight arm moves as the square root of rounding in the
/// flexion's cosine (≈ 1e-4 m for 1e-7), so it gets a looser bound.
const ELBOW_TOLERANCE: f32 = 1e-3;
/// Reached flags may differ only where the scalar error is this close to the 1 mm criterion.
const FLAG_MARGIN: f32 = 1e-5;

struct Case {
    side: Side,
    base: ChainBase,
    target: Vec3,
    params: IkParams,
}

fn random_case(r: &mut TestRng, chain: &[ArmChain; 2]) -> Case {
    let side = if r.random_bool(0.5) {
        Side::Left
    } else {
        Side::Right
    };
    let chain = &chain[(side == Side::Right) as usize];
    let mut axis = || r.random_range(-1.0f32..1.0);
    let tilt = Vec3::new(axis(), axis(), axis()).normalize_or(Vec3::Y);
    let base = ChainBase {
        rot: Quat::from_axis_angle(tilt, 0.4 * axis()),
        pos: Vec3::new(axis(), 1.3 + 0.1 * axis(), axis()),
    };
    let shoulder = chain.forward(&[Quat::IDENTITY; 5])[2];
    let dir = Vec3::new(axis(), axis(), axis()).normalize_or(Vec3::Z);
    let dist = 1.3 * chain.reach() * r.random_range(0.0f32..1.0).cbrt();
    let target = base.to_world(shoulder + dir * dist);
    let params = IkParams {
        openness: r.random_range(0.0..1.0),
        power: r.random_range(-1.0..1.0),
        max_iterations: 12,
        ..IkParams::default()
    };
    Case {
        side,
        base,
        target,
        params,
    }
}

/// `JointLimits::contains` with 1e-4 rad of slack, where an angle at the ±π cut counts on
/// either side of it (rounding picks the side of the same rotation).
fn within(lim: &JointLimits, q: Quat) -> bool {
    let (x, y, z) = q.to_euler(glam::EulerRot::XYZ);
    let ok = |a: f32, lo: f32, hi: f32| {
        [a, a - TAU, a + TAU]
            .iter()
            .any(|&a| a >= lo - 1e-4 && a <= hi + 1e-4)
    };
    ok(x, lim.min.x, lim.max.x) && ok(y, lim.min.y, lim.max.y) && ok(z, lim.min.z, lim.max.z)
}

/// Joint positions (base frame) of chain rotations.
fn joints(chain: &ArmChain, rotations: &[Quat; 5]) -> [Vec3; 5] {
    chain.forward(rotations)
}

#[test]
fn batch_matches_the_scalar_reference_lane_by_lane() {
    let skel = Skeleton::default_body();
    let chains = [
        ArmChain::new(&skel, Side::Left).unwrap(),
        ArmChain::new(&skel, Side::Right).unwrap(),
    ];
    let packs = if cfg!(debug_assertions) { 120 } else { 2000 };
    let mut r = TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]);
    let mut batch = ArmBatch::new(&skel).unwrap();
    let (mut worst, mut well, mut flags_off) = ([0.0f32; 2], 0, 0);
    let mut ill = (0usize, 0usize, 0.0f32);
    for pack in 0..packs {
        let live = if pack % 5 == 4 {
            1 + pack % LANES
        } else {
            LANES
        };
        let cases: Vec<Case> = (0..live).map(|_| random_case(&mut r, &chains)).collect();
        // Every third pack continues from the previous solutions (warm start), the rest
        // start from the rest pose.
        let warm = pack % 3 == 1;
        let mut reference = [[Quat::IDENTITY; 5]; LANES];
        for (lane, slot) in reference.iter_mut().enumerate() {
            match cases.get(lane) {
                Some(c) => {
                    batch.set_arm(lane, c.side, &c.params);
                    batch.set_target(lane, &c.base, c.target);
                    if !warm {
                        batch.set_rotations(lane, &[Quat::IDENTITY; 5]);
                    }
                    *slot = batch.rotations(lane);
                }
                None => batch.remove(lane),
            }
        }
        let before = batch.rotations(LANES - 1);
        let got = batch.solve(12);
        for (lane, c) in cases.iter().enumerate() {
            let chain = &chains[(c.side == Side::Right) as usize];
            let mut rot = reference[lane];
            let want = chain.solve_in(&c.base, &mut rot, c.target, &c.params);
            let mine = batch.rotations(lane);
            let (a, b) = (joints(chain, &mine), joints(chain, &rot));
            let (wrist, elbow) = (a[4].distance(b[4]), a[3].distance(b[3]));
            let have = got[lane];
            for (k, &j) in chain.joints().iter().enumerate() {
                assert!(
                    within(&skel.limits()[j], mine[k]),
                    "pack {pack} lane {lane} joint {k}"
                );
            }
            if want.limited && !want.reached {
                // The nearest posture within limits: an ill-conditioned choice among
                // swivels of almost equal violation. Counted, not bounded.
                ill.0 += 1;
                ill.1 += (wrist < WRIST_TOLERANCE) as usize;
                ill.2 = ill.2.max((have.error - want.error).abs());
                continue;
            }
            worst = [worst[0].max(wrist), worst[1].max(elbow)];
            let context = || format!("pack {pack} lane {lane}: {have:?} vs {want:?}");
            assert!(
                wrist < WRIST_TOLERANCE,
                "wrist {wrist} m off, {}",
                context()
            );
            assert!(
                elbow < ELBOW_TOLERANCE,
                "elbow {elbow} m off, {}",
                context()
            );
            assert!(
                (have.error - want.error).abs() < WRIST_TOLERANCE,
                "{}",
                context()
            );
            if have.reached != want.reached {
                flags_off += 1;
                assert!((want.error - 1e-3).abs() < FLAG_MARGIN, "{}", context());
            }
            well += 1;
        }
        if live < LANES {
            assert_eq!(got[LANES - 1], ArmSolve::INVALID);
            assert_eq!(
                batch.rotations(LANES - 1),
                before,
                "an empty lane is untouched"
            );
        }
    }
    println!(
        "{well} arms reached or free: worst wrist {:e} m, elbow {:e} m, {flags_off} reached \
         flags off; {} limited and unreached: {} wrists within {WRIST_TOLERANCE} m, errors \
         within {:e} m",
        worst[0], worst[1], ill.0, ill.1, ill.2
    );
    assert!(ill.1 as f64 >= 0.9 * ill.0 as f64, "{ill:?}");
}

#[test]
fn non_finite_input_is_rejected_per_lane() {
    let skel = Skeleton::default_body();
    let mut batch = ArmBatch::new(&skel).unwrap();
    let chain = batch.chain(Side::Left).clone();
    let shoulder = chain.forward(&[Quat::IDENTITY; 5])[2];
    let base = ChainBase {
        rot: Quat::IDENTITY,
        pos: Vec3::ZERO,
    };
    let bad = [
        (base, Vec3::NAN),
        (base, Vec3::new(f32::INFINITY, 0.0, 0.0)),
        (
            ChainBase {
                rot: Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0),
                pos: Vec3::ZERO,
            },
            shoulder,
        ),
        (
            ChainBase {
                rot: Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                pos: Vec3::ZERO,
            },
            shoulder,
        ),
    ];
    let params = IkParams {
        openness: f32::NAN,
        power: f32::INFINITY,
        ..IkParams::default()
    };
    for lane in 0..LANES {
        batch.set_arm(lane, Side::Left, &params);
        let (b, t) = bad
            .get(lane)
            .copied()
            .unwrap_or((base, shoulder + Vec3::new(0.1, -0.2, 0.3)));
        batch.set_target(lane, &b, t);
    }
    // A non-finite warm start in a good lane is replaced, not propagated.
    batch.set_rotations(5, &[Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0); 5]);
    let out = batch.solve(8);
    for (lane, s) in out.iter().enumerate() {
        let finite = batch.rotations(lane).iter().all(|q| q.is_finite());
        if lane < bad.len() {
            assert!(
                s.invalid_input && s.error.is_infinite(),
                "lane {lane}: {s:?}"
            );
            assert_eq!(batch.rotations(lane), [Quat::IDENTITY; 5]);
        } else {
            assert!(s.reached && finite, "lane {lane}: {s:?}");
        }
    }
}

/// Also across kernels: the AVX2 build (without FMA) rounds as the baseline build does.
#[test]
fn same_input_same_bits_on_one_or_two_threads_and_either_kernel() {
    let skel = Skeleton::default_body();
    let run = |packs: usize, threads: usize, kernel: Kernel| -> Vec<u32> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut batches: Vec<ArmBatch> = (0..packs)
            .map(|p| {
                let mut b = ArmBatch::new(&skel).unwrap();
                b.set_kernel(kernel);
                let chain = b.chain(Side::Right).clone();
                let s = chain.forward(&[Quat::IDENTITY; 5])[2];
                let base = ChainBase {
                    rot: Quat::from_rotation_y(0.1 * p as f32),
                    pos: Vec3::new(0.0, 1.2, 0.0),
                };
                for lane in 0..LANES {
                    let side = if lane % 2 == 0 {
                        Side::Right
                    } else {
                        Side::Left
                    };
                    b.set_arm(lane, side, &IkParams::default());
                    let a = (p * LANES + lane) as f32 * 0.61;
                    let t = s + Vec3::new(-0.4 * a.sin(), 0.5 * a.cos(), 0.4 * (a * 0.3).sin());
                    b.set_target(lane, &base, base.to_world(t));
                }
                b
            })
            .collect();
        pool.install(|| {
            use rayon::prelude::*;
            batches.par_iter_mut().for_each(|b| {
                for _ in 0..3 {
                    b.solve(8);
                }
            })
        });
        batches
            .iter()
            .flat_map(|b| (0..LANES).flat_map(move |l| b.rotations(l)))
            .flat_map(|q| q.to_array().map(f32::to_bits))
            .collect()
    };
    let one = run(16, 1, Kernel::detect());
    assert!(one == run(16, 2, Kernel::detect()));
    if Kernel::detect() == Kernel::Baseline {
        println!("skipped: this CPU has no AVX2, the baseline kernel is the only one");
    } else {
        assert!(one == run(16, 1, Kernel::Baseline));
    }
}
