//! The optics of a camera as numbers: Brown-Conrady lens distortion, vignetting and the image
//! sensor's response, with their checks. A scene describes its cameras with them and the twin's
//! renderer forms its frames with them (`sim::render`); the vision side estimates the radial
//! term from the markers. Distortion is OpenCV's model (`cv::projectPoints`), in normalized
//! image coordinates x = X / Z, y = Y / Z of the camera frame, r^2 = x^2 + y^2:
//!
//! ```text
//! x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
//! y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
//! ```
//!
//! Vignetting is the cos^n law of the ray's angle theta off the axis, cos theta = 1 /
//! sqrt(1 + r^2) in undistorted coordinates.

use nalgebra::{Matrix2, Vector2};

/// A lens or a sensor that no real camera has. Fix: the field named.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OpticsError {
    /// The vignetting exponent is out of range.
    #[error(
        "pinhole camera lens vignetting_exponent = {value} is invalid; accepted: 0 (none) ..= 8; 4 is natural vignetting (cos^4)"
    )]
    InvalidVignetting { value: String },
    /// The distortion folds the image, or is not finite.
    #[error(
        "camera lens: {detail}; accepted: Brown-Conrady coefficients of a real lens (|k1| < about 0.5, |p1|, |p2| < 0.01) that grow monotonically to the frame's corners"
    )]
    InvalidLens { detail: String },
    /// A sensor field is out of range.
    #[error("camera sensor {field} = {value} is invalid; accepted: {accepted}")]
    InvalidSensor {
        field: &'static str,
        value: String,
        accepted: &'static str,
    },
}

/// Brown-Conrady distortion coefficients, OpenCV's order and meaning (normalized
/// coordinates). All zero is a distortion-free lens.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrownConrady {
    /// Radial, r^2.
    pub k1: f64,
    /// Radial, r^4.
    pub k2: f64,
    /// Radial, r^6.
    pub k3: f64,
    /// Tangential (decentering), OpenCV's p1.
    pub p1: f64,
    /// Tangential (decentering), OpenCV's p2.
    pub p2: f64,
}

/// Most Newton steps of [`BrownConrady::undistort`].
const UNDISTORT_STEPS: usize = 30;

impl BrownConrady {
    /// No distortion.
    pub const NONE: BrownConrady = BrownConrady {
        k1: 0.0,
        k2: 0.0,
        k3: 0.0,
        p1: 0.0,
        p2: 0.0,
    };

    /// Whether every coefficient is zero.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// Where the lens puts the undistorted normalized point `x`.
    pub fn distort(&self, x: &Vector2<f64>) -> Vector2<f64> {
        let (u, v) = (x.x, x.y);
        let r2 = u * u + v * v;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            u * radial + 2.0 * self.p1 * u * v + self.p2 * (r2 + 2.0 * u * u),
            v * radial + self.p1 * (r2 + 2.0 * v * v) + 2.0 * self.p2 * u * v,
        )
    }

    /// d distort / d x at `x`.
    pub(crate) fn jacobian(&self, x: &Vector2<f64>) -> Matrix2<f64> {
        let (u, v) = (x.x, x.y);
        let r2 = u * u + v * v;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d radial / d r^2.
        let slope = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let (dr_du, dr_dv) = (2.0 * u * slope, 2.0 * v * slope);
        Matrix2::new(
            radial + u * dr_du + 2.0 * self.p1 * v + 6.0 * self.p2 * u,
            u * dr_dv + 2.0 * self.p1 * u + 2.0 * self.p2 * v,
            v * dr_du + 2.0 * self.p1 * u + 2.0 * self.p2 * v,
            radial + v * dr_dv + 6.0 * self.p1 * v + 2.0 * self.p2 * u,
        )
    }

    /// The undistorted normalized point the lens puts at `distorted` (Newton's method from
    /// `distorted`, to 1e-13); `None` where it does not converge (beyond the field where the
    /// model is one-to-one).
    pub fn undistort(&self, distorted: &Vector2<f64>) -> Option<Vector2<f64>> {
        if self.is_none() {
            return Some(*distorted);
        }
        let mut x = *distorted;
        for _ in 0..UNDISTORT_STEPS {
            let residual = self.distort(&x) - distorted;
            if residual.norm() < 1e-13 {
                return Some(x);
            }
            let step = self.jacobian(&x).try_inverse()? * residual;
            x -= step;
            if !x.iter().all(|v| v.is_finite()) {
                return None;
            }
        }
        ((self.distort(&x) - distorted).norm() < 1e-10).then_some(x)
    }

    /// Checks that the coefficients are finite and the radial part grows monotonically out
    /// to `max_radius` (normalized; the frame's corner with some room): beyond a fold the
    /// model maps two rays to one pixel and no real lens does that inside its field.
    pub fn validate_over(&self, max_radius: f64) -> Result<(), String> {
        for (name, value) in [
            ("k1", self.k1),
            ("k2", self.k2),
            ("k3", self.k3),
            ("p1", self.p1),
            ("p2", self.p2),
        ] {
            if !value.is_finite() {
                return Err(format!("{name} = {value} is not finite"));
            }
        }
        for p in [self.p1, self.p2] {
            if p.abs() > 0.05 {
                return Err(format!(
                    "tangential coefficient {p} is beyond +-0.05 (real lenses: |p| < 0.01)"
                ));
            }
        }
        const STEPS: usize = 200;
        for i in 0..=STEPS {
            let r = max_radius * i as f64 / STEPS as f64;
            let r2 = r * r;
            // d (r (1 + k1 r^2 + k2 r^4 + k3 r^6)) / dr.
            let growth = 1.0 + r2 * (3.0 * self.k1 + r2 * (5.0 * self.k2 + 7.0 * r2 * self.k3));
            if growth < 0.2 {
                return Err(format!(
                    "k1 = {}, k2 = {}, k3 = {} fold the image at r = {r:.3} (normalized) inside the frame: the radial distortion must grow monotonically to the corners",
                    self.k1, self.k2, self.k3
                ));
            }
        }
        Ok(())
    }
}

/// A lens: distortion and vignetting. [`Lens::IDEAL`] is the pinhole without either.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lens {
    /// Brown-Conrady distortion.
    pub distortion: BrownConrady,
    /// n of the cos^n vignetting law: 4 natural vignetting, 0 none.
    pub vignetting_exponent: f64,
}

impl Default for Lens {
    fn default() -> Self {
        Self::IDEAL
    }
}

impl Lens {
    /// No distortion, no vignetting.
    pub const IDEAL: Lens = Lens {
        distortion: BrownConrady::NONE,
        vignetting_exponent: 0.0,
    };

    /// Whether the lens neither distorts nor vignettes.
    pub fn is_ideal(&self) -> bool {
        self.distortion.is_none() && self.vignetting_exponent == 0.0
    }

    /// The share of the on-axis irradiance reaching the image of the ray through the
    /// undistorted normalized point `x`: cos^n theta = (1 + r^2)^(-n / 2).
    pub fn relative_illumination(&self, x: &Vector2<f64>) -> f64 {
        if self.vignetting_exponent == 0.0 {
            return 1.0;
        }
        (1.0 + x.norm_squared()).powf(-0.5 * self.vignetting_exponent)
    }

    /// Checks the lens for a frame whose corners lie `corner_radius` from the axis
    /// (normalized).
    pub fn validate(&self, corner_radius: f64) -> Result<(), OpticsError> {
        if !(self.vignetting_exponent.is_finite()
            && (0.0..=8.0).contains(&self.vignetting_exponent))
        {
            return Err(OpticsError::InvalidVignetting {
                value: self.vignetting_exponent.to_string(),
            });
        }
        self.distortion
            .validate_over(1.25 * corner_radius)
            .map_err(|detail| OpticsError::InvalidLens { detail })
    }
}

/// The sensor of one camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Exposure relative to the scene's nominal (1: a white lamp-facing surface near full
    /// scale).
    pub exposure: f64,
    /// Electrons of a full well (255 gray levels); 0: no shot noise.
    pub full_well_e: f64,
    /// Read noise, gray levels (standard deviation).
    pub read_noise_gray: f64,
    /// Share of the charge above a full well that spills into the neighbours (0..=1).
    pub bloom_fraction: f64,
    /// Reach of the spill, Gaussian sigma in pixels.
    pub bloom_sigma_px: f64,
}

impl Sensor {
    /// The ideal sensor of the shipped tests: no blooming, no shot noise, no read noise.
    pub const IDEAL: Sensor = Sensor {
        exposure: 1.0,
        full_well_e: 0.0,
        read_noise_gray: 0.0,
        bloom_fraction: 0.0,
        bloom_sigma_px: 1.0,
    };

    /// Whether the sensor only adds read noise to the rounded frame (the ideal camera).
    pub fn is_ideal(&self) -> bool {
        self.exposure == 1.0 && self.full_well_e == 0.0 && self.bloom_fraction == 0.0
    }

    /// Checks the fields.
    pub fn validate(&self) -> Result<(), OpticsError> {
        let checks: [(&'static str, f64, bool, &'static str); 5] = [
            (
                "exposure",
                self.exposure,
                self.exposure > 0.0 && self.exposure <= 100.0,
                "a finite factor in (0, 100]",
            ),
            (
                "full_well_e",
                self.full_well_e,
                self.full_well_e == 0.0 || (100.0..=1e7).contains(&self.full_well_e),
                "0 (no shot noise) or 100 ..= 1e7 electrons",
            ),
            (
                "read_noise_gray",
                self.read_noise_gray,
                (0.0..=50.0).contains(&self.read_noise_gray),
                "0 ..= 50 gray levels",
            ),
            (
                "bloom_fraction",
                self.bloom_fraction,
                (0.0..=1.0).contains(&self.bloom_fraction),
                "0 ..= 1",
            ),
            (
                "bloom_sigma_px",
                self.bloom_sigma_px,
                (0.3..=30.0).contains(&self.bloom_sigma_px),
                "0.3 ..= 30 px",
            ),
        ];
        for (field, value, ok, accepted) in checks {
            if !(value.is_finite() && ok) {
                return Err(OpticsError::InvalidSensor {
                    field,
                    value: value.to_string(),
                    accepted,
                });
            }
        }
        Ok(())
    }
}
