//! The scalar reference solver: the particle relaxation of the shoulder girdle, then the
//! limit-aware rebuild and the exact arm closure.
//!
//! Particles sit at the acromioclavicular joint and the shoulder (the sternoclavicular
//! joint is fixed to the torso). Per damped-Verlet step (`x ← x + D·(x − x_prev) + a`):
//! - a holding spring pulls each particle toward its rest place with a force ∝ its mass
//!   (the same acceleration for all: they settle together, but a given pull displaces a
//!   heavy particle less);
//! - the arm's reach spring pulls the shoulder toward the target once the target is
//!   farther than [`REACH_COMFORT`] of the arm's reach, with a force ∝ the excess; its
//!   acceleration is that force over the shoulder's mass, which Power scales down;
//! - constraints are then projected: the shoulder no farther from the target than the
//!   arm's reach (so a target the girdle makes reachable is reached), the two clavicle
//!   bones at their lengths, each correction shared by inverse mass.
//!
//! At rest the girdle displacement balances `m·k_hold·δ = k_reach·excess`: the energy
//! distribution by mass. The holding springs make the result independent of the warm start
//! (the warm start only saves iterations) and leave the girdle at rest for comfortable
//! targets.

use glam::{Quat, Vec3};

use super::chain::{ArmChain, ChainBase, AC, ELBOW, SC, SHOULDER, WRIST};
use super::joint_limits::{clavicle, close_within_limits, elbow_twist, wrist_split};
use super::swivel::openness_swivel;
use super::{ArmSolve, IkParams, REACHED_TOLERANCE};

/// Holding spring per step (acceleration per metre of displacement, mass-independent).
pub(super) const HOLD_STIFFNESS: f32 = 0.3;
/// Velocity kept per step; with [`HOLD_STIFFNESS`] this is near critical damping
/// (`(1 + D − k)² = 4D`), the fastest settling without overshoot.
pub(super) const DAMPING: f32 = 0.2;
/// Reach spring stiffness (force per metre of excess; divided by the shoulder's mass).
pub(super) const REACH_STIFFNESS: f32 = 0.2;
/// Fraction of the arm's reach beyond which the arm pulls on the shoulder girdle.
pub(super) const REACH_COMFORT: f32 = 0.75;
/// Power ±1 divides/multiplies the girdle masses by this ratio.
pub(super) const POWER_MASS_RATIO: f32 = 4.0;
/// The reach constraint keeps the shoulder this much inside the arm's reach, so the
/// closure after the limit rebuild still reaches.
const REACH_MARGIN: f32 = 1e-4;

/// The springs of one solve, in the base frame.
#[derive(Debug, Clone, Copy)]
pub(super) struct Springs {
    pub target: Vec3,
    /// Share of an acromioclavicular–shoulder bone correction taken by the AC particle.
    pub share_ac: f32,
    /// Reach stiffness over the (Power-scaled) shoulder mass.
    pub reach_gain: f32,
    /// Distance from the target at which the reach spring starts pulling.
    pub comfort: f32,
    /// Distances from the target that the reach constraint keeps the shoulder between.
    pub reach: f32,
    pub near: f32,
    /// Largest reach correction per step (the clavicle's length): keeps far targets tame.
    pub max_pull: f32,
}

impl Springs {
    pub(super) fn new(chain: &ArmChain, target: Vec3, params: &IkParams) -> Springs {
        let scale = POWER_MASS_RATIO.powf(-params.power);
        let [m_ac, m_sh] = chain.mass.map(|m| m * scale);
        let (w_ac, w_sh) = (1.0 / m_ac, 1.0 / m_sh);
        Springs {
            target,
            share_ac: w_ac / (w_ac + w_sh),
            reach_gain: REACH_STIFFNESS / m_sh,
            comfort: REACH_COMFORT * chain.reach,
            reach: chain.reach - REACH_MARGIN,
            near: chain.nearest + REACH_MARGIN,
            max_pull: chain.offsets[AC].length(),
        }
    }
}

/// Relaxes the girdle particles `[acromioclavicular, shoulder]` (base frame) in place;
/// returns the steps run (it stops early once no particle moves `tolerance` in a step)
/// and, when the last step's clavicle rotations were within limits (so the particles
/// stayed where they put them), those rotations: [`clavicle`] of the particles.
pub(super) fn relax(
    chain: &ArmChain,
    springs: &Springs,
    particles: &mut [Vec3; 2],
    max_iterations: u32,
    tolerance: f32,
) -> (u32, Option<[Quat; 2]>) {
    let sc = chain.rest[SC];
    let clavicle = chain.offsets[AC].length();
    let girdle = chain.offsets[SHOULDER].length();
    let mut prev = *particles;
    let mut within = None;
    for step in 0..max_iterations {
        let [ac, sh] = *particles;
        let to = springs.target - sh;
        let dist = to.length().max(1e-9);
        let excess = (dist - springs.comfort).clamp(0.0, springs.reach - springs.comfort);
        let acc_ac = HOLD_STIFFNESS * (chain.rest[AC] - ac);
        let acc_sh = HOLD_STIFFNESS * (chain.rest[SHOULDER] - sh)
            + to * (springs.reach_gain * excess / dist);
        let mut ac_n = ac + DAMPING * (ac - prev[0]) + acc_ac;
        let mut sh_n = sh + DAMPING * (sh - prev[1]) + acc_sh;
        prev = [ac, sh];

        let from_target = sh_n - springs.target;
        let far = from_target.length().max(1e-9);
        let pull = (far - springs.reach).max(0.0) + (far - springs.near).min(0.0);
        sh_n -= from_target * (pull.clamp(-springs.max_pull, springs.max_pull) / far);
        let bone = sh_n - ac_n;
        let len = bone.length().max(1e-9);
        let corr = bone * ((len - girdle) / len);
        ac_n += springs.share_ac * corr;
        sh_n -= (1.0 - springs.share_ac) * corr;
        let arm = ac_n - sc;
        ac_n = sc + arm * (clavicle / arm.length().max(1e-9));
        // Joint limits as a projection: the particles go where the clamped clavicle puts them.
        let ([q_sc, q_ac], limited) = super::joint_limits::clavicle(chain, &[ac_n, sh_n]);
        if limited {
            ac_n = sc + q_sc * chain.offsets[AC];
            sh_n = ac_n + q_sc * q_ac * chain.offsets[SHOULDER];
        }
        within = (!limited).then_some([q_sc, q_ac]);

        let moved = (ac_n - ac)
            .length_squared()
            .max((sh_n - sh).length_squared());
        *particles = [ac_n, sh_n];
        if moved <= tolerance * tolerance {
            return (step + 1, within);
        }
    }
    (max_iterations, within)
}

impl ArmChain {
    /// Solves the arm in place: `pose.local` holds the warm start (its chain rotations) and
    /// receives the solution; all other joints (torso, root) define the chain's base frame
    /// and are untouched. A non-finite target or base leaves the pose as it was.
    pub fn solve(
        &self,
        skel: &crate::body::Skeleton,
        pose: &mut crate::body::Pose,
        target: Vec3,
        params: &IkParams,
    ) -> ArmSolve {
        self.solve_on(&self.base(skel, pose), pose, target, params)
    }

    /// [`ArmChain::solve`] with the base frame of `pose` already known.
    pub fn solve_on(
        &self,
        base: &ChainBase,
        pose: &mut crate::body::Pose,
        target: Vec3,
        params: &IkParams,
    ) -> ArmSolve {
        let mut rotations = self.rotations(pose);
        let solve = self.solve_in(base, &mut rotations, target, params);
        for (&j, q) in self.ids.iter().zip(rotations) {
            pose.local[j] = q;
        }
        solve
    }

    /// [`ArmChain::solve`] on the chain's rotations alone (sternoclavicular first) under a
    /// known base frame: what an engine with world transforms at hand calls.
    pub fn solve_in(
        &self,
        base: &ChainBase,
        rotations: &mut [Quat; 5],
        target: Vec3,
        params: &IkParams,
    ) -> ArmSolve {
        let params = params.sanitized();
        let Some(t) = self.local_target(base, target) else {
            return ArmSolve::INVALID;
        };
        let warm = sanitize(rotations);
        let pos = self.positions::<{ SHOULDER + 1 }>(&warm);
        let mut particles = [pos[AC], pos[SHOULDER]];
        let springs = Springs::new(self, t, &params);
        let (iterations, within) = relax(
            self,
            &springs,
            &mut particles,
            params.max_iterations,
            params.tolerance,
        );
        let girdle = within.map_or_else(|| clavicle(self, &particles), |q| (q, false));
        let (best, solve) = self.conclude_girdle(base, &warm, t, girdle, iterations, &params);
        *rotations = best;
        solve
    }

    /// Rotations and report from relaxed particles (stages 2 and 3): the closure from where
    /// the girdle went and, when a limit left the target unreached, from the girdle at rest
    /// (the nearer wrist wins). `params` must be sanitized.
    pub(super) fn conclude(
        &self,
        base: &ChainBase,
        warm: &[Quat; 5],
        t: Vec3,
        particles: &[Vec3; 2],
        iterations: u32,
        params: &IkParams,
    ) -> ([Quat; 5], ArmSolve) {
        let girdle = clavicle(self, particles);
        self.conclude_girdle(base, warm, t, girdle, iterations, params)
    }

    /// [`ArmChain::conclude`] from the relaxed particles' [`clavicle`] rotations.
    fn conclude_girdle(
        &self,
        base: &ChainBase,
        warm: &[Quat; 5],
        t: Vec3,
        girdle: ([Quat; 2], bool),
        iterations: u32,
        params: &IkParams,
    ) -> ([Quat; 5], ArmSolve) {
        let (mut best, limited) = self.finish(base, warm, t, girdle, params);
        let mut solve = self.outcome(&best, t, iterations, limited);
        if !solve.reached && limited {
            // The shoulder's limits may reject every swivel from where the girdle went;
            // the girdle at rest is the other candidate (the nearer wrist wins).
            let rest = clavicle(self, &[self.rest[AC], self.rest[SHOULDER]]);
            let (other, other_limited) = self.finish(base, warm, t, rest, params);
            let retry = self.outcome(&other, t, iterations, other_limited);
            if retry.error < solve.error {
                (best, solve) = (other, retry);
            }
        }
        (best, solve)
    }

    /// The target in the base frame, or `None` if the input is not finite.
    pub(super) fn local_target(&self, base: &ChainBase, target: Vec3) -> Option<Vec3> {
        let t = base.to_local(target);
        (target.is_finite() && base.is_finite() && t.is_finite()).then_some(t)
    }

    /// Rotations from the relaxed particles' clavicle rebuild (`girdle`: [`clavicle`]'s
    /// rotations and whether a limit bound): arm closure, wrist orientation; `true` when a
    /// joint limit bound.
    fn finish(
        &self,
        base: &ChainBase,
        warm: &[Quat; 5],
        t: Vec3,
        girdle: ([Quat; 2], bool),
        params: &IkParams,
    ) -> ([Quat; 5], bool) {
        let ([q_sc, q_ac], clavicle_limited) = girdle;
        let parent = q_sc * q_ac;
        let shoulder = self.rest[SC] + q_sc * self.offsets[AC] + parent * self.offsets[SHOULDER];
        let to = t - shoulder;
        let d = to.length();
        let n = if d > 1e-6 {
            to / d
        } else {
            (parent * (self.offsets[ELBOW] + self.offsets[WRIST])).normalize_or(Vec3::NEG_Y)
        };
        let phi = openness_swivel(params.openness, self.side);
        let (mut twist, twist_limited) = elbow_twist(self, warm[ELBOW]);
        let mut wrist = warm[WRIST];
        let (mut closure, mut limited) =
            close_within_limits(self, &self.arm(twist), parent, n, d, phi);
        limited |= clavicle_limited || twist_limited;
        if let Some(q) = params.wrist_orientation {
            let wanted = (base.rot.inverse() * q).normalize();
            for pass in 0..2 {
                let elbow = parent * closure.shoulder * Quat::from_rotation_x(-closure.flexion);
                let (tw, wr, split_limited) =
                    wrist_split(self, (elbow.inverse() * wanted).normalize());
                limited |= split_limited;
                let retwisted = tw.dot(twist).abs() < 1.0 - 1e-7;
                (twist, wrist) = (tw, wr);
                if !retwisted || pass == 1 {
                    break;
                }
                // A twisted forearm offset off the twist axis moves the wrist: close again.
                let (c, l) = close_within_limits(self, &self.arm(twist), parent, n, d, phi);
                (closure, limited) = (c, limited || l);
            }
        }
        let rotations = [
            q_sc,
            q_ac,
            closure.shoulder,
            Quat::from_rotation_x(-closure.flexion) * twist,
            wrist,
        ];
        (rotations, limited)
    }

    /// The solve report for final rotations: wrist error by FK.
    pub(super) fn outcome(
        &self,
        rotations: &[Quat; 5],
        t: Vec3,
        iterations: u32,
        limited: bool,
    ) -> ArmSolve {
        let pos = self.positions::<{ WRIST + 1 }>(rotations);
        let error = pos[WRIST].distance(t);
        ArmSolve {
            reached: error <= REACHED_TOLERANCE,
            error,
            iterations,
            limited,
            invalid_input: false,
        }
    }
}

/// Warm-start rotations made safe: non-finite ones become identity, the rest unit length.
pub(super) fn sanitize(rotations: &[Quat; 5]) -> [Quat; 5] {
    rotations.map(|q| {
        if q.is_finite() && q.length_squared() > 1e-12 {
            q.normalize()
        } else {
            Quat::IDENTITY
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{Side, Skeleton};

    /// The clavicle rotations a relaxation hands on are those the particles it leaves
    /// give, to the bit; where its last step met a limit it hands none on.
    #[test]
    fn relaxed_clavicle_is_the_particles_clavicle() {
        let skel = Skeleton::default_body();
        let mut next = crate::lanes::signed_noise(0x0c1a_71c1_u32);
        let (mut handed, mut limited) = (0, 0);
        for side in Side::BOTH {
            let chain = ArmChain::new(&skel, side).unwrap();
            for k in 0..400 {
                let target = chain.rest[SHOULDER] + Vec3::new(next(), next(), next()) * 0.9;
                let params = IkParams {
                    power: next(),
                    ..IkParams::default()
                };
                let springs = Springs::new(&chain, target, &params);
                let mut particles = [chain.rest[AC], chain.rest[SHOULDER]];
                let (_, within) = relax(&chain, &springs, &mut particles, 1 + k % 40, 1e-5);
                let bits = |q: [Quat; 2]| q.map(|q| q.to_array().map(f32::to_bits));
                let (q, was_limited) = clavicle(&chain, &particles);
                match within {
                    Some(w) => {
                        assert!(!was_limited);
                        assert_eq!(bits(w), bits(q));
                        handed += 1;
                    }
                    None => limited += 1,
                }
            }
        }
        assert!(handed > 50 && limited > 50, "{handed} {limited}");
    }
}
