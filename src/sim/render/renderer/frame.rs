//! The frames the renderer reads back: [`Frame`] (linear RGBA, the colour picture and the gray
//! the sensor receives) and [`GrayFrame`] (the gray channel alone), with their 8-bit pictures.

use image::{GrayImage, RgbImage};

/// One rendered frame: linear light in units of full scale (at exposure 1), tightly packed
/// RGBA rows, top row first; RGB is the colour picture (recordings), A what the monochrome
/// camera's sensor receives ([`Sensor::expose`](crate::sim::render::Sensor::expose) reads it
/// out).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub(super) width_px: u32,
    pub(super) height_px: u32,
    pub(super) rgba: Vec<f32>,
}

/// Full scale of a linear value, rounded and clamped to 8 bits (what an Rgba8Unorm target
/// stores).
fn to_8_bits(value: f32) -> u8 {
    (value * 255.0).round().clamp(0.0, 255.0) as u8
}

/// The 8-bit picture of linear gray values (rows top first), each [`to_8_bits`].
fn eight_bit_gray(width_px: u32, height_px: u32, linear: impl Iterator<Item = f32>) -> GrayImage {
    let gray = linear.map(to_8_bits).collect();
    GrayImage::from_raw(width_px, height_px, gray)
        .unwrap_or_else(|| GrayImage::new(width_px, height_px))
}

impl Frame {
    /// Width in pixels.
    pub fn width_px(&self) -> u32 {
        self.width_px
    }

    /// Height in pixels.
    pub fn height_px(&self) -> u32 {
        self.height_px
    }

    /// A frame from linear RGBA values (tests, other renderers); `None` when their count is
    /// not 4 x width x height.
    pub fn from_linear_rgba(width_px: u32, height_px: u32, rgba: Vec<f32>) -> Option<Frame> {
        (rgba.len() == 4 * width_px as usize * height_px as usize).then_some(Frame {
            width_px,
            height_px,
            rgba,
        })
    }

    /// The linear RGBA values (A = gray), rows top to bottom.
    pub fn linear_rgba(&self) -> &[f32] {
        &self.rgba
    }

    /// The linear gray values the sensor receives, rows top to bottom.
    pub fn linear_gray(&self) -> impl Iterator<Item = f32> + '_ {
        self.rgba.chunks_exact(4).map(|p| p[3])
    }

    /// The 8-bit gray picture of an ideal sensor at exposure 1 (clamped at full scale, no
    /// noise: see [`Sensor`](crate::sim::render::Sensor)).
    pub fn gray(&self) -> GrayImage {
        eight_bit_gray(self.width_px, self.height_px, self.linear_gray())
    }

    /// The colour picture, for recordings.
    pub fn rgb(&self) -> RgbImage {
        let rgb = self
            .rgba
            .chunks_exact(4)
            .flat_map(|p| [to_8_bits(p[0]), to_8_bits(p[1]), to_8_bits(p[2])])
            .collect();
        RgbImage::from_raw(self.width_px, self.height_px, rgb)
            .unwrap_or_else(|| RgbImage::new(self.width_px, self.height_px))
    }
}

/// One rendered frame's gray channel alone (the A of [`Frame`], value for value): what a
/// monochrome camera's sensor receives, linear light in units of full scale at exposure 1,
/// rows top first. [`Renderer::render_gray`](super::Renderer::render_gray) reads back and
/// remaps only this channel.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayFrame {
    pub(super) width_px: u32,
    pub(super) height_px: u32,
    pub(super) linear: Vec<f32>,
}

impl GrayFrame {
    /// A gray frame from linear values (tests, other renderers); `None` when their count is
    /// not width x height.
    pub fn from_linear(width_px: u32, height_px: u32, linear: Vec<f32>) -> Option<GrayFrame> {
        (linear.len() == width_px as usize * height_px as usize).then_some(GrayFrame {
            width_px,
            height_px,
            linear,
        })
    }

    /// Width in pixels.
    pub fn width_px(&self) -> u32 {
        self.width_px
    }

    /// Height in pixels.
    pub fn height_px(&self) -> u32 {
        self.height_px
    }

    /// The linear values, rows top to bottom.
    pub fn linear(&self) -> &[f32] {
        &self.linear
    }

    /// The 8-bit picture of an ideal sensor at exposure 1 (as [`Frame::gray`]).
    pub fn gray(&self) -> GrayImage {
        eight_bit_gray(self.width_px, self.height_px, self.linear.iter().copied())
    }
}

impl From<&Frame> for GrayFrame {
    fn from(frame: &Frame) -> Self {
        GrayFrame {
            width_px: frame.width_px,
            height_px: frame.height_px,
            linear: frame.linear_gray().collect(),
        }
    }
}
