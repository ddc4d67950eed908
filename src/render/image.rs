//! [`Image`]: an RGBA8 image read back from the GPU, and its PNG file.
//! May import: render::error, png.

use crate::render::error::RenderError;

/// An RGBA8 image, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Pixels, 4 bytes each.
    pub rgba: Vec<u8>,
}

impl Image {
    /// The pixel at (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }

    /// Writes the image as a PNG file.
    pub fn write_png(&self, path: &std::path::Path) -> Result<(), RenderError> {
        let file = std::fs::File::create(path).map_err(|e| RenderError::Png(format!("{}: {e}", path.display())))?;
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), self.width, self.height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .map_err(|e| RenderError::Png(format!("{}: {e}", path.display())))?;
        writer
            .write_image_data(&self.rgba)
            .map_err(|e| RenderError::Png(format!("{}: {e}", path.display())))
    }
}
