//! Stroke path forms (paper §3.2, pipeline.md §2): the wrist goes from key A to key B
//! along the straight chord plus an offset `F`, each axis of which is the paper's
//! `f(t) = R·sin(T·π·t + Shift)` (or an interpolated keypoint sequence), with both ends
//! pinned: `P(t) = A + (B−A)·t + F(t) − (1−t)·F(0) − t·F(1)`.
//!
//! Offsets live in the stroke's own frame: *along* the chord, *up* (world up made
//! perpendicular to the chord) and *side* (toward the hand's own side), in arm lengths.
//! Paths are evaluated analytically wherever the wrist is asked for, never pre-sampled.

use std::collections::HashMap;
use std::f32::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use glam::Vec3;
use serde::Deserialize;

use super::tcb::{hermite, Tcb};
use crate::body::Side;
use crate::diag::{from_ron, read_text, InputError, RonConfig, RonSource};

/// Largest offset amplitude accepted, arm lengths.
const MAX_AMPLITUDE: f32 = 1.0;
/// Largest frequency (half-cycles over a stroke) or cycle count accepted.
const MAX_FREQUENCY: f32 = 20.0;
/// Most keypoints in one path file.
const MAX_KEYPOINTS: usize = 1000;

/// One axis of the paper's sinus: `R·sin(T·π·t + Shift)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sinus {
    /// Amplitude, arm lengths.
    pub r: f32,
    /// Frequency: half-cycles over the stroke (0: constant, removed by the pinning).
    pub t: f32,
    /// Phase, radians.
    pub shift: f32,
}

impl Sinus {
    #[inline]
    fn at(&self, s: f32) -> f32 {
        let x = self.t * PI * s + self.shift;
        // sin(±0) is ±0: an axis without frequency or phase (most forms leave two of
        // the three so) needs no sine.
        self.r * if x == 0.0 { x } else { x.sin() }
    }
}

/// The shape of a stroke between its two key positions.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
pub enum PathForm {
    /// The straight chord (T = 0).
    #[default]
    Line,
    /// A half-sine bulge, upward.
    Arc {
        /// Height of the bulge, arm lengths.
        amplitude: f32,
    },
    /// One loop above the chord while travelling along it.
    Circle {
        /// Radius of the loop, arm lengths.
        radius: f32,
    },
    /// Up-and-down zig-zags across the chord.
    Wave {
        /// Height of the zig-zags, arm lengths.
        amplitude: f32,
        /// Number of zig-zags.
        cycles: f32,
    },
    /// Loops whose radius grows linearly from 0.
    Spiral {
        /// Radius of the last loop, arm lengths.
        radius: f32,
        /// Number of loops.
        turns: f32,
    },
    /// The paper's general form: one sinus per axis (along, up, side).
    Sinus {
        /// Along the chord.
        along: Sinus,
        /// Up, across the chord.
        up: Sinus,
        /// Sideways, across the chord.
        side: Sinus,
    },
    /// Offsets from a keypoint file (`data/paths/*.ron`), interpolated by a Catmull–Rom
    /// spline at evenly spaced times.
    Keypoints {
        /// The keypoint file, relative to the stroke table's folder.
        file: String,
        /// The offsets read from it.
        #[serde(skip)]
        points: Arc<[Vec3]>,
    },
}

impl PathForm {
    /// The three sinuses of an analytic form, and whether the amplitude grows with t.
    fn sinuses(&self) -> Option<([Sinus; 3], bool)> {
        let s = |r: f32, t: f32, shift: f32| Sinus { r, t, shift };
        let zero = Sinus::default();
        Some(match *self {
            PathForm::Line => ([zero; 3], false),
            PathForm::Arc { amplitude } => ([zero, s(amplitude, 1.0, 0.0), zero], false),
            PathForm::Circle { radius } => (
                [s(radius, 2.0, 0.0), s(radius, 2.0, -FRAC_PI_2), zero],
                false,
            ),
            PathForm::Wave { amplitude, cycles } => {
                ([zero, s(amplitude, 2.0 * cycles, 0.0), zero], false)
            }
            PathForm::Spiral { radius, turns } => (
                [
                    s(radius, 2.0 * turns, 0.0),
                    s(radius, 2.0 * turns, -FRAC_PI_2),
                    zero,
                ],
                true,
            ),
            PathForm::Sinus { along, up, side } => ([along, up, side], false),
            PathForm::Keypoints { .. } => return None,
        })
    }

    /// The unpinned offset F(s), arm lengths, in the stroke frame (along, up, side).
    fn raw(&self, s: f32) -> Vec3 {
        match (self.sinuses(), self) {
            (Some(([a, u, w], grow)), _) => {
                let f = Vec3::new(a.at(s), u.at(s), w.at(s));
                if grow {
                    f * s
                } else {
                    f
                }
            }
            (None, PathForm::Keypoints { points, .. }) => catmull_rom(points, s),
            (None, _) => Vec3::ZERO,
        }
    }

    /// The pinned offset in arm lengths (stroke frame) at `s`: zero at both ends.
    pub fn offset(&self, s: f32) -> Vec3 {
        self.pinned(s, self.raw(0.0), self.raw(1.0))
    }

    /// [`PathForm::offset`] given the unpinned ends `f0 = F(0)` and `f1 = F(1)`.
    fn pinned(&self, s: f32, f0: Vec3, f1: Vec3) -> Vec3 {
        self.raw(s) - f0 * (1.0 - s) - f1 * s
    }

    /// The world offset of this form at `s` on the stroke from `a` to `b` of the hand on
    /// `side`, for a gesture space of `unit` metres per arm length.
    pub fn world_offset(&self, s: f32, a: Vec3, b: Vec3, side: Side, unit: f32) -> Vec3 {
        self.world_offsets(a, b, side, unit)(s)
    }

    /// [`PathForm::world_offset`] as a function of `s`, with the stroke frame and the
    /// pinning found once: for evaluating one stroke at many points.
    fn world_offsets(&self, a: Vec3, b: Vec3, side: Side, unit: f32) -> impl Fn(f32) -> Vec3 + '_ {
        let stroke = StrokeFrame::new(self, a, b, side, unit);
        move |s| stroke.offset(self, s)
    }

    /// Length of the path from `a` to `b` (in the units of `a`, `b` and `unit`), by 64
    /// chords: what the wrist really travels, for Fitts' law.
    pub fn length(&self, a: Vec3, b: Vec3, side: Side, unit: f32) -> f32 {
        const STEPS: usize = 64;
        let offset = self.world_offsets(a, b, side, unit);
        let at = |s: f32| a + (b - a) * s + offset(s);
        let mut from = at(0.0);
        (1..=STEPS)
            .map(|i| {
                let to = at(i as f32 / STEPS as f32);
                (to - std::mem::replace(&mut from, to)).length()
            })
            .sum()
    }

    /// Amplitudes and frequencies finite and in range.
    fn check(&self) -> Result<(), String> {
        let amp_ok = |v: f32| v.is_finite() && v.abs() <= MAX_AMPLITUDE;
        let freq_ok = |v: f32| v.is_finite() && (0.0..=MAX_FREQUENCY).contains(&v);
        let ok = match self {
            PathForm::Line | PathForm::Keypoints { .. } => true,
            PathForm::Arc { amplitude } => amp_ok(*amplitude),
            PathForm::Circle { radius } => amp_ok(*radius),
            PathForm::Wave { amplitude, cycles } => amp_ok(*amplitude) && freq_ok(*cycles),
            PathForm::Spiral { radius, turns } => amp_ok(*radius) && freq_ok(*turns),
            PathForm::Sinus { along, up, side } => [along, up, side]
                .iter()
                .all(|s| amp_ok(s.r) && freq_ok(s.t.abs()) && s.shift.is_finite()),
        };
        if ok {
            Ok(())
        } else {
            Err(format!(
                "amplitudes must be finite within ±{MAX_AMPLITUDE} arm lengths and frequencies within 0..={MAX_FREQUENCY}"
            ))
        }
    }
}

/// Evenly spaced `points` at `s` in [0, 1] by a Catmull–Rom spline (zero end tangents,
/// as [`super::TcbSpline`]), without allocating.
fn catmull_rom(points: &[Vec3], s: f32) -> Vec3 {
    let n = points.len();
    if n < 2 {
        return points.first().copied().unwrap_or(Vec3::ZERO);
    }
    let x = s.clamp(0.0, 1.0) * (n - 1) as f32;
    let i = (x.floor() as usize).min(n - 2);
    let tangent = |k: usize| {
        if k == 0 || k == n - 1 {
            Vec3::ZERO
        } else {
            Tcb::default()
                .tangents(points[k - 1], points[k], points[k + 1])
                .1
        }
    };
    hermite(
        points[i],
        points[i + 1],
        tangent(i),
        tangent(i + 1),
        x - i as f32,
    )
}

/// The stroke frame: along the chord, up (world up orthogonalised; forward when the chord
/// is vertical), and toward the hand's side.
/// What [`PathForm::world_offset`] finds once per stroke: the stroke frame, the form's
/// unpinned ends and the gesture space's unit (`None`: a line, no offset). Kept by
/// trajectories, whose every evaluation on a stroke would otherwise find them again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StrokeFrame(Option<Pinned>);

/// A stroke frame (along the stroke, up, toward the hand's side), the form's unpinned
/// ends and the unit.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pinned {
    frame: [Vec3; 3],
    ends: [Vec3; 2],
    unit: f32,
}

impl StrokeFrame {
    /// The frame of `form` on the stroke from `a` to `b` of the hand on `side`, for a
    /// gesture space of `unit` metres per arm length.
    pub(crate) fn new(form: &PathForm, a: Vec3, b: Vec3, side: Side, unit: f32) -> StrokeFrame {
        StrokeFrame((*form != PathForm::Line).then(|| {
            let (along, up, toward) = stroke_frame(a, b, side);
            Pinned {
                frame: [along, up, toward],
                ends: [form.raw(0.0), form.raw(1.0)],
                unit,
            }
        }))
    }

    /// [`PathForm::world_offset`] of `form` (the form this frame was found for) at `s`.
    pub(crate) fn offset(&self, form: &PathForm, s: f32) -> Vec3 {
        match self.0 {
            None => Vec3::ZERO,
            Some(Pinned {
                frame: [along, up, toward],
                ends: [f0, f1],
                unit,
            }) => {
                let o = form.pinned(s, f0, f1) * unit;
                along * o.x + up * o.y + toward * o.z
            }
        }
    }
}

fn stroke_frame(a: Vec3, b: Vec3, side: Side) -> (Vec3, Vec3, Vec3) {
    let along = (b - a).try_normalize().unwrap_or(Vec3::X * side.sign());
    let pick = if along.y.abs() > 0.95 {
        Vec3::Z
    } else {
        Vec3::Y
    };
    let up = (pick - along * along.dot(pick)).normalize();
    let mut toward = along.cross(up);
    if toward.x * side.sign() < 0.0 {
        toward = -toward;
    }
    (along, up, toward)
}

/// A keypoint path file: offsets in arm lengths (along, up, side) at evenly spaced times.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeypointFile {
    points: Vec<(f32, f32, f32)>,
}

/// Parses a keypoint path file (`data/paths/figure8.ron` shows the format).
pub(super) fn keypoints_from_ron(text: &str, origin: &str) -> Result<Arc<[Vec3]>, InputError> {
    let file: KeypointFile = from_ron(text, origin)?;
    let bad = |m: &str| InputError::near(origin, text, "points", m.to_string());
    if file.points.len() < 2 || file.points.len() > MAX_KEYPOINTS {
        return Err(bad(&format!(
            "a keypoint path needs 2..={MAX_KEYPOINTS} points"
        )));
    }
    let points: Vec<Vec3> = file
        .points
        .iter()
        .map(|&(x, y, z)| Vec3::new(x, y, z))
        .collect();
    if points
        .iter()
        .any(|p| !p.is_finite() || p.abs().max_element() > MAX_AMPLITUDE)
    {
        return Err(bad(&format!(
            "keypoints must be finite within ±{MAX_AMPLITUDE} arm lengths"
        )));
    }
    Ok(points.into())
}

/// Which lexemes stroke along which path (`data/paths/strokes.ron`); unlisted: a line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StrokePaths {
    forms: HashMap<String, PathForm>,
}

/// A stroke table as written, before [`RonConfig::validate`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrokeFile {
    #[serde(deserialize_with = "crate::diag::unique_keys")]
    strokes: HashMap<String, PathForm>,
}

/// Keypoint files built into the binary, by the name `strokes.ron` gives them.
const BUILTIN_KEYPOINTS: [(&str, &str); 1] =
    [("figure8.ron", include_str!("../../data/paths/figure8.ron"))];

/// The keypoint file `name`: beside the stroke table on disk, else a built-in one.
fn read_keypoints(name: &str, src: &RonSource<'_>) -> Result<(String, String), String> {
    match src.dir {
        Some(dir) => read_text(&dir.join(name)).map_err(|e| e.to_string()),
        None => BUILTIN_KEYPOINTS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(n, t)| (format!("<builtin {n}>"), t.to_string()))
            .ok_or_else(|| format!("no built-in keypoint file `{name}`")),
    }
}

impl RonConfig for StrokePaths {
    type File = StrokeFile;
    const BUILTIN_NAME: &'static str = "strokes.ron";
    const BUILTIN_TEXT: &'static str = include_str!("../../data/paths/strokes.ron");

    /// Checks each form and reads the keypoint files the table names.
    fn validate(file: StrokeFile, src: &RonSource<'_>) -> Result<StrokePaths, InputError> {
        let mut forms = HashMap::new();
        for (lexeme, mut form) in file.strokes {
            let token = format!("\"{lexeme}\"");
            let bad = |m: String| src.near(&token, format!("{lexeme}: {m}"));
            form.check().map_err(bad)?;
            if let PathForm::Keypoints { file, points } = &mut form {
                let (o, t) = read_keypoints(file, src).map_err(bad)?;
                *points = keypoints_from_ron(&t, &o)?;
            }
            forms.insert(lexeme.to_ascii_uppercase(), form);
        }
        Ok(StrokePaths { forms })
    }
}

impl StrokePaths {
    /// The stroke path of a lexeme (case-insensitive); a line when unlisted.
    pub fn get(&self, lexeme: &str) -> PathForm {
        self.forms
            .get(&lexeme.to_ascii_uppercase())
            .cloned()
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sinus is `R·sin(T·π·s + Shift)` to the bit, with or without frequency and phase.
    #[test]
    fn sinus_is_its_formula_to_the_bit() {
        for r in [0.0, -0.0, 0.3, -0.25] {
            for (t, shift) in [
                (0.0, 0.0),
                (0.0, -0.0),
                (1.0, 0.0),
                (2.0, -FRAC_PI_2),
                (0.0, 0.7),
            ] {
                let sinus = Sinus { r, t, shift };
                for s in [0.0, -0.0, 0.125, 0.5, 1.0, f32::NAN] {
                    let want = r * (t * PI * s + shift).sin();
                    assert_eq!(sinus.at(s).to_bits(), want.to_bits(), "{r} {t} {shift} {s}");
                }
            }
        }
    }

    const FORMS: [PathForm; 5] = [
        PathForm::Line,
        PathForm::Arc { amplitude: 0.1 },
        PathForm::Circle { radius: 0.1 },
        PathForm::Wave {
            amplitude: 0.05,
            cycles: 2.0,
        },
        PathForm::Spiral {
            radius: 0.1,
            turns: 2.0,
        },
    ];

    #[test]
    fn every_form_pins_both_ends() {
        let builtin = StrokePaths::builtin();
        let mut forms = FORMS.to_vec();
        forms.push(builtin.get("FIGURE8"));
        assert!(
            matches!(forms.last(), Some(PathForm::Keypoints { points, .. }) if points.len() > 2)
        );
        for f in &forms {
            assert!(f.offset(0.0).length() < 1e-6, "{f:?}");
            assert!(f.offset(1.0).length() < 1e-6, "{f:?}");
        }
    }

    #[test]
    fn forms_have_their_closed_shapes() {
        // Arc: R·sin(π·t) upward; circle: a loop of height 2R at mid-stroke, back on the
        // chord; wave: zero crossings at every half cycle.
        let arc = PathForm::Arc { amplitude: 0.1 };
        assert!((arc.offset(0.5) - Vec3::new(0.0, 0.1, 0.0)).length() < 1e-6);
        assert!((arc.offset(0.25).y - 0.1 * (PI / 4.0).sin()).abs() < 1e-6);
        let circle = PathForm::Circle { radius: 0.1 };
        assert!((circle.offset(0.5).y - 0.2).abs() < 1e-6);
        assert!((circle.offset(0.25) - Vec3::new(0.1, 0.1, 0.0)).length() < 1e-6);
        let wave = PathForm::Wave {
            amplitude: 0.05,
            cycles: 2.0,
        };
        for s in [0.25, 0.5, 0.75] {
            assert!(wave.offset(s).length() < 1e-6, "{s}");
        }
        assert!((wave.offset(0.125).y - 0.05).abs() < 1e-6);
        // Spiral loops grow: the second turn reaches higher than the first.
        let spiral = PathForm::Spiral {
            radius: 0.1,
            turns: 2.0,
        };
        assert!(spiral.offset(0.75).y > spiral.offset(0.25).y);
        // Lengths: a line is its chord, a circle adds its circumference.
        let (a, b) = (Vec3::ZERO, Vec3::new(0.3, 0.0, 0.0));
        assert!((PathForm::Line.length(a, b, Side::Left, 1.0) - 0.3).abs() < 1e-5);
        let loop_len = circle.length(a, b, Side::Left, 1.0);
        assert!(
            loop_len > 0.3 && loop_len < 0.3 + 2.0 * PI * 0.1,
            "{loop_len}"
        );
        // Line has no offset; world offsets turn with the chord.
        let (a, b) = (Vec3::ZERO, Vec3::new(0.0, 0.0, 0.3));
        assert_eq!(
            PathForm::Line.world_offset(0.5, a, b, Side::Left, 0.6),
            Vec3::ZERO
        );
        let o = arc.world_offset(0.5, a, b, Side::Left, 0.6);
        assert!((o - Vec3::new(0.0, 0.06, 0.0)).length() < 1e-6, "{o}");
    }

    #[test]
    fn bad_path_files_are_located() {
        let e = StrokePaths::from_ron_str("(strokes: {\n \"X\": Arc(amplitude: 5.0)})", "s.ron")
            .unwrap_err();
        assert_eq!((e.line, e.origin.as_str()), (2, "s.ron"));
        let e =
            StrokePaths::from_ron_str("(strokes: {\n \"X\": Arc(amp: 0.1)})", "s.ron").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        let e = keypoints_from_ron("(points: [(0, 0, 0),\n (NaN, 0, 0)])", "k.ron").unwrap_err();
        assert!(e.message.contains("finite"), "{e}");
        assert!(keypoints_from_ron("(points: [(0, 0, 0)])", "k.ron").is_err());
        let e = StrokePaths::from_ron_str(
            "(strokes: {\"X\": Keypoints(file: \"missing.ron\")})",
            "s.ron",
        )
        .unwrap_err();
        assert!(
            e.message
                .contains("no built-in keypoint file `missing.ron`"),
            "{e}"
        );
    }

    #[test]
    fn a_loaded_table_reads_its_keypoint_files_beside_it() {
        let dir = std::env::temp_dir().join(format!("gestus-strokes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let table = dir.join("strokes.ron");
        std::fs::write(&table, "(strokes: {\"zig\": Keypoints(file: \"zig.ron\")})").unwrap();
        // Absent beside the table: an error naming the file, not the built-in figure 8.
        let e = StrokePaths::load(&table).unwrap_err();
        assert!(
            e.message.contains("zig.ron") && e.origin.ends_with("strokes.ron"),
            "{e}"
        );
        std::fs::write(
            dir.join("zig.ron"),
            "(points: [(0, 0, 0), (0.5, 0.2, 0), (1, 0, 0)])",
        )
        .unwrap();
        let paths = StrokePaths::load(&table).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            matches!(paths.get("ZIG"), PathForm::Keypoints { points, .. } if points.len() == 3)
        );
    }
}
