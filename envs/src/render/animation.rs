//! Animated GIF encoding.

use std::io::{self, BufWriter, Write};
use std::path::Path;

use super::image::Image;
use super::palette::Palette;

/// Writes `frames` as a looping animated GIF at `path` (created or truncated), `delay_cs`
/// hundredths of a second per frame, with one 256-colour palette shared by all frames.
///
/// Errors (`InvalidInput`) when there are no frames, frames differ in size, or a side
/// exceeds GIF's 65535 pixels.
pub fn write_gif(path: &Path, frames: &[Image], delay_cs: u16) -> io::Result<()> {
    let invalid = |msg: String| io::Error::new(io::ErrorKind::InvalidInput, msg);
    let first = frames
        .first()
        .ok_or_else(|| invalid("no frames to write".into()))?;
    let (width, height) = (first.width, first.height);
    for (k, f) in frames.iter().enumerate() {
        f.check()?;
        if (f.width, f.height) != (width, height) {
            return Err(invalid(format!(
                "frame {k} is {}x{}, frame 0 {width}x{height}",
                f.width, f.height
            )));
        }
    }
    let (w16, h16) = match (u16::try_from(width), u16::try_from(height)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => return Err(invalid(format!("{width}x{height} is too large for a GIF"))),
    };
    let palette = Palette::median_cut(frames);
    let mut file = BufWriter::new(std::fs::File::create(path)?);
    let mut encoder =
        gif::Encoder::new(&mut file, w16, h16, &palette.rgb).map_err(io::Error::other)?;
    encoder
        .set_repeat(gif::Repeat::Infinite)
        .map_err(io::Error::other)?;
    for f in frames {
        let mut frame = gif::Frame::from_indexed_pixels(w16, h16, palette.map(f), None);
        frame.delay = delay_cs;
        encoder.write_frame(&frame).map_err(io::Error::other)?;
    }
    encoder.into_inner().map_err(io::Error::other)?;
    file.flush()
}
