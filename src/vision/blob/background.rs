//! Step 1 of the blob detector: the tiled background model (tile medians, interpolated
//! bilinearly between tile centres) and the frame's noise sigma.

/// The tiled background model: tile medians, interpolated bilinearly between tile centres.
#[derive(Debug, Clone)]
pub(super) struct Background {
    pub(super) tiles_u: usize,
    /// Median gray level per tile, row-major.
    median_gray: Vec<f32>,
    /// Per column: the tile column at or left of it and the weight of the next one.
    u_interp: Vec<(u32, f32)>,
    /// Per row: the tile row at or above it and the weight of the next one.
    v_interp: Vec<(u32, f32)>,
    pub(super) noise_sigma_gray: f64,
}

impl Background {
    pub(super) fn estimate(pixels: &[u8], width: u32, height: u32, tile_px: u32) -> Self {
        let (w, h, t) = (width as usize, height as usize, tile_px as usize);
        let tiles_u = w.div_ceil(t);
        let tiles_v = h.div_ceil(t);
        let mut histograms = vec![0u32; tiles_u * tiles_v * 256];
        for v in 0..h {
            let tile_row = (v / t) * tiles_u;
            let row = &pixels[v * w..(v + 1) * w];
            for (tu, chunk) in row.chunks(t).enumerate() {
                let hist = &mut histograms[(tile_row + tu) * 256..(tile_row + tu + 1) * 256];
                for &p in chunk {
                    hist[p as usize] += 1;
                }
            }
        }
        let mut median_gray = Vec::with_capacity(tiles_u * tiles_v);
        let mut sigmas = Vec::with_capacity(tiles_u * tiles_v);
        for hist in histograms.chunks(256) {
            let n: u32 = hist.iter().sum();
            median_gray.push(histogram_quantile(hist, n, 0.5) as f32);
            let iqr = histogram_quantile(hist, n, 0.75) - histogram_quantile(hist, n, 0.25);
            sigmas.push(iqr / 1.349);
        }
        sigmas.sort_by(f64::total_cmp);
        let noise_sigma_gray = sigmas[sigmas.len() / 2];
        Self {
            tiles_u,
            median_gray,
            u_interp: interpolation_table(w, t),
            v_interp: interpolation_table(h, t),
            noise_sigma_gray,
        }
    }

    /// Background at pixel (u, v), gray levels.
    pub(super) fn at(&self, u: usize, v: usize) -> f64 {
        let (tu, fu) = self.u_interp[u];
        let (tv, fv) = self.v_interp[v];
        let (tu, tv) = (tu as usize, tv as usize);
        let tu1 = (tu + 1).min(self.tiles_u - 1);
        let tiles_v = self.median_gray.len() / self.tiles_u;
        let tv1 = (tv + 1).min(tiles_v - 1);
        let m = |a: usize, b: usize| f64::from(self.median_gray[b * self.tiles_u + a]);
        let (fu, fv) = (f64::from(fu), f64::from(fv));
        let top = m(tu, tv) * (1.0 - fu) + m(tu1, tv) * fu;
        let bottom = m(tu, tv1) * (1.0 - fu) + m(tu1, tv1) * fu;
        top * (1.0 - fv) + bottom * fv
    }

    /// The tile backgrounds interpolated to row v, one per tile column, into `column`.
    pub(super) fn column_values(&self, v: usize, column: &mut [f32]) {
        let (tv, fv) = self.v_interp[v];
        let tv = tv as usize;
        let tiles_v = self.median_gray.len() / self.tiles_u;
        let tv1 = (tv + 1).min(tiles_v - 1);
        let top = &self.median_gray[tv * self.tiles_u..(tv + 1) * self.tiles_u];
        let bottom = &self.median_gray[tv1 * self.tiles_u..(tv1 + 1) * self.tiles_u];
        for ((c, &a), &b) in column.iter_mut().zip(top).zip(bottom) {
            *c = a * (1.0 - fv) + b * fv;
        }
    }

    /// Background at column u of the row whose [`Self::column_values`] are `column`.
    pub(super) fn interpolate_row(&self, column: &[f32], u: usize) -> f32 {
        let (tu, fu) = self.u_interp[u];
        let tu = tu as usize;
        let right = column[(tu + 1).min(self.tiles_u - 1)];
        column[tu] * (1.0 - fu) + right * fu
    }

    pub(super) fn median_of_tiles(&self) -> f64 {
        let mut m = self.median_gray.clone();
        m.sort_by(f32::total_cmp);
        f64::from(m[m.len() / 2])
    }
}

/// Quantile q of a 256-bin histogram of n samples, each bin spread uniformly over
/// [value - 0.5, value + 0.5].
fn histogram_quantile(hist: &[u32], n: u32, q: f64) -> f64 {
    let target = q * f64::from(n);
    let mut below = 0.0;
    for (value, &count) in hist.iter().enumerate() {
        let count = f64::from(count);
        if count > 0.0 && below + count >= target {
            return value as f64 - 0.5 + (target - below) / count;
        }
        below += count;
    }
    255.0
}

/// For each of `len` pixels along one axis cut into tiles of `tile` pixels: the tile whose
/// centre is at or before the pixel and the interpolation weight of the next tile (clamped to
/// the first and last centres).
fn interpolation_table(len: usize, tile: usize) -> Vec<(u32, f32)> {
    let tiles = len.div_ceil(tile);
    let centres: Vec<f64> = (0..tiles)
        .map(|k| 0.5 * (k * tile + ((k + 1) * tile).min(len) - 1) as f64)
        .collect();
    let last = tiles - 1;
    let mut table = Vec::with_capacity(len);
    let mut k = 0;
    for x in 0..len {
        let xf = x as f64;
        if xf <= centres[0] {
            table.push((0, 0.0));
        } else if xf >= centres[last] {
            table.push((last as u32, 0.0));
        } else {
            while centres[k + 1] <= xf {
                k += 1;
            }
            let fraction = (xf - centres[k]) / (centres[k + 1] - centres[k]);
            table.push((k as u32, fraction as f32));
        }
    }
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn background_interpolation_is_exact_on_a_linear_ramp() {
        // Tile medians of a ramp lie on the ramp; bilinear interpolation reproduces it inside
        // the hull of the tile centres (independent check: the ramp's formula).
        let (w, h) = (100u32, 70u32);
        let raw: Vec<u8> = (0..h)
            .flat_map(|v| (0..w).map(move |u| (20 + u + v) as u8))
            .collect();
        let bg = Background::estimate(&raw, w, h, 16);
        for (u, v) in [(8, 8), (20, 30), (50, 40), (83, 55)] {
            let expect = f64::from(20 + u + v);
            assert!(
                (bg.at(u as usize, v as usize) - expect).abs() < 0.6,
                "({u},{v})"
            );
        }
        let mut column = vec![0f32; bg.tiles_u];
        bg.column_values(30, &mut column);
        for u in [10usize, 40, 77] {
            assert!((f64::from(bg.interpolate_row(&column, u)) - bg.at(u, 30)).abs() < 1e-4);
        }
    }
}
