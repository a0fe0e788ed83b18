//! The frame's way back to the CPU: the resolved colour copied into the readback buffer (rows
//! padded to 256 bytes), mapped once the GPU is done, and its half floats converted by a table
//! of every half float's value, all four channels or the gray one alone ([`Readback`]).

use super::{COLOR_PIXEL_BYTES, Renderer, Targets};
use crate::sim::render::RenderError;

/// Which channels a frame's readback converts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Readback {
    /// All four (RGB for pictures, A the gray).
    Rgba,
    /// A alone (what the sensor reads).
    Gray,
}

impl Readback {
    /// Values per pixel read back.
    pub(super) fn channels(self) -> usize {
        match self {
            Readback::Rgba => 4,
            Readback::Gray => 1,
        }
    }
}

/// Copies the resolved colour of `targets` into their readback buffer, rows padded.
pub(super) fn copy_to_readback(
    encoder: &mut wgpu::CommandEncoder,
    targets: &Targets,
    width_px: u32,
    height_px: u32,
) {
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture: &targets.resolved,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &targets.readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(targets.padded_bytes_per_row),
                rows_per_image: Some(height_px),
            },
        },
        wgpu::Extent3d {
            width: width_px,
            height: height_px,
            depth_or_array_layers: 1,
        },
    );
}

impl Renderer {
    /// Waits for the frame submitted, maps the readback buffer of `targets` and converts the
    /// `readback` channels of its `width_px` x `height_px` pixels, rows unpadded.
    pub(super) fn read_back(
        &self,
        targets: &Targets,
        width_px: u32,
        height_px: u32,
        readback: Readback,
    ) -> Result<(u32, u32, Vec<f32>), RenderError> {
        let slice = targets.readback.slice(..);
        let (sender, receiver) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |result| {
            let _ = sender.send(result);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|err| self.gpu_error("readback wait", err.to_string()))?;
        match receiver.recv() {
            Ok(Ok(())) => {}
            Ok(Err(err)) => return Err(self.gpu_error("readback map", err.to_string())),
            Err(err) => return Err(self.gpu_error("readback map", err.to_string())),
        }
        let row_bytes = (width_px * COLOR_PIXEL_BYTES) as usize;
        let channels = readback.channels();
        let mut values = Vec::with_capacity(channels * width_px as usize * height_px as usize);
        {
            let mapped = slice
                .get_mapped_range()
                .map_err(|err| self.gpu_error("readback view", err.to_string()))?;
            let table = f16_table();
            let half = |b: &[u8]| table[usize::from(u16::from_le_bytes([b[0], b[1]]))];
            for row in mapped.chunks_exact(targets.padded_bytes_per_row as usize) {
                let pixels = row[..row_bytes].chunks_exact(COLOR_PIXEL_BYTES as usize);
                match readback {
                    Readback::Rgba => values.extend(row[..row_bytes].chunks_exact(2).map(half)),
                    // A: the pixel's last half float.
                    Readback::Gray => values.extend(pixels.map(|p| half(&p[6..8]))),
                }
            }
        }
        targets.readback.unmap();
        Ok((width_px, height_px, values))
    }
}

/// Every IEEE half float's value as f32, by its bits ([`f16_to_f32`] tabulated once: the
/// readback converts a frame's values by lookup).
fn f16_table() -> &'static [f32] {
    static TABLE: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| (0..=u16::MAX).map(f16_to_f32).collect())
}

/// An IEEE half float's bits as f32 (normals, subnormals, infinities, NaN).
fn f16_to_f32(bits: u16) -> f32 {
    let sign = if bits & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exponent = i32::from((bits >> 10) & 0x1f);
    let mantissa = f32::from(bits & 0x3ff);
    match exponent {
        0 => sign * mantissa * (2.0f32).powi(-24),
        31 if mantissa == 0.0 => sign * f32::INFINITY,
        31 => f32::NAN,
        _ => sign * (1.0 + mantissa / 1024.0) * (2.0f32).powi(exponent - 15),
    }
}
