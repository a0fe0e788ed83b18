//! Steps 2 and 3 of the blob detector: the foreground mask (the threshold above the local
//! background) and its 8-connected components.

use super::background::Background;
use super::{BlobDetector, Threshold};

impl BlobDetector {
    /// The foreground mask (1 where a pixel is above the threshold, 0 elsewhere) and the
    /// foreground pixel indices in raster order.
    ///
    /// Each row is scanned in tile-wide chunks: a chunk whose brightest pixel is not above the
    /// lowest threshold the chunk can have (the smallest of the three neighbouring tile
    /// backgrounds, interpolated to this row, plus the contrast) is skipped; only the others
    /// get the exact per-pixel bilinear threshold. Spots are sparse, so almost all are skipped.
    pub(super) fn foreground_mask(
        &self,
        pixels: &[u8],
        width: u32,
        height: u32,
        background: &Background,
    ) -> (Vec<u8>, Vec<u32>) {
        let w = width as usize;
        let tile = self.settings.background_tile_px as usize;
        let mut mask = vec![0u8; pixels.len()];
        let mut seeds = Vec::new();
        let mut column = vec![0f32; background.tiles_u];
        let last = background.tiles_u - 1;
        for v in 0..height as usize {
            let row = &pixels[v * w..(v + 1) * w];
            let contrast = match self.settings.threshold {
                Threshold::Fixed { .. } => 0.0,
                Threshold::Auto {
                    k_sigma,
                    min_contrast_gray,
                } => {
                    background.column_values(v, &mut column);
                    (k_sigma * background.noise_sigma_gray).max(min_contrast_gray) as f32
                }
            };
            for (tu, chunk) in row.chunks(tile).enumerate() {
                let level = match self.settings.threshold {
                    Threshold::Fixed { level_gray } => level_gray,
                    Threshold::Auto { .. } => {
                        let lowest = column[tu.saturating_sub(1)..=(tu + 1).min(last)]
                            .iter()
                            .fold(f32::INFINITY, |a, &b| a.min(b));
                        let bound = (lowest + contrast).floor();
                        if bound >= 255.0 {
                            continue;
                        }
                        bound.max(0.0) as u8
                    }
                };
                let brightest = chunk.iter().fold(0u8, |a, &b| a.max(b));
                if brightest <= level {
                    continue;
                }
                let u0 = tu * tile;
                for (k, &p) in chunk.iter().enumerate() {
                    let u = u0 + k;
                    let above = match self.settings.threshold {
                        Threshold::Fixed { level_gray } => p > level_gray,
                        Threshold::Auto { .. } => {
                            f32::from(p) > background.interpolate_row(&column, u) + contrast
                        }
                    };
                    if above {
                        mask[v * w + u] = 1;
                        seeds.push((v * w + u) as u32);
                    }
                }
            }
        }
        (mask, seeds)
    }
}

/// 8-connected flood fill from `start`: clears the component's pixels in `mask` and lists
/// their indices in `component`.
pub(super) fn flood_fill(
    mask: &mut [u8],
    width: u32,
    height: u32,
    start: u32,
    stack: &mut Vec<u32>,
    component: &mut Vec<u32>,
) {
    component.clear();
    stack.clear();
    mask[start as usize] = 0;
    stack.push(start);
    while let Some(i) = stack.pop() {
        component.push(i);
        let (u, v) = (i % width, i / width);
        let u_lo = u.saturating_sub(1);
        let u_hi = (u + 1).min(width - 1);
        let v_lo = v.saturating_sub(1);
        let v_hi = (v + 1).min(height - 1);
        for nv in v_lo..=v_hi {
            for nu in u_lo..=u_hi {
                let n = nv * width + nu;
                if mask[n as usize] != 0 {
                    mask[n as usize] = 0;
                    stack.push(n);
                }
            }
        }
    }
}
