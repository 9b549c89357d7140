//! Kochanek–Bartels (TCB) splines (Kochanek & Bartels 1984; pipeline.md §6.1): cubic
//! Hermite segments whose key tangents are shaped by tension, continuity and bias.
//!
//! Keys may be unevenly spaced in time; tangents then get Kochanek–Bartels' spacing
//! adjustment so that, at continuity 0, velocity (not just the tangent per segment) is
//! continuous across keys.

use std::ops::{Add, Mul, Sub};

/// What a TCB spline interpolates: points (`Vec3`) or scalars (`f32`, time-warps).
pub(crate) trait Knot:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<f32, Output = Self>
{
}
impl<T: Copy + Add<Output = T> + Sub<Output = T> + Mul<f32, Output = T>> Knot for T {}

/// Tension, continuity and bias of one key, each in [−1, 1]; all zero is Catmull–Rom.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Tcb {
    /// 1 shortens the tangents to nothing (straight segments), −1 doubles them.
    pub tension: f32,
    /// 0 keeps the tangent continuous; −1 makes a corner (incoming follows the previous
    /// chord, outgoing the next one).
    pub continuity: f32,
    /// +1 takes the tangent from the incoming chord (overshoot), −1 from the outgoing one.
    pub bias: f32,
}

impl Tcb {
    /// `(incoming, outgoing)` tangents at `p` between `prev` and `next`, for unit
    /// parameter spacing (pipeline.md §6.1).
    pub(crate) fn tangents<T: Knot>(&self, prev: T, p: T, next: T) -> (T, T) {
        let (t, c, b) = (self.tension, self.continuity, self.bias);
        let (d0, d1) = (p - prev, next - p);
        let k = (1.0 - t) / 2.0;
        let incoming = d0 * (k * (1.0 - c) * (1.0 + b)) + d1 * (k * (1.0 + c) * (1.0 - b));
        let outgoing = d0 * (k * (1.0 + c) * (1.0 + b)) + d1 * (k * (1.0 - c) * (1.0 - b));
        (incoming, outgoing)
    }

    /// Every parameter finite and within [−1, 1].
    pub(crate) fn clamped(self) -> Tcb {
        let c = |v: f32| {
            if v.is_finite() {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        Tcb {
            tension: c(self.tension),
            continuity: c(self.continuity),
            bias: c(self.bias),
        }
    }
}

/// The cubic Hermite basis `[h1, h2, h3, h4]` at `s`.
#[inline]
pub(crate) fn hermite_basis(s: f32) -> [f32; 4] {
    let (s2, s3) = (s * s, s * s * s);
    [
        2.0 * s3 - 3.0 * s2 + 1.0,
        -2.0 * s3 + 3.0 * s2,
        s3 - 2.0 * s2 + s,
        s3 - s2,
    ]
}

/// The Hermite segment from `p0` (tangent `m0`) to `p1` (tangent `m1`) at `s` in [0, 1].
#[inline]
pub(crate) fn hermite<T: Knot>(p0: T, p1: T, m0: T, m1: T, s: f32) -> T {
    let [h1, h2, h3, h4] = hermite_basis(s);
    p0 * h1 + p1 * h2 + m0 * h3 + m1 * h4
}

/// d/ds of [`hermite`] (the tests check the splines' continuity with it).
#[cfg(test)]
pub(crate) fn hermite_derivative<T: Knot>(p0: T, p1: T, m0: T, m1: T, s: f32) -> T {
    let s2 = s * s;
    p0 * (6.0 * s2 - 6.0 * s)
        + p1 * (6.0 * s - 6.0 * s2)
        + m0 * (3.0 * s2 - 4.0 * s + 1.0)
        + m1 * (3.0 * s2 - 2.0 * s)
}

/// A TCB spline through timed keys. The first and last keys have zero tangents: the
/// motion starts and ends at rest.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TcbSpline<T> {
    times: Vec<f32>,
    values: Vec<T>,
    /// Per key, (incoming, outgoing) tangent in units of the adjacent segment's parameter.
    tangents: Vec<(T, T)>,
}

impl<T: Knot> TcbSpline<T> {
    /// Keys `(time, value, tcb)` with strictly increasing finite times; `zero` is the
    /// additive identity of `T`. `None` for fewer than one key or bad times.
    pub(crate) fn new(keys: &[(f32, T, Tcb)], zero: T) -> Option<TcbSpline<T>> {
        if keys.is_empty() || keys.iter().any(|k| !k.0.is_finite()) {
            return None;
        }
        if keys.windows(2).any(|w| w[1].0 <= w[0].0) {
            return None;
        }
        let n = keys.len();
        let mut tangents = vec![(zero, zero); n];
        for i in 1..n.saturating_sub(1) {
            let (prev, (t, p, tcb), next) = (keys[i - 1], keys[i], keys[i + 1]);
            let (inc, out) = tcb.clamped().tangents(prev.1, p, next.1);
            // Kochanek–Bartels' adjustment for uneven spacing.
            let (d_in, d_out) = (t - prev.0, next.0 - t);
            let sum = d_in + d_out;
            tangents[i] = (inc * (2.0 * d_in / sum), out * (2.0 * d_out / sum));
        }
        Some(TcbSpline {
            times: keys.iter().map(|k| k.0).collect(),
            values: keys.iter().map(|k| k.1).collect(),
            tangents,
        })
    }

    pub(crate) fn times(&self) -> &[f32] {
        &self.times
    }

    pub(crate) fn values(&self) -> &[T] {
        &self.values
    }

    /// The segment holding `t` and the parameter in it; clamps outside the keys.
    #[inline]
    pub(crate) fn locate(&self, t: f32) -> (usize, f32) {
        if let Some(clamped) = self.outside(t) {
            return clamped;
        }
        self.within(self.search(t), t)
    }

    /// [`TcbSpline::locate`] starting from segment `from` (the one found for an earlier
    /// time): the segment is found by stepping forward from there, which for times
    /// sampled in order is a comparison or two, not a search. The same segment and
    /// parameter as `locate`, to the bit, whatever `from` is.
    #[inline]
    pub(crate) fn locate_after(&self, from: usize, t: f32) -> (usize, f32) {
        if let Some(clamped) = self.outside(t) {
            return clamped;
        }
        let mut i = from.min(self.times.len() - 2);
        if self.times[i] > t {
            // Asked out of order: search.
            i = self.search(t);
        }
        // The last key at or before `t` (`t` is before the last key: the step stops).
        while self.times[i + 1] <= t {
            i += 1;
        }
        self.within(i, t)
    }

    /// The clamped segment and parameter for a `t` at or outside the first and last
    /// keys (or a spline of one key); `None` for a `t` between them.
    #[inline]
    fn outside(&self, t: f32) -> Option<(usize, f32)> {
        let n = self.times.len();
        if n == 1 || t <= self.times[0] {
            Some((0, 0.0))
        } else if t >= self.times[n - 1] {
            Some((n - 2, 1.0))
        } else {
            None
        }
    }

    /// The segment holding a `t` between the first and last keys: the last key at or
    /// before it.
    #[inline]
    fn search(&self, t: f32) -> usize {
        self.times.partition_point(|&k| k <= t) - 1
    }

    /// Segment `i` and the parameter of `t` in it.
    #[inline]
    fn within(&self, i: usize, t: f32) -> (usize, f32) {
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        (i, (t - t0) / (t1 - t0))
    }

    /// Value on segment `i` at parameter `s` (any real `s`: outside [0, 1] extrapolates
    /// the cubic).
    #[inline]
    pub(crate) fn segment(&self, i: usize, s: f32) -> T {
        if self.values.len() == 1 {
            return self.values[0];
        }
        let (p0, p1) = (self.values[i], self.values[i + 1]);
        hermite(p0, p1, self.tangents[i].1, self.tangents[i + 1].0, s)
    }

    /// Value at time `t` (held before the first and after the last key).
    #[cfg(test)]
    pub(crate) fn at(&self, t: f32) -> T {
        let (i, s) = self.locate(t);
        self.segment(i, s)
    }

    /// Derivative with respect to time at `t` (zero outside the keys).
    #[cfg(test)]
    pub(crate) fn velocity(&self, t: f32, zero: T) -> T {
        let n = self.times.len();
        if n == 1 || t <= self.times[0] || t >= self.times[n - 1] {
            return zero;
        }
        let (i, s) = self.locate(t);
        let (p0, p1) = (self.values[i], self.values[i + 1]);
        let d = hermite_derivative(p0, p1, self.tangents[i].1, self.tangents[i + 1].0, s);
        d * (1.0 / (self.times[i + 1] - self.times[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// Stepping forward from any segment finds what the search finds, to the bit: for
    /// times in order, out of order, before, on and after the keys.
    #[test]
    fn locate_after_is_locate_from_any_segment() {
        let times = [0.1f32, 0.3, 0.35, 1.0, 2.2, 2.25];
        let keys: Vec<(f32, Vec3, Tcb)> = times
            .iter()
            .map(|&t| (t, Vec3::splat(t), Tcb::default()))
            .collect();
        let spline = TcbSpline::new(&keys, Vec3::ZERO).unwrap();
        let bits = |(i, s): (usize, f32)| (i, s.to_bits());
        let mut hint = 0;
        for k in 0..=500 {
            let t = -0.1 + k as f32 * 0.005;
            let want = bits(spline.locate(t));
            for from in 0..times.len() + 2 {
                assert_eq!(bits(spline.locate_after(from, t)), want, "{t} from {from}");
            }
            let found = spline.locate_after(hint, t);
            assert_eq!(bits(found), want, "{t} in order");
            hint = found.0;
        }
        let one = TcbSpline::new(&keys[..1], Vec3::ZERO).unwrap();
        assert_eq!(bits(one.locate_after(3, 0.5)), bits(one.locate(0.5)));
    }

    #[test]
    fn basis_has_the_closed_form_end_values_and_slopes() {
        let [a, b, c, d] = hermite_basis(0.0);
        assert_eq!([a, b, c, d], [1.0, 0.0, 0.0, 0.0]);
        let [a, b, c, d] = hermite_basis(1.0);
        assert_eq!([a, b, c, d], [0.0, 1.0, 0.0, 0.0]);
        // Tangents: d/ds at 0 is m0, at 1 is m1.
        let (p0, p1, m0, m1) = (1.0f32, 3.0, -2.0, 5.0);
        assert!((hermite_derivative(p0, p1, m0, m1, 0.0) - m0).abs() < 1e-6);
        assert!((hermite_derivative(p0, p1, m0, m1, 1.0) - m1).abs() < 1e-6);
        // The basis is a partition of unity for positions.
        for i in 0..=10 {
            let [a, b, _, _] = hermite_basis(i as f32 / 10.0);
            assert!((a + b - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn tangents_match_the_kochanek_bartels_formulas() {
        let (p1, p2, p3) = (
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 2.0, 0.0),
        );
        let cr = Tcb::default().tangents(p1, p2, p3);
        // Catmull–Rom: both tangents are half the span from prev to next.
        assert!((cr.0 - (p3 - p1) * 0.5).length() < 1e-6);
        assert!((cr.1 - (p3 - p1) * 0.5).length() < 1e-6);
        let tcb = Tcb {
            tension: 0.3,
            continuity: -0.4,
            bias: 0.2,
        };
        let (t, c, b) = (0.3f32, -0.4f32, 0.2f32);
        let out = (p2 - p1) * ((1.0 - t) * (1.0 + c) * (1.0 + b) / 2.0)
            + (p3 - p2) * ((1.0 - t) * (1.0 - c) * (1.0 - b) / 2.0);
        let inc = (p2 - p1) * ((1.0 - t) * (1.0 - c) * (1.0 + b) / 2.0)
            + (p3 - p2) * ((1.0 - t) * (1.0 + c) * (1.0 - b) / 2.0);
        let (i, o) = tcb.tangents(p1, p2, p3);
        assert!((i - inc).length() < 1e-6 && (o - out).length() < 1e-6);
        // Tension 1 kills the tangents; bias ±1 picks one chord; continuity −1 makes a corner.
        let (i, o) = Tcb {
            tension: 1.0,
            ..Tcb::default()
        }
        .tangents(p1, p2, p3);
        assert_eq!((i, o), (Vec3::ZERO, Vec3::ZERO));
        let (i, o) = Tcb {
            bias: 1.0,
            ..Tcb::default()
        }
        .tangents(p1, p2, p3);
        assert!((i - (p2 - p1)).length() < 1e-6 && (o - (p2 - p1)).length() < 1e-6);
        let (i, o) = Tcb {
            continuity: -1.0,
            ..Tcb::default()
        }
        .tangents(p1, p2, p3);
        assert!((i - (p2 - p1)).length() < 1e-6 && (o - (p3 - p2)).length() < 1e-6);
    }

    #[test]
    fn spline_interpolates_keys_and_is_c1_in_time_at_zero_continuity() {
        let keys = [
            (0.0, Vec3::ZERO, Tcb::default()),
            (0.4, Vec3::new(0.3, 0.1, 0.0), Tcb::default()),
            (1.3, Vec3::new(0.5, -0.2, 0.4), Tcb::default()),
            (1.5, Vec3::new(0.1, 0.0, 0.2), Tcb::default()),
        ];
        let s = TcbSpline::new(&keys, Vec3::ZERO).unwrap();
        for (t, p, _) in keys {
            assert!((s.at(t) - p).length() < 1e-6, "{t}");
        }
        // Velocity from both sides of the uneven interior keys agrees (C1 in time).
        for t in [0.4f32, 1.3] {
            let (l, r) = (
                s.velocity(t - 1e-5, Vec3::ZERO),
                s.velocity(t + 1e-5, Vec3::ZERO),
            );
            assert!(
                (l - r).length() < 2e-3 * l.length().max(1.0),
                "{t}: {l} {r}"
            );
        }
        // Ends at rest.
        assert!(s.velocity(1e-5, Vec3::ZERO).length() < 1e-3);
        // A corner at continuity −1: the velocity jumps.
        let mut sharp = keys;
        sharp[1].2.continuity = -1.0;
        let s = TcbSpline::new(&sharp, Vec3::ZERO).unwrap();
        let (l, r) = (
            s.velocity(0.4 - 1e-4, Vec3::ZERO),
            s.velocity(0.4 + 1e-4, Vec3::ZERO),
        );
        assert!((l - r).length() > 0.1, "{l} {r}");
        assert!(TcbSpline::new(
            &[(1.0, 0.0f32, Tcb::default()), (1.0, 1.0, Tcb::default())],
            0.0
        )
        .is_none());
    }
}
