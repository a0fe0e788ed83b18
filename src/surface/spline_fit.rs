//! A smoothing spline over the spots: eq 6's quadratic plus a penalised correction,
//!
//! z(x, y) = a0 + a1 u + a2 v + a3 u² + a4 u v + a5 v² + sum_j w_j phi(|(u, v) - (u_j, v_j)|),
//!
//! in the local frame of the global fit ([`super::quadratic_fit`]), u = x / s, v = y / s with s
//! the footprint's radius, phi(r) = -r⁴ ln r (the polyharmonic kernel whose null space is the
//! quadratics: the weights are orthogonal to every quadratic over the spots). It minimises
//!
//! sum_i (z_i - z(x_i))² + mu J(z), J = the integral of the squared third derivatives,
//!
//! so the penalty charges only what eq 6 cannot hold: with mu large the spline is the paper's
//! single quadratic, with mu small it interpolates the spots. Between the spots it bends like a
//! cubic, so a surface whose curvature changes within a spot spacing (a ridge's flank) keeps its
//! slope there, where a local quadratic's slope is off by about h² f''' / 2.
//!
//! mu is chosen from the spots: the exact leave-one-out residuals of a linear smoother,
//! e_i = r_i / (1 - A_ii), over a grid of mu, and then the smoothest mu whose mean squared
//! leave-one-out error lies within one standard error of the smallest (the one-standard-error
//! rule). The leave-one-out error measures heights at the spots; the tool's orientation needs
//! the slope, whose noise grows faster than the height's as mu falls, so among the mu the
//! heights cannot tell apart the smoothest is taken.
//!
//! The solve: with Z an orthonormal basis of the vectors orthogonal to the quadratics over the
//! spots and Z^T K Z = U diag(l) U^T, the residual is r = Z U diag(mu / (l + mu)) U^T Z^T z and
//! 1 - A_ii = sum_k (Z U)_ik² mu / (l_k + mu): one eigen decomposition serves every mu.
//!
//! **Over the quartic.** The family above runs from eq 6's quadratic (mu large) to the
//! interpolant (mu small). A part whose section is a circle (a pipe of 50 mm radius: z =
//! sqrt(r² - x²) - r) or whose curvature changes sign across the patch (a torus's crown) holds
//! quartic and cubic terms of 0.4 to 1 mm over one grid, which that family reaches only at a
//! small mu, where the slope follows every spot's noise (0.7 to 1 degree of tilt at 0.06 to
//! 0.08 mm of spot noise on the shipped elbow's crown). A second family takes the global
//! quartic (15 monomials) for its polynomial part, the same kernel on the quartics'
//! complement (where phi, conditionally positive definite over the quadratics' complement, is
//! positive definite too): mu large gives the quartic. Its leave-one-out errors are exact by
//! the same solve. The one-standard-error rule runs over both families at once: among the
//! candidates within one standard error of the smallest error, the one of the fewest
//! effective degrees of freedom (the smoother's trace, n minus the sum of 1 - A_ii: from 6 for
//! the quadratic and 15 for the quartic, rising as mu falls; within one family, the largest
//! mu, as before). On the elbow's crown the quartic's tilt error is about half the spline's
//! at the same noise; on a sphere, a cylinder, a wavy or a ridged plate the first family
//! stays the choice where its fewer degrees of freedom hold the shape. The second family
//! needs at least [`QUARTIC_MIN_SPOTS`] spots, and a blend's patches go without it
//! ([`super::blend`]).
//!
//! Jets are C² (phi is C³ at the nodes), so geodesic integration sees continuous curvature.

use nalgebra::{DMatrix, DVector, Isometry3, Point2, Point3};

use super::quadratic_fit::{QuadraticFit, QuadraticFitOptions, check_points, fit_quadratic};
use super::{SurfaceError, SurfaceJet, SurfaceModel};

/// The smoothing grid: mu = 10^(k / 4) times the mean eigenvalue of Z^T K Z, k in this range.
const SMOOTHING_STEPS: std::ops::RangeInclusive<i32> = -40..=16;

/// Leave-one-out errors (root mean square) closer than this are ties, mm: a nanometre, far below
/// any spot's noise, above the rounding of exact data.
const LOO_TIE_MM: f64 = 1e-6;

/// The fewest spots the quartic candidate needs: twice its 15 coefficients.
pub const QUARTIC_MIN_SPOTS: usize = 30;

/// The quartic candidate's degree.
const QUARTIC_DEGREE: usize = 4;

/// What the fit's errors call it.
const WHAT: &str = "smoothing spline fit";

/// Settings of [`fit_smoothing_spline`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplineFitOptions {
    /// Frame, support and conditioning settings shared with the global fit.
    pub global: QuadraticFitOptions,
    /// How many standard errors of the smallest leave-one-out error a smoother mu may give
    /// away (the one-standard-error rule: 1; 0 takes the smallest error).
    pub standard_errors: f64,
    /// Whether the family over the quartic is a candidate (module doc; it needs
    /// [`QUARTIC_MIN_SPOTS`] spots too).
    pub quartic: bool,
}

impl Default for SplineFitOptions {
    fn default() -> Self {
        Self {
            global: QuadraticFitOptions::default(),
            standard_errors: 1.0,
            quartic: true,
        }
    }
}

/// Eq 6 plus the penalised correction, over the global fit's frame and support.
#[derive(Debug, Clone, PartialEq)]
pub struct SplineFit {
    global: QuadraticFit,
    scale_mm: f64,
    nodes: Vec<Point2<f64>>,
    weights: Vec<f64>,
    /// The polynomial part's coefficients over [`monomial_jets`] of its degree: eq 6's six
    /// beside the kernel, or the quartic's fifteen alone.
    polynomial: Vec<f64>,
    smoothing_log10: f64,
    loo_mm: f64,
    best_loo_mm: f64,
    rms_mm: f64,
    /// The smoother as a linear map of the spots' heights.
    smoother: Box<Smoother>,
}

/// The spline as a linear smoother: what the heights of the spots make of it.
#[derive(Debug, Clone, PartialEq)]
struct Smoother {
    /// The map from the spots' local heights to the kernel weights (n x n).
    weights_from_heights: DMatrix<f64>,
    /// ... and to the polynomial part's coefficients (6 or 15 x n).
    polynomial_from_heights: DMatrix<f64>,
    /// Each spot's height minus the fit without it at its place, mm (chosen smoothing).
    loo_residuals_mm: Vec<f64>,
    /// The kernel weights and the polynomial of the candidate of the smallest leave-one-out
    /// error (the one-standard-error rule chose a smoother one).
    best_weights: Vec<f64>,
    best_polynomial: Vec<f64>,
    /// That candidate's maps from the heights, as the chosen one's above.
    best_weights_from_heights: DMatrix<f64>,
    best_polynomial_from_heights: DMatrix<f64>,
}

/// phi(r) = -r⁴ ln r at the offset (du, dv) and its derivatives: [phi, d/du, d/dv, d²/du²,
/// d²/du dv, d²/dv²]. With rho = r²: phi = -rho² ln(rho) / 2.
fn kernel_jet(du: f64, dv: f64) -> [f64; 6] {
    let rho = du * du + dv * dv;
    if rho < 1e-300 {
        return [0.0; 6];
    }
    let ln = rho.ln();
    let d1 = -(rho * ln + rho / 2.0);
    let d2 = -(ln + 1.5);
    [
        -rho * rho * ln / 2.0,
        2.0 * du * d1,
        2.0 * dv * d1,
        2.0 * d1 + 4.0 * du * du * d2,
        4.0 * du * dv * d2,
        2.0 * d1 + 4.0 * dv * dv * d2,
    ]
}

/// The monomials u^a v^b of total degree up to `degree` at (u, v), in the order 1, u, v, u²,
/// u v, v², u³, ... (eq 6's six first), each as [value, d/du, d/dv, d²/du², d²/du dv,
/// d²/dv²].
fn monomial_jets(degree: usize, u: f64, v: f64) -> Vec<[f64; 6]> {
    // x^n for n >= 0, and 0 for the exponents a derivative takes below zero.
    let pow = |x: f64, n: i32| if n < 0 { 0.0 } else { x.powi(n) };
    let mut out = Vec::with_capacity((degree + 1) * (degree + 2) / 2);
    for k in 0..=degree as i32 {
        for b in 0..=k {
            let a = k - b;
            let (af, bf) = (f64::from(a), f64::from(b));
            out.push([
                pow(u, a) * pow(v, b),
                af * pow(u, a - 1) * pow(v, b),
                bf * pow(u, a) * pow(v, b - 1),
                af * (af - 1.0) * pow(u, a - 2) * pow(v, b),
                af * bf * pow(u, a - 1) * pow(v, b - 1),
                bf * (bf - 1.0) * pow(u, a) * pow(v, b - 2),
            ]);
        }
    }
    out
}

/// The polynomial degree whose monomials number `count` (6: 2, 15: 4).
fn degree_of(count: usize) -> usize {
    (0..).find(|d| (d + 1) * (d + 2) / 2 >= count).unwrap_or(0)
}

/// The monomials' values at the nodes (n x count).
fn monomial_matrix(degree: usize, nodes: &[Point2<f64>]) -> DMatrix<f64> {
    let count = (degree + 1) * (degree + 2) / 2;
    let mut m = DMatrix::zeros(nodes.len(), count);
    for (i, node) in nodes.iter().enumerate() {
        for (c, jet) in monomial_jets(degree, node.x, node.y).iter().enumerate() {
            m[(i, c)] = jet[0];
        }
    }
    m
}

/// Fit the smoothing spline to points in the base frame (at least six; the global quadratic
/// fixes frame and support and must itself be well-conditioned).
pub fn fit_smoothing_spline(
    points_in_base: &[Point3<f64>],
    options: &SplineFitOptions,
) -> Result<SplineFit, SurfaceError> {
    check_inputs(points_in_base, options)?;
    let global = fit_quadratic(points_in_base, &options.global)?;
    spline_over(global, options)
}

/// [`fit_smoothing_spline`] in a given local frame (`base_from_local`: its z the surface's
/// side, as [`QuadraticFitOptions::up_in_base`] says): the patches of one outline fitted in
/// one frame, so that their heights blend ([`super::blend`]).
pub fn fit_smoothing_spline_in_frame(
    points_in_base: &[Point3<f64>],
    base_from_local: Isometry3<f64>,
    options: &SplineFitOptions,
) -> Result<SplineFit, SurfaceError> {
    check_inputs(points_in_base, options)?;
    let global = QuadraticFit::in_frame(points_in_base, base_from_local, &options.global)?;
    spline_over(global, options)
}

/// The points (at least six, finite) and the options (a finite, non-negative standard-error
/// allowance) a spline accepts.
fn check_inputs(
    points_in_base: &[Point3<f64>],
    options: &SplineFitOptions,
) -> Result<(), SurfaceError> {
    check_points(points_in_base, WHAT)?;
    if !(options.standard_errors.is_finite() && options.standard_errors >= 0.0) {
        return Err(SurfaceError::InvalidParameter {
            name: "standard_errors".to_string(),
            value: options.standard_errors,
            accepted: "finite and >= 0".to_string(),
        });
    }
    Ok(())
}

/// The spline over the points of `global`, in its frame and support.
fn spline_over(
    global: QuadraticFit,
    options: &SplineFitOptions,
) -> Result<SplineFit, SurfaceError> {
    let local = global.points_in_local().to_vec();
    let n = local.len();
    let scale_mm = global.footprint().radius_mm().max(1e-9);
    let nodes: Vec<Point2<f64>> = local
        .iter()
        .map(|p| Point2::new(p.x / scale_mm, p.y / scale_mm))
        .collect();
    let z = DVector::from_iterator(n, local.iter().map(|p| p.z));
    let kernel = DMatrix::from_fn(n, n, |i, j| {
        kernel_jet(nodes[i].x - nodes[j].x, nodes[i].y - nodes[j].y)[0]
    });
    let degrees: &[usize] = if options.quartic && n >= QUARTIC_MIN_SPOTS {
        &[2, QUARTIC_DEGREE]
    } else {
        &[2]
    };
    let mut families = Vec::with_capacity(degrees.len());
    for &degree in degrees {
        let polynomial = monomial_matrix(degree, &nodes);
        // A higher family the spots cannot hold (its normal matrix singular) is no candidate.
        if degree > 2 && (polynomial.transpose() * &polynomial).cholesky().is_none() {
            continue;
        }
        families.push(Family::new(families.len(), polynomial, &kernel, &z)?);
    }
    let parts = Parts {
        kernel: &kernel,
        z: &z,
        families: &families,
    };
    let (chosen, best) = choose(&parts, options.standard_errors)?;
    let state = parts.state(chosen.choice)?;
    let best_state = parts.state(best.choice)?;
    let mut fit = SplineFit {
        global,
        scale_mm,
        nodes,
        weights: state.weights.iter().copied().collect(),
        polynomial: state.polynomial.iter().copied().collect(),
        smoothing_log10: match chosen.choice {
            Choice::Spline { family, mu } => families[family]
                .modes
                .as_ref()
                .map_or(f64::INFINITY, |m| (mu / m.mean_eigenvalue).log10()),
            Choice::Quadratic => f64::INFINITY,
        },
        loo_mm: chosen.mean.sqrt(),
        best_loo_mm: best.mean.sqrt(),
        rms_mm: 0.0,
        smoother: Box::new(Smoother {
            weights_from_heights: state.weights_from_heights,
            polynomial_from_heights: state.polynomial_from_heights,
            loo_residuals_mm: Vec::new(),
            best_weights: best_state.weights.iter().copied().collect(),
            best_polynomial: best_state.polynomial.iter().copied().collect(),
            best_weights_from_heights: best_state.weights_from_heights,
            best_polynomial_from_heights: best_state.polynomial_from_heights,
        }),
    };
    fit.fill_residuals(&local);
    Ok(fit)
}

/// Z: the eigenvectors of the projector onto the quadratics' orthogonal complement.
fn complement_columns(polynomial: &DMatrix<f64>, n: usize) -> Vec<DVector<f64>> {
    let thin_q = polynomial.clone().qr().q();
    let complement = DMatrix::identity(n, n) - &thin_q * thin_q.transpose();
    let eigen = complement.symmetric_eigen();
    (0..n)
        .filter(|&k| eigen.eigenvalues[k] > 0.5)
        .map(|k| eigen.eigenvectors.column(k).into_owned())
        .collect()
}

/// One candidate of the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Choice {
    /// The spline over the polynomial of family `family` at this mu.
    Spline { family: usize, mu: f64 },
    /// Six spots: the quadratic through them.
    Quadratic,
}

/// A candidate with its mean squared leave-one-out error, that mean's standard error and its
/// effective degrees of freedom (the smoother's trace).
#[derive(Debug, Clone, Copy)]
struct Scored {
    choice: Choice,
    mean: f64,
    se: f64,
    dof: f64,
}

/// The spline's modes: Z^T K Z = U diag(l) U^T, with Z U and (Z U)^T z, and the scores of
/// every mu of the smoothing grid.
struct SplineModes {
    eigenvalues: DVector<f64>,
    zu: DMatrix<f64>,
    projected: DVector<f64>,
    mean_eigenvalue: f64,
    scores: Vec<Scored>,
}

impl SplineModes {
    fn new(
        family: usize,
        columns: &[DVector<f64>],
        kernel: &DMatrix<f64>,
        z: &DVector<f64>,
        n: usize,
    ) -> Result<Self, SurfaceError> {
        let basis = DMatrix::from_columns(columns);
        let reduced = (basis.transpose() * kernel * &basis).symmetric_eigen();
        let zu = &basis * &reduced.eigenvectors;
        let projected = zu.transpose() * z;
        let modes = reduced.eigenvalues.len();
        let mean_eigenvalue = reduced.eigenvalues.iter().sum::<f64>() / modes as f64;
        if !(mean_eigenvalue.is_finite() && mean_eigenvalue > 0.0) {
            return Err(SurfaceError::IllConditioned {
                what: WHAT.to_string(),
                detail: format!("the kernel's mean eigenvalue is {mean_eigenvalue:.3e}"),
            });
        }
        let scores = loo_scores(
            family,
            &reduced.eigenvalues,
            &zu,
            &projected,
            mean_eigenvalue,
            n,
        );
        Ok(SplineModes {
            eigenvalues: reduced.eigenvalues,
            zu,
            projected,
            mean_eigenvalue,
            scores,
        })
    }
}

/// Mean squared leave-one-out error, its standard error and the effective degrees of
/// freedom, per mu of the smoothing grid.
fn loo_scores(
    family: usize,
    eigenvalues: &DVector<f64>,
    zu: &DMatrix<f64>,
    projected: &DVector<f64>,
    mean_eigenvalue: f64,
    n: usize,
) -> Vec<Scored> {
    let modes = eigenvalues.len();
    SMOOTHING_STEPS
        .map(|k| {
            let mu = 10f64.powf(k as f64 / 4.0) * mean_eigenvalue;
            let gains: Vec<f64> = eigenvalues.iter().map(|l| mu / (l.max(0.0) + mu)).collect();
            let mut trace_left = 0.0;
            let squares: Vec<f64> = (0..n)
                .map(|i| {
                    let (mut residual, mut diagonal) = (0.0, 0.0);
                    for m in 0..modes {
                        residual += zu[(i, m)] * gains[m] * projected[m];
                        diagonal += zu[(i, m)] * zu[(i, m)] * gains[m];
                    }
                    trace_left += diagonal;
                    (residual / diagonal.max(1e-300)).powi(2)
                })
                .collect();
            let (mean, se) = mean_and_standard_error(&squares);
            Scored {
                choice: Choice::Spline { family, mu },
                mean,
                se,
                dof: n as f64 - trace_left,
            }
        })
        .collect()
}

/// The mean of `squares` and its standard error.
fn mean_and_standard_error(squares: &[f64]) -> (f64, f64) {
    let n = squares.len().max(1);
    let mean = squares.iter().sum::<f64>() / n as f64;
    let spread = squares.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / ((n - 1).max(1) as f64);
    (mean, (spread / n as f64).sqrt())
}

/// The spline over the monomials of one degree: their values at the nodes and the kernel's
/// modes on their complement (`None`: the monomials interpolate the spots).
struct Family {
    polynomial: DMatrix<f64>,
    modes: Option<SplineModes>,
}

impl Family {
    fn new(
        index: usize,
        polynomial: DMatrix<f64>,
        kernel: &DMatrix<f64>,
        z: &DVector<f64>,
    ) -> Result<Family, SurfaceError> {
        let n = polynomial.nrows();
        let columns = complement_columns(&polynomial, n);
        let modes = if columns.is_empty() {
            None
        } else {
            Some(SplineModes::new(index, &columns, kernel, z, n)?)
        };
        Ok(Family { polynomial, modes })
    }
}

/// What the candidates are made of.
struct Parts<'a> {
    kernel: &'a DMatrix<f64>,
    z: &'a DVector<f64>,
    families: &'a [Family],
}

/// A candidate's coefficients and its map from the heights.
struct State {
    weights: DVector<f64>,
    polynomial: DVector<f64>,
    weights_from_heights: DMatrix<f64>,
    polynomial_from_heights: DMatrix<f64>,
}

impl Parts<'_> {
    fn state(&self, choice: Choice) -> Result<State, SurfaceError> {
        let n = self.z.len();
        let (family, mu) = match choice {
            Choice::Spline { family, mu } => (family, Some(mu)),
            Choice::Quadratic => (0, None),
        };
        let Some(family) = self.families.get(family) else {
            return Err(SurfaceError::IllConditioned {
                what: WHAT.to_string(),
                detail: "no polynomial family to fit".to_string(),
            });
        };
        let (weights, weights_from_heights) = match (mu, &family.modes) {
            (Some(mu), Some(modes)) => {
                let count = modes.eigenvalues.len();
                let gain = |m: usize| 1.0 / (modes.eigenvalues[m].max(0.0) + mu);
                let coefficients =
                    DVector::from_iterator(count, (0..count).map(|m| modes.projected[m] * gain(m)));
                // The weights are Z U diag(1 / (l + mu)) U^T Z^T z: linear in the heights.
                let mut scaled = modes.zu.clone();
                for m in 0..count {
                    scaled.column_mut(m).scale_mut(gain(m));
                }
                (&modes.zu * coefficients, scaled * modes.zu.transpose())
            }
            _ => (DVector::zeros(n), DMatrix::zeros(n, n)),
        };
        // The polynomial part: least squares of what the kernel part leaves (exact: the
        // residual mu w is orthogonal to the polynomials).
        let p = &family.polynomial;
        let Some(cholesky) = (p.transpose() * p).cholesky() else {
            return Err(SurfaceError::IllConditioned {
                what: WHAT.to_string(),
                detail: "the polynomial part's normal matrix is not positive definite".to_string(),
            });
        };
        let polynomial_from_heights = cholesky.solve(
            &(p.transpose() * (DMatrix::identity(n, n) - self.kernel * &weights_from_heights)),
        );
        let polynomial = cholesky.solve(&(p.transpose() * (self.z - self.kernel * &weights)));
        Ok(State {
            weights,
            polynomial,
            weights_from_heights,
            polynomial_from_heights,
        })
    }
}

/// The chosen candidate and the one of the smallest leave-one-out error: among the spline's
/// mu and the quartic, the fewest degrees of freedom within `standard_errors` standard errors
/// of the smallest error (module doc). Six spots: the quadratic through them.
fn choose(parts: &Parts<'_>, standard_errors: f64) -> Result<(Scored, Scored), SurfaceError> {
    let candidates: Vec<Scored> = parts
        .families
        .iter()
        .filter_map(|f| f.modes.as_ref())
        .flat_map(|m| m.scores.iter().copied())
        .collect();
    if candidates.is_empty() {
        let exact = Scored {
            choice: Choice::Quadratic,
            mean: 0.0,
            se: 0.0,
            dof: 6.0,
        };
        return Ok((exact, exact));
    }
    let Some(best) = candidates
        .iter()
        .filter(|s| s.mean.is_finite())
        .min_by(|a, b| a.mean.total_cmp(&b.mean))
        .copied()
    else {
        return Err(SurfaceError::IllConditioned {
            what: WHAT.to_string(),
            detail: "no smoothing gives a finite leave-one-out error".to_string(),
        });
    };
    let limit = best.mean + standard_errors * best.se + LOO_TIE_MM.powi(2);
    let chosen = candidates
        .iter()
        .filter(|s| s.mean <= limit)
        .min_by(|a, b| a.dof.total_cmp(&b.dof))
        .copied()
        .unwrap_or(best);
    Ok((chosen, best))
}

impl SplineFit {
    /// The fit's RMS residual over the spots and each spot's leave-one-out residual.
    fn fill_residuals(&mut self, local: &[Point3<f64>]) {
        let n = local.len();
        let mut sum = 0.0;
        let mut loo_residuals_mm = Vec::with_capacity(n);
        for (i, p) in local.iter().enumerate() {
            let residual = p.z - self.height_at(p.x, p.y)[0];
            sum += residual.powi(2);
            let own = self.influence_at(p.x, p.y)[0][i];
            loo_residuals_mm.push(residual / (1.0 - own).max(1e-12));
        }
        self.rms_mm = (sum / n as f64).sqrt();
        self.smoother.loo_residuals_mm = loo_residuals_mm;
    }
}

impl SplineFit {
    /// The global fit that fixes frame and support.
    pub fn global(&self) -> &QuadraticFit {
        &self.global
    }

    /// The degree of the polynomial part: 2 (eq 6's, beside the kernel) or 4 (the quartic
    /// alone, [`QUARTIC_MIN_SPOTS`]).
    pub fn polynomial_degree(&self) -> usize {
        degree_of(self.polynomial.len())
    }

    /// log10 of the chosen mu over the mean eigenvalue of Z^T K Z (the smoothing's strength;
    /// infinite for six spots and for the quartic).
    pub fn smoothing_log10(&self) -> f64 {
        self.smoothing_log10
    }

    /// Root mean squared leave-one-out error of the spots at the chosen smoothing, mm.
    pub fn loo_mm(&self) -> f64 {
        self.loo_mm
    }

    /// The smallest root mean squared leave-one-out error over the smoothing grid, mm (what
    /// the family does at its best on heights; [`SplineFit::loo_mm`] is at the chosen mu).
    pub fn best_loo_mm(&self) -> f64 {
        self.best_loo_mm
    }

    /// RMS of the spots' height residuals, mm.
    pub fn rms_mm(&self) -> f64 {
        self.rms_mm
    }

    /// How each spot's local height moves the fit at local (x, y), anywhere (no support
    /// check): the rows of the linear smoother for [z, dz/dx, dz/dy], one entry per spot in
    /// the order fitted (mm per mm). The fit at (x, y) is each row times the spots' heights.
    pub fn influence_at(&self, x_mm: f64, y_mm: f64) -> [DVector<f64>; 3] {
        self.influence_with(
            &self.smoother.weights_from_heights,
            &self.smoother.polynomial_from_heights,
            x_mm,
            y_mm,
        )
    }

    /// The rows of [`Self::influence_at`] of the candidate of the smallest leave-one-out error
    /// minus the chosen one's: what the spots' heights make of their difference
    /// ([`Self::chosen_and_least_smoothed_at`]).
    pub fn least_minus_chosen_influence_at(&self, x_mm: f64, y_mm: f64) -> [DVector<f64>; 3] {
        let least = self.influence_with(
            &self.smoother.best_weights_from_heights,
            &self.smoother.best_polynomial_from_heights,
            x_mm,
            y_mm,
        );
        let chosen = self.influence_at(x_mm, y_mm);
        std::array::from_fn(|d| &least[d] - &chosen[d])
    }

    /// The influence rows of the smoother given by its two maps from the heights.
    fn influence_with(
        &self,
        weights_from_heights: &DMatrix<f64>,
        polynomial_from_heights: &DMatrix<f64>,
        x_mm: f64,
        y_mm: f64,
    ) -> [DVector<f64>; 3] {
        let (u, v) = (x_mm / self.scale_mm, y_mm / self.scale_mm);
        let n = self.nodes.len();
        let mut kernel = [DVector::zeros(n), DVector::zeros(n), DVector::zeros(n)];
        for (j, node) in self.nodes.iter().enumerate() {
            let k = kernel_jet(u - node.x, v - node.y);
            kernel[0][j] = k[0];
            kernel[1][j] = k[1];
            kernel[2][j] = k[2];
        }
        let monomials = monomial_jets(degree_of(polynomial_from_heights.nrows()), u, v);
        let scale = [1.0, 1.0 / self.scale_mm, 1.0 / self.scale_mm];
        std::array::from_fn(|d| {
            let q = nalgebra::RowDVector::from_iterator(
                monomials.len(),
                monomials.iter().map(|jet| jet[d]),
            );
            let row = kernel[d].transpose() * weights_from_heights + q * polynomial_from_heights;
            row.transpose() * scale[d]
        })
    }

    /// Each spot's height minus the height there of the fit without it, at the chosen
    /// smoothing and the same frame, mm (exact for this linear smoother: r_i / (1 - A_ii)).
    pub fn loo_residuals_mm(&self) -> &[f64] {
        &self.smoother.loo_residuals_mm
    }

    /// [z, dz/du, dz/dv, d²z/du², d²z/du dv, d²z/dv²] at local (x, y), u and v scaled.
    fn height_at(&self, x_mm: f64, y_mm: f64) -> [f64; 6] {
        self.height_with(&self.weights, &self.polynomial, x_mm, y_mm)
    }

    /// [z, dz/dx, dz/dy] at local (x, y) anywhere (no support check), mm and mm per mm: of the
    /// chosen fit, and of the spline at the smoothing of the smallest leave-one-out error.
    /// Their difference is what the one-standard-error rule's smoothing may have taken from
    /// the shape.
    pub fn chosen_and_least_smoothed_at(&self, x_mm: f64, y_mm: f64) -> [[f64; 3]; 2] {
        let chosen = self.height_at(x_mm, y_mm);
        let least = self.height_with(
            &self.smoother.best_weights,
            &self.smoother.best_polynomial,
            x_mm,
            y_mm,
        );
        let s = self.scale_mm;
        [
            [chosen[0], chosen[1] / s, chosen[2] / s],
            [least[0], least[1] / s, least[2] / s],
        ]
    }

    /// [`Self::height_at`] with the given kernel weights and polynomial (its degree from its
    /// length).
    fn height_with(&self, weights: &[f64], a: &[f64], x_mm: f64, y_mm: f64) -> [f64; 6] {
        let (u, v) = (x_mm / self.scale_mm, y_mm / self.scale_mm);
        let mut jet = [0.0; 6];
        for (node, w) in self.nodes.iter().zip(weights) {
            let k = kernel_jet(u - node.x, v - node.y);
            for (j, kk) in jet.iter_mut().zip(k) {
                *j += w * kk;
            }
        }
        for (c, monomial) in a.iter().zip(monomial_jets(degree_of(a.len()), u, v)) {
            for (j, m) in jet.iter_mut().zip(monomial) {
                *j += c * m;
            }
        }
        jet
    }
}

impl SurfaceModel for SplineFit {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.global.base_from_local()
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        let footprint = self.global.footprint();
        if !footprint.contains(&Point2::new(x_mm, y_mm)) {
            return Err(footprint.outside_error(x_mm, y_mm));
        }
        Ok(self.jet_anywhere(x_mm, y_mm))
    }
}

impl SplineFit {
    /// The jet at local (x, y) without the support check: for a caller that weighs the
    /// answer down to nothing where the spots end ([`super::blend`]).
    pub fn jet_anywhere(&self, x_mm: f64, y_mm: f64) -> SurfaceJet {
        let j = self.height_at(x_mm, y_mm);
        let (s, s2) = (self.scale_mm, self.scale_mm * self.scale_mm);
        SurfaceJet {
            z_mm: j[0],
            p: j[1] / s,
            q: j[2] / s,
            r: j[3] / s2,
            s: j[4] / s2,
            t: j[5] / s2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn the_influence_rows_give_the_fit_and_the_loo_residuals_the_refit_without_each_spot() {
        // A dome with a bump, noisy: the spline smooths, so every row matters.
        let height = |x: f64, y: f64| -(x * x + 0.5 * y * y) / 400.0 + 0.3 * (x / 9.0).sin();
        let spots = grid_spots(&height, 1.4, 0.05, 7);
        let fit = fit_smoothing_spline(&spots, &SplineFitOptions::default()).unwrap();
        let local = fit.global().points_in_local().to_vec();
        let z = DVector::from_iterator(local.len(), local.iter().map(|p| p.z));
        for (x, y) in [(0.0, 0.0), (7.3, -4.1), (-15.0, 12.0), (20.0, 3.0)] {
            let jet = fit.jet(x, y).unwrap();
            let rows = fit.influence_at(x, y);
            assert!(
                (rows[0].dot(&z) - jet.z_mm).abs() < 1e-9,
                "height at ({x}, {y})"
            );
            assert!(
                (rows[1].dot(&z) - jet.p).abs() < 1e-9,
                "dz/dx at ({x}, {y})"
            );
            assert!(
                (rows[2].dot(&z) - jet.q).abs() < 1e-9,
                "dz/dy at ({x}, {y})"
            );
        }
        // The leave-one-out residual: the spot's height minus the smoother's value there
        // without it, by the smoother's own equations solved for the other spots with the
        // same smoothing: the fit of z' (spot i's height replaced by that value) must give
        // that value back at spot i.
        for i in [0, 10, 24, 48] {
            let e = fit.loo_residuals_mm()[i];
            let mut replaced = z.clone();
            replaced[i] = z[i] - e;
            let row = fit.influence_at(local[i].x, local[i].y);
            assert!(
                (row[0].dot(&replaced) - replaced[i]).abs() < 1e-9,
                "spot {i}: {} against {}",
                row[0].dot(&replaced),
                replaced[i]
            );
        }
    }

    /// A 7x7 laser grid (the shipped head: `pitch_deg` from 400 mm above the origin) on the
    /// surface z = height(x, y), with seeded Gaussian height noise.
    fn grid_spots(
        height: &impl Fn(f64, f64) -> f64,
        pitch_deg: f64,
        noise_mm: f64,
        seed: u64,
    ) -> Vec<Point3<f64>> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, noise_mm.max(1e-12)).unwrap();
        let pitch = pitch_deg.to_radians();
        let mut spots = Vec::new();
        for row in -3..=3 {
            for col in -3..=3 {
                let (kx, ky) = ((col as f64 * pitch).sin(), (row as f64 * pitch).sin());
                let beam = Vector3::new(kx, ky, -(1.0 - kx * kx - ky * ky).sqrt());
                let head = Point3::new(0.0, 0.0, 400.0);
                let mut t = 400.0;
                for _ in 0..40 {
                    let p = head + beam * t;
                    t -= (p.z - height(p.x, p.y)) / beam.z;
                }
                let p = head + beam * t;
                spots.push(Point3::new(p.x, p.y, p.z + noise.sample(&mut rng)));
            }
        }
        spots
    }

    /// The largest normal error (degrees) and height error (mm) of a model against the truth,
    /// along the square of half side `half_mm` about the origin.
    fn square_errors(
        model: &impl SurfaceModel,
        height: &impl Fn(f64, f64) -> f64,
        half_mm: f64,
    ) -> (f64, f64) {
        let corners = [
            (-half_mm, -half_mm),
            (half_mm, -half_mm),
            (half_mm, half_mm),
            (-half_mm, half_mm),
        ];
        let (mut normal_deg, mut height_mm): (f64, f64) = (0.0, 0.0);
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            for step in 0..=60 {
                let f = step as f64 / 60.0;
                let (x, y) = (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f);
                let e = 1e-5;
                let p = (height(x + e, y) - height(x - e, y)) / (2.0 * e);
                let q = (height(x, y + e) - height(x, y - e)) / (2.0 * e);
                let truth = Vector3::new(-p, -q, 1.0).normalize();
                let local = model.local_from_base_point(&Point3::new(x, y, height(x, y)));
                let normal = model.normal_in_base(local.x, local.y).unwrap();
                let jet = model.jet(local.x, local.y).unwrap();
                normal_deg = normal_deg.max(normal.angle(&truth).to_degrees());
                height_mm = height_mm.max((local.z - jet.z_mm).abs());
            }
        }
        (normal_deg, height_mm)
    }

    #[test]
    fn the_kernel_derivatives_match_finite_differences() {
        let e = 1e-6;
        for (u, v) in [(0.3, -0.2), (-0.7, 0.45), (0.05, 0.9)] {
            let k = kernel_jet(u, v);
            let at = |du: f64, dv: f64| kernel_jet(u + du, v + dv);
            let checks = [
                (k[1], (at(e, 0.0)[0] - at(-e, 0.0)[0]) / (2.0 * e)),
                (k[2], (at(0.0, e)[0] - at(0.0, -e)[0]) / (2.0 * e)),
                (k[3], (at(e, 0.0)[1] - at(-e, 0.0)[1]) / (2.0 * e)),
                (k[4], (at(0.0, e)[1] - at(0.0, -e)[1]) / (2.0 * e)),
                (k[5], (at(0.0, e)[2] - at(0.0, -e)[2]) / (2.0 * e)),
            ];
            for (analytic, numeric) in checks {
                assert!((analytic - numeric).abs() < 1e-7, "{analytic} vs {numeric}");
            }
        }
        // phi = -r⁴ ln r.
        let r: f64 = 0.5;
        assert!((kernel_jet(0.3, 0.4)[0] + r.powi(4) * r.ln()).abs() < 1e-15);
        assert_eq!(kernel_jet(0.0, 0.0), [0.0; 6]);
    }

    #[test]
    fn quadratic_spots_give_the_quadratic_exactly() {
        // z = 2 + 0.003 x² - 0.001 x y - 0.002 y² on the symmetric grid: the spots' plane is
        // z = const, so the local frame is the base's shifted, eq 6 holds the surface exactly,
        // no correction is left (at any smoothing), and the jet is the analytic one. (A tilted
        // quadratic is no quadratic in its plane's frame.)
        let height = |x: f64, y: f64| 2.0 + 0.003 * x * x - 0.001 * x * y - 0.002 * y * y;
        let spots = grid_spots(&height, 1.67, 0.0, 1);
        let fit = fit_smoothing_spline(&spots, &SplineFitOptions::default()).unwrap();
        assert!(fit.rms_mm() < 1e-9, "{}", fit.rms_mm());
        let (normal_deg, height_mm) = square_errors(&fit, &height, 25.0);
        // Rounding only (the least smoothing amplifies it; 1e-3 deg is 2e-5 rad).
        assert!(normal_deg < 1e-3, "{normal_deg}");
        assert!(height_mm < 1e-6, "{height_mm}");
    }

    /// The ridged panel's top (`crate::sim::truth::parts::RidgedPanel`), turned 15 degrees
    /// under the grid as in the shipped scene.
    fn ridge() -> impl Fn(f64, f64) -> f64 {
        let panel = crate::sim::truth::parts::RidgedPanel::default();
        let (c, s) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
        move |x: f64, y: f64| panel.height_mm(c * x + s * y, -s * x + c * y)
    }

    #[test]
    fn the_spline_keeps_a_ridge_flanks_slope_the_quadratics_miss() {
        let height = ridge();
        for (noise_mm, seed, within_deg) in [(0.0, 1, 0.5), (0.03, 2, 1.0)] {
            let spots = grid_spots(&height, 1.67, noise_mm, seed);
            let spline = fit_smoothing_spline(&spots, &SplineFitOptions::default()).unwrap();
            let (spline_deg, _) = square_errors(&spline, &height, 15.0);
            // The paper's single quadratic, and the best moving local quadratic.
            let single = fit_quadratic(&spots, &QuadraticFitOptions::default()).unwrap();
            let (single_deg, _) = square_errors(&single, &height, 15.0);
            let moving_deg = [4.0, 5.5, 7.5, 10.0]
                .iter()
                .map(|&bandwidth_mm| {
                    let options = crate::surface::moving_fit::MovingFitOptions {
                        bandwidth_mm,
                        ..Default::default()
                    };
                    let fit =
                        crate::surface::moving_fit::fit_moving_quadratic(&spots, &options).unwrap();
                    square_errors(&fit, &height, 15.0).0
                })
                .fold(f64::INFINITY, f64::min);
            println!(
                "ridge, noise {noise_mm} mm: spline {spline_deg:.3} deg (smoothing 10^{:.2}), \
                 single quadratic {single_deg:.3}, best moving quadratic {moving_deg:.3}",
                spline.smoothing_log10()
            );
            assert!(spline_deg < within_deg, "{spline_deg}");
            assert!(moving_deg > 1.2, "{moving_deg}");
            assert!(single_deg > 3.0, "{single_deg}");
        }
    }

    #[test]
    fn noise_on_a_sphere_is_smoothed_towards_eq_6() {
        // A 120 mm sphere (the shipped spheres) under 0.05 mm of height noise: the spline's
        // normal stays within half a degree over a 60 mm square, and the smoothing is strong.
        let height = |x: f64, y: f64| (120f64.powi(2) - x * x - y * y).sqrt() - 120.0;
        let spots = grid_spots(&height, 1.9, 0.05, 3);
        let fit = fit_smoothing_spline(&spots, &SplineFitOptions::default()).unwrap();
        let (normal_deg, height_mm) = square_errors(&fit, &height, 30.0);
        println!(
            "sphere, 0.05 mm noise: normal {normal_deg:.3} deg, height {height_mm:.3} mm, \
             smoothing 10^{:.2}, leave-one-out {:.4} mm",
            fit.smoothing_log10(),
            fit.loo_mm()
        );
        assert!(normal_deg < 0.5, "{normal_deg}");
        assert!(height_mm < 0.1, "{height_mm}");
        // The leave-one-out error is the noise and the error of predicting a spot from the
        // others (the rim's by extrapolation): between one and three times the noise.
        assert!((0.05..0.15).contains(&fit.loo_mm()), "{}", fit.loo_mm());
    }

    #[test]
    fn the_monomials_derivatives_match_finite_differences() {
        let e = 1e-6;
        for (u, v) in [(0.3, -0.2), (-0.7, 0.45)] {
            let at = |du: f64, dv: f64| monomial_jets(4, u + du, v + dv);
            let m = at(0.0, 0.0);
            assert_eq!(m.len(), 15);
            let (right, left) = (at(e, 0.0), at(-e, 0.0));
            let (up, down) = (at(0.0, e), at(0.0, -e));
            for (c, jet) in m.iter().enumerate() {
                let central = |plus: &[[f64; 6]], minus: &[[f64; 6]], k: usize| {
                    (plus[c][k] - minus[c][k]) / (2.0 * e)
                };
                let checks = [
                    (jet[1], central(&right, &left, 0)),
                    (jet[2], central(&up, &down, 0)),
                    (jet[3], central(&right, &left, 1)),
                    (jet[4], central(&up, &down, 1)),
                    (jet[5], central(&up, &down, 2)),
                ];
                for (analytic, numeric) in checks {
                    assert!(
                        (analytic - numeric).abs() < 1e-7,
                        "{c}: {analytic} vs {numeric}"
                    );
                }
            }
        }
        assert_eq!(degree_of(6), 2);
        assert_eq!(degree_of(15), 4);
    }

    /// The outer surface of the shipped pipe elbow (`crate::sim::truth::parts::PipeElbow`: bend
    /// radius 160 mm, pipe radius 50 mm) about its crown, the pipe's axis along y there.
    fn elbow_crown(x: f64, y: f64) -> f64 {
        let (bend, pipe) = (160.0, 50.0);
        let across = ((x + bend).powi(2) + y * y).sqrt() - bend;
        (pipe * pipe - across * across).sqrt() - pipe
    }

    #[test]
    fn on_a_pipes_crown_the_quartic_family_halves_the_tilt() {
        // The elbow's grid (1.2 degrees from 400 mm) under 0.07 mm of noise, the spots'
        // scatter on the twin: the worst normal error along the 30 mm square, over 8 draws,
        // with and without the family over the quartic.
        let without = SplineFitOptions {
            quartic: false,
            ..SplineFitOptions::default()
        };
        let (mut with_deg, mut without_deg) = (Vec::new(), Vec::new());
        let mut quartics = 0;
        for seed in 0..8 {
            let spots = grid_spots(&elbow_crown, 1.2, 0.07, 40 + seed);
            let fit = fit_smoothing_spline(&spots, &SplineFitOptions::default()).unwrap();
            quartics += usize::from(fit.polynomial_degree() == 4);
            with_deg.push(square_errors(&fit, &elbow_crown, 15.0).0);
            let fit = fit_smoothing_spline(&spots, &without).unwrap();
            assert_eq!(fit.polynomial_degree(), 2);
            without_deg.push(square_errors(&fit, &elbow_crown, 15.0).0);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        println!(
            "elbow crown: with the quartic {:.3} deg (worst {:.3}, {quartics} of 8 chose it),              without {:.3} deg (worst {:.3})",
            mean(&with_deg),
            with_deg.iter().fold(0.0f64, |a, b| a.max(*b)),
            mean(&without_deg),
            without_deg.iter().fold(0.0f64, |a, b| a.max(*b)),
        );
        assert!(quartics >= 6, "{quartics}");
        assert!(mean(&with_deg) < 0.7 * mean(&without_deg));
        // Exact spots: the quartic holds the crown to a few hundredths of a degree.
        let exact = fit_smoothing_spline(
            &grid_spots(&elbow_crown, 1.2, 0.0, 1),
            &SplineFitOptions::default(),
        )
        .unwrap();
        assert!(square_errors(&exact, &elbow_crown, 15.0).0 < 0.1);
    }

    #[test]
    fn quartic_spots_give_the_quartic_exactly() {
        // Even in x and in y on the symmetric grid: the spots' plane is level, so the local
        // frame is the base's shifted and the surface is a quartic in it.
        let height = |x: f64, y: f64| {
            1.0 + 0.002 * x * x - 0.001 * y * y + 3e-7 * x.powi(4) - 1e-7 * (x * y).powi(2)
                + 2e-7 * y.powi(4)
        };
        let spots = grid_spots(&height, 1.67, 0.0, 1);
        let fit = fit_smoothing_spline(&spots, &SplineFitOptions::default()).unwrap();
        assert_eq!(fit.polynomial_degree(), 4);
        assert!(fit.rms_mm() < 1e-6, "{}", fit.rms_mm());
        let (normal_deg, height_mm) = square_errors(&fit, &height, 25.0);
        assert!(normal_deg < 1e-3, "{normal_deg}");
        assert!(height_mm < 1e-5, "{height_mm}");
    }

    #[test]
    fn bad_input_is_refused_with_what_is_accepted() {
        let height = ridge();
        let spots = grid_spots(&height, 1.67, 0.0, 1);
        assert_eq!(
            fit_smoothing_spline(&spots[..5], &SplineFitOptions::default())
                .unwrap_err()
                .to_string(),
            "smoothing spline fit: 5 points given, at least 6 are needed"
        );
        let options = SplineFitOptions {
            standard_errors: -1.0,
            ..Default::default()
        };
        assert_eq!(
            fit_smoothing_spline(&spots, &options)
                .unwrap_err()
                .to_string(),
            "invalid surface parameter standard_errors = -1: finite and >= 0"
        );
        let fit = fit_smoothing_spline(&spots, &SplineFitOptions::default()).unwrap();
        assert!(
            fit.jet(0.0, 60.0)
                .unwrap_err()
                .to_string()
                .contains("outside the surface model's support"),
        );
        // Six spots (four corners, the centre, a mid-edge: on no conic): the quadratic through
        // them, no correction.
        let six: Vec<Point3<f64>> = [0, 6, 42, 48, 24, 3].iter().map(|&k| spots[k]).collect();
        let fit = fit_smoothing_spline(&six, &SplineFitOptions::default()).unwrap();
        assert!(fit.rms_mm() < 1e-9, "{}", fit.rms_mm());
        assert!(fit.smoothing_log10().is_infinite());
    }
}
