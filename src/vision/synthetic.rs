//! Test helper (compiled for tests only): seeded synthetic 8-bit frames with Gaussian laser
//! spots and flat round markers on a flat or shaded background, with Gaussian gray-level noise.
//!
//! Pixel convention as in [`super::blob`]: pixel (i, j) covers [i, i+1) x [j, j+1).

use image::GrayImage;
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// A Gaussian spot: amplitude * exp(-r^2 / (2 sigma^2)) above the background.
#[derive(Debug, Clone, Copy)]
pub struct Spot {
    pub u_px: f64,
    pub v_px: f64,
    pub sigma_px: f64,
    pub amplitude_gray: f64,
}

/// A uniformly bright disk with an antialiased edge (a marker seen face-on).
#[derive(Debug, Clone, Copy)]
pub struct Disk {
    pub u_px: f64,
    pub v_px: f64,
    pub radius_px: f64,
    pub amplitude_gray: f64,
}

/// Background shapes.
#[derive(Debug, Clone, Copy)]
pub enum Shading {
    /// The same gray level everywhere.
    Flat(f64),
    /// A linear ramp across u, a quadratic bowl in v and a vignette: from about 25 to 95.
    Shaded,
}

impl Shading {
    pub fn at(&self, u: f64, v: f64, width: f64, height: f64) -> f64 {
        match *self {
            Shading::Flat(g) => g,
            Shading::Shaded => {
                let x = u / width - 0.5;
                let y = v / height - 0.5;
                let vignette = 1.0 - 0.6 * (x * x + y * y);
                (30.0 + 45.0 * (x + 0.5) + 40.0 * y * y) * vignette + 10.0
            }
        }
    }
}

/// Renders a frame: background + spots + disks + N(0, noise_sigma) noise, rounded and clamped.
pub fn render(
    width: u32,
    height: u32,
    shading: Shading,
    spots: &[Spot],
    disks: &[Disk],
    noise_sigma_gray: f64,
    rng: &mut impl Rng,
) -> GrayImage {
    let (w, h) = (width as usize, height as usize);
    let mut level = vec![0.0f64; w * h];
    for v in 0..h {
        for u in 0..w {
            level[v * w + u] = shading.at(u as f64, v as f64, width as f64, height as f64);
        }
    }
    for s in spots {
        let reach = (5.0 * s.sigma_px).ceil() as i64;
        let (cu, cv) = (s.u_px.round() as i64, s.v_px.round() as i64);
        for v in (cv - reach).max(0)..=(cv + reach).min(h as i64 - 1) {
            for u in (cu - reach).max(0)..=(cu + reach).min(w as i64 - 1) {
                let r2 = (u as f64 + 0.5 - s.u_px).powi(2) + (v as f64 + 0.5 - s.v_px).powi(2);
                level[v as usize * w + u as usize] +=
                    s.amplitude_gray * (-r2 / (2.0 * s.sigma_px * s.sigma_px)).exp();
            }
        }
    }
    for d in disks {
        let reach = d.radius_px.ceil() as i64 + 1;
        let (cu, cv) = (d.u_px.round() as i64, d.v_px.round() as i64);
        for v in (cv - reach).max(0)..=(cv + reach).min(h as i64 - 1) {
            for u in (cu - reach).max(0)..=(cu + reach).min(w as i64 - 1) {
                let r =
                    ((u as f64 + 0.5 - d.u_px).powi(2) + (v as f64 + 0.5 - d.v_px).powi(2)).sqrt();
                let coverage = (d.radius_px - r + 0.5).clamp(0.0, 1.0);
                level[v as usize * w + u as usize] += d.amplitude_gray * coverage;
            }
        }
    }
    let noise = Normal::new(0.0, noise_sigma_gray.max(1e-12)).unwrap();
    let raw: Vec<u8> = level
        .iter()
        .map(|&g| (g + noise.sample(rng)).round().clamp(0.0, 255.0) as u8)
        .collect();
    GrayImage::from_raw(width, height, raw).unwrap()
}

/// Spots of sigma `sigma_px` on a jittered grid of `cols` x `rows` cells over the frame (each
/// at a random subpixel position inside the middle of its cell), amplitudes uniform in
/// `amplitude_gray`.
pub fn grid_spots(
    width: u32,
    height: u32,
    cols: u32,
    rows: u32,
    sigma_px: f64,
    amplitude_gray: std::ops::Range<f64>,
    rng: &mut impl Rng,
) -> Vec<Spot> {
    let cell_u = f64::from(width) / f64::from(cols);
    let cell_v = f64::from(height) / f64::from(rows);
    let mut spots = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            spots.push(Spot {
                u_px: (f64::from(c) + rng.random_range(0.3..0.7)) * cell_u,
                v_px: (f64::from(r) + rng.random_range(0.3..0.7)) * cell_v,
                sigma_px,
                amplitude_gray: rng.random_range(amplitude_gray.clone()),
            });
        }
    }
    spots
}
