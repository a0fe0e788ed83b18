//! Subpixel laser-spot centres by a least-squares fit of an elliptical Gaussian.
//!
//! The intensity-weighted centroid of a spot a pixel or so across is pulled towards the pixel
//! grid ("pixel locking"): the laser spots of the shipped cells are 1.5 mm (1/e^2 radius) at
//! about 1.2 mm per pixel, their cores saturate, and on a flank seen obliquely they shrink to
//! a fraction of a pixel across one axis. There, the windowed centroid of a noise-free frame is
//! 0.04 px off the spot's true image (0.05 mm of spot height after eq 3), as much as the
//! sensor's noise adds. A Gaussian of free centre, shape, amplitude and offset fitted to the
//! unclipped pixels follows a spot wherever it lies between pixel centres (the model matches
//! the profile at any phase, so no phase is preferred), and it ignores the saturated core,
//! whose gray levels are bounds, not measurements (a centroid weights the clipped plateau as if
//! it were the profile).
//!
//! Model, pixel centre x (px), gray level above the local background:
//!
//! ```text
//! m(x) = b + A exp(-(x - c)^T P (x - c) / 2),  P = [[p_uu, p_uv], [p_uv, p_vv]] > 0
//! ```
//!
//! Seven parameters, Levenberg-Marquardt from the moments' centre and shape; every accepted
//! step lowers the squared residuals. A spot narrower than a pixel across one axis, centred
//! between two rows, leaves its amplitude and width along that axis free to trade (a long,
//! slow valley), while its centre is fixed by the symmetry of the two rows; so the fit is not
//! required to converge in the shape, only to stay proper. A fit that leaves the start by
//! more than [`MAX_SHIFT_PX`] or ends with an improper shape is refused, and the caller keeps
//! the moments' centroid.

use nalgebra::{Matrix2, Point2, SMatrix, SVector, Vector2};

/// Fewest unclipped pixels a fit accepts (seven parameters, and some to spare).
pub const MIN_FIT_PIXELS: usize = 12;

/// A fitted centre farther than this from the start is refused, px (the moments' centroid is
/// already within a few tenths of a pixel).
pub const MAX_SHIFT_PX: f64 = 1.0;

/// Most Levenberg-Marquardt iterations.
const MAX_ITERATIONS: usize = 100;

/// The fit stops when a step moves the centre by less than this, px.
const CENTRE_TOLERANCE_PX: f64 = 1e-5;

/// The fit also stops when a step lowers the squared residuals by less than this fraction.
const COST_TOLERANCE: f64 = 1e-12;

/// Accepted range of the fitted Gaussian's variances (eigenvalues of P^-1), px^2: from a
/// spot a tenth of a pixel across to one far wider than any laser spot.
const VARIANCE_RANGE_PX2: (f64, f64) = (0.01, 100.0);

type Params = SVector<f64, 7>;

/// One fitted spot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianSpot {
    /// Centre, pixels (the frame's coordinates of the samples).
    pub centre_px: Point2<f64>,
    /// Peak above the offset, gray levels.
    pub amplitude_gray: f64,
    /// Constant offset left after the background, gray levels.
    pub offset_gray: f64,
    /// Inverse covariance P, 1/px^2.
    pub inverse_covariance: Matrix2<f64>,
    /// RMS of the residuals, gray levels.
    pub rms_gray: f64,
}

/// One sample of a spot: a pixel's centre and its gray level above the local background.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpotSample {
    pub centre_px: Point2<f64>,
    pub gray: f64,
}

/// The model and its gradient at `x` (relative to the start), for parameters `p`:
/// [b, A, c_u, c_v, p_uu, p_uv, p_vv].
fn model(p: &Params, x: &Vector2<f64>) -> (f64, Params) {
    let (du, dv) = (x.x - p[2], x.y - p[3]);
    let q = p[4] * du * du + 2.0 * p[5] * du * dv + p[6] * dv * dv;
    let e = (-0.5 * q).exp();
    let ae = p[1] * e;
    let gradient = Params::from_column_slice(&[
        1.0,
        e,
        ae * (p[4] * du + p[5] * dv),
        ae * (p[5] * du + p[6] * dv),
        -0.5 * ae * du * du,
        -ae * du * dv,
        -0.5 * ae * dv * dv,
    ]);
    (p[0] + ae, gradient)
}

/// Whether `p`'s shape is a proper, sane Gaussian with positive amplitude.
fn proper(p: &Params) -> bool {
    let det = p[4] * p[6] - p[5] * p[5];
    if !(p[1] > 0.0 && p[4] > 0.0 && p[6] > 0.0 && det > 0.0) {
        return false;
    }
    // Eigenvalues of P; the variances are their inverses.
    let half_trace = 0.5 * (p[4] + p[6]);
    let spread = (0.25 * (p[4] - p[6]).powi(2) + p[5] * p[5]).sqrt();
    let (largest, smallest) = (half_trace + spread, half_trace - spread);
    smallest > 0.0
        && 1.0 / largest >= VARIANCE_RANGE_PX2.0
        && 1.0 / smallest <= VARIANCE_RANGE_PX2.1
}

/// Fits the Gaussian to `samples` (unclipped pixels only), starting at `start_px` with the
/// start shape `start_covariance_px2` (the moments' covariance) and amplitude
/// `start_amplitude_gray`. `None` where the fit is refused (see the module's notes).
pub fn fit_gaussian_spot(
    samples: &[SpotSample],
    start_px: Point2<f64>,
    start_covariance_px2: &Matrix2<f64>,
    start_amplitude_gray: f64,
) -> Option<GaussianSpot> {
    if samples.len() < MIN_FIT_PIXELS
        || !start_amplitude_gray.is_finite()
        || start_amplitude_gray <= 0.0
    {
        return None;
    }
    let inverse = start_covariance_px2.try_inverse()?;
    let local: Vec<(Vector2<f64>, f64)> = samples
        .iter()
        .map(|s| (s.centre_px - start_px, s.gray))
        .collect();
    let mut p = Params::from_column_slice(&[
        0.0,
        start_amplitude_gray,
        0.0,
        0.0,
        inverse[(0, 0)],
        inverse[(0, 1)],
        inverse[(1, 1)],
    ]);
    if !proper(&p) {
        return None;
    }
    let cost = |p: &Params| -> f64 { local.iter().map(|(x, g)| (model(p, x).0 - g).powi(2)).sum() };
    let mut current = cost(&p);
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let mut normal = SMatrix::<f64, 7, 7>::zeros();
        let mut rhs = Params::zeros();
        for (x, g) in &local {
            let (m, gradient) = model(&p, x);
            normal += gradient * gradient.transpose();
            rhs += gradient * (g - m);
        }
        let mut stepped = None;
        for _ in 0..12 {
            let mut damped = normal;
            for k in 0..7 {
                damped[(k, k)] += lambda * normal[(k, k)].max(1e-12);
            }
            if let Some(step) = damped.cholesky().map(|c| c.solve(&rhs)) {
                let trial = p + step;
                if proper(&trial) {
                    let trial_cost = cost(&trial);
                    if trial_cost <= current {
                        stepped = Some((trial, trial_cost, step));
                        break;
                    }
                }
            }
            lambda *= 10.0;
        }
        let Some((trial, trial_cost, step)) = stepped else {
            // No descent step left: a minimum, to the damping's resolution.
            break;
        };
        let gain = current - trial_cost;
        p = trial;
        current = trial_cost;
        lambda = (lambda * 0.2).max(1e-12);
        if step.fixed_rows::<2>(2).norm() < CENTRE_TOLERANCE_PX || gain <= COST_TOLERANCE * current
        {
            break;
        }
    }
    let shift = Vector2::new(p[2], p[3]);
    if !shift.iter().all(|v| v.is_finite()) || shift.norm() > MAX_SHIFT_PX {
        return None;
    }
    Some(GaussianSpot {
        centre_px: start_px + shift,
        amplitude_gray: p[1],
        offset_gray: p[0],
        inverse_covariance: Matrix2::new(p[4], p[5], p[5], p[6]),
        rms_gray: (current / local.len() as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// A point-sampled elliptical Gaussian (the twin's spot pass samples at pixel centres),
    /// peak `peak` gray levels above the background, over a 9x9 window around pixel (20, 20):
    /// each pixel centre and the profile's value there, in raster order.
    fn window_profile(
        centre: Point2<f64>,
        sigma_px: (f64, f64),
        peak: f64,
    ) -> impl Iterator<Item = (Point2<f64>, f64)> {
        (16..25).flat_map(move |j| {
            (16..25).map(move |i| {
                let x = Point2::new(f64::from(i) + 0.5, f64::from(j) + 0.5);
                let d = x - centre;
                let value = peak
                    * (-0.5 * (d.x * d.x / sigma_px.0.powi(2) + d.y * d.y / sigma_px.1.powi(2)))
                        .exp();
                (x, value)
            })
        })
    }

    /// [`window_profile`] with noise, rounded, clipped at `clip`: the samples, the clipped ones
    /// left out.
    fn spot_samples(
        centre: Point2<f64>,
        sigma_px: (f64, f64),
        peak: f64,
        clip: f64,
        noise: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<SpotSample> {
        let mut samples = Vec::new();
        for (x, value) in window_profile(centre, sigma_px, peak) {
            let n: f64 = StandardNormal.sample(rng);
            let gray = (value + noise * n).round();
            if gray >= clip {
                continue;
            }
            samples.push(SpotSample { centre_px: x, gray });
        }
        samples
    }

    /// The intensity-weighted mean of the same samples, clipped pixels at the clip level.
    fn moments_centre(
        centre: Point2<f64>,
        sigma_px: (f64, f64),
        peak: f64,
        clip: f64,
    ) -> Point2<f64> {
        let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
        for (x, value) in window_profile(centre, sigma_px, peak) {
            let value = value.round().min(clip);
            sw += value;
            su += value * x.x;
            sv += value * x.y;
        }
        Point2::new(su / sw, sv / sw)
    }

    #[test]
    fn a_small_saturated_spot_is_found_where_the_moments_are_pulled_to_the_pixel_grid() {
        // Spots of sigma 0.6 x 0.45 px (a 1.5 mm spot foreshortened on a flank), three times
        // brighter than white (the twin's default peak), anywhere between pixel centres. (Much
        // narrower, a spot covers two rows only, and its centre, width and amplitude along
        // them are not all determined: no estimator finds it.)
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut worst_fit, mut worst_moments): (f64, f64) = (0.0, 0.0);
        for _ in 0..200 {
            let centre = Point2::new(20.0 + rng.random::<f64>(), 20.0 + rng.random::<f64>());
            let sigma = (0.6, 0.45);
            let samples = spot_samples(centre, sigma, 300.0, 255.0, 0.0, &mut rng);
            let start = moments_centre(centre, sigma, 300.0, 255.0);
            worst_moments = worst_moments.max((start - centre).norm());
            let fit = fit_gaussian_spot(&samples, start, &Matrix2::new(0.5, 0.0, 0.0, 0.5), 255.0)
                .expect("the fit converges");
            worst_fit = worst_fit.max((fit.centre_px - centre).norm());
        }
        // Rounding to gray levels is all that remains of the fit's error.
        assert!(worst_fit < 0.01, "fit off by {worst_fit} px");
        assert!(worst_moments > 0.03, "moments off by {worst_moments} px");
    }

    #[test]
    fn with_noise_the_fit_scatters_less_than_the_moments() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut fit_sq, mut moments_sq) = (0.0, 0.0);
        let runs = 300;
        for _ in 0..runs {
            let centre = Point2::new(20.0 + rng.random::<f64>(), 20.0 + rng.random::<f64>());
            let sigma = (0.8, 0.7);
            let samples = spot_samples(centre, sigma, 200.0, 255.0, 2.8, &mut rng);
            let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
            for s in &samples {
                sw += s.gray;
                su += s.gray * s.centre_px.x;
                sv += s.gray * s.centre_px.y;
            }
            let start = Point2::new(su / sw, sv / sw);
            moments_sq += (start - centre).norm_squared();
            let fit = fit_gaussian_spot(&samples, start, &Matrix2::new(0.7, 0.0, 0.0, 0.7), 200.0)
                .expect("the fit converges");
            fit_sq += (fit.centre_px - centre).norm_squared();
        }
        let (fit_rms, moments_rms) = (
            (fit_sq / f64::from(runs)).sqrt(),
            (moments_sq / f64::from(runs)).sqrt(),
        );
        // The 9x9 window's noise weighs on the moments; the fit weights by the profile.
        assert!(
            fit_rms < 0.6 * moments_rms,
            "fit {fit_rms} px, moments {moments_rms} px"
        );
    }

    #[test]
    fn too_few_pixels_or_a_bad_start_is_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let centre = Point2::new(20.3, 20.6);
        let samples = spot_samples(centre, (0.7, 0.7), 200.0, 255.0, 0.0, &mut rng);
        let shape = Matrix2::new(0.5, 0.0, 0.0, 0.5);
        assert!(fit_gaussian_spot(&samples[..MIN_FIT_PIXELS - 1], centre, &shape, 200.0).is_none());
        assert!(fit_gaussian_spot(&samples, centre, &shape, 0.0).is_none());
        assert!(fit_gaussian_spot(&samples, centre, &Matrix2::zeros(), 200.0).is_none());
    }
}
