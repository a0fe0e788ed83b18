//! The run's own accuracy, predicted before the torch, and the gate that stops a run that
//! cannot hold the job's tolerance (DESIGN section 1, the step between the motion plan and
//! the execution).
//!
//! Everything here is what the planner alone knows: the located spots, the fit, the views and
//! their residuals, the mapped path, the correction visits. Never the twin's truth.
//!
//! **The fit's own uncertainty along the path.** The spline (and the single quadratic) is a
//! linear smoother: its height and slope at a point are rows of weights times the spots'
//! heights ([`crate::surface::spline_fit::SplineFit::influence_at`]). Leaving spot i out moves the fit at x by
//! `-e_i L_i(x)`, with `e_i` the spot's exact leave-one-out residual (a penalised least-squares
//! fit without a spot is the fit with that spot's height replaced by the reduced fit's own
//! value there). The jackknife over the spots turns these into a standard error of the height
//! and of the slope at every mapped point: small where many spots agree around the path,
//! large where the path leans on a few spots (the hull's edge, beyond it, a mismatched spot
//! the fit bends to). Beyond the spots' hull the data say nothing of the curvature: a point
//! `d` mm outside is charged a share of the fit's own curvature `k`, `s k d² / 2` of height
//! and `s k d` of tilt ([`EXTRAPOLATION_SHARE`]).
//!
//! **The views and the correction.** A camera's view residual in pixels over its scale (eq 1)
//! is its misfit in mm. Where the correction visits measured the path's own poses, the misfit
//! there is absorbed (the local skewing), and what is left is the cameras' misfit combined by
//! eq 3: their root sum of squares over their count. Without visits it is `COVERAGE` times the
//! worst camera's. The visits' scatter about their smoothed offsets and, on a closed path, the
//! two end visits' mismatch are the markers' own location error at the path's poses.
//!
//! **The bounds.** At each mapped point, height = `COVERAGE` x the root sum of squares of the
//! fit's height error and the correction's (or the smoothing's bias, where larger), plus the
//! views' term and the extrapolation charge, and [`FLOOR_MM`] in quadrature; orientation =
//! `TILT_COVERAGE` x the root sum of squares of the fit's tilt error and the views' (their
//! term over the markers' spread: how far the views can turn the tool's frame), or the bias,
//! plus the extrapolation charge, and [`FLOOR_DEG`] in quadrature. The trace (the tool point
//! across the path, and the start) moves with the views, the correction, the closure and,
//! where the path climbs a slope, with the height error times the slope, [`FLOOR_MM`] in
//! quadrature. Each bound is the largest along the path. The constants were calibrated on the
//! twin over random what-if scenes (`docs/accuracy.md`, "The self-check"), not on the shipped
//! scenes.
//!
//! **The smoothing's bias.** The spline's smoothing is the one-standard-error rule's: the
//! smoothest candidate whose leave-one-out error the spots cannot tell from the smallest.
//! What it may have smoothed away of the shape is the difference, at each point, between the
//! chosen fit and the candidate of the smallest leave-one-out error. That difference holds the
//! less smoothed candidate's own noise too, which its own jackknife over the same residuals
//! measures: the bias is the difference with that noise taken off in quadrature, and it is
//! not added to the jackknife's term: each bound takes the larger of the two (on a 73 mm
//! sphere whose grid lost half its spots, the jackknife said 0.7 degrees of tilt, the
//! difference 3.9, and the run tilted 3.5; on the pipe elbow's crown, where the chosen fit is
//! the quartic and the least smoothed candidate follows the spots' noise, the difference said
//! up to 1.1 degrees and the runs tilted 0.26 to 0.49).

use nalgebra::{DMatrix, DVector, Point2, Point3, Vector3};

use super::calibrate::CameraView;
use super::characterize::LocatedSpot;
use super::fit::{FittedSurface, SurfaceFit};
use super::refine::PathCorrection;
use crate::plan::MappedPath;
use crate::surface::SurfaceModel;
use crate::surface::quadratic_fit::QuadraticFit;
use crate::vision::ViewSample;

/// What a run must hold (the job's `[tolerance]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// The largest height, trace or start error accepted, mm.
    pub position_mm: f64,
    /// The largest tilt of the tool from the surface normal accepted, degrees.
    pub orientation_deg: f64,
}

impl Default for Tolerance {
    /// The paper's cutting requirement: 1 mm and 1 degree.
    fn default() -> Self {
        Self {
            position_mm: 1.0,
            orientation_deg: 1.0,
        }
    }
}

/// How many standard errors a height or trace bound spans.
pub const COVERAGE: f64 = 3.0;

/// How many standard errors the orientation bound spans. The jackknife's slope error is itself
/// generous (a slope is a difference of heights, and the jackknife overstates the spread of a
/// difference): one standard error, or the smoothing's bias where that is larger, covered the
/// measured tilt in 136 of 138 calibration runs (docs/accuracy.md, "The self-check").
pub const TILT_COVERAGE: f64 = 1.0;

/// The height and trace error no term of the planner's sees, mm, added in quadrature: the
/// arm's tracking and repeatability, the views' misfit between the correction visits, the
/// judge's sampling. It sets the bound of a well-supported run (0.3 to 0.4 mm) and hardly
/// moves one near 1 mm.
pub const FLOOR_MM: f64 = 0.3;

/// The tilt no term of the planner's sees, degrees, added in quadrature: the arm's own
/// orientation error (its kinematic errors turn the tool by tenths of a degree, and the
/// correction moves the tool point only), a meshed part's facets, the arm's tracking. It sets
/// the bound of a well-supported run (0.3 to 0.4 degrees) and hardly moves one near 1 degree.
pub const FLOOR_DEG: f64 = 0.3;

/// The share of the fit's own curvature a point beyond the spots' hull is charged (per mm of
/// tilt, half per mm² of height). The mapping never goes beyond the footprint's 5 mm margin,
/// and beyond the hull the jackknife grows by itself (the reduced fits disagree there); this
/// charge is what no spot can tell: a curvature that changes by a tenth past the last spot
/// (on new-scene's torus quarter, 4.8 mm beyond the hull, the spline's tilt there was 0.37
/// degrees off against a bound of 0.82 with this share).
pub const EXTRAPOLATION_SHARE: f64 = 0.1;

/// One mapped path point's prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct PointPrediction {
    /// Arc length along the whole path from its start, mm.
    pub s_mm: f64,
    pub point_in_base: Point3<f64>,
    /// How far beyond the located spots' hull, mm (0 inside).
    pub outside_support_mm: f64,
    /// Predicted height error bound, mm.
    pub height_mm: f64,
    /// Predicted orientation error bound, degrees.
    pub orientation_deg: f64,
    /// Where camera 0 sees the point (the views' model), px.
    pub pixel_in_camera0: Point2<f64>,
}

/// The terms the bounds are made of, for the report and the calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionTerms {
    /// Located spots the fit used.
    pub spots_used: usize,
    /// The most spots a camera saw in its region.
    pub spots_seen: usize,
    /// The fit's leave-one-out RMS at its chosen smoothing, mm.
    pub fit_loo_mm: f64,
    /// The fit's largest jackknife height error along the path, mm (one standard error).
    pub fit_height_mm: f64,
    /// The fit's largest jackknife tilt error along the path, degrees (one standard error).
    pub fit_tilt_deg: f64,
    /// The largest difference along the path between the chosen spline and the one of the
    /// smallest leave-one-out error: height mm and tilt degrees.
    pub fit_bias_mm: f64,
    pub fit_bias_deg: f64,
    /// The farthest mapped point beyond the located spots' hull, mm.
    pub outside_support_mm: f64,
    /// The extrapolation charge there: height mm and tilt degrees.
    pub extrapolation_mm: f64,
    pub extrapolation_deg: f64,
    /// Per camera, the view residual (RMS px).
    pub view_rms_px: Vec<f64>,
    /// What the views' misfit (residual over scale) leaves at the path, mm: with correction
    /// visits, the cameras' root sum of squares over their count; without, `COVERAGE` times
    /// the worst camera's.
    pub view_error_mm: f64,
    /// Per camera, the calibration samples within the path's reach (its centre's distance plus
    /// the calibration's own spread).
    pub marker_samples_near_path: Vec<usize>,
    /// The correction visits' RMS scatter about their smoothed offsets, mm (None: no
    /// correction).
    pub correction_scatter_mm: Option<f64>,
    /// The closed path's two end visits apart, mm.
    pub correction_closure_mm: Option<f64>,
    /// The mapped path's own closure gap, mm.
    pub closure_gap_mm: f64,
    /// The steepest slope along the path in the fit's frame (tan of the tilt).
    pub max_slope: f64,
}

/// What stands between the run and its tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// The path reaches beyond the located spots.
    Unsupported,
    /// The spots around the path disagree, or too few carry it.
    FitUncertain,
    /// The views locate too coarsely.
    Views,
    /// The correction visits disagree.
    Correction,
    /// The mapped path does not close.
    Closure,
}

impl Cause {
    /// A short name for reports and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Cause::Unsupported => "unsupported",
            Cause::FitUncertain => "fit",
            Cause::Views => "views",
            Cause::Correction => "correction",
            Cause::Closure => "closure",
        }
    }
}

/// A stretch of the path whose predicted error exceeds the tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct UnsupportedSpan {
    pub from_s_mm: f64,
    pub to_s_mm: f64,
    /// The stretch's points in camera 0, px.
    pub pixels_in_camera0: Vec<Point2<f64>>,
    /// The stretch's mapped points, base frame (for the console to draw in every camera).
    pub points_in_base: Vec<Point3<f64>>,
}

/// The predicted error of a run, before the trace.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Bound on the largest height error along the path, mm.
    pub height_mm: f64,
    /// Bound on the largest tilt of the tool from the true normal, degrees.
    pub orientation_deg: f64,
    /// Bound on the trace error (the tool point across the path) and the start error, mm.
    pub trace_mm: f64,
    pub terms: PredictionTerms,
    /// Every mapped point's prediction.
    pub points: Vec<PointPrediction>,
}

impl Prediction {
    /// The position bound the tolerance's `position_mm` is held against: the larger of the
    /// height and the trace bound.
    pub fn position_mm(&self) -> f64 {
        self.height_mm.max(self.trace_mm)
    }

    /// Whether the bounds lie within `tolerance`.
    pub fn within(&self, tolerance: &Tolerance) -> bool {
        self.position_mm() <= tolerance.position_mm
            && self.orientation_deg <= tolerance.orientation_deg
    }

    /// The term that weighs most in the largest excess over `tolerance`.
    pub fn cause(&self, tolerance: &Tolerance) -> Cause {
        let t = &self.terms;
        let position_excess = self.position_mm() / tolerance.position_mm;
        let orientation_excess = self.orientation_deg / tolerance.orientation_deg;
        if orientation_excess >= position_excess {
            if t.extrapolation_deg >= TILT_COVERAGE * t.fit_tilt_deg {
                return Cause::Unsupported;
            }
            return Cause::FitUncertain;
        }
        let candidates = [
            (Cause::Unsupported, t.extrapolation_mm),
            (Cause::FitUncertain, COVERAGE * t.fit_height_mm),
            (Cause::Views, t.view_error_mm),
            (
                Cause::Correction,
                COVERAGE * t.correction_scatter_mm.unwrap_or(0.0)
                    + t.correction_closure_mm.unwrap_or(0.0),
            ),
            (Cause::Closure, t.closure_gap_mm),
        ];
        candidates
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(Cause::FitUncertain, |c| c.0)
    }

    /// The stretches of the path whose point bounds exceed `tolerance` or lie beyond the spots.
    pub fn unsupported_spans(&self, tolerance: &Tolerance) -> Vec<UnsupportedSpan> {
        let mut spans: Vec<UnsupportedSpan> = Vec::new();
        let mut open = false;
        for point in &self.points {
            let bad = point.outside_support_mm > 0.0
                || point.height_mm > tolerance.position_mm
                || point.orientation_deg > tolerance.orientation_deg;
            match (bad, open, spans.last_mut()) {
                (true, true, Some(span)) => {
                    span.to_s_mm = point.s_mm;
                    span.pixels_in_camera0.push(point.pixel_in_camera0);
                    span.points_in_base.push(point.point_in_base);
                }
                (true, _, _) => spans.push(UnsupportedSpan {
                    from_s_mm: point.s_mm,
                    to_s_mm: point.s_mm,
                    pixels_in_camera0: vec![point.pixel_in_camera0],
                    points_in_base: vec![point.point_in_base],
                }),
                _ => {}
            }
            open = bad;
        }
        spans
    }

    /// One line: the bounds against `tolerance` and the verdict.
    pub fn summary(&self, tolerance: &Tolerance) -> String {
        format!(
            "height {:.2} mm, trace {:.2} mm, orientation {:.2} deg against {:.2} mm and {:.2} deg: {}",
            self.height_mm,
            self.trace_mm,
            self.orientation_deg,
            tolerance.position_mm,
            tolerance.orientation_deg,
            if self.within(tolerance) {
                "within".to_string()
            } else {
                format!("beyond ({})", self.cause(tolerance).name())
            }
        )
    }

    /// What to change, in words, for `cause`.
    pub fn remedy(&self, tolerance: &Tolerance) -> String {
        let t = &self.terms;
        match self.cause(tolerance) {
            Cause::Unsupported => format!(
                "the path runs up to {:.1} mm beyond the {} located spots: aim the laser grid at the \
                 path's centre, widen its pitch, move the cameras so that both see the grid's \
                 outer rows, or choose a smaller outline",
                t.outside_support_mm, t.spots_used
            ),
            Cause::FitUncertain => format!(
                "{} of {} spots carry the fit and they disagree near the path (jackknife: {:.2} mm, \
                 {:.2} deg; leave-one-out {:.2} mm): more spots along the path (re-aim the laser, \
                 move the cameras so both see the grid), a smaller outline, or a second patch",
                t.spots_used, t.spots_seen, t.fit_height_mm, t.fit_tilt_deg, t.fit_loo_mm
            ),
            Cause::Views => format!(
                "the views locate to {:.2} mm (residuals {} px): calibrate over a box nearer the \
                 path, with more poses, or move the cameras closer",
                t.view_error_mm,
                t.view_rms_px
                    .iter()
                    .map(|r| format!("{r:.2}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Cause::Correction => format!(
                "the correction visits disagree by {:.2} mm (closure {:.2} mm): check that every \
                 camera sees the markers along the path",
                t.correction_scatter_mm.unwrap_or(0.0),
                t.correction_closure_mm.unwrap_or(0.0)
            ),
            Cause::Closure => format!(
                "the mapped path leaves a {:.2} mm closure gap: try --strategy balanced",
                t.closure_gap_mm
            ),
        }
    }
}

/// What the prediction reads.
pub struct Evidence<'a> {
    pub spots: &'a [LocatedSpot],
    /// In-region blob counts per camera.
    pub region_blobs: &'a [usize],
    pub fit: &'a SurfaceFit,
    pub views: &'a [CameraView],
    /// Calibration samples per camera.
    pub samples: &'a [Vec<ViewSample>],
    pub mapped: &'a MappedPath,
    pub correction: Option<&'a PathCorrection>,
    /// The tool markers' RMS distance from their centroid, mm.
    pub marker_spread_mm: f64,
}

/// A linear smoother's rows at a point and the spots' leave-one-out residuals.
enum Smoother<'a> {
    Spline(&'a crate::surface::spline_fit::SplineFit),
    Blend(&'a crate::surface::blend::PatchBlend, Vec<f64>),
    Quadratic(QuadraticSmoother),
}

/// The single quadratic of eq 6 as a linear smoother (scaled coordinates).
struct QuadraticSmoother {
    scale_mm: f64,
    /// (P^T P)^-1 P^T, 6 x n.
    coefficients_from_heights: DMatrix<f64>,
    loo_residuals_mm: Vec<f64>,
}

impl QuadraticSmoother {
    fn new(fit: &QuadraticFit) -> Option<Self> {
        let points = fit.points_in_local();
        let n = points.len();
        let scale_mm = fit.footprint().radius_mm().max(1e-9);
        let row = |p: &Point3<f64>| {
            let (u, v) = (p.x / scale_mm, p.y / scale_mm);
            [1.0, u, v, u * u, u * v, v * v]
        };
        let design = DMatrix::from_fn(n, 6, |i, c| row(&points[i])[c]);
        let normal = (design.transpose() * &design).try_inverse()?;
        let coefficients_from_heights = &normal * design.transpose();
        let heights = DVector::from_iterator(n, points.iter().map(|p| p.z));
        let coefficients = &coefficients_from_heights * &heights;
        let loo_residuals_mm = (0..n)
            .map(|i| {
                let r = row(&points[i]);
                let fitted: f64 = (0..6).map(|c| r[c] * coefficients[c]).sum();
                let own: f64 = (0..6)
                    .map(|c| r[c] * coefficients_from_heights[(c, i)])
                    .sum();
                (points[i].z - fitted) / (1.0 - own).max(1e-12)
            })
            .collect();
        Some(Self {
            scale_mm,
            coefficients_from_heights,
            loo_residuals_mm,
        })
    }

    fn influence_at(&self, x_mm: f64, y_mm: f64) -> [DVector<f64>; 3] {
        let (u, v) = (x_mm / self.scale_mm, y_mm / self.scale_mm);
        let s = self.scale_mm;
        let rows = [
            [1.0, u, v, u * u, u * v, v * v],
            [0.0, 1.0 / s, 0.0, 2.0 * u / s, v / s, 0.0],
            [0.0, 0.0, 1.0 / s, 0.0, u / s, 2.0 * v / s],
        ];
        std::array::from_fn(|d| {
            let r = nalgebra::RowDVector::from_row_slice(&rows[d]);
            (r * &self.coefficients_from_heights).transpose()
        })
    }
}

impl Smoother<'_> {
    fn influence_at(&self, x_mm: f64, y_mm: f64) -> [DVector<f64>; 3] {
        match self {
            Smoother::Spline(fit) => fit.influence_at(x_mm, y_mm),
            Smoother::Blend(fit, _) => fit.influence_at(x_mm, y_mm),
            Smoother::Quadratic(fit) => fit.influence_at(x_mm, y_mm),
        }
    }

    fn loo_residuals_mm(&self) -> &[f64] {
        match self {
            Smoother::Spline(fit) => fit.loo_residuals_mm(),
            Smoother::Blend(_, loo) => loo,
            Smoother::Quadratic(fit) => &fit.loo_residuals_mm,
        }
    }
}

/// Jackknife standard errors of the height (mm) and of the slope (per mm) at a point, from the
/// smoother's rows there and the spots' leave-one-out residuals.
fn jackknife(rows: &[DVector<f64>; 3], loo_mm: &[f64]) -> (f64, f64) {
    let n = loo_mm.len();
    if n < 2 {
        return (0.0, 0.0);
    }
    let shifts = |d: usize| -> Vec<f64> { (0..n).map(|i| -loo_mm[i] * rows[d][i]).collect() };
    let spread = |values: &[f64]| {
        let mean = values.iter().sum::<f64>() / n as f64;
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() * (n - 1) as f64 / n as f64
    };
    let height = spread(&shifts(0)).sqrt();
    let slope = (spread(&shifts(1)) + spread(&shifts(2))).sqrt();
    (height, slope)
}

/// The largest principal curvature's magnitude of a jet, 1/mm.
fn curvature_per_mm(jet: &crate::surface::SurfaceJet) -> f64 {
    let grow = 1.0 + jet.p * jet.p + jet.q * jet.q;
    let (r, s, t) = (jet.r, jet.s, jet.t);
    let mean = 0.5 * (r + t);
    let radius = (0.25 * (r - t).powi(2) + s * s).sqrt();
    (mean.abs() + radius) / grow.powf(1.5)
}

/// The views' terms: each camera's residual (px), and what their misfit leaves at the path
/// (mm). Where correction visits measured the path's own poses, the misfit there is absorbed
/// (camera-space manipulation's local skewing) and what is left is the cameras' misfit
/// (residual over scale) combined by eq 3, their root sum of squares over their count, once;
/// without them, the worst camera's misfit, `COVERAGE` times.
fn view_terms(evidence: &Evidence<'_>) -> (Vec<f64>, f64) {
    let view_rms_px: Vec<f64> = evidence
        .views
        .iter()
        .map(|v| v.estimate().rms_residual_px)
        .collect();
    let camera_errors_mm: Vec<f64> = evidence
        .views
        .iter()
        .zip(&view_rms_px)
        .map(|(v, rms)| rms / v.params().scale_px_per_mm().max(1e-9))
        .collect();
    let corrected = evidence
        .correction
        .is_some_and(|c| c.offsets_in_base.len() >= 2);
    let view_error_mm = if corrected {
        camera_errors_mm.iter().map(|e| e * e).sum::<f64>().sqrt()
            / camera_errors_mm.len().max(1) as f64
    } else {
        COVERAGE * camera_errors_mm.iter().copied().fold(0.0, f64::max)
    };
    (view_rms_px, view_error_mm)
}

/// The correction's terms: the visits' RMS scatter about their smoothed offsets, and the closed
/// path's end mismatch (mm; `None` without visits).
fn correction_terms(correction: Option<&PathCorrection>) -> (Option<f64>, Option<f64>) {
    match correction {
        Some(c) if !c.offsets_in_base.is_empty() => {
            let n = c
                .offsets_in_base
                .len()
                .min(c.measured_offsets_in_base.len());
            let sum: f64 = (0..n)
                .map(|i| (c.measured_offsets_in_base[i] - c.offsets_in_base[i]).norm_squared())
                .sum();
            (
                Some((sum / n.max(1) as f64).sqrt()),
                Some(c.closure_mismatch_mm),
            )
        }
        _ => (None, None),
    }
}

/// What the chosen smoothing may have smoothed away at local (x, y), in height (mm) and tilt
/// (rad) (0 for the other fits): the candidate of the smallest leave-one-out error against
/// the chosen one, less what the spots' noise alone puts between them. The difference d of
/// two linear smoothers is itself one, (L_least - L_chosen) z, so its noise has the
/// jackknife's standard error `se` over the same leave-one-out residuals, and the shape the
/// chosen fit may lack is sqrt(max(0, d² - se²)) (E d² = bias² + se²). Without that, a
/// least-smoothed candidate that follows every spot's noise charged its noise as a bias: a
/// degree of tilt where the elbow's chosen quartic measured 0.5.
fn smoothing_bias(
    fit: &FittedSurface,
    loo: Option<&[f64]>,
    x_mm: f64,
    y_mm: f64,
    slope: f64,
) -> (f64, f64) {
    let ([chosen, least], rows) = match fit {
        FittedSurface::Blend(blend) => (
            blend.chosen_and_least_smoothed_at(x_mm, y_mm),
            blend.least_minus_chosen_influence_at(x_mm, y_mm),
        ),
        FittedSurface::Spline(spline) => (
            spline.chosen_and_least_smoothed_at(x_mm, y_mm),
            spline.least_minus_chosen_influence_at(x_mm, y_mm),
        ),
        _ => return (0.0, 0.0),
    };
    let (height_se, slope_se) = loo.map_or((0.0, 0.0), |loo| jackknife(&rows, loo));
    let height = (least[0] - chosen[0]).abs();
    let slope_difference = (least[1] - chosen[1]).hypot(least[2] - chosen[2]);
    let beyond_noise = |d: f64, se: f64| (d * d - se * se).max(0.0).sqrt();
    (
        beyond_noise(height, height_se),
        beyond_noise(slope_difference, slope_se) / (1.0 + slope * slope),
    )
}

/// The fit's leave-one-out RMS, mm (its RMS residual where nothing was left out).
fn fit_loo_mm(fit: &SurfaceFit, loo: Option<&[f64]>) -> f64 {
    match &fit.surface {
        FittedSurface::Spline(spline) => spline.loo_mm(),
        FittedSurface::Blend(blend) => blend.loo_mm(),
        _ => loo.map_or(fit.rms_mm, |l| {
            (l.iter().map(|e| e * e).sum::<f64>() / l.len().max(1) as f64).sqrt()
        }),
    }
}

/// Per camera, the marker samples near the path: within the path's radius plus the samples'
/// own spread of its centre (horizontal, base frame).
fn marker_samples_near_path(evidence: &Evidence<'_>) -> Vec<usize> {
    let centre = evidence
        .mapped
        .points
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.in_base.coords)
        / evidence.mapped.points.len().max(1) as f64;
    let reach_mm = evidence
        .mapped
        .points
        .iter()
        .map(|p| (p.in_base.coords - centre).xy().norm())
        .fold(0.0, f64::max)
        + NEAR_PATH_MM;
    evidence
        .samples
        .iter()
        .map(|samples| {
            samples
                .iter()
                .filter(|s| (s.point_in_base.coords - centre).xy().norm() <= reach_mm)
                .count()
        })
        .collect()
}

/// Predict the run's errors from what the planner knows ([`Evidence`]).
pub fn predict(evidence: &Evidence<'_>) -> Prediction {
    let fit = &evidence.fit.surface;
    // The moving fit is smoothed by the global quadratic's rows here (its own are local).
    let smoother = match fit {
        FittedSurface::Spline(spline) => Some(Smoother::Spline(spline)),
        FittedSurface::Blend(blend) => Some(Smoother::Blend(blend, blend.loo_residuals_mm())),
        other => QuadraticSmoother::new(other.global()).map(Smoother::Quadratic),
    };
    let local_from_base = fit.base_from_local().inverse();
    let footprint = fit.global().footprint();
    let (correction_scatter_mm, correction_closure_mm) = correction_terms(evidence.correction);
    let correction_mm = correction_scatter_mm.unwrap_or(0.0);
    let closure_mm = correction_closure_mm.unwrap_or(0.0);
    let (view_rms_px, view_error_mm) = view_terms(evidence);
    // An open (naive) path's gap is the surface's own (the ideal path has it too): only a
    // strategy that closes the path owes it.
    let closure_gap_mm = if evidence.mapped.strategy == crate::plan::Strategy::Naive {
        0.0
    } else {
        evidence.mapped.closure_gap_mm
    };
    // Along the path.
    let loo = smoother.as_ref().map(Smoother::loo_residuals_mm);
    let mut points = Vec::with_capacity(evidence.mapped.points.len());
    let (mut fit_height_mm, mut fit_tilt_deg) = (0.0f64, 0.0f64);
    let (mut fit_bias_mm, mut fit_bias_deg) = (0.0f64, 0.0f64);
    let mut height_core_max_mm = 0.0f64;
    let (mut outside_support_mm, mut extrapolation_mm, mut extrapolation_deg) = (0.0f64, 0.0, 0.0);
    let mut max_slope = 0.0f64;
    let global_jet = |x: f64, y: f64| {
        crate::surface::quadratic_fit::quadratic_jet(&fit.global().coefficients(), x, y)
    };
    let mut s_mm = 0.0;
    let mut previous: Option<Point3<f64>> = None;
    for point in &evidence.mapped.points {
        s_mm += previous.map_or(0.0, |p| (point.in_base - p).norm());
        previous = Some(point.in_base);
        let local = local_from_base * point.in_base;
        let outside = footprint.distance_outside_mm(&Point2::new(local.x, local.y));
        let jet = fit
            .jet(local.x, local.y)
            .unwrap_or_else(|_| global_jet(local.x, local.y));
        let slope = (jet.p * jet.p + jet.q * jet.q).sqrt();
        let (height_se, slope_se) = match (&smoother, loo) {
            (Some(smoother), Some(loo)) => jackknife(&smoother.influence_at(local.x, local.y), loo),
            _ => (evidence.fit.rms_mm, 0.0),
        };
        let tilt_se_rad = slope_se / (1.0 + slope * slope);
        // What the chosen smoothing may have smoothed away: the candidate of the smallest
        // leave-one-out error against the chosen one, beyond their difference's noise (a
        // bias: taken as the larger, not squared in).
        let (bias_mm, bias_rad) = smoothing_bias(fit, loo, local.x, local.y, slope);
        fit_bias_mm = fit_bias_mm.max(bias_mm);
        fit_bias_deg = fit_bias_deg.max(bias_rad.to_degrees());
        let curvature = curvature_per_mm(&jet);
        let extra_mm = EXTRAPOLATION_SHARE * 0.5 * curvature * outside * outside;
        let extra_rad = EXTRAPOLATION_SHARE * curvature * outside;
        let height_core_mm =
            (COVERAGE * height_se.hypot(correction_mm)).max(bias_mm) + view_error_mm + extra_mm;
        let height_mm = height_core_mm.hypot(FLOOR_MM);
        height_core_max_mm = height_core_max_mm.max(height_core_mm);
        let view_tilt_rad = view_error_mm / evidence.marker_spread_mm.max(1.0);
        let orientation_deg = ((TILT_COVERAGE * tilt_se_rad.hypot(view_tilt_rad)).max(bias_rad)
            + extra_rad)
            .to_degrees()
            .hypot(FLOOR_DEG);
        fit_height_mm = fit_height_mm.max(height_se);
        fit_tilt_deg = fit_tilt_deg.max(tilt_se_rad.to_degrees());
        outside_support_mm = outside_support_mm.max(outside);
        extrapolation_mm = f64::max(extrapolation_mm, extra_mm);
        extrapolation_deg = f64::max(extrapolation_deg, extra_rad.to_degrees());
        max_slope = max_slope.max(slope);
        points.push(PointPrediction {
            s_mm,
            point_in_base: point.in_base,
            outside_support_mm: outside,
            height_mm,
            orientation_deg,
            pixel_in_camera0: evidence
                .views
                .first()
                .map_or(Point2::origin(), |v| v.project(&point.in_base)),
        });
    }
    let height_bound = points.iter().map(|p| p.height_mm).fold(0.0, f64::max);
    let orientation_bound = points.iter().map(|p| p.orientation_deg).fold(0.0, f64::max);
    // The trace: the views, the correction and the closure across the path; a height error
    // where the path climbs moves the tool point along the slope.
    let trace_mm = (view_error_mm
        + COVERAGE * correction_mm
        + closure_mm
        + closure_gap_mm
        + height_core_max_mm * max_slope.min(1.0))
    .hypot(FLOOR_MM);
    Prediction {
        height_mm: height_bound,
        orientation_deg: orientation_bound,
        trace_mm,
        terms: PredictionTerms {
            spots_used: evidence.spots.len(),
            spots_seen: evidence.region_blobs.iter().copied().max().unwrap_or(0),
            fit_loo_mm: fit_loo_mm(evidence.fit, loo),
            fit_height_mm,
            fit_tilt_deg,
            fit_bias_mm,
            fit_bias_deg,
            outside_support_mm,
            extrapolation_mm,
            extrapolation_deg,
            view_rms_px,
            view_error_mm,
            marker_samples_near_path: marker_samples_near_path(evidence),
            correction_scatter_mm,
            correction_closure_mm,
            closure_gap_mm,
            max_slope,
        },
        points,
    }
}

/// A calibration sample counts as near the path within the path's own radius plus this, mm.
pub const NEAR_PATH_MM: f64 = 20.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::quadratic_fit::{QuadraticFitOptions, fit_quadratic};

    /// A noisy paraboloid's spots on a 7 x 7 grid, 10 mm apart.
    fn spots(noise_mm: f64) -> Vec<Point3<f64>> {
        let mut spots = Vec::new();
        for (k, (i, j)) in (-3..=3)
            .flat_map(|i| (-3..=3).map(move |j| (i, j)))
            .enumerate()
        {
            let (x, y) = (10.0 * i as f64, 10.0 * j as f64);
            // A deterministic spread of +-noise (no generator needed).
            let wobble = noise_mm * ((k * 7919 % 13) as f64 / 6.0 - 1.0);
            spots.push(Point3::new(x, y, 300.0 - (x * x + y * y) / 240.0 + wobble));
        }
        spots
    }

    #[test]
    fn the_quadratic_leave_one_out_residuals_are_the_refits_without_each_spot() {
        let fit = fit_quadratic(&spots(0.05), &QuadraticFitOptions::default()).unwrap();
        let smoother = QuadraticSmoother::new(&fit).unwrap();
        let local = fit.points_in_local();
        let scale = smoother.scale_mm;
        let row = |p: &Point3<f64>| {
            let (u, v) = (p.x / scale, p.y / scale);
            [1.0, u, v, u * u, u * v, v * v]
        };
        for i in [0, 17, 24, 48] {
            // Least squares over the other spots, in the same frame, by the normal equations.
            let rest: Vec<&Point3<f64>> = local
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != i)
                .map(|(_, p)| p)
                .collect();
            let design = DMatrix::from_fn(rest.len(), 6, |r, c| row(rest[r])[c]);
            let heights = DVector::from_iterator(rest.len(), rest.iter().map(|p| p.z));
            let coefficients = (design.transpose() * &design).try_inverse().unwrap()
                * design.transpose()
                * heights;
            let at: f64 = (0..6).map(|c| row(&local[i])[c] * coefficients[c]).sum();
            let expected = local[i].z - at;
            let got = smoother.loo_residuals_mm[i];
            assert!(
                (got - expected).abs() < 1e-9,
                "spot {i}: {got} against {expected}"
            );
        }
    }

    fn point(s_mm: f64, outside_support_mm: f64, orientation_deg: f64) -> PointPrediction {
        PointPrediction {
            s_mm,
            point_in_base: Point3::new(s_mm, 0.0, 0.0),
            outside_support_mm,
            height_mm: 0.2,
            orientation_deg,
            pixel_in_camera0: Point2::new(s_mm, 1.0),
        }
    }

    #[test]
    fn the_stretches_beyond_the_tolerance_are_the_runs_of_points_beyond_it() {
        let points = vec![
            point(0.0, 0.0, 0.3),
            point(1.0, 2.0, 0.3),
            point(2.0, 0.0, 1.5),
            point(3.0, 0.0, 0.3),
            point(4.0, 0.0, 2.0),
        ];
        let prediction = Prediction {
            height_mm: 0.2,
            orientation_deg: 2.0,
            trace_mm: 0.3,
            terms: PredictionTerms {
                spots_used: 30,
                spots_seen: 49,
                fit_loo_mm: 0.1,
                fit_height_mm: 0.02,
                fit_tilt_deg: 0.5,
                fit_bias_mm: 0.0,
                fit_bias_deg: 0.0,
                outside_support_mm: 2.0,
                extrapolation_mm: 0.0,
                extrapolation_deg: 0.0,
                view_rms_px: vec![0.1, 0.1],
                view_error_mm: 0.1,
                marker_samples_near_path: vec![10, 10],
                correction_scatter_mm: None,
                correction_closure_mm: None,
                closure_gap_mm: 0.0,
                max_slope: 0.2,
            },
            points,
        };
        let tolerance = Tolerance::default();
        assert!(!prediction.within(&tolerance));
        assert_eq!(prediction.cause(&tolerance), Cause::FitUncertain);
        let spans = prediction.unsupported_spans(&tolerance);
        let ranges: Vec<(f64, f64)> = spans.iter().map(|s| (s.from_s_mm, s.to_s_mm)).collect();
        assert_eq!(ranges, [(1.0, 2.0), (4.0, 4.0)]);
        assert_eq!(spans[0].points_in_base.len(), 2);
        assert_eq!(spans[0].pixels_in_camera0[1], Point2::new(2.0, 1.0));
        assert!(prediction.summary(&tolerance).contains("beyond (fit)"));
    }

    #[test]
    fn the_jackknife_grows_beyond_the_spots_and_with_their_noise() {
        let quiet = fit_quadratic(&spots(0.01), &QuadraticFitOptions::default()).unwrap();
        let noisy = fit_quadratic(&spots(0.1), &QuadraticFitOptions::default()).unwrap();
        let error_at = |fit: &QuadraticFit, x: f64, y: f64| {
            let smoother = QuadraticSmoother::new(fit).unwrap();
            jackknife(&smoother.influence_at(x, y), &smoother.loo_residuals_mm)
        };
        let (inside_h, inside_s) = error_at(&noisy, 0.0, 0.0);
        let (edge_h, edge_s) = error_at(&noisy, 30.0, 30.0);
        let (beyond_h, beyond_s) = error_at(&noisy, 45.0, 45.0);
        assert!(
            inside_h < edge_h && edge_h < beyond_h,
            "{inside_h} {edge_h} {beyond_h}"
        );
        assert!(
            inside_s < edge_s && edge_s < beyond_s,
            "{inside_s} {edge_s} {beyond_s}"
        );
        // Ten times the noise, ten times the error (the smoother is linear).
        let (quiet_h, _) = error_at(&quiet, 0.0, 0.0);
        assert!(
            (inside_h / quiet_h - 10.0).abs() < 0.5,
            "{inside_h} / {quiet_h}"
        );
    }
}
