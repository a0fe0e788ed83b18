//! The surface model (paper eq 6) fitted to the located spots: one quadratic patch, as in the
//! paper, a moving local quadratic, or eq 6 plus a penalised correction whose smoothing the
//! spots choose ([`crate::surface::spline_fit`]) (DESIGN section 1, step 4).
//!
//! The maneuver's default is the spline ([`FitChoice::Spline`]). It is one family from the
//! paper's single quadratic (the strongest smoothing) to an interpolant of the spots, and its
//! smoothing is chosen by the spots' exact leave-one-out error and then the one-standard-error
//! rule, for the slope's sake: the trace is walked on the model's slope and curvature, and the
//! tool is turned by its normal, while the spots measure only heights.
//!
//! [`FitChoice::Auto`] races the models instead: each model's leave-one-out error (every spot
//! predicted by the model fitted without it, height along the model's local z) is compared,
//! and the smallest wins; the moving fit's bandwidth is chosen the same way among
//! [`AUTO_BANDWIDTH_FACTORS`], the spline by its best smoothing's error (exact for a linear
//! smoother, over every spot, the rim's included: the other models' skip the rim spots their
//! reduced fit does not cover, so the comparison leans to them). When the spline wins, its
//! smoothing is then the one-standard-error rule's. The race sees heights only. On a sphere
//! it picks a narrow moving fit whose normals and curvature along the path are worse than the
//! spline's, noise or none (the tests below). That is why it is not the default.

use nalgebra::{Isometry3, Point3};

use crate::surface::blend::PatchBlend;
use crate::surface::moving_fit::{MovingFitOptions, MovingQuadraticFit, fit_moving_quadratic};
use crate::surface::quadratic_fit::{
    QuadraticFit, QuadraticFitOptions, fit_quadratic, quadratic_jet,
};
use crate::surface::spline_fit::{SplineFit, SplineFitOptions, fit_smoothing_spline};
use crate::surface::{SurfaceError, SurfaceJet, SurfaceModel};

use super::scan::ScanSurface;
use super::settings::FitChoice;

/// The fitted model.
#[derive(Debug, Clone, PartialEq)]
pub enum FittedSurface {
    Quadratic(QuadraticFit),
    Moving(MovingQuadraticFit),
    Spline(SplineFit),
    /// The patches of a scanned outline, each its own spline, blended
    /// ([`crate::surface::blend`]).
    Blend(PatchBlend),
}

impl FittedSurface {
    /// "quadratic", "moving" or "spline".
    pub fn kind(&self) -> &'static str {
        match self {
            FittedSurface::Quadratic(_) => "quadratic",
            FittedSurface::Moving(_) => "moving",
            FittedSurface::Spline(_) => "spline",
            FittedSurface::Blend(_) => "blend",
        }
    }

    /// RMS height residual of the spots against the model, mm.
    pub fn rms_mm(&self) -> Result<f64, SurfaceError> {
        match self {
            FittedSurface::Quadratic(fit) => Ok(fit.rms_mm()),
            FittedSurface::Moving(fit) => fit.rms_mm(),
            FittedSurface::Spline(fit) => Ok(fit.rms_mm()),
            FittedSurface::Blend(fit) => Ok(fit.rms_mm()),
        }
    }

    /// The global quadratic (the moving fit's and the spline's frame and support come from it).
    pub fn global(&self) -> &QuadraticFit {
        match self {
            FittedSurface::Quadratic(fit) => fit,
            FittedSurface::Moving(fit) => fit.global(),
            FittedSurface::Spline(fit) => fit.global(),
            FittedSurface::Blend(fit) => fit.global(),
        }
    }
}

impl FittedSurface {
    /// The jet at local (x, y) wherever it is asked, the support unchecked: each model's own
    /// formula carried past its spots (the moving fit's global quadratic where it has no
    /// neighbours; a blend's nearest patch beyond its disks). For reading how far a path
    /// reaches beyond the spots, never for tracing a path.
    pub fn jet_unbounded(&self, x_mm: f64, y_mm: f64) -> SurfaceJet {
        let global = || quadratic_jet(&self.global().coefficients(), x_mm, y_mm);
        match self {
            FittedSurface::Quadratic(_) => global(),
            FittedSurface::Moving(fit) => fit.jet(x_mm, y_mm).unwrap_or_else(|_| global()),
            FittedSurface::Spline(fit) => fit.jet_anywhere(x_mm, y_mm),
            FittedSurface::Blend(fit) => fit.jet(x_mm, y_mm).unwrap_or_else(|_| {
                let nearest = fit.patches().iter().min_by(|a, b| {
                    let d = |p: &crate::surface::blend::BlendedPatch| {
                        (nalgebra::Point2::new(x_mm, y_mm) - p.centre_mm).norm() / p.radius_mm
                    };
                    d(a).total_cmp(&d(b))
                });
                nearest.map_or_else(global, |p| p.spline.jet_anywhere(x_mm, y_mm))
            }),
        }
    }
}

/// A fitted surface whose every query is answered ([`FittedSurface::jet_unbounded`]).
pub struct Unbounded<'a>(pub &'a FittedSurface);

impl SurfaceModel for Unbounded<'_> {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.0.base_from_local()
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        Ok(self.0.jet_unbounded(x_mm, y_mm))
    }
}

impl SurfaceModel for FittedSurface {
    fn base_from_local(&self) -> Isometry3<f64> {
        match self {
            FittedSurface::Quadratic(fit) => fit.base_from_local(),
            FittedSurface::Moving(fit) => fit.base_from_local(),
            FittedSurface::Spline(fit) => fit.base_from_local(),
            FittedSurface::Blend(fit) => fit.base_from_local(),
        }
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        match self {
            FittedSurface::Quadratic(fit) => fit.jet(x_mm, y_mm),
            FittedSurface::Moving(fit) => fit.jet(x_mm, y_mm),
            FittedSurface::Spline(fit) => fit.jet(x_mm, y_mm),
            FittedSurface::Blend(fit) => fit.jet(x_mm, y_mm),
        }
    }
}

/// The chosen fit and the accuracy figures that chose it.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceFit {
    pub surface: FittedSurface,
    /// RMS height residual of the spots against the chosen model, mm.
    pub rms_mm: f64,
    /// Leave-one-out RMS of the single quadratic, mm (when computed).
    pub loo_quadratic_mm: Option<f64>,
    /// Leave-one-out RMS of the moving fit, mm (when computed).
    pub loo_moving_mm: Option<f64>,
    /// Leave-one-out RMS of the spline at its best smoothing, mm (when computed).
    pub loo_spline_mm: Option<f64>,
}

/// Height of `point` above `model` along the model's local z, mm.
fn height_mm(model: &impl SurfaceModel, point: &Point3<f64>) -> Result<f64, SurfaceError> {
    let local = model.local_from_base_point(point);
    Ok(local.z - model.jet(local.x, local.y)?.z_mm)
}

/// Leave-one-out RMS of a fitting method, mm; points whose reduced fit does not cover them
/// (hull corners beyond the margin) are left out of the RMS.
fn leave_one_out_mm<M: SurfaceModel>(
    points: &[Point3<f64>],
    fit: impl Fn(&[Point3<f64>]) -> Result<M, SurfaceError>,
) -> Option<f64> {
    let mut sum = 0.0;
    let mut count = 0usize;
    for index in 0..points.len() {
        let rest: Vec<Point3<f64>> = points
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != index)
            .map(|(_, p)| *p)
            .collect();
        let Ok(model) = fit(&rest) else { continue };
        if let Ok(h) = height_mm(&model, &points[index]) {
            sum += h * h;
            count += 1;
        }
    }
    (count > 0).then(|| (sum / count as f64).sqrt())
}

/// Grid lines per side of the support check of [`answers_over_support`].
const SUPPORT_CHECK_LINES: usize = 15;

/// Whether a moving fit gives a jet at every spot and on a grid over its whole support.
fn answers_over_support(fit: &MovingQuadraticFit) -> bool {
    let points = fit.global().points_in_local();
    if fit.rms_mm().is_err() {
        return false;
    }
    let (mut low, mut high) = (
        nalgebra::Point2::new(f64::INFINITY, f64::INFINITY),
        nalgebra::Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for p in points {
        low = low.inf(&p.xy());
        high = high.sup(&p.xy());
    }
    let footprint = fit.global().footprint();
    let step = (high - low) / (SUPPORT_CHECK_LINES - 1) as f64;
    (0..SUPPORT_CHECK_LINES).all(|i| {
        (0..SUPPORT_CHECK_LINES).all(|j| {
            let at = low + nalgebra::Vector2::new(step.x * i as f64, step.y * j as f64);
            !footprint.contains(&at) || fit.jet(at.x, at.y).is_ok()
        })
    })
}

/// The bandwidths [`FitChoice::Auto`] tries, as fractions of its bandwidth.
pub const AUTO_BANDWIDTH_FACTORS: [f64; 6] = [0.22, 0.3, 0.4, 0.5, 0.7, 1.0];

/// The spots of several laser patches (a scanned outline, [`super::scan`]): each patch's
/// spline blended into one surface ([`PatchBlend`]), or with [`ScanSurface::Spline`] every
/// spot in one fit as `choice` says; one patch is fitted as `choice` says, as a fixed head's.
pub fn fit_patches(
    patches: &[Vec<Point3<f64>>],
    choice: &FitChoice,
    surface: ScanSurface,
) -> Result<SurfaceFit, SurfaceError> {
    if patches.len() == 1 || surface == ScanSurface::Spline {
        let all: Vec<Point3<f64>> = patches.iter().flatten().copied().collect();
        return fit_surface(&all, choice);
    }
    let blend = PatchBlend::fit(patches, &SplineFitOptions::default())?;
    Ok(SurfaceFit {
        rms_mm: blend.rms_mm(),
        loo_spline_mm: Some(blend.best_loo_mm()),
        surface: FittedSurface::Blend(blend),
        loo_quadratic_mm: None,
        loo_moving_mm: None,
    })
}

/// Fit eq 6 to the spots as `choice` says.
pub fn fit_surface(
    points_in_base: &[Point3<f64>],
    choice: &FitChoice,
) -> Result<SurfaceFit, SurfaceError> {
    let quadratic_options = QuadraticFitOptions::default();
    let moving_options = |bandwidth_mm: f64| MovingFitOptions {
        bandwidth_mm,
        global: quadratic_options,
    };
    let spline_options = SplineFitOptions {
        global: quadratic_options,
        ..SplineFitOptions::default()
    };
    let (surface, loo_quadratic_mm, loo_moving_mm, loo_spline_mm) = match *choice {
        FitChoice::Quadratic => (
            FittedSurface::Quadratic(fit_quadratic(points_in_base, &quadratic_options)?),
            None,
            None,
            None,
        ),
        FitChoice::Spline => {
            let spline = fit_smoothing_spline(points_in_base, &spline_options)?;
            let loo_s = Some(spline.best_loo_mm());
            (FittedSurface::Spline(spline), None, None, loo_s)
        }
        FitChoice::Moving { bandwidth_mm } => (
            FittedSurface::Moving(fit_moving_quadratic(
                points_in_base,
                &moving_options(bandwidth_mm),
            )?),
            None,
            None,
            None,
        ),
        FitChoice::Auto { bandwidth_mm } => {
            // The spline: its best smoothing's error enters the comparison. Its frame is the
            // single quadratic, fitted with the same options. The race is of eq 6's family
            // (the quadratic, moving quadratics, the spline over the quadratic): the spline's
            // family over the quartic holds more shape, and its smallest error among twice
            // the candidates would win the race on noise alone.
            let race_options = SplineFitOptions {
                quartic: false,
                ..spline_options
            };
            let spline = fit_smoothing_spline(points_in_base, &race_options).ok();
            let quadratic = match &spline {
                Some(spline) => spline.global().clone(),
                None => fit_quadratic(points_in_base, &quadratic_options)?,
            };
            let loo_q = leave_one_out_mm(points_in_base, |p| fit_quadratic(p, &quadratic_options));
            // The moving fit's bandwidth chosen by the same measure: a narrower one follows
            // what the grid resolves (a ridged panel's flanks), a wider one averages the spots'
            // noise (a sphere); the spots say which they need.
            let mut best: Option<(MovingQuadraticFit, Option<f64>)> = None;
            for factor in AUTO_BANDWIDTH_FACTORS {
                let options = moving_options(bandwidth_mm * factor);
                let Ok(moving) = fit_moving_quadratic(points_in_base, &options) else {
                    continue;
                };
                // A bandwidth too narrow for the spots' spacing leaves parts of the support
                // ill-conditioned: the path may cross them anywhere.
                if !answers_over_support(&moving) {
                    continue;
                }
                let loo = leave_one_out_mm(points_in_base, |p| fit_moving_quadratic(p, &options));
                let score = |loo: Option<f64>| loo.unwrap_or(f64::INFINITY);
                if best.as_ref().is_none_or(|(_, b)| score(loo) < score(*b)) {
                    best = Some((moving, loo));
                }
            }
            let (moving, loo_m) = match best {
                Some(best) => best,
                None => (
                    fit_moving_quadratic(points_in_base, &moving_options(bandwidth_mm))?,
                    None,
                ),
            };
            let moving_wins = matches!((loo_q, loo_m), (Some(q), Some(m)) if m < q);
            let best_other = match (loo_q, loo_m) {
                (Some(q), Some(m)) => q.min(m),
                (Some(v), None) | (None, Some(v)) => v,
                (None, None) => f64::INFINITY,
            };
            let loo_s = spline.as_ref().map(SplineFit::best_loo_mm);
            let surface = match spline {
                Some(spline) if spline.best_loo_mm() < best_other => FittedSurface::Spline(spline),
                _ if moving_wins => FittedSurface::Moving(moving),
                _ => FittedSurface::Quadratic(quadratic),
            };
            (surface, loo_q, loo_m, loo_s)
        }
    };
    let rms_mm = surface.rms_mm()?;
    Ok(SurfaceFit {
        surface,
        rms_mm,
        loo_quadratic_mm,
        loo_moving_mm,
        loo_spline_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// A 7x7 grid of points on a sphere of radius `radius_mm` centred below the origin, with
    /// Gaussian height noise.
    fn sphere_spots(radius_mm: f64, half_mm: f64, noise_mm: f64, seed: u64) -> Vec<Point3<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, noise_mm.max(1e-12)).unwrap();
        let mut out = Vec::new();
        for i in 0..7 {
            for j in 0..7 {
                let x = -half_mm + 2.0 * half_mm * i as f64 / 6.0;
                let y = -half_mm + 2.0 * half_mm * j as f64 / 6.0;
                let z = (radius_mm * radius_mm - x * x - y * y).sqrt() - radius_mm;
                out.push(Point3::new(x, y, z + normal.sample(&mut rng)));
            }
        }
        out
    }

    #[test]
    fn the_quadratic_wins_on_a_small_noisy_sphere_patch() {
        let points = sphere_spots(120.0, 35.0, 0.1, 7);
        let fit = fit_surface(&points, &FitChoice::Auto { bandwidth_mm: 10.0 }).unwrap();
        assert_eq!(fit.surface.kind(), "quadratic", "{fit:?}");
        let (q, m) = (fit.loo_quadratic_mm.unwrap(), fit.loo_moving_mm.unwrap());
        assert!(q < m, "{q} {m}");
        // Noise 0.1 mm: the leave-one-out error is about the noise, slightly above.
        assert!((0.08..0.16).contains(&q), "{q}");
    }

    #[test]
    fn the_moving_fit_wins_on_a_noise_free_tight_sphere() {
        // A 40 mm sphere over +-30 mm: the quartic term is far beyond what eq 6 holds.
        let points = sphere_spots(40.0, 25.0, 0.0, 1);
        let fit = fit_surface(&points, &FitChoice::Auto { bandwidth_mm: 8.0 }).unwrap();
        assert_eq!(fit.surface.kind(), "moving", "{fit:?}");
    }

    #[test]
    fn the_spline_wins_on_a_ridge_and_follows_its_flanks() {
        // The ridged panel's analytic top (`RidgedPanel`), a 7x7 grid of 11.7 mm, turned 15
        // degrees, 0.03 mm of noise: the moving quadratics' slope between the spots is off by
        // more than a degree (h² f''' / 2), the spline's is not, and the spots' leave-one-out
        // error says so.
        let panel = crate::sim::truth::parts::RidgedPanel::default();
        let (c, s) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
        let height = |x: f64, y: f64| panel.height_mm(c * x + s * y, -s * x + c * y);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.03).unwrap();
        let mut spots = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                let (x, y) = (i as f64 * 11.7, j as f64 * 11.7);
                spots.push(Point3::new(x, y, height(x, y) + noise.sample(&mut rng)));
            }
        }
        let fit = fit_surface(&spots, &FitChoice::Auto { bandwidth_mm: 25.0 }).unwrap();
        assert_eq!(fit.surface.kind(), "spline", "{fit:?}");
        let (spline, moving) = (fit.loo_spline_mm.unwrap(), fit.loo_moving_mm.unwrap());
        assert!(spline < moving, "{spline} {moving}");
        let mut worst_deg: f64 = 0.0;
        for k in 0..=60 {
            // Along the flank, across the ridge: x from -15 to 15 mm at y = 15.
            let (x, y) = (-15.0 + k as f64 * 0.5, 15.0);
            let e = 1e-5;
            let p = (height(x + e, y) - height(x - e, y)) / (2.0 * e);
            let q = (height(x, y + e) - height(x, y - e)) / (2.0 * e);
            let truth = nalgebra::Vector3::new(-p, -q, 1.0).normalize();
            let local = fit
                .surface
                .local_from_base_point(&Point3::new(x, y, height(x, y)));
            let normal = fit.surface.normal_in_base(local.x, local.y).unwrap();
            worst_deg = worst_deg.max(normal.angle(&truth).to_degrees());
        }
        assert!(worst_deg < 1.0, "{worst_deg}");
    }

    /// The worst normal error (degrees) and height error (mm) of `choice`'s fit along the
    /// 60 mm square about the apex of the R120 sphere, spots on the 14 mm grid of
    /// `sphere_square60`, over `draws` draws of `noise_mm`.
    fn worst_on_the_square(choice: &FitChoice, noise_mm: f64, draws: u64) -> (f64, f64, String) {
        let radius_mm = 120.0;
        let height = |x: f64, y: f64| (radius_mm * radius_mm - x * x - y * y).sqrt() - radius_mm;
        let (mut normal_deg, mut height_mm, mut kinds): (f64, f64, Vec<&str>) = (0.0, 0.0, vec![]);
        for draw in 0..draws {
            let spots = sphere_spots(radius_mm, 42.0, noise_mm, 100 + draw);
            let fit = fit_surface(&spots, choice).unwrap();
            kinds.push(fit.surface.kind());
            let corners = [(-30.0, -30.0), (30.0, -30.0), (30.0, 30.0), (-30.0, 30.0)];
            for (k, from) in corners.iter().enumerate() {
                let to = corners[(k + 1) % 4];
                for step in 0..=30 {
                    let f = step as f64 / 30.0;
                    let (x, y) = (from.0 + (to.0 - from.0) * f, from.1 + (to.1 - from.1) * f);
                    let truth = Point3::new(x, y, height(x, y));
                    let normal = (truth - Point3::new(0.0, 0.0, -radius_mm)).normalize();
                    let local = fit.surface.local_from_base_point(&truth);
                    let fitted = fit.surface.normal_in_base(local.x, local.y).unwrap();
                    normal_deg = normal_deg.max(fitted.angle(&normal).to_degrees());
                    let z_mm = fit.surface.jet(local.x, local.y).unwrap().z_mm;
                    height_mm = height_mm.max((local.z - z_mm).abs());
                }
            }
        }
        kinds.dedup();
        (normal_deg, height_mm, kinds.join(","))
    }

    #[test]
    fn on_a_sphere_the_height_race_picks_a_moving_fit_and_the_spline_is_truer() {
        // The default (the spline) against the race of heights (Auto), on the analytic sphere
        // of `sphere_square60`: exact spots, then the twin's height scatter (0.035 mm, about
        // what its located spots show) over 12 draws.
        let race = FitChoice::Auto { bandwidth_mm: 25.0 };
        for (noise_mm, draws) in [(0.0, 1), (0.035, 12)] {
            let (spline_deg, spline_mm, kind) =
                worst_on_the_square(&FitChoice::Spline, noise_mm, draws);
            assert_eq!(kind, "spline");
            let (race_deg, race_mm, kinds) = worst_on_the_square(&race, noise_mm, draws);
            assert!(kinds.contains("moving"), "{kinds}");
            assert!(
                spline_deg < race_deg && spline_mm < race_mm,
                "noise {noise_mm} mm: spline {spline_deg:.3} deg {spline_mm:.4} mm, \
                 race ({kinds}) {race_deg:.3} deg {race_mm:.4} mm"
            );
            eprintln!(
                "noise {noise_mm} mm: spline {spline_deg:.3} deg {spline_mm:.4} mm, race ({kinds}) {race_deg:.3} deg {race_mm:.4} mm"
            );
        }
        // Exact spots: the sphere's quartic term is what eq 6 cannot hold, and the spline's
        // cubic bending between the spots holds it to a tenth of a degree.
        let (exact_deg, _, _) = worst_on_the_square(&FitChoice::Spline, 0.0, 1);
        assert!(exact_deg < 0.1, "{exact_deg}");
    }

    #[test]
    fn too_few_spots_are_refused_with_the_count() {
        let points = sphere_spots(120.0, 35.0, 0.0, 1);
        let error = fit_surface(&points[..5], &FitChoice::Quadratic).unwrap_err();
        assert_eq!(
            error.to_string(),
            "quadratic fit (eq 6): 5 points given, at least 6 are needed"
        );
    }
}
