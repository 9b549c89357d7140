//! Animated GIF of a recording: front and side views side by side, the time stamped in
//! the corner, looping, framed so every frame's pose fits. Frames are written at up to 25 per second (GIF delays
//! are whole centiseconds and viewers slow down delays under 2 cs).

use std::io::{self, Write};

use super::{digits, fill, indexed, paper, place, Figure, Ink, View, PALETTE};
use crate::body::Skeleton;
use crate::engine::Recording;

/// Size of one view, pixels.
pub(crate) const PANEL_W: u32 = 180;
/// See [`PANEL_W`].
pub(crate) const PANEL_H: u32 = 260;
/// Most GIF frames per second.
pub(crate) const MAX_RATE: f32 = 25.0;
/// Font pixel size of the time stamp.
const STAMP_PX: f32 = 2.0;

/// Every how many recorded frames one GIF frame is written, and its delay (centiseconds).
pub(crate) fn frame_step(fps: f32) -> (usize, u16) {
    let fps = if fps.is_finite() && fps > 0.0 {
        fps
    } else {
        MAX_RATE
    };
    let step = (fps / MAX_RATE).ceil().max(1.0) as usize;
    let delay = (100.0 * step as f32 / fps).round().clamp(2.0, 6000.0) as u16;
    (step, delay)
}

/// Writes `rec` as a looping GIF.
pub fn write(out: &mut impl Write, skel: &Skeleton, rec: &Recording) -> io::Result<()> {
    let (w, h) = (2 * PANEL_W, PANEL_H);
    let palette: Vec<u8> = PALETTE.iter().flatten().copied().collect();
    let mut encoder =
        gif::Encoder::new(&mut *out, w as u16, h as u16, &palette).map_err(io::Error::other)?;
    encoder
        .set_repeat(gif::Repeat::Infinite)
        .map_err(io::Error::other)?;
    let (step, delay) = frame_step(rec.fps());
    let mut figure = Figure::new(skel);
    for f in (0..rec.frames()).step_by(step) {
        figure.set_pose(rec.local_at(f), rec.world_at(f)[0]);
        figure.include_pose();
    }
    let mut pixels = Vec::with_capacity((w * h) as usize);
    let mut pixmap = paper(w, h);
    let mut panel = paper(PANEL_W, PANEL_H);
    for f in (0..rec.frames()).step_by(step) {
        figure.set_pose(rec.local_at(f), rec.world_at(f)[0]);
        for (i, view) in [View::Front, View::Side].into_iter().enumerate() {
            figure.draw(&mut panel, view);
            place(&mut pixmap, &panel, i as u32 * PANEL_W, 0);
        }
        fill(&mut pixmap, Ink::Rule, PANEL_W as f32, 0.0, 1.0, h as f32);
        digits::draw(
            &mut pixmap,
            &digits::stamp(rec.time(f)),
            4.0,
            4.0,
            STAMP_PX,
            Ink::Text,
        );
        indexed(&pixmap, &mut pixels);
        let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, pixels, None);
        frame.delay = delay;
        encoder.write_frame(&frame).map_err(io::Error::other)?;
        pixels = frame.buffer.into_owned();
    }
    encoder.into_inner().map_err(io::Error::other)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_step_keeps_real_time_within_a_centisecond() {
        for fps in [10.0, 24.0, 25.0, 30.0, 50.0, 60.0, 120.0, 1000.0] {
            let (step, delay) = frame_step(fps);
            assert!(
                step as f32 / fps * MAX_RATE >= 0.999,
                "{fps}: too many frames"
            );
            let real = 100.0 * step as f32 / fps;
            assert!(
                (real - delay as f32).abs() <= 0.5,
                "{fps}: {real} cs vs {delay}"
            );
            assert!(delay >= 2);
        }
        assert_eq!(frame_step(f32::NAN), (1, 4));
    }
}
