//! The wrist paths a clip carries for the engine's reach pass (`reach.rs`): one
//! arm's path sampled at a fixed rate, with the IK parameters at its keys, read at any
//! time with no search; and [`reach_track`], which samples a planned
//! [`WristTrajectory`].

use glam::Vec3;

use super::clip::ClipError;
use crate::body::Side;
use crate::ik::{path_weight, ArmChain, ArmLaneParams};
use crate::lanes;
use crate::targeting::WristTrajectory;

/// One arm's wrist path, sampled uniformly over its span.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachTrack {
    side: Side,
    start: f32,
    end: f32,
    /// Samples per second of clip time.
    rate: f32,
    samples: Vec<Sample>,
    /// The IK parameters at each key time; they move from one to the next in between.
    params: Vec<(f32, ArmLaneParams)>,
    /// The first and last key segments, over which the solution fades in and out.
    fades: [(f32, f32); 2],
}

/// Where a [`ReachTrack`] puts its arm at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PathPoint {
    /// The planned wrist (rest-pose gesture space).
    pub wrist: Vec3,
    pub params: ArmLaneParams,
    /// How much of the solution the arm takes against its slerped key posture
    /// ([`crate::ik::path_weight`]).
    pub weight: f32,
}

/// A planned wrist position (rest-pose gesture space, world metres) and the index of the
/// last key with IK parameters at or before its time, side by side: the four samples a
/// frame reads share one or two cache lines.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    target: Vec3,
    params: u32,
}

impl ReachTrack {
    /// Samples the wrist path `path(t)` at about `hz` samples per second from `start` to
    /// `end` (both ends sampled). `params` lists the IK parameters at key times, in time
    /// order (the first holds before its time, the last after it; between two keys they
    /// move as [`ArmLaneParams::toward`] does); they must be made for `side`'s chain. The
    /// solution fades in over the first of `fades` and out over the second (the path's
    /// first and last key segments; [`crate::ik::path_weight`]).
    pub(crate) fn sample(
        side: Side,
        (start, end): (f32, f32),
        hz: f32,
        mut path: impl FnMut(f32) -> Vec3,
        params: &[(f32, ArmLaneParams)],
        fades: [(f32, f32); 2],
    ) -> Result<ReachTrack, ClipError> {
        if !(start.is_finite() && end.is_finite() && start <= end && hz.is_finite() && hz > 0.0) {
            return Err(ClipError::Reach(
                "span and rate must be finite, start ≤ end, rate > 0",
            ));
        }
        if params.is_empty()
            || params
                .iter()
                .any(|(t, p)| !t.is_finite() || p.side() != side)
            || params.windows(2).any(|w| w[0].0 > w[1].0)
        {
            return Err(ClipError::Reach(
                "IK parameters: at least one set, of this arm, at finite times in order",
            ));
        }
        let n = (((end - start) * hz).ceil() as usize).clamp(1, 1 << 20) + 1;
        let step = (end - start) / (n - 1) as f32;
        let mut track = ReachTrack {
            side,
            start,
            end,
            rate: if step > 0.0 { 1.0 / step } else { 0.0 },
            samples: Vec::with_capacity(n),
            params: Vec::with_capacity(params.len()),
            fades,
        };
        for &(t, p) in params {
            match track.params.last_mut() {
                // Of keys at one time, the last one counts (it holds from there on).
                Some(last) if last.0 >= t => *last = (t, p),
                _ => track.params.push((t, p)),
            }
        }
        let mut in_force = 0;
        for i in 0..n {
            let t = if i + 1 == n {
                end
            } else {
                start + i as f32 * step
            };
            let p = path(t);
            if !p.is_finite() {
                return Err(ClipError::Reach("a wrist target is not finite"));
            }
            while track.params.get(in_force + 1).is_some_and(|q| q.0 <= t) {
                in_force += 1;
            }
            track.samples.push(Sample {
                target: p,
                params: in_force as u32,
            });
        }
        Ok(track)
    }

    /// The arm the track is for.
    pub fn side(&self) -> Side {
        self.side
    }

    /// Bytes the track holds on the heap (its samples and IK parameter keys).
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&self.samples[..]) + std::mem::size_of_val(&self.params[..])
    }

    /// First and last sample times.
    pub fn span(&self) -> (f32, f32) {
        (self.start, self.end)
    }

    /// The sample [`ReachTrack::at`] starts from at `t` (clamped to the span).
    #[inline(always)]
    fn sample_at(&self, t: f32) -> usize {
        let u = ((t - self.start) * self.rate).max(0.0);
        (u as usize).min(self.samples.len() - 1)
    }

    /// See [`super::Clip::prefetch`]: the samples [`ReachTrack::at`] reads at `t`.
    #[inline]
    pub(crate) fn prefetch(&self, t: f32) {
        let i = self.sample_at(t);
        lanes::prefetch(&self.samples[i]);
        lanes::prefetch(&self.samples[(i + 2).min(self.samples.len() - 1)]);
    }

    /// See [`super::Clip::prefetch_params`]: the two parameter keys [`ReachTrack::at`]
    /// reads at `t`, found from its sample (which [`ReachTrack::prefetch`] fetched).
    #[inline]
    pub(crate) fn prefetch_params(&self, t: f32) {
        let k = self.samples[self.sample_at(t)].params as usize;
        lanes::prefetch_slice(&self.params[k..(k + 2).min(self.params.len())]);
    }

    /// The planned wrist at `t` (uniform Catmull-Rom through the samples, exact on
    /// straight lines), the IK parameters and the solution's weight there; `None` outside
    /// the span. The keys around `t` are found from the sample before it, moved on past
    /// the keys since (one, nearly always): no search.
    #[inline]
    pub(crate) fn at(&self, t: f32) -> Option<PathPoint> {
        if !(t >= self.start && t <= self.end) {
            return None;
        }
        let last = self.samples.len() - 1;
        let u = (t - self.start) * self.rate;
        let i = (u as usize).min(last.saturating_sub(1));
        let f = (u - i as f32).clamp(0.0, 1.0);
        let p = |k: usize| self.samples[k.min(last)].target;
        let (p1, p2) = (p(i), p(i + 1));
        // Past the ends, the phantom samples continue the end segments' lines.
        let p0 = if i > 0 { p(i - 1) } else { 2.0 * p1 - p2 };
        let p3 = if i + 2 <= last {
            p(i + 2)
        } else {
            2.0 * p2 - p1
        };
        let (f2, f3) = (f * f, f * f * f);
        let wrist = 0.5
            * (2.0 * p1
                + (p2 - p0) * f
                + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * f2
                + (3.0 * p1 - p0 - 3.0 * p2 + p3) * f3);
        let mut k = self.samples[i].params as usize;
        while self.params.get(k + 1).is_some_and(|q| q.0 <= t) {
            k += 1;
        }
        let (t0, from) = &self.params[k];
        let params = match self.params.get(k + 1) {
            Some((t1, to)) if t > *t0 => from.toward(to, ((t - t0) / (t1 - t0)).min(1.0)),
            _ => *from,
        };
        Some(PathPoint {
            wrist,
            params,
            weight: path_weight(t, self.fades[0], self.fades[1]),
        })
    }
}

/// `path` sampled at `hz` per second over its span for the engine's reach pass, which
/// solves the arms onto it at every frame (the batched form of
/// [`crate::realize::follow_paths`]). `chain` is the path's arm.
pub fn reach_track(
    path: &WristTrajectory,
    chain: &ArmChain,
    hz: f32,
) -> Result<ReachTrack, ClipError> {
    let params: Vec<(f32, ArmLaneParams)> = (path.ik_keys().iter())
        .map(|(t, ik)| (*t, ArmLaneParams::new(chain, ik)))
        .collect();
    // Sampled in time order: each sample's key segment is found from the one before.
    let mut segment = 0;
    let at = |t| path.at_in_order(t, &mut segment);
    ReachTrack::sample(path.side(), path.span(), hz, at, &params, path.ik_fades())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::Skeleton;
    use crate::ik::IkParams;

    fn params(skel: &Skeleton, side: Side, openness: f32) -> ArmLaneParams {
        let chain = ArmChain::new(skel, side).unwrap();
        ArmLaneParams::new(
            &chain,
            &IkParams {
                openness,
                ..IkParams::default()
            },
        )
    }

    #[test]
    fn tracks_interpolate_their_samples_and_move_parameters_between_keys() {
        let skel = Skeleton::default_body();
        let (a, b) = (
            params(&skel, Side::Left, 0.2),
            params(&skel, Side::Left, 0.8),
        );
        let line = |t: f32| Vec3::new(0.1 + t, 1.2 - 0.5 * t, 0.3);
        let keys = [(0.0, a), (1.234, b)];
        let fades = [(0.5, 1.0), (1.5, 2.0)];
        let track = ReachTrack::sample(Side::Left, (0.5, 2.0), 10.0, line, &keys, fades).unwrap();
        assert_eq!(track.span(), (0.5, 2.0));
        assert!(track.at(0.49).is_none() && track.at(2.01).is_none());
        assert!(track.at(f32::NAN).is_none());
        // Catmull-Rom reproduces a straight line between any samples, and ends exactly.
        for t in [0.5, 0.77, 1.0, 1.2345, 1.99, 2.0] {
            let p = track.at(t).unwrap().wrist;
            assert!(p.distance(line(t)) < 1e-5, "{t}: {p}");
        }
        // It passes through the samples of a curve and stays near it between them.
        let curve = |t: f32| Vec3::new(t.sin(), t.cos(), 0.0) * 0.3;
        let no_fades = [(0.0, 0.0), (1.0, 1.0)];
        let arc =
            ReachTrack::sample(Side::Left, (0.0, 1.0), 30.0, curve, &[(0.0, a)], no_fades).unwrap();
        assert_eq!(arc.at(0.0).unwrap().weight, 1.0);
        for i in 0..=30 {
            let t = i as f32 / 30.0;
            assert!(arc.at(t).unwrap().wrist.distance(curve(t)) < 1e-6, "{t}");
            let mid = (t + 1.0 / 60.0).min(1.0);
            assert!(
                arc.at(mid).unwrap().wrist.distance(curve(mid)) < 1e-4,
                "{mid}"
            );
        }
        // Between keys the parameters move in proportion to the time elapsed, whatever
        // the samples; at a key they are the key's, and after the last they hold.
        let openness = |t: f32| track.at(t).unwrap().params.params().openness;
        for t in [0.5, 0.617, 0.9, 1.2] {
            let want = 0.2 + 0.6 * t / 1.234;
            assert!((openness(t) - want).abs() < 1e-5, "{t}: {}", openness(t));
        }
        assert_eq!(track.at(1.234).unwrap().params, b);
        assert_eq!(track.at(1.9).unwrap().params, b);
        // The solution fades in over the first fade and out over the second.
        let weight = |t: f32| track.at(t).unwrap().weight;
        assert_eq!((weight(0.5), weight(1.2), weight(2.0)), (0.0, 1.0, 0.0));
        assert!(weight(0.6) > 0.0 && weight(0.6) < weight(0.8));
        assert!(weight(1.9) > 0.0 && weight(1.9) < weight(1.7));
    }

    #[test]
    fn bad_tracks_are_errors() {
        let skel = Skeleton::default_body();
        let left = params(&skel, Side::Left, 0.5);
        let right = params(&skel, Side::Right, 0.5);
        let at = |_: f32| Vec3::ZERO;
        let sample = |span, hz, path: &dyn Fn(f32) -> Vec3, ps: &[(f32, ArmLaneParams)]| {
            ReachTrack::sample(Side::Left, span, hz, path, ps, [(0.0, 0.0), (1.0, 1.0)])
        };
        assert!(sample((1.0, 0.5), 30.0, &at, &[(0.0, left)]).is_err());
        assert!(sample((0.0, 1.0), 0.0, &at, &[(0.0, left)]).is_err());
        assert!(sample((0.0, f32::INFINITY), 30.0, &at, &[(0.0, left)]).is_err());
        assert!(sample((0.0, 1.0), 30.0, &at, &[]).is_err());
        assert!(sample((0.0, 1.0), 30.0, &at, &[(0.0, right)]).is_err());
        assert!(sample((0.0, 1.0), 30.0, &at, &[(0.5, left), (0.2, left)]).is_err());
        let nan = |t: f32| Vec3::splat(if t > 0.5 { f32::NAN } else { 0.0 });
        assert!(sample((0.0, 1.0), 30.0, &nan, &[(0.0, left)]).is_err());
        // A span of one instant holds its one point.
        let point = sample((0.3, 0.3), 30.0, &|_| Vec3::ONE, &[(0.0, left)]).unwrap();
        assert_eq!(point.at(0.3).unwrap().wrist, Vec3::ONE);
    }
}
