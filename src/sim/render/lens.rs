//! The twin's lens: Brown-Conrady distortion and natural vignetting, and the per-pixel remap
//! that turns an ideal pinhole render into the frame such a lens forms.
//!
//! Distortion is OpenCV's model (`cv::projectPoints`), in normalized image coordinates
//! x = X / Z, y = Y / Z of the camera frame, r^2 = x^2 + y^2:
//!
//! ```text
//! x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
//! y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
//! ```
//!
//! and the pixel is (f x_d + c_u, f y_d + c_v). Vignetting is the cos^n law of the ray's angle
//! theta off the axis, cos theta = 1 / sqrt(1 + r^2) in undistorted coordinates (n = 4 is the
//! natural fall-off of a thin lens: Hecht, Optics, and Szeliski, Computer Vision, 2.2.3).
//!
//! The renderer draws an ideal pinhole with a margin wide enough for every pixel's
//! undistorted ray ([`LensRemap::render_camera`]), then each output pixel takes the ideal
//! image at its undistorted position, bilinearly, times the vignetting gain
//! ([`LensRemap::apply`]).

use nalgebra::{Matrix2, Point2, Vector2};

use super::RenderError;
use super::camera::PinholeCamera;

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
    fn jacobian(&self, x: &Vector2<f64>) -> Matrix2<f64> {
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
    pub fn validate(&self, corner_radius: f64) -> Result<(), RenderError> {
        if !(self.vignetting_exponent.is_finite()
            && (0.0..=8.0).contains(&self.vignetting_exponent))
        {
            return Err(RenderError::InvalidCamera {
                field: "lens vignetting_exponent",
                value: self.vignetting_exponent.to_string(),
                accepted: "0 (none) ..= 8; 4 is natural vignetting (cos^4)",
            });
        }
        self.distortion
            .validate_over(1.25 * corner_radius)
            .map_err(|detail| RenderError::InvalidLens { detail })
    }
}

/// One output pixel's source: the four ideal-image pixels around its undistorted position
/// and the bilinear weights, times the vignetting gain.
#[derive(Debug, Clone, Copy)]
struct Tap {
    /// Index of the top-left source pixel.
    index: u32,
    /// Weights of the top-left, top-right, bottom-left, bottom-right source pixels.
    weights: [f32; 4],
}

/// The remap of one camera: where each pixel of the lens's frame takes the ideal image.
#[derive(Debug, Clone)]
pub struct LensRemap {
    width_px: u32,
    height_px: u32,
    /// Margin of the ideal render around the frame, px (left/right, top/bottom).
    margin_px: (u32, u32),
    taps: Vec<Tap>,
}

impl LensRemap {
    /// The remap of `camera` (its lens must be valid).
    pub fn new(camera: &PinholeCamera) -> Result<Self, RenderError> {
        let (width_px, height_px) = (camera.width_px, camera.height_px);
        let centre = camera.principal_point_px();
        let f = camera.focal_px;
        let lens = camera.lens;
        // Undistorted position (frame pixels, continuous) and gain of every pixel centre.
        let mut sources = Vec::with_capacity(width_px as usize * height_px as usize);
        let (mut low, mut high) = (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN));
        for j in 0..height_px {
            for i in 0..width_px {
                let pixel = Point2::new(f64::from(i) + 0.5, f64::from(j) + 0.5);
                let distorted = (pixel - centre) / f;
                let undistorted = lens.distortion.undistort(&distorted).ok_or_else(|| {
                    RenderError::InvalidLens {
                        detail: format!(
                            "the distortion cannot be inverted at pixel ({i}, {j}): the coefficients fold the image there"
                        ),
                    }
                })?;
                let source = centre + undistorted * f;
                low = low.inf(&source.coords);
                high = high.sup(&source.coords);
                sources.push((source, lens.relative_illumination(&undistorted)));
            }
        }
        let size = Vector2::new(f64::from(width_px), f64::from(height_px));
        let reach = |low: f64, high: f64, size: f64| (-low).max(high - size).max(0.0).ceil() + 2.0;
        let margin = (reach(low.x, high.x, size.x), reach(low.y, high.y, size.y));
        if margin.0 > size.x || margin.1 > size.y {
            return Err(RenderError::InvalidLens {
                detail: format!(
                    "the undistorted frame reaches {:.0} x {:.0} px beyond the {width_px} x {height_px} frame: the distortion is far stronger than a real lens's",
                    margin.0, margin.1
                ),
            });
        }
        let margin_px = (margin.0 as u32, margin.1 as u32);
        let source_width = width_px + 2 * margin_px.0;
        let source_height = height_px + 2 * margin_px.1;
        let taps = sources
            .into_iter()
            .map(|(source, gain)| {
                // Index space of the ideal render: pixel k's centre at k.
                let x = source.x + margin.0 - 0.5;
                let y = source.y + margin.1 - 0.5;
                let x0 = x.floor().clamp(0.0, f64::from(source_width - 2));
                let y0 = y.floor().clamp(0.0, f64::from(source_height - 2));
                let (fx, fy) = ((x - x0).clamp(0.0, 1.0), (y - y0).clamp(0.0, 1.0));
                Tap {
                    index: y0 as u32 * source_width + x0 as u32,
                    weights: [
                        ((1.0 - fx) * (1.0 - fy) * gain) as f32,
                        (fx * (1.0 - fy) * gain) as f32,
                        ((1.0 - fx) * fy * gain) as f32,
                        (fx * fy * gain) as f32,
                    ],
                }
            })
            .collect();
        Ok(Self {
            width_px,
            height_px,
            margin_px,
            taps,
        })
    }

    /// The ideal pinhole to render for `camera`: its pose and focal length, no lens, the
    /// frame grown by the margin on every side (the principal point stays at the centre).
    pub fn render_camera(&self, camera: &PinholeCamera) -> PinholeCamera {
        PinholeCamera {
            world_from_camera: camera.world_from_camera,
            width_px: self.width_px + 2 * self.margin_px.0,
            height_px: self.height_px + 2 * self.margin_px.1,
            focal_px: camera.focal_px,
            lens: Lens::IDEAL,
        }
    }

    /// Margin of the ideal render around the frame, px (left/right, top/bottom).
    pub fn margin_px(&self) -> (u32, u32) {
        self.margin_px
    }

    /// The lens's frame from the ideal render's `channels`-interleaved values (rows top
    /// first, [`Self::render_camera`]'s size).
    pub fn apply(&self, ideal: &[f32], channels: usize) -> Vec<f32> {
        match channels {
            1 => self.apply_channels::<1>(ideal),
            4 => self.apply_channels::<4>(ideal),
            _ => {
                let source_width = (self.width_px + 2 * self.margin_px.0) as usize;
                self.taps
                    .iter()
                    .flat_map(|tap| self.apply_tap(ideal, tap, channels, source_width))
                    .collect()
            }
        }
    }

    /// [`Self::apply`] of `N` channels, the four source pixels of a tap read as two rows.
    fn apply_channels<const N: usize>(&self, ideal: &[f32]) -> Vec<f32> {
        let source_width = (self.width_px + 2 * self.margin_px.0) as usize;
        let mut out = Vec::with_capacity(self.taps.len() * N);
        for tap in &self.taps {
            let i = tap.index as usize * N;
            let below = i + source_width * N;
            let rows = (ideal.get(i..i + 2 * N), ideal.get(below..below + 2 * N));
            let (Some(top), Some(bottom)) = rows else {
                // A tap at the very end of a short buffer: the general path's zeros.
                out.extend(self.apply_tap(ideal, tap, N, source_width));
                continue;
            };
            let [w0, w1, w2, w3] = tap.weights;
            for c in 0..N {
                // Summed in this order, from -0.0 as `Iterator::sum` does.
                let value: f32 = [
                    top[c] * w0,
                    top[N + c] * w1,
                    bottom[c] * w2,
                    bottom[N + c] * w3,
                ]
                .into_iter()
                .sum();
                out.push(value);
            }
        }
        out
    }

    /// One tap's `channels` values; a source pixel past the buffer reads 0.
    fn apply_tap<'a>(
        &self,
        ideal: &'a [f32],
        tap: &'a Tap,
        channels: usize,
        source_width: usize,
    ) -> impl Iterator<Item = f32> + 'a {
        let at = |k: usize| ideal.get(k).copied().unwrap_or(0.0);
        let i = tap.index as usize * channels;
        let below = i + source_width * channels;
        let [w0, w1, w2, w3] = tap.weights;
        (0..channels).map(move |c| {
            [
                at(i + c) * w0,
                at(i + channels + c) * w1,
                at(below + c) * w2,
                at(below + channels + c) * w3,
            ]
            .into_iter()
            .sum::<f32>()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry3;

    fn lens() -> BrownConrady {
        BrownConrady {
            k1: -0.12,
            k2: 0.05,
            k3: -0.01,
            p1: 4e-4,
            p2: -3e-4,
        }
    }

    #[test]
    fn undistort_inverts_distort_over_the_field() {
        let d = lens();
        for i in -10..=10 {
            for j in -10..=10 {
                let x = Vector2::new(0.05 * f64::from(i), 0.04 * f64::from(j));
                let back = d.undistort(&d.distort(&x)).unwrap();
                assert!((back - x).norm() < 1e-12, "{x} -> {back}");
            }
        }
    }

    #[test]
    fn the_jacobian_is_the_derivative() {
        let d = lens();
        let x = Vector2::new(0.31, -0.22);
        let h = 1e-6;
        let numeric = Matrix2::from_columns(&[
            (d.distort(&(x + Vector2::x() * h)) - d.distort(&(x - Vector2::x() * h))) / (2.0 * h),
            (d.distort(&(x + Vector2::y() * h)) - d.distort(&(x - Vector2::y() * h))) / (2.0 * h),
        ]);
        assert!((numeric - d.jacobian(&x)).norm() < 1e-8);
    }

    #[test]
    fn folding_and_bad_coefficients_are_refused() {
        let folding = BrownConrady {
            k1: -1.5,
            ..BrownConrady::NONE
        };
        let message = folding.validate_over(0.5).unwrap_err();
        assert!(message.contains("fold the image"), "{message}");
        assert!(lens().validate_over(0.6).is_ok());
        let wild = BrownConrady {
            p1: 0.2,
            ..BrownConrady::NONE
        };
        assert!(wild.validate_over(0.5).is_err());
    }

    #[test]
    fn cos4_vignetting_at_a_known_angle() {
        let lens = Lens {
            distortion: BrownConrady::NONE,
            vignetting_exponent: 4.0,
        };
        // 30 degrees off axis: r = tan 30, cos^4 30 = 9 / 16.
        let x = Vector2::new((30.0_f64).to_radians().tan(), 0.0);
        assert!((lens.relative_illumination(&x) - 9.0 / 16.0).abs() < 1e-12);
    }

    #[test]
    fn an_ideal_remap_is_the_identity_and_a_barrel_lens_needs_a_margin() {
        let mut camera = PinholeCamera::new(Isometry3::identity(), 40, 30, 50.0).unwrap();
        camera.lens.vignetting_exponent = 1e-12;
        let remap = LensRemap::new(&camera).unwrap();
        let source = remap.render_camera(&camera);
        let values: Vec<f32> = (0..source.width_px * source.height_px)
            .map(|k| k as f32)
            .collect();
        let out = remap.apply(&values, 1);
        let (mx, my) = remap.margin_px();
        for j in 0..30 {
            for i in 0..40 {
                let expected = values[((j + my) * source.width_px + i + mx) as usize];
                assert!((out[(j * 40 + i) as usize] - expected).abs() < 1e-2);
            }
        }
        camera.lens.distortion.k1 = -0.2;
        let barrel = LensRemap::new(&camera).unwrap();
        // The corner's ray lies further out than the corner: the render must reach it.
        assert!(barrel.margin_px().0 > 2 && barrel.margin_px().1 > 2);
    }
}
