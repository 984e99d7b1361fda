//! Rendered images and their PNG encoding.

use std::io::{self, BufWriter, Write};
use std::path::Path;

/// An 8-bit RGB image, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width (pixels).
    pub width: u32,
    /// Height (pixels).
    pub height: u32,
    /// `width * height` pixels as `[r, g, b]` triples, row-major from the top-left.
    pub rgb: Vec<u8>,
}

impl Image {
    /// The `[r, g, b]` of pixel `(x, y)` (x right, y down from the top-left).
    ///
    /// # Panics
    /// If `(x, y)` lies outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}x{}",
            self.width,
            self.height
        );
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// An `InvalidInput` error unless `rgb` holds exactly `width * height` pixels.
    pub(crate) fn check(&self) -> io::Result<()> {
        if self.rgb.len() as u64 == 3 * u64::from(self.width) * u64::from(self.height) {
            Ok(())
        } else {
            Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "{}x{} image holds {} bytes, not 3 per pixel",
                    self.width,
                    self.height,
                    self.rgb.len()
                ),
            ))
        }
    }
}

/// Writes `image` as an 8-bit RGB PNG at `path` (created or truncated).
pub fn write_png(path: &Path, image: &Image) -> io::Result<()> {
    image.check()?;
    let mut file = BufWriter::new(std::fs::File::create(path)?);
    let mut encoder = png::Encoder::new(&mut file, image.width, image.height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(io::Error::other)?;
    writer
        .write_image_data(&image.rgb)
        .map_err(io::Error::other)?;
    writer.finish().map_err(io::Error::other)?;
    file.flush()
}
