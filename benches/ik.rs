//! Arm IK cost per arm (issue 4), one group, same targets, same 1 mm criterion:
//! - `scalar_cold`: `ArmChain::solve_in` from the rest pose;
//! - `scalar_warm`: the same, warm-started from the previous frame's solution;
//! - `batch_warm`: `ArmBatch`, 8 arms per pack, warm-started (per arm = amortised);
//! - `two_bone`: an analytic shoulder/elbow solve without limits or girdle (the floor);
//! - `k_jacobian_warm`: the `k` crate's Jacobian solver on the equivalent 4-joint arm
//!   (shoulder X·Y·Z Euler joints with the skeleton's limits, elbow hinge), warm-started.
//!
//! Targets: per arm a 60 fps path of shoulder/elbow angles drifting inside the limits
//! (reachable by construction, girdle at rest), left and right arms alternating. Before
//! timing, each method's share of targets within 1 mm is printed (k: converged solves).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

#[path = "support/bench.rs"]
mod bench;
#[path = "support/tail.rs"]
mod tail;
use bench::timed;
use gestus::body::{Side, Skeleton};
use gestus::engine::LANES;
use gestus::ik::{ArmBatch, ArmChain, ChainBase, IkParams, REACHED_TOLERANCE};
use glam::{EulerRot, Quat, Vec3};
use k::nalgebra as na;
use k::InverseKinematicsSolver;
use std::hint::black_box;

const ARMS: usize = 64;
const FRAMES: usize = 240;
/// The fixed relaxation budget per call.
const BUDGET: u32 = 8;

struct Setup {
    skel: Skeleton,
    chains: [ArmChain; 2],
    /// `paths[arm][frame]`: base-frame targets.
    paths: Vec<Vec<Vec3>>,
    params: IkParams,
}

fn side(arm: usize) -> Side {
    if arm % 2 == 0 {
        Side::Left
    } else {
        Side::Right
    }
}

/// A xorshift stream in [0, 1).
fn stream(seed: u32) -> impl FnMut() -> f32 {
    let mut s = seed.max(1);
    move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s as f32 / (u32::MAX as f32 + 1.0)
    }
}

fn setup() -> Setup {
    let skel = Skeleton::default_body();
    let chains = [Side::Left, Side::Right].map(|s| ArmChain::new(&skel, s).unwrap());
    let mut rnd = stream(0x1234_5678);
    let paths = (0..ARMS)
        .map(|arm| {
            let chain = &chains[arm % 2];
            let ids = chain.joints();
            let lims = [skel.limits()[ids[2]], skel.limits()[ids[3]]];
            // Angles kept 10% inside each limit and 10° from the Euler gimbal lock.
            let inner = |lo: f32, hi: f32| (lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo));
            let mut angles: Vec<Vec3> = lims
                .iter()
                .map(|l| {
                    Vec3::new(
                        l.min.x + (l.max.x - l.min.x) * (0.25 + 0.5 * rnd()),
                        (l.min.y + (l.max.y - l.min.y) * (0.25 + 0.5 * rnd())).clamp(-1.4, 1.4),
                        l.min.z + (l.max.z - l.min.z) * (0.25 + 0.5 * rnd()),
                    )
                })
                .collect();
            let mut vel = [Vec3::ZERO; 2];
            (0..FRAMES)
                .map(|_| {
                    for (j, a) in angles.iter_mut().enumerate() {
                        let push = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.004;
                        vel[j] = (vel[j] + push).clamp_length_max(0.02);
                        *a += vel[j];
                        let l = lims[j];
                        let (x0, x1) = inner(l.min.x, l.max.x);
                        let (y0, y1) = inner(l.min.y.max(-1.4), l.max.y.min(1.4));
                        let (z0, z1) = inner(l.min.z, l.max.z);
                        *a = a.clamp(Vec3::new(x0, y0, z0), Vec3::new(x1, y1, z1));
                    }
                    let mut rot = [Quat::IDENTITY; 5];
                    rot[2] = Quat::from_euler(EulerRot::XYZ, angles[0].x, angles[0].y, angles[0].z);
                    // The elbow is a hinge (the k peer has no forearm twist).
                    rot[3] = Quat::from_rotation_x(angles[1].x);
                    chain.forward(&rot)[4]
                })
                .collect()
        })
        .collect();
    Setup {
        skel,
        chains,
        paths,
        params: IkParams {
            max_iterations: BUDGET,
            ..IkParams::default()
        },
    }
}

const BASE: ChainBase = ChainBase {
    rot: Quat::IDENTITY,
    pos: Vec3::ZERO,
};

/// Analytic two-bone solve toward `t` (shoulder frame): elbow flexion by the closed form,
/// shoulder by the shortest arc to the target and a turn about it toward `pole`.
fn two_bone(upper: Vec3, fore: Vec3, t: Vec3, pole: Vec3) -> (Quat, Quat) {
    let (l1, l2) = (upper.length(), fore.length());
    let d = t.length().clamp((l1 - l2).abs() + 1e-6, l1 + l2 - 1e-6);
    // |upper + Rx(−θ)·fore|² = k + a·cos θ + b·sin θ.
    let k = l1 * l1 + l2 * l2 + 2.0 * upper.x * fore.x;
    let a = 2.0 * (upper.y * fore.y + upper.z * fore.z);
    let b = 2.0 * (upper.y * fore.z - upper.z * fore.y);
    let theta = b.atan2(a) + ((d * d - k) / a.hypot(b)).clamp(-1.0, 1.0).acos();
    let elbow = Quat::from_rotation_x(-theta);
    let wrist = upper + elbow * fore;
    let n = t.normalize_or(Vec3::NEG_Y);
    let arc = Quat::from_rotation_arc(wrist.normalize(), n);
    let e = arc * upper;
    let (pe, pp) = (e - e.dot(n) * n, pole - pole.dot(n) * n);
    let turn = Quat::from_rotation_arc(pe.normalize_or(pp), pp.normalize_or(pe));
    (turn * arc, elbow)
}

/// The 4-joint k arm of `chain` (rest offsets, the skeleton's shoulder and elbow limits).
fn k_arm(skel: &Skeleton, chain: &ArmChain) -> k::SerialChain<f32> {
    let ids = chain.joints();
    let p = chain.forward(&[Quat::IDENTITY; 5]);
    let (ls, le) = (skel.limits()[ids[2]], skel.limits()[ids[3]]);
    let v = |v: Vec3| na::Translation3::new(v.x, v.y, v.z);
    let joint = |name: &str, at: Vec3, axis: na::Unit<na::Vector3<f32>>, lo: f32, hi: f32| {
        k::NodeBuilder::new()
            .name(name)
            .translation(v(at))
            .joint_type(k::JointType::Rotational { axis })
            .limits(Some(k::joint::Range::new(lo, hi)))
            .finalize()
    };
    let sx = joint("sx", p[2], na::Vector3::x_axis(), ls.min.x, ls.max.x);
    let sy = joint("sy", Vec3::ZERO, na::Vector3::y_axis(), ls.min.y, ls.max.y);
    let sz = joint("sz", Vec3::ZERO, na::Vector3::z_axis(), ls.min.z, ls.max.z);
    let el = joint("el", p[3] - p[2], na::Vector3::x_axis(), le.min.x, le.max.x);
    let wr: k::Node<f32> = k::NodeBuilder::new()
        .name("wr")
        .translation(v(p[4] - p[3]))
        .joint_type(k::JointType::Fixed)
        .finalize()
        .into();
    let nodes: [k::Node<f32>; 4] = [sx.into(), sy.into(), sz.into(), el.into()];
    nodes[1].set_parent(&nodes[0]);
    nodes[2].set_parent(&nodes[1]);
    nodes[3].set_parent(&nodes[2]);
    wr.set_parent(&nodes[3]);
    k::SerialChain::from_end(&wr)
}

fn k_target(t: Vec3) -> na::Isometry3<f32> {
    na::Isometry3::from_parts(
        na::Translation3::new(t.x, t.y, t.z),
        na::UnitQuaternion::identity(),
    )
}

fn k_solver() -> (k::JacobianIkSolver<f32>, k::Constraints) {
    let constraints = k::Constraints {
        rotation_x: false,
        rotation_y: false,
        rotation_z: false,
        ..Default::default()
    };
    (
        k::JacobianIkSolver::new(REACHED_TOLERANCE, 10.0, 0.5, 100),
        constraints,
    )
}

fn k_reached(arm: &k::SerialChain<f32>, t: Vec3) -> bool {
    arm.update_transforms();
    let e = arm.end_transform().translation.vector;
    Vec3::new(e.x, e.y, e.z).distance(t) <= REACHED_TOLERANCE
}

/// Share of targets within 1 mm per method, printed once.
fn accuracy(s: &Setup) {
    let total = (ARMS * FRAMES) as f64;
    let (mut cold, mut warm, mut batch_ok, mut kk) = (0, 0, 0, 0);
    let mut warm_rot = vec![[Quat::IDENTITY; 5]; ARMS];
    let mut packs = packs(s);
    let (solver, constraints) = k_solver();
    let k_arms: Vec<_> = (0..ARMS)
        .map(|a| k_arm(&s.skel, &s.chains[a % 2]))
        .collect();
    for f in 0..FRAMES {
        for (a, path) in s.paths.iter().enumerate() {
            let chain = &s.chains[a % 2];
            let mut r = [Quat::IDENTITY; 5];
            cold += chain.solve_in(&BASE, &mut r, path[f], &s.params).reached as usize;
            warm += chain
                .solve_in(&BASE, &mut warm_rot[a], path[f], &s.params)
                .reached as usize;
            let ok = solver
                .solve_with_constraints(&k_arms[a], &k_target(path[f]), &constraints)
                .is_ok();
            kk += (ok && k_reached(&k_arms[a], path[f])) as usize;
        }
        for (p, pack) in packs.iter_mut().enumerate() {
            for lane in 0..LANES {
                pack.set_target(lane, &BASE, s.paths[p * LANES + lane][f]);
            }
            batch_ok += pack.solve(BUDGET).iter().filter(|r| r.reached).count();
        }
    }
    let pct = |n: usize| 100.0 * n as f64 / total;
    eprintln!(
        "within 1 mm of {total} targets: scalar cold {:.2}%, scalar warm {:.2}%, batch warm \
         {:.2}%, k warm (converged) {:.2}%",
        pct(cold),
        pct(warm),
        pct(batch_ok),
        pct(kk)
    );
}

fn packs(s: &Setup) -> Vec<ArmBatch> {
    (0..ARMS / LANES)
        .map(|p| {
            let mut b = ArmBatch::new(&s.skel).unwrap();
            for lane in 0..LANES {
                b.set_arm(lane, side(p * LANES + lane), &s.params);
            }
            b
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let s = setup();
    accuracy(&s);
    let mut g = c.benchmark_group("ik_arm");
    g.throughput(Throughput::Elements(ARMS as u64));
    let mut frame = 0usize;
    let mut next = move || {
        frame = (frame + 1) % FRAMES;
        frame
    };
    timed(&mut g, "ik_arm", "scalar_cold", || {
        let f = next();
        for (a, path) in s.paths.iter().enumerate() {
            let mut r = [Quat::IDENTITY; 5];
            black_box(s.chains[a % 2].solve_in(&BASE, &mut r, path[f], &s.params));
        }
    });
    let mut warm = vec![[Quat::IDENTITY; 5]; ARMS];
    timed(&mut g, "ik_arm", "scalar_warm", || {
        let f = next();
        for (a, path) in s.paths.iter().enumerate() {
            let chain = &s.chains[a % 2];
            black_box(chain.solve_in(&BASE, &mut warm[a], path[f], &s.params));
        }
    });
    let mut packs = packs(&s);
    timed(&mut g, "ik_arm", "batch_warm", || {
        let f = next();
        for (p, pack) in packs.iter_mut().enumerate() {
            for lane in 0..LANES {
                pack.set_target(lane, &BASE, s.paths[p * LANES + lane][f]);
            }
            black_box(pack.solve(BUDGET));
        }
    });
    let arms: Vec<(Vec3, Vec3, Vec3)> = s
        .chains
        .iter()
        .map(|c| {
            let p = c.forward(&[Quat::IDENTITY; 5]);
            (p[2], p[3] - p[2], p[4] - p[3])
        })
        .collect();
    timed(&mut g, "ik_arm", "two_bone", || {
        let f = next();
        for (a, path) in s.paths.iter().enumerate() {
            let (sh, upper, fore) = arms[a % 2];
            black_box(two_bone(upper, fore, path[f] - sh, Vec3::NEG_Y));
        }
    });
    let (solver, constraints) = k_solver();
    let k_arms: Vec<_> = (0..ARMS)
        .map(|a| k_arm(&s.skel, &s.chains[a % 2]))
        .collect();
    timed(&mut g, "ik_arm", "k_jacobian_warm", || {
        let f = next();
        for (a, path) in s.paths.iter().enumerate() {
            let t = k_target(path[f]);
            let _ = black_box(solver.solve_with_constraints(&k_arms[a], &t, &constraints));
        }
    });
    g.finish();
}

/// The binary's allocator, so that what allocates is timed as `gestus` runs it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, bench);
criterion_main!(benches);
