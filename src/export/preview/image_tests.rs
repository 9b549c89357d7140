//! Previews decode, have the promised layout, and show motion: GIF frames change where
//! the figure is (both views), the contact sheet has one stamped cell per key posture,
//! both hands of a wide gesture stay in view.

use super::{gif as gif_preview, sheet, Figure, View, PALETTE};
use crate::bml;
use crate::realize::{realize, Assets, Realization};

const WAVE: &str = r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="b1">
  <gesture id="g1" lexeme="WAVE" mode="RIGHT_HAND" start="0"/>
  <head id="h1" lexeme="NOD" start="0.2"/>
</bml>"#;

fn wave() -> (Assets, Realization) {
    let assets = Assets::builtin();
    let r = realize(&bml::parse(WAVE, "wave").unwrap(), &assets, 25.0).unwrap();
    (assets, r)
}

/// Decoded GIF frames as palette indices.
fn gif_frames(bytes: &[u8]) -> (u16, u16, Vec<Vec<u8>>, Vec<u16>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut d = options.read_info(bytes).expect("a GIF");
    let (w, h) = (d.width(), d.height());
    let mut frames = Vec::new();
    let mut delays = Vec::new();
    while let Some(f) = d.read_next_frame().expect("frame decodes") {
        assert_eq!((f.width, f.height), (w, h), "full frames");
        frames.push(f.buffer.to_vec());
        delays.push(f.delay);
    }
    (w, h, frames, delays)
}

/// Whether two frames differ inside the rectangle `x0..x1` × `y0..y1`.
fn differ(
    a: &[u8],
    b: &[u8],
    w: usize,
    (x0, x1): (usize, usize),
    (y0, y1): (usize, usize),
) -> bool {
    (y0..y1).any(|y| (x0..x1).any(|x| a[y * w + x] != b[y * w + x]))
}

#[test]
fn gif_shows_both_views_moving_at_the_recording_rate() {
    let (assets, r) = wave();
    let mut bytes = Vec::new();
    gif_preview::write(&mut bytes, &assets.skeleton, &r.recording).unwrap();
    let (w, h, frames, delays) = gif_frames(&bytes);
    let (pw, ph) = (gif_preview::PANEL_W as usize, gif_preview::PANEL_H as usize);
    assert_eq!((w as usize, h as usize), (2 * pw, ph));
    let (step, delay) = gif_preview::frame_step(r.recording.fps());
    assert_eq!(frames.len(), r.recording.frames().div_ceil(step));
    assert!(delays.iter().all(|&d| d == delay));
    assert!(frames.len() > 10, "{} frames", frames.len());
    for f in &frames {
        assert!(f.iter().all(|&i| (i as usize) < PALETTE.len()));
        assert!(f.iter().any(|&i| i != 0), "a blank frame");
    }
    // Below the time stamp, each view changes between frames.
    let below_stamp = (24, ph);
    let mid = frames.len() / 2;
    for (name, cols) in [("front", (0, pw)), ("side", (pw, 2 * pw))] {
        assert!(
            differ(&frames[0], &frames[mid], w as usize, cols, below_stamp),
            "{name} view does not move"
        );
    }
    let moving = frames
        .windows(2)
        .filter(|p| differ(&p[0], &p[1], w as usize, (0, 2 * pw), below_stamp))
        .count();
    assert!(
        moving * 2 > frames.len(),
        "only {moving} of {} frames move",
        frames.len()
    );
}

#[test]
fn contact_sheet_has_one_stamped_cell_per_key_posture() {
    let (assets, r) = wave();
    let keys = &r.postures.keys;
    assert!(keys.len() >= 3, "{} keys", keys.len());
    let mut bytes = Vec::new();
    sheet::write(&mut bytes, &assets.skeleton, keys).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).expect("decodes");
    assert_eq!(info.color_type, png::ColorType::Rgba);
    let cells = keys.len().min(sheet::MAX_CELLS);
    let cols = cells.min(sheet::COLUMNS);
    let rows = cells.div_ceil(sheet::COLUMNS);
    let (cw, ch) = (sheet::CELL_W as usize, sheet::CELL_H as usize);
    assert_eq!(
        (info.width as usize, info.height as usize),
        (cols * cw, rows * ch)
    );
    let w = info.width as usize;
    let px = |x: usize, y: usize| {
        [
            buf[4 * (y * w + x)],
            buf[4 * (y * w + x) + 1],
            buf[4 * (y * w + x) + 2],
        ]
    };
    let text = PALETTE[5];
    let mut figures = Vec::new();
    for c in 0..cells {
        let (x0, y0) = ((c % sheet::COLUMNS) * cw, (c / sheet::COLUMNS) * ch);
        let stamp_ink = (y0..y0 + 14).flat_map(|y| (x0..x0 + 60).map(move |x| (x, y)));
        assert!(
            stamp_ink.clone().any(|(x, y)| px(x, y) == text),
            "cell {c} has no time stamp"
        );
        let figure: Vec<[u8; 3]> = (y0 + 16..y0 + ch - 2)
            .flat_map(|y| (x0..x0 + cw - 2).map(move |x| (x, y)))
            .map(|(x, y)| px(x, y))
            .collect();
        assert!(figure.iter().any(|p| *p == PALETTE[3]) && figure.iter().any(|p| *p == PALETTE[4]));
        figures.push(figure);
    }
    let distinct = figures.iter().filter(|f| **f != figures[0]).count();
    assert!(distinct >= 2, "the key postures look alike");
}

/// Both hands as far out as the lexicon goes (BIG at full spatial extent).
const WIDE: &str = r#"<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" xmlns:gx="urn:gestus:expressivity" id="b1">
  <gesture id="g1" lexeme="BIG" start="0" gx:spc="1"/>
</bml>"#;

/// Whether the 3×3 pixels around `(x, y)` of a `w`-wide indexed picture hold any of
/// the figure's inks (limbs, trunk).
fn inked(pixels: &[u8], w: usize, h: usize, (x, y): (f32, f32)) -> bool {
    let (x, y) = (x.floor() as i64, y.floor() as i64);
    (-1..=1).any(|dy| {
        (-1..=1).any(|dx| {
            let (px, py) = (x + dx, y + dy);
            (0..w as i64).contains(&px)
                && (0..h as i64).contains(&py)
                && [2, 3, 4].contains(&pixels[py as usize * w + px as usize])
        })
    })
}

/// The built-in assets on a body whose arms are `scale` times as long: the gesture space
/// (in arm lengths) grows with them, the rest framing (by stature) does not.
fn long_armed(scale: f32) -> Assets {
    let mut assets = Assets::builtin();
    let skel = &assets.skeleton;
    let mut offsets = skel.offsets().to_vec();
    for side in ["l_", "r_"] {
        for joint in ["elbow", "wrist"] {
            offsets[skel.joint(&format!("{side}{joint}")).unwrap()] *= scale;
        }
    }
    assets.skeleton = std::sync::Arc::new(skel.with_offsets(offsets).unwrap());
    assets
}

#[test]
fn previews_keep_both_hands_of_a_wide_gesture_in_view() {
    // The body's extent keeps a person's hands within the rest framing; long arms
    // reach past it, the case that needs fitting.
    let assets = long_armed(1.6);
    let skel = &assets.skeleton;
    let r = realize(&bml::parse(WIDE, "wide").unwrap(), &assets, 25.0).unwrap();
    let rec = &r.recording;
    let wrists = [
        skel.joint("l_wrist").unwrap(),
        skel.joint("r_wrist").unwrap(),
    ];
    let (pw, ph) = (gif_preview::PANEL_W as f32, gif_preview::PANEL_H as f32);
    let inside = |(x, y): (f32, f32), w: f32, h: f32| x >= 0.0 && x < w && y >= 0.0 && y < h;

    // The rest framing would crop this gesture: it is the case that needs fitting.
    let mut rest_framed = Figure::new(skel);
    let cropped = (0..rec.frames()).any(|f| {
        rest_framed.set_pose(rec.local_at(f), rec.world_at(f)[0]);
        wrists.iter().any(|&j| {
            let p = rest_framed.pos[j];
            [View::Front, View::Side]
                .iter()
                .any(|&v| !inside(rest_framed.project(p, v, pw, ph), pw, ph))
        })
    });
    assert!(
        cropped,
        "the gesture fits the rest framing: not a test of fitting"
    );

    let mut bytes = Vec::new();
    gif_preview::write(&mut bytes, skel, rec).unwrap();
    let (w, h, frames, _) = gif_frames(&bytes);
    let (step, _) = gif_preview::frame_step(rec.fps());
    let mut figure = Figure::new(skel);
    for f in (0..rec.frames()).step_by(step) {
        figure.set_pose(rec.local_at(f), rec.world_at(f)[0]);
        figure.include_pose();
    }
    for (g, f) in (0..rec.frames()).step_by(step).enumerate() {
        figure.set_pose(rec.local_at(f), rec.world_at(f)[0]);
        for (k, view) in [View::Front, View::Side].into_iter().enumerate() {
            for &j in &wrists {
                let (x, y) = figure.project(figure.pos[j], view, pw, ph);
                assert!(
                    inside((x, y), pw, ph),
                    "frame {f}: {} at {x},{y}",
                    skel.names()[j]
                );
                let at = (x + k as f32 * pw, y);
                assert!(
                    inked(&frames[g], w as usize, h as usize, at),
                    "frame {f}: no ink at {} ({at:?})",
                    skel.names()[j]
                );
            }
        }
    }

    // The contact sheet frames its key postures alike.
    let keys = &r.postures.keys;
    let mut bytes = Vec::new();
    sheet::write(&mut bytes, skel, keys).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let (sw, sh) = (info.width as usize, info.height as usize);
    let indexed: Vec<u8> = buf
        .chunks(4)
        .map(|p| PALETTE.iter().position(|c| c[..] == p[..3]).unwrap_or(0) as u8)
        .collect();
    let cells = sheet::chosen(keys.len());
    let mut figure = Figure::new(skel);
    for &k in &cells {
        figure.set_pose(&keys[k].1.local, keys[k].1.root);
        figure.include_pose();
    }
    let (vw, vh) = (sheet::VIEW_W as f32, sheet::VIEW_H as f32);
    for (c, &k) in cells.iter().enumerate() {
        figure.set_pose(&keys[k].1.local, keys[k].1.root);
        let (cx, cy) = (
            (c % sheet::COLUMNS) * sheet::CELL_W as usize,
            (c / sheet::COLUMNS) * sheet::CELL_H as usize,
        );
        for (v, view) in [View::Front, View::Side].into_iter().enumerate() {
            for &j in &wrists {
                let (x, y) = figure.project(figure.pos[j], view, vw, vh);
                assert!(
                    inside((x, y), vw, vh),
                    "key {k}: {} at {x},{y}",
                    skel.names()[j]
                );
                let at = (
                    cx as f32 + v as f32 * vw + x,
                    (cy + sheet::CELL_H as usize) as f32 - vh + y,
                );
                assert!(
                    inked(&indexed, sw, sh, at),
                    "key {k}: no ink at {} ({at:?})",
                    skel.names()[j]
                );
            }
        }
    }
}
