//! View-parameter estimation: C1..C6 of eq 1, 2 for one camera from samples (a marker point
//! in the base frame, from the arm's nominal kinematics, and the pixel where the camera saw it).
//!
//! Two stages, as camera-space manipulation does it:
//! 1. **Linear start.** Each row of eq 1 is affine in the point, so b1..b4 and b5..b8 are
//!    fitted by (weighted) linear least squares. The two 3-vectors (b1, b2, b3) and
//!    (b5, b6, b7) are rows of a scaled rotation: they are replaced by the nearest pair of
//!    orthogonal rows of equal norm (SVD), completed to a rotation, and C1..C4 is its
//!    quaternion scaled by the square root of the scale ([`ViewParams::from_rotation`]).
//! 2. **Levenberg-Marquardt** on the pixel residuals with the analytic Jacobian of
//!    [`ViewParams::jacobian_wrt_params`], optional per-sample weights (camera-space
//!    manipulation weights samples near the work region more heavily).
//!
//! The result carries the RMS residual in pixels and a conditioning figure: the condition
//! number of the column-scaled Jacobian at the solution (large means the samples pin some
//! combination of C poorly).

use nalgebra::{DMatrix, Matrix2x3, Matrix3, Matrix6, Point2, Point3, Rotation3, Vector2, Vector6};

use super::camera_model::ViewParams;

/// Fewest samples the estimation accepts: the linear start fits 4 unknowns per image row.
pub const MIN_VIEW_SAMPLES: usize = 4;

/// One sample: a marker point in the base frame and the pixel where a camera saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSample {
    /// The marker point from the arm's nominal kinematics, base frame, mm.
    pub point_in_base: Point3<f64>,
    /// The observed pixel (u right, v down).
    pub pixel: Point2<f64>,
}

/// Settings of [`estimate_view`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewEstimationOptions {
    /// Most Levenberg-Marquardt iterations before [`ViewEstimationError::NoConvergence`].
    pub max_iterations: usize,
    /// Converged when every step component is below this fraction of its parameter block
    /// (|dC1..4| / |C1..4| and |dC5,6| / (|C5,6| + 1 px)).
    pub step_tolerance: f64,
    /// The samples' spread along their thinnest principal axis, as a fraction of the widest,
    /// below which the layout counts as coplanar (second axis: collinear).
    pub min_layout_ratio: f64,
}

impl Default for ViewEstimationOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            step_tolerance: 1e-12,
            min_layout_ratio: 1e-2,
        }
    }
}

/// The fitted view parameters and how well they fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewEstimate {
    /// C1..C6, canonical sign.
    pub params: ViewParams,
    /// RMS over all 2N pixel components of the (unweighted) residuals, px.
    pub rms_residual_px: f64,
    /// Largest reprojection distance of one sample, px.
    pub max_residual_px: f64,
    /// Condition number of the weighted Jacobian with unit-norm columns at the solution.
    pub condition_number: f64,
    /// Thinnest over widest principal spread of the sample points (1 = isotropic).
    pub layout_ratio: f64,
    /// Levenberg-Marquardt iterations used.
    pub iterations: usize,
}

/// What can go wrong in view estimation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ViewEstimationError {
    /// Too few samples. Move the tool through more poses.
    #[error("view estimation: {got} samples given, at least {needed} are needed")]
    TooFewSamples { got: usize, needed: usize },
    /// The weights do not match the samples. Give one weight per sample, or none.
    #[error(
        "view estimation: {got} weights given for {expected} samples (one per sample, or none)"
    )]
    WeightCount { got: usize, expected: usize },
    /// A weight is negative, zero or not finite. Weights must be finite and > 0.
    #[error("view estimation: weight {index} is {value}, weights must be finite and > 0")]
    InvalidWeight { index: usize, value: f64 },
    /// A sample holds a NaN or infinite coordinate. Drop the sample.
    #[error("view estimation: sample {index} has a non-finite point or pixel")]
    NonFiniteSample { index: usize },
    /// The sample points lie on a line. Move the tool through poses that span a volume.
    #[error(
        "view estimation: the sample points are collinear (second spread / first = {ratio:.2e}, at least {min:.2e} needed); move the tool through poses that span a volume"
    )]
    Collinear { ratio: f64, min: f64 },
    /// The sample points lie in a plane. Move the tool through poses that span a volume.
    #[error(
        "view estimation: the sample points are coplanar (third spread / first = {ratio:.2e}, at least {min:.2e} needed); move the tool through poses that span a volume"
    )]
    Coplanar { ratio: f64, min: f64 },
    /// The affine fit gave rows that are not a scaled rotation (zero or parallel rows): the
    /// pixels do not follow the points. Check the marker identification.
    #[error(
        "view estimation: the linear fit is not a camera ({detail}); check that the pixels belong to the points"
    )]
    NotACamera { detail: String },
    /// Levenberg-Marquardt did not converge. Raise `max_iterations` or check the samples.
    #[error(
        "view estimation did not converge in {iterations} iterations (last relative step {last_step:.2e}, tolerance {tolerance:.2e})"
    )]
    NoConvergence {
        iterations: usize,
        last_step: f64,
        tolerance: f64,
    },
}

/// Estimate the view parameters of one camera: linear start, then Levenberg-Marquardt.
///
/// `weights`, when given, holds one finite weight > 0 per sample.
pub fn estimate_view(
    samples: &[ViewSample],
    weights: Option<&[f64]>,
    options: &ViewEstimationOptions,
) -> Result<ViewEstimate, ViewEstimationError> {
    let start = linear_view_estimate(samples, weights, options)?;
    refine_view(samples, weights, start, options)
}

/// Check samples and weights; returns the square roots of the weights and the layout ratio.
fn validate(
    samples: &[ViewSample],
    weights: Option<&[f64]>,
    options: &ViewEstimationOptions,
) -> Result<(Vec<f64>, f64), ViewEstimationError> {
    if samples.len() < MIN_VIEW_SAMPLES {
        return Err(ViewEstimationError::TooFewSamples {
            got: samples.len(),
            needed: MIN_VIEW_SAMPLES,
        });
    }
    for (index, sample) in samples.iter().enumerate() {
        let finite = sample.point_in_base.coords.iter().all(|v| v.is_finite())
            && sample.pixel.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(ViewEstimationError::NonFiniteSample { index });
        }
    }
    let root_weights = match weights {
        None => vec![1.0; samples.len()],
        Some(weights) => {
            if weights.len() != samples.len() {
                return Err(ViewEstimationError::WeightCount {
                    got: weights.len(),
                    expected: samples.len(),
                });
            }
            let mut roots = Vec::with_capacity(weights.len());
            for (index, &value) in weights.iter().enumerate() {
                if !(value.is_finite() && value > 0.0) {
                    return Err(ViewEstimationError::InvalidWeight { index, value });
                }
                roots.push(value.sqrt());
            }
            roots
        }
    };
    let spreads = principal_spreads(samples.iter().map(|s| s.point_in_base));
    let min = options.min_layout_ratio;
    let widest = spreads[0];
    let ratio2 = if widest > 0.0 {
        spreads[1] / widest
    } else {
        0.0
    };
    let ratio3 = if widest > 0.0 {
        spreads[2] / widest
    } else {
        0.0
    };
    if ratio2 < min {
        return Err(ViewEstimationError::Collinear { ratio: ratio2, min });
    }
    if ratio3 < min {
        return Err(ViewEstimationError::Coplanar { ratio: ratio3, min });
    }
    Ok((root_weights, ratio3))
}

/// Principal spreads (singular values of the centred points), widest first.
fn principal_spreads(points: impl Iterator<Item = Point3<f64>> + Clone) -> [f64; 3] {
    let count = points.clone().count().max(1) as f64;
    let centroid = points
        .clone()
        .fold(Point3::origin().coords, |acc, p| acc + p.coords)
        / count;
    let mut scatter = Matrix3::zeros();
    for point in points {
        let d = point.coords - centroid;
        scatter += d * d.transpose();
    }
    let mut values: Vec<f64> = scatter
        .symmetric_eigenvalues()
        .iter()
        .map(|v| v.max(0.0).sqrt())
        .collect();
    values.sort_by(|a, b| b.total_cmp(a));
    [values[0], values[1], values[2]]
}

/// The linear start: eq 1 fitted affinely by weighted least squares, then C recovered from
/// b1..b8 by [`view_from_affine`].
pub fn linear_view_estimate(
    samples: &[ViewSample],
    weights: Option<&[f64]>,
    options: &ViewEstimationOptions,
) -> Result<ViewParams, ViewEstimationError> {
    let (root_weights, _) = validate(samples, weights, options)?;
    let count = samples.len();
    let centroid = samples.iter().fold(Point3::origin().coords, |acc, s| {
        acc + s.point_in_base.coords
    }) / count as f64;
    // Centred design matrix [dx dy dz 1], each row scaled by sqrt(weight).
    let mut design = DMatrix::zeros(count, 4);
    let mut rhs = DMatrix::zeros(count, 2);
    for (row, (sample, w)) in samples.iter().zip(&root_weights).enumerate() {
        let d = sample.point_in_base.coords - centroid;
        design[(row, 0)] = w * d.x;
        design[(row, 1)] = w * d.y;
        design[(row, 2)] = w * d.z;
        design[(row, 3)] = *w;
        rhs[(row, 0)] = w * sample.pixel.x;
        rhs[(row, 1)] = w * sample.pixel.y;
    }
    let solution = design
        .svd(true, true)
        .solve(&rhs, 1e-12)
        .map_err(|detail| ViewEstimationError::NotACamera {
            detail: detail.to_string(),
        })?;
    // Back from centred coordinates: offset = fitted constant - linear * centroid.
    let linear = Matrix2x3::new(
        solution[(0, 0)],
        solution[(1, 0)],
        solution[(2, 0)],
        solution[(0, 1)],
        solution[(1, 1)],
        solution[(2, 1)],
    );
    let offset = Vector2::new(solution[(3, 0)], solution[(3, 1)]) - linear * centroid;
    view_from_affine(&[
        linear[(0, 0)],
        linear[(0, 1)],
        linear[(0, 2)],
        offset.x,
        linear[(1, 0)],
        linear[(1, 1)],
        linear[(1, 2)],
        offset.y,
    ])
}

/// C1..C6 from a general affine camera b1..b8: the rows (b1, b2, b3), (b5, b6, b7) replaced by
/// the nearest orthogonal rows of equal norm, completed to a rotation.
pub fn view_from_affine(b: &[f64; 8]) -> Result<ViewParams, ViewEstimationError> {
    if b.iter().any(|v| !v.is_finite()) {
        return Err(ViewEstimationError::NotACamera {
            detail: "non-finite coefficients".to_string(),
        });
    }
    let linear = Matrix2x3::new(b[0], b[1], b[2], b[4], b[5], b[6]);
    let svd = linear.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(ViewEstimationError::NotACamera {
            detail: "SVD failed".to_string(),
        });
    };
    let sigma = svd.singular_values;
    let (largest, smallest) = (sigma.max(), sigma.min());
    if smallest.is_nan() || smallest <= 1e-9 * largest.max(f64::MIN_POSITIVE) {
        return Err(ViewEstimationError::NotACamera {
            detail: format!("row singular values {largest:.3e} and {smallest:.3e}"),
        });
    }
    // Nearest matrix with orthonormal rows: U V^T.
    let rows = u * v_t;
    let x_axis = rows.row(0).transpose();
    let y_axis = rows.row(1).transpose();
    let z_axis = x_axis.cross(&y_axis);
    let camera_from_base = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
        x_axis.transpose(),
        y_axis.transpose(),
        z_axis.transpose(),
    ]));
    let scale = 0.5 * (largest + smallest);
    Ok(ViewParams::from_rotation(
        &camera_from_base,
        scale,
        Vector2::new(b[3], b[7]),
    ))
}

/// Weighted cost, normal matrix and gradient of the residuals at `view`.
fn normal_equations(
    samples: &[ViewSample],
    root_weights: &[f64],
    view: &ViewParams,
) -> (f64, Matrix6<f64>, Vector6<f64>) {
    let mut cost = 0.0;
    let mut jtj = Matrix6::zeros();
    let mut jtr = Vector6::zeros();
    for (sample, w) in samples.iter().zip(root_weights) {
        let residual = (view.project(&sample.point_in_base) - sample.pixel) * *w;
        let jacobian = view.jacobian_wrt_params(&sample.point_in_base) * *w;
        cost += residual.norm_squared();
        jtj += jacobian.transpose() * jacobian;
        jtr += jacobian.transpose() * residual;
    }
    (cost, jtj, jtr)
}

fn weighted_cost(samples: &[ViewSample], root_weights: &[f64], view: &ViewParams) -> f64 {
    samples
        .iter()
        .zip(root_weights)
        .map(|(s, w)| ((view.project(&s.point_in_base) - s.pixel) * *w).norm_squared())
        .sum()
}

/// Relative size of a step: the larger of |dC1..4| / |C1..4| and |dC5,6| / (|C5,6| + 1).
fn relative_step(step: &Vector6<f64>, view: &ViewParams) -> f64 {
    let q_norm = view.c[..4].iter().map(|c| c * c).sum::<f64>().sqrt();
    let t_norm = (view.c[4] * view.c[4] + view.c[5] * view.c[5]).sqrt();
    let dq = step.fixed_rows::<4>(0).norm();
    let dt = step.fixed_rows::<2>(4).norm();
    (dq / q_norm.max(f64::MIN_POSITIVE)).max(dt / (t_norm + 1.0))
}

/// Levenberg-Marquardt from `start` with the analytic Jacobian.
pub fn refine_view(
    samples: &[ViewSample],
    weights: Option<&[f64]>,
    start: ViewParams,
    options: &ViewEstimationOptions,
) -> Result<ViewEstimate, ViewEstimationError> {
    let (root_weights, layout_ratio) = validate(samples, weights, options)?;
    let mut view = start;
    let (mut cost, mut jtj, mut jtr) = normal_equations(samples, &root_weights, &view);
    let mut lambda = 1e-6;
    let mut last_step = f64::INFINITY;
    let mut converged = false;
    let mut iterations = 0;
    while iterations < options.max_iterations {
        iterations += 1;
        let mut damped = jtj;
        let max_diagonal = jtj.diagonal().max();
        for k in 0..6 {
            damped[(k, k)] += lambda * jtj[(k, k)].max(1e-12 * max_diagonal);
        }
        let Some(cholesky) = damped.cholesky() else {
            lambda *= 10.0;
            continue;
        };
        let step = -cholesky.solve(&jtr);
        last_step = relative_step(&step, &view);
        let mut candidate = view;
        for k in 0..6 {
            candidate.c[k] += step[k];
        }
        let candidate_cost = weighted_cost(samples, &root_weights, &candidate);
        if candidate_cost <= cost {
            view = candidate;
            (cost, jtj, jtr) = normal_equations(samples, &root_weights, &view);
            lambda = (lambda / 3.0).max(1e-15);
            if last_step <= options.step_tolerance {
                converged = true;
                break;
            }
        } else {
            if last_step <= options.step_tolerance {
                // At the numerical minimum: the tiny step only adds rounding.
                converged = true;
                break;
            }
            lambda *= 10.0;
        }
    }
    if !converged {
        return Err(ViewEstimationError::NoConvergence {
            iterations,
            last_step,
            tolerance: options.step_tolerance,
        });
    }
    let params = view.canonical();
    let mut sum_squares = 0.0;
    let mut max_residual_px: f64 = 0.0;
    for sample in samples {
        let distance = (params.project(&sample.point_in_base) - sample.pixel).norm();
        sum_squares += distance * distance;
        max_residual_px = max_residual_px.max(distance);
    }
    Ok(ViewEstimate {
        params,
        rms_residual_px: (sum_squares / (2 * samples.len()) as f64).sqrt(),
        max_residual_px,
        condition_number: scaled_condition_number(&jtj),
        layout_ratio,
        iterations,
    })
}

/// Condition number of J with unit-norm columns, from J^T J.
fn scaled_condition_number(jtj: &Matrix6<f64>) -> f64 {
    let mut scaled = *jtj;
    for i in 0..6 {
        for j in 0..6 {
            let d = (jtj[(i, i)] * jtj[(j, j)]).sqrt();
            scaled[(i, j)] = if d > 0.0 { jtj[(i, j)] / d } else { 0.0 };
        }
    }
    let eigen = scaled.symmetric_eigenvalues();
    let (max, min) = (eigen.max(), eigen.min());
    if min > 0.0 {
        (max / min).sqrt()
    } else {
        f64::INFINITY
    }
}

/// Samples made with a given model, for tests elsewhere in the crate.
#[cfg(test)]
pub(crate) fn random_view(rng: &mut impl rand::Rng) -> ViewParams {
    use nalgebra::{Unit, UnitQuaternion, Vector3};
    let axis = Unit::new_normalize(Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    ));
    let rotation =
        UnitQuaternion::from_axis_angle(&axis, rng.random_range(0.0..3.0)).to_rotation_matrix();
    let scale = rng.random_range(1.5..4.0);
    let offset = Vector2::new(
        rng.random_range(-2000.0..2000.0),
        rng.random_range(-2000.0..2000.0),
    );
    ViewParams::from_rotation(&rotation, scale, offset)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn cube_points(rng: &mut impl Rng, count: usize) -> Vec<Point3<f64>> {
        (0..count)
            .map(|_| {
                Point3::new(
                    900.0 + rng.random_range(-150.0..150.0),
                    rng.random_range(-150.0..150.0),
                    100.0 + rng.random_range(-150.0..150.0),
                )
            })
            .collect()
    }

    fn observe(
        view: &ViewParams,
        points: &[Point3<f64>],
        sigma_px: f64,
        rng: &mut impl Rng,
    ) -> Vec<ViewSample> {
        let noise = Normal::new(0.0, sigma_px.max(1e-300)).unwrap();
        points
            .iter()
            .map(|p| {
                let mut pixel = view.project(p);
                if sigma_px > 0.0 {
                    pixel.x += noise.sample(rng);
                    pixel.y += noise.sample(rng);
                }
                ViewSample {
                    point_in_base: *p,
                    pixel,
                }
            })
            .collect()
    }

    fn relative_error(fit: &ViewParams, truth: &ViewParams) -> f64 {
        let (fit, truth) = (fit.canonical(), truth.canonical());
        let q_err = (0..4)
            .map(|k| (fit.c[k] - truth.c[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let q_norm = (0..4).map(|k| truth.c[k].powi(2)).sum::<f64>().sqrt();
        let t_err = (4..6)
            .map(|k| (fit.c[k] - truth.c[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let t_norm = (4..6).map(|k| truth.c[k].powi(2)).sum::<f64>().sqrt();
        (q_err / q_norm).max(t_err / t_norm)
    }

    #[test]
    fn noiseless_samples_recover_the_parameters() {
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let mut worst: f64 = 0.0;
        for _ in 0..10 {
            let truth = random_view(&mut rng);
            let points = cube_points(&mut rng, 30);
            let samples = observe(&truth, &points, 0.0, &mut rng);
            let fit = estimate_view(&samples, None, &ViewEstimationOptions::default()).unwrap();
            worst = worst.max(relative_error(&fit.params, &truth));
            assert!(fit.rms_residual_px < 1e-8);
        }
        println!("noiseless view estimation: worst relative parameter error {worst:.2e}");
        assert!(worst < 1e-6, "relative error {worst}");
    }

    #[test]
    fn noisy_samples_reproject_held_out_points_below_0_3_px() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut worst_noisy: f64 = 0.0;
        let mut worst_exact: f64 = 0.0;
        for _ in 0..10 {
            let truth = random_view(&mut rng);
            let points = cube_points(&mut rng, 30);
            let samples = observe(&truth, &points, 0.2, &mut rng);
            let fit = estimate_view(&samples, None, &ViewEstimationOptions::default()).unwrap();
            let held_out = cube_points(&mut rng, 200);
            let held_samples = observe(&truth, &held_out, 0.2, &mut rng);
            let rms = |exact: bool| {
                let sum: f64 = held_samples
                    .iter()
                    .map(|s| {
                        let target = if exact {
                            truth.project(&s.point_in_base)
                        } else {
                            s.pixel
                        };
                        (fit.params.project(&s.point_in_base) - target).norm_squared()
                    })
                    .sum();
                (sum / (2 * held_samples.len()) as f64).sqrt()
            };
            worst_noisy = worst_noisy.max(rms(false));
            worst_exact = worst_exact.max(rms(true));
            assert!(fit.condition_number.is_finite());
        }
        println!(
            "sigma 0.2 px, 30 samples: held-out RMS per pixel coordinate {worst_noisy:.3} px against noisy observations, {worst_exact:.3} px against exact projections (worst of 10)"
        );
        assert!(worst_noisy < 0.3);
        assert!(worst_exact < 0.15);
    }

    #[test]
    fn weights_favour_the_heavy_samples() {
        // Half the samples are off by 3 px: heavy weights on the good half keep the fit there.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let truth = random_view(&mut rng);
        let points = cube_points(&mut rng, 40);
        let mut samples = observe(&truth, &points, 0.0, &mut rng);
        for sample in samples.iter_mut().skip(20) {
            sample.pixel.x += 3.0;
        }
        let weights: Vec<f64> = (0..40).map(|i| if i < 20 { 1e6 } else { 1.0 }).collect();
        let weighted = estimate_view(&samples, Some(&weights), &Default::default()).unwrap();
        let plain = estimate_view(&samples, None, &Default::default()).unwrap();
        let error = |fit: &ViewEstimate| {
            points[..20]
                .iter()
                .map(|p| (fit.params.project(p) - truth.project(p)).norm())
                .fold(0.0, f64::max)
        };
        assert!(error(&weighted) < 0.01, "{}", error(&weighted));
        assert!(error(&plain) > 0.5, "{}", error(&plain));
    }

    fn good_samples() -> Vec<ViewSample> {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let truth = random_view(&mut rng);
        let points = cube_points(&mut rng, 30);
        observe(&truth, &points, 0.2, &mut rng)
    }

    #[test]
    fn error_too_few_samples() {
        let samples = good_samples();
        let error = estimate_view(&samples[..3], None, &Default::default()).unwrap_err();
        assert_eq!(
            error.to_string(),
            "view estimation: 3 samples given, at least 4 are needed"
        );
    }

    #[test]
    fn error_collinear_and_coplanar() {
        let view = ViewParams::new([1.0, 0.2, 0.3, 0.4, 10.0, 20.0]);
        let line: Vec<ViewSample> = (0..10)
            .map(|i| {
                let p = Point3::new(i as f64 * 10.0, i as f64 * 5.0, 3.0);
                ViewSample {
                    point_in_base: p,
                    pixel: view.project(&p),
                }
            })
            .collect();
        let error = estimate_view(&line, None, &Default::default()).unwrap_err();
        assert!(
            error.to_string().starts_with(
                "view estimation: the sample points are collinear (second spread / first = "
            ),
            "{error}"
        );
        let plane: Vec<ViewSample> = (0..16)
            .map(|i| {
                let p = Point3::new((i % 4) as f64 * 50.0, (i / 4) as f64 * 50.0, 7.0);
                ViewSample {
                    point_in_base: p,
                    pixel: view.project(&p),
                }
            })
            .collect();
        let error = estimate_view(&plane, None, &Default::default()).unwrap_err();
        let message = error.to_string();
        assert!(
            message.starts_with(
                "view estimation: the sample points are coplanar (third spread / first = "
            ) && message.ends_with(
                ", at least 1.00e-2 needed); move the tool through poses that span a volume"
            ),
            "{message}"
        );
    }

    #[test]
    fn error_no_convergence() {
        let samples = good_samples();
        let options = ViewEstimationOptions {
            max_iterations: 1,
            ..Default::default()
        };
        let error = estimate_view(&samples, None, &options).unwrap_err();
        assert!(
            error.to_string().starts_with(
                "view estimation did not converge in 1 iterations (last relative step "
            ),
            "{error}"
        );
    }

    #[test]
    fn error_weights_and_non_finite() {
        let mut samples = good_samples();
        let error = estimate_view(&samples, Some(&[1.0; 5]), &Default::default()).unwrap_err();
        assert_eq!(
            error.to_string(),
            "view estimation: 5 weights given for 30 samples (one per sample, or none)"
        );
        let mut weights = vec![1.0; 30];
        weights[4] = -2.0;
        let error = estimate_view(&samples, Some(&weights), &Default::default()).unwrap_err();
        assert_eq!(
            error.to_string(),
            "view estimation: weight 4 is -2, weights must be finite and > 0"
        );
        samples[2].pixel.x = f64::NAN;
        let error = estimate_view(&samples, None, &Default::default()).unwrap_err();
        assert_eq!(
            error.to_string(),
            "view estimation: sample 2 has a non-finite point or pixel"
        );
    }

    #[test]
    fn error_not_a_camera() {
        // Unequal row norms are still a camera (the nearest scaled rotation).
        let view = view_from_affine(&[1.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0]).unwrap();
        assert!((view.scale_px_per_mm() - 1.5).abs() < 1e-12);
        let error = view_from_affine(&[1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0 * f64::INFINITY])
            .unwrap_err();
        assert_eq!(
            error.to_string(),
            "view estimation: the linear fit is not a camera (non-finite coefficients); check that the pixels belong to the points"
        );
        let error = view_from_affine(&[1.0, 2.0, 3.0, 0.0, 2.0, 4.0, 6.0, 0.0]).unwrap_err();
        assert!(
            error.to_string().starts_with(
                "view estimation: the linear fit is not a camera (row singular values "
            ),
            "{error}"
        );
    }
}
