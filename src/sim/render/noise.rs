//! Sensor noise, added on the CPU from a seed: independent Gaussian noise of `sigma_gray` gray
//! levels on every 8-bit value, rounded and clamped to 0..=255. The same seed gives the same
//! noise on every machine (ChaCha8).

use image::GrayImage;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

use super::RenderError;

/// Adds Gaussian noise of `sigma_gray` gray levels to every byte of `values` (a gray image, or
/// an RGB image's channels), rounding and clamping to 0..=255. `sigma_gray = 0` leaves them.
pub fn add_sensor_noise(values: &mut [u8], sigma_gray: f64, seed: u64) -> Result<(), RenderError> {
    match noise_of(sigma_gray)? {
        Some(normal) => {
            add_noise(values, &normal, &standard_normals(seed, values.len()));
            Ok(())
        }
        None => Ok(()),
    }
}

/// [`add_sensor_noise`] with its draws made beforehand ([`standard_normals`] of the seed, one
/// per value).
pub fn add_drawn_noise(
    values: &mut [u8],
    sigma_gray: f64,
    draws: &[f64],
) -> Result<(), RenderError> {
    if let Some(normal) = noise_of(sigma_gray)? {
        add_noise(values, &normal, draws);
    }
    Ok(())
}

/// The noise of `sigma_gray` gray levels; `None` for none (0), refused when not finite and >= 0.
fn noise_of(sigma_gray: f64) -> Result<Option<Normal<f64>>, RenderError> {
    if !(sigma_gray.is_finite() && sigma_gray >= 0.0) {
        return Err(RenderError::InvalidNoise { sigma_gray });
    }
    if sigma_gray == 0.0 {
        return Ok(None);
    }
    Normal::new(0.0, sigma_gray)
        .map(Some)
        .map_err(|_| RenderError::InvalidNoise { sigma_gray })
}

/// Each value plus `normal` at its draw, rounded and clamped.
fn add_noise(values: &mut [u8], normal: &Normal<f64>, draws: &[f64]) {
    for (value, &z) in values.iter_mut().zip(draws) {
        let noisy: f64 = f64::from(*value) + normal.from_zscore(z);
        *value = super::sensor::gray_level(noisy);
    }
}

/// The first `count` standard normal draws of `seed`'s ChaCha8 stream, in order: the noise of
/// one frame, which depends on its seed alone, so that it can be drawn before the frame is
/// rendered (the twin draws the next frame's while the arm moves).
pub fn standard_normals(seed: u64, count: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect()
}

/// A copy of `image` with sensor noise (see [`add_sensor_noise`]).
pub fn with_sensor_noise(
    image: &GrayImage,
    sigma_gray: f64,
    seed: u64,
) -> Result<GrayImage, RenderError> {
    let mut noisy = image.clone();
    add_sensor_noise(&mut noisy, sigma_gray, seed)?;
    Ok(noisy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_noise_and_another_seed_other_noise() {
        let image = GrayImage::from_pixel(64, 48, image::Luma([128]));
        let a = with_sensor_noise(&image, 2.0, 42).unwrap();
        let b = with_sensor_noise(&image, 2.0, 42).unwrap();
        let c = with_sensor_noise(&image, 2.0, 43).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, image);
    }

    #[test]
    fn noise_has_the_asked_sigma_and_no_bias() {
        // Mid-gray, far from the clamps: sample mean and standard deviation of the noise,
        // 100 000 samples: the standard error of sigma is about sigma / sqrt(2 n) = 0.2 %;
        // rounding adds 1/12 to the variance.
        let image = GrayImage::from_pixel(400, 250, image::Luma([128]));
        let sigma = 3.0;
        let noisy = with_sensor_noise(&image, sigma, 7).unwrap();
        let n = noisy.len() as f64;
        let mean = noisy.iter().map(|&v| f64::from(v) - 128.0).sum::<f64>() / n;
        let var = noisy
            .iter()
            .map(|&v| (f64::from(v) - 128.0 - mean).powi(2))
            .sum::<f64>()
            / n;
        let expected_sd = (sigma * sigma + 1.0 / 12.0).sqrt();
        assert!(mean.abs() < 0.05, "mean {mean}");
        assert!(
            (var.sqrt() - expected_sd).abs() / expected_sd < 0.02,
            "sd {}",
            var.sqrt()
        );
    }

    #[test]
    fn noise_clamps_at_black_and_white() {
        // Nothing wraps around: white stays near white.
        let mut whites = vec![255u8; 10_000];
        add_sensor_noise(&mut whites, 10.0, 2).unwrap();
        assert!(whites.iter().all(|&v| v > 200));
        let mut zeros = vec![0u8; 10_000];
        add_sensor_noise(&mut zeros, 10.0, 3).unwrap();
        let mean = zeros.iter().map(|&v| f64::from(v)).sum::<f64>() / 10_000.0;
        // Clamped half-normal: mean sigma / sqrt(2 pi) = 3.99.
        assert!((mean - 3.99).abs() < 0.3, "mean {mean}");
    }

    #[test]
    fn zero_sigma_leaves_the_image_and_a_bad_sigma_is_refused() {
        let image = GrayImage::from_pixel(8, 8, image::Luma([77]));
        assert_eq!(with_sensor_noise(&image, 0.0, 1).unwrap(), image);
        let err = with_sensor_noise(&image, -1.0, 1).unwrap_err();
        assert_eq!(
            err.to_string(),
            "sensor noise sigma_gray = -1 is invalid; accepted: a finite value >= 0 (gray levels)"
        );
        assert!(with_sensor_noise(&image, f64::NAN, 1).is_err());
    }
}
