//! The image observation: `height × width × 3` RGB values in `[0, 1]`, row
//! major (HWC), the layout the image observations of the environments use
//! (docs/design.md §3 "Observations"), and its PNG encoding (8-bit sRGB-tagged RGB via
//! the `png` crate).

use super::RenderError;
use std::io::{BufWriter, Cursor, Write};
use std::path::Path;

/// An RGB image with `f32` channels in `[0, 1]`, stored HWC row-major:
/// the value of channel `c` of pixel (`x`, `y`) is `data[(y * width + x) * 3 + c]`,
/// with `y = 0` the top row.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl Image {
    /// A black image of `width × height` pixels.
    pub fn new(width: usize, height: usize) -> Image {
        Image { width, height, data: vec![0.0; width * height * 3] }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The channel values, HWC row-major (`height * width * 3` of them).
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The channel values, mutable.
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The RGB value of pixel (`x`, `y`); `y = 0` is the top row.
    ///
    /// # Panics
    /// When the pixel lies outside the image.
    pub fn pixel(&self, x: usize, y: usize) -> [f32; 3] {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside a {}×{} image", self.width, self.height);
        let i = (y * self.width + x) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Make the image `width × height`, reusing its buffer (allocates only when it grows).
    pub(crate) fn resize(&mut self, width: usize, height: usize) {
        if self.width != width || self.height != height {
            self.width = width;
            self.height = height;
            self.data.resize(width * height * 3, 0.0);
        }
    }

    /// 8-bit RGB bytes (each channel clamped to `[0, 1]` and rounded to the nearest of 0..=255).
    pub fn to_rgb8(&self) -> Vec<u8> {
        self.data.iter().map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect()
    }

    /// An image from 8-bit RGB bytes (`width * height * 3` of them).
    pub fn from_rgb8(width: usize, height: usize, bytes: &[u8]) -> Result<Image, RenderError> {
        if bytes.len() != width * height * 3 {
            return Err(RenderError::Pixels { expected: width * height * 3, got: bytes.len() });
        }
        Ok(Image { width, height, data: bytes.iter().map(|&b| f32::from(b) / 255.0).collect() })
    }

    /// Encode as an 8-bit RGB PNG into `w`.
    pub fn write_png_to(&self, w: impl Write) -> Result<(), RenderError> {
        let (width, height) = (dim_u32(self.width)?, dim_u32(self.height)?);
        let mut enc = png::Encoder::new(w, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| RenderError::PngEncode(e.to_string()))?;
        writer.write_image_data(&self.to_rgb8()).map_err(|e| RenderError::PngEncode(e.to_string()))?;
        writer.finish().map_err(|e| RenderError::PngEncode(e.to_string()))
    }

    /// Write an 8-bit RGB PNG file.
    pub fn write_png(&self, path: &Path) -> Result<(), RenderError> {
        let io = |e: std::io::Error| RenderError::Io {
            path: path.display().to_string(),
            message: format!("cannot write: {e}"),
        };
        let mut w = BufWriter::new(std::fs::File::create(path).map_err(io)?);
        self.write_png_to(&mut w)?;
        w.flush().map_err(io)
    }

    /// Decode a PNG (any bit depth and colour type; alpha is dropped, grey is
    /// spread over the three channels).
    pub fn read_png_bytes(bytes: &[u8]) -> Result<Image, RenderError> {
        let mut dec = png::Decoder::new(Cursor::new(bytes));
        dec.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = dec.read_info().map_err(|e| RenderError::PngDecode(e.to_string()))?;
        let size = reader.output_buffer_size().ok_or_else(|| RenderError::PngDecode("image too large".into()))?;
        let mut buf = vec![0u8; size];
        let info = reader.next_frame(&mut buf).map_err(|e| RenderError::PngDecode(e.to_string()))?;
        let (width, height) = (info.width as usize, info.height as usize);
        let channels = info.color_type.samples();
        let bytes = &buf[..info.buffer_size()];
        let mut rgb = Vec::with_capacity(width * height * 3);
        for row in bytes.chunks_exact(info.line_size) {
            for px in row[..width * channels].chunks_exact(channels) {
                match channels {
                    1 | 2 => rgb.extend_from_slice(&[px[0]; 3]),
                    _ => rgb.extend_from_slice(&px[..3]),
                }
            }
        }
        Image::from_rgb8(width, height, &rgb)
    }

    /// Read a PNG file.
    pub fn read_png(path: &Path) -> Result<Image, RenderError> {
        let bytes = std::fs::read(path)
            .map_err(|e| RenderError::Io { path: path.display().to_string(), message: format!("cannot read: {e}") })?;
        Image::read_png_bytes(&bytes).map_err(|e| match e {
            RenderError::PngDecode(m) => RenderError::PngDecode(format!("{}: {m}", path.display())),
            e => e,
        })
    }
}

fn dim_u32(n: usize) -> Result<u32, RenderError> {
    u32::try_from(n).map_err(|_| RenderError::PngEncode(format!("dimension {n} does not fit a PNG")))
}
