//! PNG contact sheet of key postures: one cell per key posture (front and side views),
//! its time stamped above, in reading order, all framed alike so every posture fits.
//! Up to 48 postures; more are sampled evenly (the first and last always kept).

use std::io::{self, Write};

use super::{digits, fill, paper, place, Figure, Ink, View};
use crate::body::Pose;
use crate::body::Skeleton;

/// Size of one view in a cell, pixels.
pub(crate) const VIEW_W: u32 = 90;
/// See [`VIEW_W`].
pub(crate) const VIEW_H: u32 = 130;
/// Height of the time stamp strip above the views.
const STAMP_H: u32 = 16;
const STAMP_PX: f32 = 2.0;
/// Width of a cell: the two views side by side.
pub(crate) const CELL_W: u32 = 2 * VIEW_W;
/// Height of a cell: the views and the time stamp.
pub(crate) const CELL_H: u32 = VIEW_H + STAMP_H;
/// Cells per row, and most cells per sheet.
pub(crate) const COLUMNS: usize = 6;
/// See [`COLUMNS`].
pub(crate) const MAX_CELLS: usize = 48;

/// Which of `n` postures the sheet shows.
pub(crate) fn chosen(n: usize) -> Vec<usize> {
    if n <= MAX_CELLS {
        return (0..n).collect();
    }
    (0..MAX_CELLS)
        .map(|i| (i * (n - 1) + (MAX_CELLS - 1) / 2) / (MAX_CELLS - 1))
        .collect()
}

/// Writes the contact sheet of `keys` (time, posture); an empty list gives the rest pose
/// at 0 s.
pub fn write(out: &mut impl Write, skel: &Skeleton, keys: &[(f32, Pose)]) -> io::Result<()> {
    let rest = [(0.0, Pose::rest(skel))];
    let keys = if keys.is_empty() { &rest[..] } else { keys };
    let cells = chosen(keys.len());
    let columns = cells.len().min(COLUMNS);
    let rows = cells.len().div_ceil(COLUMNS);
    let (w, h) = (columns as u32 * CELL_W, rows as u32 * CELL_H);
    let mut pixmap = paper(w, h);
    let mut figure = Figure::new(skel);
    for &k in &cells {
        let pose = &keys[k].1;
        figure.set_pose(&pose.local, pose.root);
        figure.include_pose();
    }
    let mut panel = paper(VIEW_W, VIEW_H);
    for (i, &k) in cells.iter().enumerate() {
        let (time, pose) = &keys[k];
        let (cx, cy) = ((i % COLUMNS) as u32 * CELL_W, (i / COLUMNS) as u32 * CELL_H);
        figure.set_pose(&pose.local, pose.root);
        for (v, view) in [View::Front, View::Side].into_iter().enumerate() {
            figure.draw(&mut panel, view);
            place(&mut pixmap, &panel, cx + v as u32 * VIEW_W, cy + STAMP_H);
        }
        let (x, y) = (cx as f32, cy as f32);
        digits::draw(
            &mut pixmap,
            &digits::stamp(*time),
            x + 4.0,
            y + 3.0,
            STAMP_PX,
            Ink::Text,
        );
        fill(
            &mut pixmap,
            Ink::Rule,
            x + CELL_W as f32 - 1.0,
            y,
            1.0,
            CELL_H as f32,
        );
        fill(
            &mut pixmap,
            Ink::Rule,
            x,
            y + CELL_H as f32 - 1.0,
            CELL_W as f32,
            1.0,
        );
    }
    let mut encoder = png::Encoder::new(&mut *out, w, h);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(io::Error::other)?;
    writer
        .write_image_data(pixmap.data())
        .map_err(io::Error::other)?;
    writer.finish().map_err(io::Error::other)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chosen_keeps_ends_and_order_without_repeats() {
        assert_eq!(chosen(3), vec![0, 1, 2]);
        for n in [MAX_CELLS + 1, 100, 1000] {
            let c = chosen(n);
            assert_eq!(c.len(), MAX_CELLS);
            assert_eq!((c[0], *c.last().unwrap()), (0, n - 1));
            assert!(c.windows(2).all(|w| w[0] < w[1]), "{c:?}");
        }
    }
}
