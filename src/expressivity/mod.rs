//! Expressivity (paper §3.5, pipeline.md §6): how the seven Greta qualities shape a
//! movement, and the wrist trajectories they shape.
//!
//! | quality | where it acts |
//! |---|---|
//! | SPC | sector scaling of key positions (`plan::arms::spatial_scale`) |
//! | TMP | phase durations (Fitts' law in [`timing::ExpressiveTiming`]) |
//! | FLD | TCB continuity `(FLD − 1)/2` and hold shortening ([`hold_share`]) |
//! | PWR | TCB bias `2·PWR − 1` at stroke ends, the stroke time-warp ([`ease::power_warp`]), segment eases, IK power |
//! | TEN | TCB tension |
//! | REP | extra stroke repetitions ([`ExpressivityConfig::repetitions`]) |
//! | OPN | elbow swivel (IK openness `(OPN + 1)/2`) |
//!
//! [`trajectory::WristTrajectory`] is the wrist path of one arm: a TCB spline through the
//! arm's keys, stroke path forms ([`path`]) and the power time-warp, evaluated at any time.
//! [`frames`] follows it with IK at every frame (the exact realisation mode).

pub mod config;
pub mod ease;
pub mod frames;
pub mod path;
pub mod tcb;
pub mod timing;
pub mod trajectory;

pub use config::{ExpressivityConfig, RealizationMode};
pub use path::{PathForm, Sinus, StrokePaths};
pub use tcb::{Tcb, TcbSpline};
pub use trajectory::WristTrajectory;

use crate::bml::Expressivity;
use crate::pose::ik::IkParams;

/// The Kochanek–Bartels parameters of a key (paper §3.5): Tension ← TEN, Bias ← PWR
/// (remapped at stroke ends by [`WristTrajectory`]), and
/// Continuity ← FLD mapped so that FLD = 1 is C1 (continuity 0) and FLD = −1 turns every
/// key into a corner (continuity −1). Positive continuity would loop past the keys, which
/// no fluidity value asks for.
pub fn tcb_of(e: &Expressivity) -> Tcb {
    Tcb {
        tension: e.ten,
        continuity: (e.fld - 1.0) / 2.0,
        bias: e.pwr,
    }
    .clamped()
}

/// Share of a hold (a key repeated in place) that is kept: fluid movement does not pause.
/// FLD ≤ 0 keeps the whole hold; FLD = 1 removes it, so strokes flow into each other.
pub fn hold_share(fld: f32) -> f32 {
    (1.0 - fld).clamp(0.0, 1.0)
}

/// Arm IK settings of a behaviour: BML openness in [−1, 1] maps to the paper's [0, 1];
/// power lightens the shoulder girdle's particles (pipeline.md §6.3).
pub fn ik_params(e: &Expressivity) -> IkParams {
    IkParams {
        openness: (e.opn + 1.0) * 0.5,
        power: e.pwr,
        ..IkParams::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mappings_cover_their_ranges_in_the_documented_direction() {
        let e = |fld: f32, ten: f32, pwr: f32| Expressivity {
            fld,
            ten,
            pwr,
            ..Expressivity::default()
        };
        assert_eq!(tcb_of(&e(1.0, 0.0, 0.0)).continuity, 0.0);
        assert_eq!(tcb_of(&e(-1.0, 0.0, 0.0)).continuity, -1.0);
        assert_eq!(
            tcb_of(&e(0.0, 0.7, -0.2)),
            Tcb {
                tension: 0.7,
                continuity: -0.5,
                bias: -0.2
            }
        );
        assert_eq!(
            (
                hold_share(-1.0),
                hold_share(0.0),
                hold_share(0.5),
                hold_share(1.0)
            ),
            (1.0, 1.0, 0.5, 0.0)
        );
        let p = |opn: f32| {
            ik_params(&Expressivity {
                opn,
                ..Expressivity::default()
            })
            .openness
        };
        assert_eq!((p(-1.0), p(0.0), p(1.0)), (0.0, 0.5, 1.0));
    }
}
