//! The twin's image sensor: what turns the irradiance the lens forms into 8-bit gray levels.
//!
//! The renderer's frame is linear light in units of full scale at exposure 1 (a white,
//! lamp-facing surface reads about 0.9). The sensor, pixel by pixel:
//! 1. multiplies by the exposure (integration time x gain, relative to the scene's nominal);
//! 2. blooms: the charge above a full well spills into the neighbours, a share
//!    `bloom_fraction` of the excess spread over a Gaussian of `bloom_sigma_px` (charge that
//!    the anti-blooming drain does not catch, and the lens's veiling glare around bright
//!    points); the halo grows with the exposure, since the excess does;
//! 3. adds noise: shot noise of the collected electrons (variance in gray levels = level / K,
//!    K = full_well_e / 255 electrons per level) and read noise (`read_noise_gray`), one
//!    Gaussian draw per pixel from a seeded ChaCha8 stream;
//! 4. saturates at 255 and rounds.
//!
//! [`Sensor::IDEAL`] is today's camera: no exposure change, no blooming, no shot noise, the
//! read noise added to the rounded frame ([`super::add_sensor_noise`]).

pub use crate::optics::Sensor;

use super::RenderError;
use super::noise::{add_drawn_noise, standard_normals};
use super::renderer::{Frame, GrayFrame};
use image::GrayImage;

impl Sensor {
    /// The 8-bit gray frame this sensor reads from `frame`, noise drawn from `seed`.
    pub fn expose(&self, frame: &Frame, seed: u64) -> Result<GrayImage, RenderError> {
        self.expose_gray(&GrayFrame::from(frame), seed)
    }

    /// [`Self::expose`] of a frame's gray channel alone ([`super::Renderer::render_gray`]).
    pub fn expose_gray(&self, frame: &GrayFrame, seed: u64) -> Result<GrayImage, RenderError> {
        let pixels = frame.linear().len();
        let draws = if self.draws_noise() {
            standard_normals(seed, pixels)
        } else {
            Vec::new()
        };
        self.expose_gray_drawn(frame, &draws)
    }

    /// Whether exposing a frame draws noise (one standard normal per pixel, in order).
    pub fn draws_noise(&self) -> bool {
        !self.is_ideal() || self.read_noise_gray > 0.0
    }

    /// [`Self::expose_gray`] with the noise drawn beforehand: `draws` is
    /// [`standard_normals`]`(seed, pixels)` when [`Self::draws_noise`], else may be empty.
    pub fn expose_gray_drawn(
        &self,
        frame: &GrayFrame,
        draws: &[f64],
    ) -> Result<GrayImage, RenderError> {
        self.validate()?;
        let (width, height) = (frame.width_px(), frame.height_px());
        if self.draws_noise() && draws.len() != frame.linear().len() {
            return Err(RenderError::InvalidSensor {
                field: "noise draws",
                value: format!("{} for {width} x {height} pixels", draws.len()),
                accepted: "one draw per pixel",
            });
        }
        if self.is_ideal() {
            let mut gray = frame.gray();
            add_drawn_noise(&mut gray, self.read_noise_gray, draws)?;
            return Ok(gray);
        }
        let exposure = self.exposure as f32;
        let mut signal: Vec<f32> = frame.linear().iter().map(|&v| v * exposure).collect();
        if self.bloom_fraction > 0.0 {
            bloom(
                &mut signal,
                width as usize,
                height as usize,
                self.bloom_fraction as f32,
                self.bloom_sigma_px,
            );
        }
        let electrons_per_level = self.full_well_e / 255.0;
        let read_variance = self.read_noise_gray * self.read_noise_gray;
        let levels = signal
            .iter()
            .zip(draws)
            .map(|(&s, &z)| {
                let mean = 255.0 * f64::from(s.max(0.0));
                let shot_variance = if electrons_per_level > 0.0 {
                    mean.min(255.0) / electrons_per_level
                } else {
                    0.0
                };
                gray_level(mean + (shot_variance + read_variance).sqrt() * z)
            })
            .collect();
        GrayImage::from_raw(width, height, levels).ok_or(RenderError::InvalidSensor {
            field: "frame",
            value: format!("{width} x {height}"),
            accepted: "a frame whose size matches its pixels",
        })
    }
}

/// `level` rounded half away from zero and clamped to 0..=255: `level.round().clamp(0.0,
/// 255.0) as u8` to the bit (NaN reads 0), without the library call `round` is on a CPU
/// without SSE4.1.
pub(super) fn gray_level(level: f64) -> u8 {
    if level.is_nan() || level < 0.5 {
        0
    } else if level >= 254.5 {
        255
    } else {
        // Positive, so the cast truncates to the floor; x + 0.5 may round up to the next
        // integer just below a half (0.5 - 2^-54 + 0.5 = 1.0): that one is taken back.
        let up = (level + 0.5) as u8;
        if f64::from(up) - level > 0.5 {
            up - 1
        } else {
            up
        }
    }
}

/// Adds the spill of the charge above a full well (1.0): `fraction` of the excess, spread by
/// a Gaussian of `sigma_px` (separable, truncated at 3 sigma, normalized); the well itself
/// keeps reading full.
fn bloom(signal: &mut [f32], width: usize, height: usize, fraction: f32, sigma_px: f64) {
    let excess: Vec<f32> = signal.iter().map(|&s| (s - 1.0).max(0.0)).collect();
    if excess.iter().all(|&e| e == 0.0) {
        return;
    }
    let reach = (3.0 * sigma_px).ceil() as usize;
    let mut kernel: Vec<f32> = (0..=2 * reach)
        .map(|k| {
            let d = k as f64 - reach as f64;
            (-(d * d) / (2.0 * sigma_px * sigma_px)).exp() as f32
        })
        .collect();
    let total: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= total);
    // Along the rows (neighbours 1 apart, rows `width` apart), then along the columns.
    let along_rows = blur_lines(&excess, &kernel, height, width, width, 1);
    let spread = blur_lines(&along_rows, &kernel, width, height, 1, width);
    for (s, e) in signal.iter_mut().zip(spread) {
        *s += fraction * e;
    }
}

/// `input` blurred by `kernel` (odd length, centred) along `lines` lines of `length` values,
/// line k starting at `k * line_step` with its values `step` apart; lines of zeros skipped.
fn blur_lines(
    input: &[f32],
    kernel: &[f32],
    lines: usize,
    length: usize,
    line_step: usize,
    step: usize,
) -> Vec<f32> {
    let reach = kernel.len() / 2;
    let mut out = vec![0.0f32; input.len()];
    for line in 0..lines {
        let at = |i: usize| line * line_step + i * step;
        if (0..length).all(|i| input[at(i)] == 0.0) {
            continue;
        }
        for i in 0..length {
            let value = input[at(i)];
            if value == 0.0 {
                continue;
            }
            for (k, weight) in kernel.iter().enumerate() {
                if let Some(target) = (i + k).checked_sub(reach).filter(|t| *t < length) {
                    out[at(target)] += value * weight;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn frame(width: u32, height: u32, value: impl Fn(u32, u32) -> f32) -> Frame {
        let mut rgba = Vec::new();
        for y in 0..height {
            for x in 0..width {
                let v = value(x, y);
                rgba.extend_from_slice(&[v, v, v, v]);
            }
        }
        Frame::from_linear_rgba(width, height, rgba).unwrap()
    }

    fn realistic() -> Sensor {
        Sensor {
            exposure: 1.0,
            full_well_e: 10_000.0,
            read_noise_gray: 0.5,
            bloom_fraction: 0.2,
            bloom_sigma_px: 2.0,
        }
    }

    #[test]
    fn gray_levels_round_as_the_library_does() {
        let reference = |x: f64| x.round().clamp(0.0, 255.0) as u8;
        let mut values = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 0.0, 1e300];
        for k in -2..=258 {
            let half = f64::from(k) + 0.5;
            for x in [f64::from(k), half] {
                values.extend([x, x.next_up(), x.next_down()]);
                values.extend([x.next_up().next_up(), x.next_down().next_down()]);
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        values.extend((0..200_000).map(|_| rand::Rng::random_range(&mut rng, -10.0..270.0)));
        for x in values {
            assert_eq!(gray_level(x), reference(x), "level {x:e}");
        }
    }

    #[test]
    fn shot_noise_grows_with_the_level_as_the_electrons_say() {
        // K = 10000 / 255 = 39.2 e- per level: at level 200 the shot noise is sqrt(200 / K)
        // = 2.26 levels, at level 20 it is 0.71 (read noise 0.5 beside both).
        let sensor = Sensor {
            bloom_fraction: 0.0,
            ..realistic()
        };
        for (level, expected) in [(200.0f64, 2.258f64), (20.0, 0.714)] {
            let picture = frame(300, 300, |_, _| (level / 255.0) as f32);
            let gray = sensor.expose(&picture, 9).unwrap();
            let n = gray.len() as f64;
            let mean = gray.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
            let sd = (gray
                .iter()
                .map(|&v| (f64::from(v) - mean).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            // Rounding adds 1/12 to the variance.
            let predicted = (expected * expected + 0.25 + 1.0 / 12.0).sqrt();
            assert!((mean - level).abs() < 0.05, "mean {mean} at {level}");
            assert!(
                (sd - predicted).abs() / predicted < 0.03,
                "sd {sd} vs {predicted}"
            );
        }
    }

    #[test]
    fn saturation_reads_255_and_exposure_scales_the_signal() {
        let picture = frame(64, 64, |x, _| if x < 32 { 0.3 } else { 3.0 });
        let sensor = Sensor {
            bloom_fraction: 0.0,
            read_noise_gray: 0.0,
            full_well_e: 0.0,
            exposure: 2.0,
            bloom_sigma_px: 1.0,
        };
        let gray = sensor.expose(&picture, 1).unwrap();
        assert_eq!(gray.get_pixel(10, 10).0[0], 153);
        assert_eq!(gray.get_pixel(50, 10).0[0], 255);
    }

    #[test]
    fn blooming_spreads_the_excess_and_grows_with_exposure() {
        // One over-exposed pixel on a background of 51 levels: its neighbours light up, more
        // at the higher exposure, and the spill carries the asked share of the excess.
        let picture = frame(41, 41, |x, y| if (x, y) == (20, 20) { 4.0 } else { 0.2 });
        let sensor = Sensor {
            read_noise_gray: 0.0,
            full_well_e: 0.0,
            ..realistic()
        };
        let low = sensor.expose(&picture, 1).unwrap();
        let high = Sensor {
            exposure: 2.0,
            ..sensor
        }
        .expose(&picture, 1)
        .unwrap();
        // Halo 2 px from the spot, above each exposure's background (51 and 102 levels).
        let halo_low = f64::from(low.get_pixel(22, 20).0[0]) - 51.0;
        let halo_high = f64::from(high.get_pixel(22, 20).0[0]) - 102.0;
        // Exposure 1: excess 3, 20 % spills, the 2D Gaussian's weight there 0.0242: 3.7.
        assert!((halo_low - 3.7).abs() <= 1.0, "{halo_low}");
        assert!(halo_high > 2.0 * halo_low, "{halo_high} vs {halo_low}");
        // The whole spill outside the spot's pixel: 0.6 of full scale times the 96 % of the
        // Gaussian that lies outside the centre pixel.
        let spill: f64 = low
            .enumerate_pixels()
            .filter(|(x, y, _)| (*x, *y) != (20, 20))
            .map(|(_, _, p)| (f64::from(p.0[0]) - 51.0) / 255.0)
            .sum();
        assert!((spill - 0.576).abs() < 0.03, "spill {spill}");
    }

    #[test]
    fn the_same_seed_gives_the_same_frame_and_bad_fields_are_named() {
        let picture = frame(32, 32, |x, y| (x + y) as f32 / 64.0);
        let sensor = realistic();
        assert_eq!(
            sensor.expose(&picture, 5).unwrap(),
            sensor.expose(&picture, 5).unwrap()
        );
        assert_ne!(
            sensor.expose(&picture, 5).unwrap(),
            sensor.expose(&picture, 6).unwrap()
        );
        let bad = Sensor {
            exposure: 0.0,
            ..realistic()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "camera sensor exposure = 0 is invalid; accepted: a finite factor in (0, 100]"
        );
    }
}
