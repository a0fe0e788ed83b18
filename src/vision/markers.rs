//! Marker identification: which blob is which tool marker, so that view-parameter estimation
//! (eq 1, 2) gets correct (marker point, pixel) pairs.
//!
//! The tool carries at least four markers in a known, non-coplanar layout (positions in the
//! flange frame, radii). Over a tool-sized layout the paper's orthographic camera model is a
//! scaled orthographic projection: pixel = s * R2 * x + t, with R2 two orthonormal rows of a
//! rotation (eq 2's b1..b3 and b5..b7 are the rows of |C|^2 times a rotation matrix). So for
//! each injective assignment of candidate blobs to markers:
//!
//! 1. fit the 2x4 affine map pixel = M x + t by linear least squares (the design matrix
//!    depends on the layout only, so its pseudo-inverse is computed once);
//! 2. replace M by the nearest scaled-orthographic matrix s U V^T (Frobenius norm; closed form
//!    through the 2x2 matrix square root of M M^T), refit t, and take the RMS pixel residual;
//! 3. add, in quadrature and weighted, the RMS residual of the marker sizes: the blobs'
//!    equivalent radii sqrt(area / pi) against a line k * radius_mm + c with k >= 0 (so a
//!    larger marker may not look smaller; the intercept absorbs the threshold's blur).
//!
//! With four markers, step 1 fits any assignment exactly: step 2's two extra constraints per
//! view identify them. The assignment with the smallest residual wins if it is below
//! `max_residual_px` and the runner-up is clearly worse (`ambiguity_ratio` times, the best
//! floored at `pixel_noise_px`); otherwise a typed error says which. Hidden markers are
//! allowed on request (`max_missing_markers`): then subsets of the layout with fewer markers
//! are tried, largest first, when the full layout finds no accepted assignment.

use nalgebra::{Matrix2x3, Matrix3, Point2, Point3, Vector2, Vector3};

use super::blob::Blob;

/// Smallest accepted ratio of a layout's thinnest to its widest extent.
pub const MIN_LAYOUT_THICKNESS_RATIO: f64 = 0.01;

/// Largest number of assignments examined (candidates!/(candidates - markers)!).
pub const MAX_ASSIGNMENTS: u64 = 2_000_000;

/// One tool marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Identifier (unique in its layout).
    pub id: u32,
    /// Centre of the marker in the flange frame, mm.
    pub position_in_flange: Point3<f64>,
    /// Radius of the marker, mm.
    pub radius_mm: f64,
}

/// A validated layout: at least four markers, unique ids, not coplanar.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerLayout {
    markers: Vec<Marker>,
    /// Mean marker position, flange frame, mm.
    centre_in_flange: Point3<f64>,
    /// Rows g_i of G = X (X^T X)^-1 for the centred positions X (n x 3): the affine fit's
    /// linear part is M = sum_i pixel_i g_i^T.
    fit_rows: Vec<Vector3<f64>>,
}

/// Settings of [`identify_markers`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentificationSettings {
    /// Largest accepted RMS residual of the winning assignment, pixels. It must cover the
    /// pixel noise and the perspective of the real cameras (a 100 mm layout at 1 m deviates
    /// from scaled orthographic by a few pixels).
    pub max_residual_px: f64,
    /// The runner-up assignment must fit at least this many times worse than the best.
    pub ambiguity_ratio: f64,
    /// Expected pixel noise of the blob centroids; the best residual is floored at it before
    /// the ambiguity test.
    pub pixel_noise_px: f64,
    /// Weight of the size residual against the position residual (0 ignores sizes).
    pub size_weight: f64,
    /// Most candidate blobs accepted.
    pub max_candidates: usize,
    /// How many markers may be hidden (0: every marker must be seen). At most the layout's
    /// marker count minus 4.
    pub max_missing_markers: usize,
}

impl Default for IdentificationSettings {
    fn default() -> Self {
        Self {
            max_residual_px: 8.0,
            ambiguity_ratio: 3.0,
            pixel_noise_px: 0.5,
            size_weight: 1.0,
            max_candidates: 10,
            max_missing_markers: 0,
        }
    }
}

/// One identified marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerObservation {
    /// The marker's id.
    pub marker_id: u32,
    /// The marker's centre in the flange frame, mm.
    pub marker_in_flange: Point3<f64>,
    /// The blob centroid, pixels.
    pub pixel_px: Point2<f64>,
    /// Index of the blob in the slice given to [`identify_markers`].
    pub blob_index: usize,
}

/// The result of [`identify_markers`].
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerIdentification {
    /// One observation per seen marker, in layout order.
    pub observations: Vec<MarkerObservation>,
    /// Ids of the markers not seen (only with `max_missing_markers` > 0), in layout order.
    pub missing_marker_ids: Vec<u32>,
    /// RMS residual of the winning assignment (position and weighted size), pixels.
    pub rms_residual_px: f64,
    /// RMS residual of the second-best assignment, if there was one, pixels.
    pub runner_up_rms_px: Option<f64>,
    /// Scale of the fitted scaled-orthographic projection, pixels per mm.
    pub scale_px_per_mm: f64,
    /// Indices of the candidate blobs that are no marker (spurious), ascending.
    pub unused_blob_indices: Vec<usize>,
}

/// What can go wrong with a layout or an identification.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MarkerError {
    /// Put at least four markers on the tool.
    #[error("a marker layout needs at least 4 markers, got {count}")]
    TooFewMarkers {
        /// Markers given.
        count: usize,
    },
    /// Give every marker its own id.
    #[error("marker id {id} appears more than once in the layout")]
    DuplicateId {
        /// The repeated id.
        id: u32,
    },
    /// Positions must be finite millimetres.
    #[error("marker {id} position ({x}, {y}, {z}) mm is not finite")]
    NonFinitePosition {
        /// The marker.
        id: u32,
        /// x, mm.
        x: f64,
        /// y, mm.
        y: f64,
        /// z, mm.
        z: f64,
    },
    /// Radii must be finite and above zero.
    #[error("marker {id} radius {radius_mm} mm is not accepted: it must be finite and > 0")]
    InvalidRadius {
        /// The marker.
        id: u32,
        /// The radius given.
        radius_mm: f64,
    },
    /// Move a marker out of the plane of the others.
    #[error(
        "marker layout is (nearly) coplanar: its thinnest RMS extent is {thinnest_mm:.4} mm against {widest_mm:.4} mm; at least {MIN_LAYOUT_THICKNESS_RATIO} of the widest is needed"
    )]
    CoplanarLayout {
        /// RMS extent along the thinnest direction, mm.
        thinnest_mm: f64,
        /// RMS extent along the widest direction, mm.
        widest_mm: f64,
    },
    /// Settings must be finite; see [`IdentificationSettings`].
    #[error(
        "identification setting {name} = {value} is not accepted: it must be finite and {accepted}"
    )]
    InvalidSetting {
        /// The setting's name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is accepted.
        accepted: &'static str,
    },
    /// Too few markers seen: check exposure, the detector's area range, occlusion, or allow
    /// more missing markers.
    #[error(
        "{blobs} candidate blobs are too few: at least {needed} of the {markers} markers must be seen"
    )]
    TooFewCandidates {
        /// Candidate blobs given.
        blobs: usize,
        /// Markers that must be seen (the layout's count minus `max_missing_markers`).
        needed: usize,
        /// Markers in the layout.
        markers: usize,
    },
    /// Filter the blobs first (camera-space region, area range) or raise `max_candidates`.
    #[error(
        "{blobs} candidate blobs for {markers} markers is too many: at most {max_candidates} candidates and {MAX_ASSIGNMENTS} assignments are examined"
    )]
    TooManyCandidates {
        /// Candidate blobs given.
        blobs: usize,
        /// Markers in the layout.
        markers: usize,
        /// The setting.
        max_candidates: usize,
    },
    /// No assignment fits: wrong layout, a marker hidden with a spurious blob in its place, or
    /// a view too close for scaled orthography (raise `max_residual_px`).
    #[error(
        "no assignment of blobs to markers fits a scaled orthographic view: the best RMS residual is {best_rms_px:.3} px, at most {max_residual_px} px is accepted"
    )]
    NoConsistentAssignment {
        /// The best assignment's residual, pixels.
        best_rms_px: f64,
        /// The setting.
        max_residual_px: f64,
    },
    /// The candidate blobs lie on a line, so no assignment gives a rank-2 view: the tool is
    /// seen edge-on or the blobs are not markers; use another sample pose.
    #[error(
        "the {blobs} candidate blobs are collinear: no assignment to the markers gives a scaled orthographic view of rank 2"
    )]
    CollinearBlobs {
        /// Candidate blobs given.
        blobs: usize,
    },
    /// Two assignments fit about equally well (a near-degenerate view, or a spurious blob
    /// close to a marker): use another sample pose or markers of more distinct sizes.
    #[error(
        "marker identification is ambiguous: the best assignment fits with {best_rms_px:.3} px RMS and the runner-up with {runner_up_rms_px:.3} px; the runner-up must be at least {ambiguity_ratio} times worse than max(best, {pixel_noise_px} px)"
    )]
    Ambiguous {
        /// The best residual, pixels.
        best_rms_px: f64,
        /// The runner-up's residual, pixels.
        runner_up_rms_px: f64,
        /// The setting.
        ambiguity_ratio: f64,
        /// The setting.
        pixel_noise_px: f64,
    },
}

impl MarkerLayout {
    /// Checks a layout: at least 4 markers, unique ids, finite positions, radii > 0, and not
    /// coplanar (thinnest extent at least [`MIN_LAYOUT_THICKNESS_RATIO`] of the widest).
    pub fn new(markers: Vec<Marker>) -> Result<Self, MarkerError> {
        if markers.len() < 4 {
            return Err(MarkerError::TooFewMarkers {
                count: markers.len(),
            });
        }
        for (i, m) in markers.iter().enumerate() {
            if markers[..i].iter().any(|other| other.id == m.id) {
                return Err(MarkerError::DuplicateId { id: m.id });
            }
            let p = m.position_in_flange;
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                return Err(MarkerError::NonFinitePosition {
                    id: m.id,
                    x: p.x,
                    y: p.y,
                    z: p.z,
                });
            }
            if !(m.radius_mm.is_finite() && m.radius_mm > 0.0) {
                return Err(MarkerError::InvalidRadius {
                    id: m.id,
                    radius_mm: m.radius_mm,
                });
            }
        }
        let n = markers.len() as f64;
        let centre = markers
            .iter()
            .fold(Vector3::zeros(), |s, m| s + m.position_in_flange.coords)
            / n;
        let centred: Vec<Vector3<f64>> = markers
            .iter()
            .map(|m| m.position_in_flange.coords - centre)
            .collect();
        let scatter: Matrix3<f64> = centred.iter().map(|x| x * x.transpose()).sum();
        let eigen = scatter.symmetric_eigen();
        let widest = eigen.eigenvalues.max().max(0.0);
        let thinnest = eigen.eigenvalues.min().max(0.0);
        let (widest_mm, thinnest_mm) = ((widest / n).sqrt(), (thinnest / n).sqrt());
        let inverse = scatter.try_inverse();
        let inverse = match inverse {
            Some(inv) if thinnest_mm >= MIN_LAYOUT_THICKNESS_RATIO * widest_mm => inv,
            _ => {
                return Err(MarkerError::CoplanarLayout {
                    thinnest_mm,
                    widest_mm,
                });
            }
        };
        let fit_rows = centred.iter().map(|x| inverse * x).collect();
        Ok(Self {
            markers,
            centre_in_flange: Point3::from(centre),
            fit_rows,
        })
    }

    /// The markers' RMS distance from their centroid, mm.
    pub fn spread_mm(&self) -> f64 {
        let markers = self.markers();
        let n = markers.len().max(1) as f64;
        let centroid = markers.iter().fold(nalgebra::Vector3::zeros(), |acc, m| {
            acc + m.position_in_flange.coords
        }) / n;
        (markers
            .iter()
            .map(|m| (m.position_in_flange.coords - centroid).norm_squared())
            .sum::<f64>()
            / n)
            .sqrt()
    }

    /// The markers, in the order given.
    pub fn markers(&self) -> &[Marker] {
        &self.markers
    }

    /// Each marker's centre in the flange frame, mm, in the layout's order.
    pub fn positions_in_flange(&self) -> Vec<Point3<f64>> {
        self.markers.iter().map(|m| m.position_in_flange).collect()
    }

    /// Residual of one assignment (blob index per marker): position RMS and the scale, or None
    /// when the fitted map has rank below 2 (the blobs are collinear).
    fn position_fit(&self, pixels: &[Vector2<f64>]) -> Option<(f64, f64)> {
        let n = pixels.len() as f64;
        let mut m = Matrix2x3::zeros();
        for (p, g) in pixels.iter().zip(&self.fit_rows) {
            m += p * g.transpose();
        }
        let (m_ortho, scale) = nearest_scaled_orthographic(&m)?;
        let mean = pixels.iter().sum::<Vector2<f64>>() / n;
        let sum2: f64 = pixels
            .iter()
            .zip(&self.markers)
            .map(|(p, marker)| {
                let x = marker.position_in_flange - self.centre_in_flange;
                ((p - mean) - m_ortho * x).norm_squared()
            })
            .sum();
        Some(((sum2 / n).sqrt(), scale))
    }

    /// RMS residual of the blobs' equivalent radii against k * radius_mm + c, k >= 0, pixels.
    fn size_rms_px(&self, radii_px: &[f64]) -> f64 {
        let n = radii_px.len() as f64;
        let mean_r = self.markers.iter().map(|m| m.radius_mm).sum::<f64>() / n;
        let mean_rho = radii_px.iter().sum::<f64>() / n;
        let (mut srr, mut srp) = (0.0, 0.0);
        for (m, rho) in self.markers.iter().zip(radii_px) {
            let dr = m.radius_mm - mean_r;
            srr += dr * dr;
            srp += dr * (rho - mean_rho);
        }
        let k = if srr > 0.0 { (srp / srr).max(0.0) } else { 0.0 };
        let sum2: f64 = self
            .markers
            .iter()
            .zip(radii_px)
            .map(|(m, rho)| ((rho - mean_rho) - k * (m.radius_mm - mean_r)).powi(2))
            .sum();
        (sum2 / n).sqrt()
    }
}

/// A scaled orthographic view fitted to points and their pixels: pixel = M (x - centre) +
/// mean pixel, M = s * [two orthonormal rows].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaledOrthographicFit {
    /// The linear part.
    pub linear: Matrix2x3<f64>,
    /// Mean of the points, mm.
    pub centre: Point3<f64>,
    /// Mean of the pixels.
    pub mean_pixel: Point2<f64>,
    /// RMS pixel residual.
    pub rms_px: f64,
    /// s, pixels per mm.
    pub scale_px_per_mm: f64,
}

impl ScaledOrthographicFit {
    /// The pixel the fit predicts for a point.
    pub fn project(&self, point: &Point3<f64>) -> Point2<f64> {
        self.mean_pixel + self.linear * (point - self.centre)
    }
}

/// The scaled orthographic view (the paper's eq 1 model: eq 2's rows are |C|^2 times a
/// rotation's) that best fits points and their pixels: the affine least-squares fit, replaced by
/// its nearest scaled-orthographic matrix. None for fewer than 4 points, points (nearly)
/// coplanar (their thinnest RMS extent under [`MIN_LAYOUT_THICKNESS_RATIO`] of the widest), or
/// collinear pixels.
pub fn fit_scaled_orthographic(
    points: &[Point3<f64>],
    pixels: &[Point2<f64>],
) -> Option<ScaledOrthographicFit> {
    let n = points.len();
    if n < 4 || pixels.len() != n {
        return None;
    }
    let centre = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n as f64;
    let mean_pixel = pixels.iter().fold(Vector2::zeros(), |s, p| s + p.coords) / n as f64;
    let scatter: Matrix3<f64> = points
        .iter()
        .map(|p| (p.coords - centre) * (p.coords - centre).transpose())
        .sum();
    let eigen = scatter.symmetric_eigen();
    if eigen.eigenvalues.min().max(0.0)
        < MIN_LAYOUT_THICKNESS_RATIO.powi(2) * eigen.eigenvalues.max()
    {
        return None;
    }
    let inverse = scatter.try_inverse()?;
    let mut m = Matrix2x3::zeros();
    for (p, x) in pixels.iter().zip(points) {
        m += (p.coords - mean_pixel) * (inverse * (x.coords - centre)).transpose();
    }
    let (linear, scale) = nearest_scaled_orthographic(&m)?;
    let sum2: f64 = pixels
        .iter()
        .zip(points)
        .map(|(p, x)| ((p.coords - mean_pixel) - linear * (x.coords - centre)).norm_squared())
        .sum();
    Some(ScaledOrthographicFit {
        linear,
        centre: Point3::from(centre),
        mean_pixel: Point2::from(mean_pixel),
        rms_px: (sum2 / n as f64).sqrt(),
        scale_px_per_mm: scale,
    })
}

/// The nearest (Frobenius) matrix s * [two orthonormal rows] to a 2x3 matrix M, and s.
///
/// With A = M M^T, d = sqrt(det A) and tau = sqrt(tr A + 2 d) (the sum of M's singular
/// values), it is s (M M^T)^(-1/2) M with s = tau / 2, and the 2x2 square root
/// sqrt(A) = (A + d I) / tau gives the closed form ([[c + d, -b], [-b, a + d]] M) / (2 d).
/// None when M has rank below 2.
fn nearest_scaled_orthographic(m: &Matrix2x3<f64>) -> Option<(Matrix2x3<f64>, f64)> {
    let (r1, r2) = (m.row(0), m.row(1));
    let (a, b, c) = (r1.dot(&r1), r1.dot(&r2), r2.dot(&r2));
    let d = (a * c - b * b).max(0.0).sqrt();
    if d.is_nan() || d <= 1e-12 * (a + c) {
        return None;
    }
    let tau = (a + c + 2.0 * d).sqrt();
    let left = nalgebra::Matrix2::new(c + d, -b, -b, a + d);
    Some((left * m / (2.0 * d), 0.5 * tau))
}

/// Tells which blob is which marker of `layout` (see the module doc for the method).
///
/// With `max_missing_markers` > 0, when no assignment of all the markers is accepted, subsets
/// with one marker fewer are tried, down to `markers - max_missing_markers` (at least 4, and
/// only non-coplanar subsets); the first level with an accepted assignment wins, and the error
/// of the last level tried is returned when none does.
pub fn identify_markers(
    layout: &MarkerLayout,
    blobs: &[Blob],
    settings: &IdentificationSettings,
) -> Result<MarkerIdentification, MarkerError> {
    check_settings(settings)?;
    let (n, m) = (layout.markers.len(), blobs.len());
    if settings.max_missing_markers > n - 4 {
        return Err(MarkerError::InvalidSetting {
            name: "max_missing_markers",
            value: settings.max_missing_markers as f64,
            accepted: "at most the layout's marker count minus 4",
        });
    }
    let needed = n - settings.max_missing_markers;
    if m < needed {
        return Err(MarkerError::TooFewCandidates {
            blobs: m,
            needed,
            markers: n,
        });
    }
    let top = n.min(m);
    let assignments = (needed..=top).fold(0u64, |total, k| {
        let per_subset = ((m - k + 1)..=m).fold(1u64, |a, j| a.saturating_mul(j as u64));
        total.saturating_add(binomial(n, k).saturating_mul(per_subset))
    });
    if m > settings.max_candidates || m > 64 || assignments > MAX_ASSIGNMENTS {
        return Err(MarkerError::TooManyCandidates {
            blobs: m,
            markers: n,
            max_candidates: settings.max_candidates,
        });
    }
    let pixels: Vec<Vector2<f64>> = blobs.iter().map(|b| b.centroid_px.coords).collect();
    let radii: Vec<f64> = blobs
        .iter()
        .map(|b| (f64::from(b.area_px) / std::f64::consts::PI).sqrt())
        .collect();
    let mut last_error = MarkerError::CollinearBlobs { blobs: m };
    for seen in (needed..=top).rev() {
        match identify_seen(layout, seen, blobs, &pixels, &radii, settings) {
            Ok(found) => return Ok(found),
            Err(e) => last_error = e,
        }
    }
    Err(last_error)
}

/// The best assignment of `seen` of the layout's markers to the blobs, over every
/// non-coplanar subset of that many markers, if it is accepted.
fn identify_seen(
    layout: &MarkerLayout,
    seen: usize,
    blobs: &[Blob],
    pixels: &[Vector2<f64>],
    radii: &[f64],
    settings: &IdentificationSettings,
) -> Result<MarkerIdentification, MarkerError> {
    let n = layout.markers.len();
    let mut best: Option<(Vec<usize>, Scored)> = None;
    let mut runner_up_rms_px: Option<f64> = None;
    for subset in combinations(n, seen) {
        let owned;
        let sub = if seen == n {
            layout
        } else {
            match MarkerLayout::new(subset.iter().map(|&i| layout.markers[i]).collect()) {
                Ok(sub) => {
                    owned = sub;
                    &owned
                }
                Err(_) => continue, // a coplanar subset cannot tell assignments apart
            }
        };
        let mut search = Search {
            layout: sub,
            pixels,
            radii,
            size_weight: settings.size_weight,
            chosen: Vec::with_capacity(seen),
            chosen_pixels: Vec::with_capacity(seen),
            chosen_radii: Vec::with_capacity(seen),
            best: None,
            runner_up: None,
        };
        search.descend(0u64);
        for candidate in [search.best, search.runner_up].into_iter().flatten() {
            match &best {
                Some((_, b)) if b.rms_px <= candidate.rms_px => {
                    if runner_up_rms_px.is_none_or(|r| candidate.rms_px < r) {
                        runner_up_rms_px = Some(candidate.rms_px);
                    }
                }
                _ => {
                    if let Some((_, b)) = &best {
                        runner_up_rms_px = Some(b.rms_px);
                    }
                    best = Some((subset.clone(), candidate));
                }
            }
        }
    }
    let Some((subset, best)) = best else {
        return Err(MarkerError::CollinearBlobs { blobs: blobs.len() });
    };
    if best.rms_px > settings.max_residual_px {
        return Err(MarkerError::NoConsistentAssignment {
            best_rms_px: best.rms_px,
            max_residual_px: settings.max_residual_px,
        });
    }
    if let Some(runner) = runner_up_rms_px
        && runner < settings.ambiguity_ratio * best.rms_px.max(settings.pixel_noise_px)
    {
        return Err(MarkerError::Ambiguous {
            best_rms_px: best.rms_px,
            runner_up_rms_px: runner,
            ambiguity_ratio: settings.ambiguity_ratio,
            pixel_noise_px: settings.pixel_noise_px,
        });
    }
    let observations = subset
        .iter()
        .zip(&best.blobs)
        .map(|(&marker_index, &blob_index)| {
            let marker = layout.markers[marker_index];
            MarkerObservation {
                marker_id: marker.id,
                marker_in_flange: marker.position_in_flange,
                pixel_px: blobs[blob_index].centroid_px,
                blob_index,
            }
        })
        .collect();
    let missing_marker_ids = (0..n)
        .filter(|i| !subset.contains(i))
        .map(|i| layout.markers[i].id)
        .collect();
    let unused_blob_indices = (0..blobs.len())
        .filter(|i| !best.blobs.contains(i))
        .collect();
    Ok(MarkerIdentification {
        observations,
        missing_marker_ids,
        rms_residual_px: best.rms_px,
        runner_up_rms_px,
        scale_px_per_mm: best.scale_px_per_mm,
        unused_blob_indices,
    })
}

/// n choose k.
fn binomial(n: usize, k: usize) -> u64 {
    (0..k).fold(1u64, |acc, i| acc * (n - i) as u64 / (i + 1) as u64)
}

/// All k-element subsets of 0..n, ascending, in lexicographic order.
fn combinations(n: usize, k: usize) -> Vec<Vec<usize>> {
    fn extend(
        start: usize,
        n: usize,
        k: usize,
        current: &mut Vec<usize>,
        out: &mut Vec<Vec<usize>>,
    ) {
        if current.len() == k {
            out.push(current.clone());
            return;
        }
        for i in start..n {
            current.push(i);
            extend(i + 1, n, k, current, out);
            current.pop();
        }
    }
    let mut out = Vec::new();
    extend(0, n, k, &mut Vec::with_capacity(k), &mut out);
    out
}

fn check_settings(s: &IdentificationSettings) -> Result<(), MarkerError> {
    let checks = [
        (
            "max_residual_px",
            s.max_residual_px,
            s.max_residual_px > 0.0,
            "> 0",
        ),
        (
            "ambiguity_ratio",
            s.ambiguity_ratio,
            s.ambiguity_ratio >= 1.0,
            ">= 1",
        ),
        (
            "pixel_noise_px",
            s.pixel_noise_px,
            s.pixel_noise_px > 0.0,
            "> 0",
        ),
        ("size_weight", s.size_weight, s.size_weight >= 0.0, ">= 0"),
    ];
    for (name, value, ok, accepted) in checks {
        if !(value.is_finite() && ok) {
            return Err(MarkerError::InvalidSetting {
                name,
                value,
                accepted,
            });
        }
    }
    if s.max_candidates < 4 {
        return Err(MarkerError::InvalidSetting {
            name: "max_candidates",
            value: s.max_candidates as f64,
            accepted: ">= 4",
        });
    }
    Ok(())
}

/// A scored assignment: blob index per marker.
#[derive(Debug, Clone)]
struct Scored {
    blobs: Vec<usize>,
    rms_px: f64,
    scale_px_per_mm: f64,
}

/// Depth-first enumeration of the injective assignments, keeping the best two.
struct Search<'a> {
    layout: &'a MarkerLayout,
    pixels: &'a [Vector2<f64>],
    radii: &'a [f64],
    size_weight: f64,
    chosen: Vec<usize>,
    chosen_pixels: Vec<Vector2<f64>>,
    chosen_radii: Vec<f64>,
    best: Option<Scored>,
    runner_up: Option<Scored>,
}

impl Search<'_> {
    fn descend(&mut self, used: u64) {
        if self.chosen.len() == self.layout.markers.len() {
            self.score();
            return;
        }
        for blob in 0..self.pixels.len() {
            if used & (1u64 << blob) != 0 {
                continue;
            }
            self.chosen.push(blob);
            self.chosen_pixels.push(self.pixels[blob]);
            self.chosen_radii.push(self.radii[blob]);
            self.descend(used | (1u64 << blob));
            self.chosen.pop();
            self.chosen_pixels.pop();
            self.chosen_radii.pop();
        }
    }

    fn score(&mut self) {
        let Some((position_rms, scale)) = self.layout.position_fit(&self.chosen_pixels) else {
            return;
        };
        let size_rms = self.size_weight * self.layout.size_rms_px(&self.chosen_radii);
        let rms_px = (position_rms * position_rms + size_rms * size_rms).sqrt();
        let scored = Scored {
            blobs: self.chosen.clone(),
            rms_px,
            scale_px_per_mm: scale,
        };
        match &self.best {
            Some(best) if best.rms_px <= rms_px => {
                if self.runner_up.as_ref().is_none_or(|r| rms_px < r.rms_px) {
                    self.runner_up = Some(scored);
                }
            }
            _ => {
                self.runner_up = self.best.take();
                self.best = Some(scored);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::blob::PixelBox;
    use nalgebra::{Quaternion, UnitQuaternion};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn marker(id: u32, x: f64, y: f64, z: f64, radius_mm: f64) -> Marker {
        Marker {
            id,
            position_in_flange: Point3::new(x, y, z),
            radius_mm,
        }
    }

    /// Four markers of distinct sizes, not coplanar (a torch-sized cluster, mm).
    fn four_markers() -> Vec<Marker> {
        vec![
            marker(10, 0.0, 0.0, 0.0, 4.0),
            marker(11, 60.0, 0.0, 0.0, 5.0),
            marker(12, 0.0, 45.0, 0.0, 6.0),
            marker(13, 10.0, 15.0, 50.0, 7.5),
        ]
    }

    fn blob_at(pixel: Vector2<f64>, radius_px: f64) -> Blob {
        Blob {
            centroid_px: Point2::from(pixel),
            area_px: (std::f64::consts::PI * radius_px * radius_px)
                .round()
                .max(1.0) as u32,
            peak: 220,
            peak_above_background_gray: 180.0,
            signal_gray: 1.0e4,
            elongation: 1.0,
            fitted: false,
            bounding_box: PixelBox {
                u_min: 0,
                v_min: 0,
                u_max: 1,
                v_max: 1,
            },
        }
    }

    /// A random scaled orthographic view: pixel = s * R[0..2] * x + t.
    struct View {
        rows: Matrix2x3<f64>,
        t: Vector2<f64>,
        scale: f64,
    }

    fn random_view(rng: &mut ChaCha8Rng) -> View {
        let n = Normal::new(0.0, 1.0).unwrap();
        let q = UnitQuaternion::from_quaternion(Quaternion::new(
            n.sample(rng),
            n.sample(rng),
            n.sample(rng),
            n.sample(rng),
        ));
        let r = q.to_rotation_matrix();
        let scale = rng.random_range(1.5..3.0);
        let rows = r.matrix().fixed_rows::<2>(0) * scale;
        let t = Vector2::new(
            rng.random_range(400.0..880.0),
            rng.random_range(300.0..660.0),
        );
        View { rows, t, scale }
    }

    /// Projects the markers with pixel noise; the blob radius is scale * radius + 1.5 px
    /// (the threshold's blur). None when two markers would overlap in the image.
    fn project(
        markers: &[Marker],
        view: &View,
        noise_px: f64,
        rng: &mut ChaCha8Rng,
    ) -> Option<Vec<Blob>> {
        let n = Normal::new(0.0, noise_px).unwrap();
        let blobs: Vec<Blob> = markers
            .iter()
            .map(|m| {
                let p = view.rows * m.position_in_flange.coords + view.t;
                let noise = Vector2::new(n.sample(rng), n.sample(rng));
                blob_at(p + noise, view.scale * m.radius_mm + 1.5)
            })
            .collect();
        for (i, a) in blobs.iter().enumerate() {
            for b in &blobs[..i] {
                let ra = (f64::from(a.area_px) / std::f64::consts::PI).sqrt();
                let rb = (f64::from(b.area_px) / std::f64::consts::PI).sqrt();
                if (a.centroid_px - b.centroid_px).norm() < ra + rb + 2.0 {
                    return None;
                }
            }
        }
        Some(blobs)
    }

    /// Shuffles blobs; returns them and, per marker, the index of its blob.
    fn shuffled<T: Copy>(blobs: Vec<T>, rng: &mut ChaCha8Rng) -> (Vec<T>, Vec<usize>) {
        let mut order: Vec<usize> = (0..blobs.len()).collect();
        for i in (1..order.len()).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        // order[k] = original index placed at position k.
        let out = order.iter().map(|&i| blobs[i]).collect();
        let mut where_is = vec![0; blobs.len()];
        for (k, &i) in order.iter().enumerate() {
            where_is[i] = k;
        }
        (out, where_is)
    }

    /// Runs many random views; returns (identified correctly, refused, views used). Panics on
    /// a wrong identification.
    fn run_views(
        markers: Vec<Marker>,
        spurious: bool,
        size_weight: f64,
        seed: u64,
    ) -> (usize, usize, usize) {
        run_views_hiding(markers, spurious, None, size_weight, seed)
    }

    /// As [`run_views`], with the marker `hidden` (by index) left out of the blobs.
    fn run_views_hiding(
        markers: Vec<Marker>,
        spurious: bool,
        hidden: Option<usize>,
        size_weight: f64,
        seed: u64,
    ) -> (usize, usize, usize) {
        let layout = MarkerLayout::new(markers.clone()).unwrap();
        let settings = IdentificationSettings {
            size_weight,
            max_missing_markers: usize::from(hidden.is_some()),
            ..IdentificationSettings::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut correct, mut refused, mut views) = (0, 0, 0);
        while views < 300 {
            let view = random_view(&mut rng);
            let Some(projected) = project(&markers, &view, 0.2, &mut rng) else {
                continue;
            };
            // Each blob with the index of its marker (None: spurious).
            let mut blobs: Vec<(Blob, Option<usize>)> = projected
                .iter()
                .copied()
                .enumerate()
                .filter(|&(k, _)| Some(k) != hidden)
                .map(|(k, b)| (b, Some(k)))
                .collect();
            if spurious {
                // A stray reflection somewhere among the markers, of a random size.
                let (lo, hi) = blobs.iter().fold(
                    (
                        Vector2::repeat(f64::INFINITY),
                        Vector2::repeat(f64::NEG_INFINITY),
                    ),
                    |(lo, hi), (b, _)| {
                        (lo.inf(&b.centroid_px.coords), hi.sup(&b.centroid_px.coords))
                    },
                );
                let p = Vector2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y));
                // Far from every marker, hidden ones included: a blob where a hidden marker
                // should be is that marker as far as anyone can tell.
                let far = projected
                    .iter()
                    .all(|b| (b.centroid_px.coords - p).norm() > 30.0);
                if !far {
                    continue;
                }
                blobs.push((blob_at(p, rng.random_range(5.0..25.0)), None));
            }
            views += 1;
            let (blobs, _) = shuffled(blobs, &mut rng);
            let truth: Vec<Option<usize>> = blobs.iter().map(|&(_, t)| t).collect();
            let blobs: Vec<Blob> = blobs.iter().map(|&(b, _)| b).collect();
            match identify_markers(&layout, &blobs, &settings) {
                Ok(found) => {
                    let seen: Vec<usize> =
                        (0..markers.len()).filter(|&k| Some(k) != hidden).collect();
                    assert_eq!(found.observations.len(), seen.len());
                    for (obs, &k) in found.observations.iter().zip(&seen) {
                        assert_eq!(obs.marker_id, markers[k].id);
                        assert_eq!(truth[obs.blob_index], Some(k), "view {views}: wrong blob");
                        assert_eq!(obs.pixel_px, blobs[obs.blob_index].centroid_px);
                    }
                    let hidden_ids: Vec<u32> = hidden.iter().map(|&k| markers[k].id).collect();
                    assert_eq!(found.missing_marker_ids, hidden_ids);
                    assert!((found.scale_px_per_mm - view.scale).abs() < 0.02 * view.scale);
                    let spurious_indices: Vec<usize> =
                        (0..blobs.len()).filter(|&j| truth[j].is_none()).collect();
                    assert_eq!(found.unused_blob_indices, spurious_indices);
                    correct += 1;
                }
                Err(e @ MarkerError::Ambiguous { .. })
                | Err(e @ MarkerError::NoConsistentAssignment { .. }) => {
                    if refused < 3 {
                        println!("refused: {e}");
                    }
                    refused += 1
                }
                Err(e) => panic!("{e}"),
            }
        }
        (correct, refused, views)
    }

    #[test]
    fn five_markers_one_hidden_with_a_spurious_blob() {
        let mut markers = four_markers();
        markers.push(marker(14, 45.0, 35.0, 15.0, 8.5));
        for hidden in [0, 3] {
            let (correct, refused, views) =
                run_views_hiding(markers.clone(), true, Some(hidden), 1.0, 28 + hidden as u64);
            println!(
                "5 markers, marker {hidden} hidden, + 1 spurious blob: {correct}/{views} identified, {refused} refused, 0 wrong"
            );
            assert!(correct >= views * 90 / 100, "{correct}/{views}");
        }
    }

    #[test]
    fn four_markers_identified_under_random_orthographic_views() {
        let (correct, refused, views) = run_views(four_markers(), false, 1.0, 21);
        println!("4 markers, sizes used: {correct}/{views} identified, {refused} refused, 0 wrong");
        assert!(correct >= views * 98 / 100, "{correct}/{views}");
    }

    #[test]
    fn four_markers_identified_by_geometry_alone() {
        // size_weight 0: only the scaled-orthographic constraint tells the assignments apart.
        let (correct, refused, views) = run_views(four_markers(), false, 0.0, 22);
        println!(
            "4 markers, geometry only: {correct}/{views} identified, {refused} refused, 0 wrong"
        );
        assert!(correct >= views * 90 / 100, "{correct}/{views}");
    }

    #[test]
    fn four_markers_identified_with_a_spurious_blob() {
        let (correct, refused, views) = run_views(four_markers(), true, 1.0, 23);
        println!(
            "4 markers + 1 spurious blob: {correct}/{views} identified, {refused} refused, 0 wrong"
        );
        assert!(correct >= views * 95 / 100, "{correct}/{views}");
    }

    #[test]
    fn five_equal_markers_with_a_spurious_blob_identified_by_geometry() {
        let mut markers = four_markers();
        // Not at barycentric weight -1 to any other marker: (40, 50, 25) is, nearly, for marker
        // 10, which makes swapping those two an affine symmetry of the layout.
        markers.push(marker(14, 45.0, 35.0, 15.0, 4.0));
        for m in &mut markers {
            m.radius_mm = 5.0;
        }
        let (correct, refused, views) = run_views(markers, true, 1.0, 24);
        println!(
            "5 equal markers + 1 spurious blob: {correct}/{views} identified, {refused} refused, 0 wrong"
        );
        assert!(correct >= views * 95 / 100, "{correct}/{views}");
    }

    #[test]
    fn a_scaled_orthographic_view_is_fitted_exactly_and_a_wrong_pairing_is_not() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let view = random_view(&mut rng);
        // Six points of two poses of three markers (not coplanar).
        let points = [
            Point3::new(850.0, 0.0, 230.0),
            Point3::new(900.0, 10.0, 260.0),
            Point3::new(820.0, -40.0, 200.0),
            Point3::new(870.0, 60.0, 215.0),
            Point3::new(840.0, 30.0, 280.0),
            Point3::new(880.0, -20.0, 245.0),
        ];
        let pixels: Vec<Point2<f64>> = points
            .iter()
            .map(|p| Point2::from(view.rows * p.coords + view.t))
            .collect();
        let fit = fit_scaled_orthographic(&points, &pixels).unwrap();
        assert!(fit.rms_px < 1e-9, "{}", fit.rms_px);
        assert!((fit.scale_px_per_mm - view.scale).abs() < 1e-9);
        let far = Point3::new(700.0, 100.0, 400.0);
        let expected = Point2::from(view.rows * far.coords + view.t);
        assert!((fit.project(&far) - expected).norm() < 1e-6);
        let mut swapped = pixels.clone();
        swapped.swap(0, 1);
        assert!(fit_scaled_orthographic(&points, &swapped).unwrap().rms_px > 1.0);
        // Coplanar points, or too few, give no view.
        let flat: Vec<Point3<f64>> = points.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
        assert_eq!(fit_scaled_orthographic(&flat, &pixels), None);
        assert_eq!(fit_scaled_orthographic(&points[..3], &pixels[..3]), None);
    }

    #[test]
    fn nearest_scaled_orthographic_is_exact_on_orthographic_and_projects_others() {
        let mut rng = ChaCha8Rng::seed_from_u64(25);
        let view = random_view(&mut rng);
        let (m, s) = nearest_scaled_orthographic(&view.rows).unwrap();
        assert!((m - view.rows).norm() < 1e-12 && (s - view.scale).abs() < 1e-12);
        // A general matrix: the result has orthogonal rows of equal norm, and its scale is the
        // mean of the singular values (independent check: nalgebra's SVD).
        let g = Matrix2x3::new(1.0, 0.3, -0.2, 0.4, 2.0, 0.5);
        let (m, s) = nearest_scaled_orthographic(&g).unwrap();
        let mmt = m * m.transpose();
        assert!((mmt[(0, 1)]).abs() < 1e-12);
        assert!((mmt[(0, 0)] - s * s).abs() < 1e-12 && (mmt[(1, 1)] - s * s).abs() < 1e-12);
        let svd = g.svd(true, true);
        let mean_sigma = 0.5 * (svd.singular_values[0] + svd.singular_values[1]);
        assert!((s - mean_sigma).abs() < 1e-12);
        let expect = svd.u.unwrap() * svd.v_t.unwrap() * mean_sigma;
        assert!((m - expect).norm() < 1e-12);
        // Rank one: refused.
        assert!(
            nearest_scaled_orthographic(&Matrix2x3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0)).is_none()
        );
    }

    fn layout_error(markers: Vec<Marker>) -> String {
        MarkerLayout::new(markers).unwrap_err().to_string()
    }

    #[test]
    fn each_layout_error_names_what_was_wrong() {
        assert_eq!(
            layout_error(four_markers()[..3].to_vec()),
            "a marker layout needs at least 4 markers, got 3"
        );
        let mut dup = four_markers();
        dup[2].id = 10;
        assert_eq!(
            layout_error(dup),
            "marker id 10 appears more than once in the layout"
        );
        let mut nan = four_markers();
        nan[1].position_in_flange.y = f64::NAN;
        assert_eq!(
            layout_error(nan),
            "marker 11 position (60, NaN, 0) mm is not finite"
        );
        let mut radius = four_markers();
        radius[3].radius_mm = 0.0;
        assert_eq!(
            layout_error(radius),
            "marker 13 radius 0 mm is not accepted: it must be finite and > 0"
        );
        let mut flat = four_markers();
        flat[3].position_in_flange.z = 0.0;
        // The widest RMS extent, independently: the largest singular value of the centred
        // positions over sqrt(n).
        let centred = nalgebra::Matrix4x3::from_fn(|i, j| flat[i].position_in_flange[j]);
        let mean = centred.row_mean();
        let centred = nalgebra::Matrix4x3::from_fn(|i, j| centred[(i, j)] - mean[j]);
        let widest_mm = centred.singular_values().max() / 2.0;
        assert_eq!(
            layout_error(flat),
            format!(
                "marker layout is (nearly) coplanar: its thinnest RMS extent is 0.0000 mm against {widest_mm:.4} mm; at least 0.01 of the widest is needed"
            )
        );
    }

    #[test]
    fn each_identification_error_names_what_was_wrong() {
        let markers = four_markers();
        let layout = MarkerLayout::new(markers.clone()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(26);
        let view = random_view(&mut rng);
        let blobs = project(&markers, &view, 0.0, &mut rng).unwrap();
        let settings = IdentificationSettings::default();
        let err = |blobs: &[Blob], s: &IdentificationSettings| {
            identify_markers(&layout, blobs, s).unwrap_err().to_string()
        };
        assert_eq!(
            err(&blobs[..3], &settings),
            "3 candidate blobs are too few: at least 4 of the 4 markers must be seen"
        );
        let many: Vec<Blob> = (0..11)
            .map(|k| blob_at(Vector2::new(100.0 + 40.0 * k as f64, 200.0), 5.0))
            .collect();
        assert_eq!(
            err(&many, &settings),
            "11 candidate blobs for 4 markers is too many: at most 10 candidates and 2000000 assignments are examined"
        );
        // Collinear blobs fit no scaled orthographic view.
        assert_eq!(
            err(&many[..4], &settings),
            "the 4 candidate blobs are collinear: no assignment to the markers gives a scaled orthographic view of rank 2"
        );
        // A marker moved by 40 px: nothing fits within 2 px.
        let mut moved = blobs.clone();
        moved[2].centroid_px.x += 40.0;
        let tight = IdentificationSettings {
            max_residual_px: 2.0,
            ..settings
        };
        let e = identify_markers(&layout, &moved, &tight).unwrap_err();
        assert!(
            matches!(e, MarkerError::NoConsistentAssignment { best_rms_px, .. } if best_rms_px > 2.0),
            "{e}"
        );
        assert!(
            e.to_string().ends_with("px, at most 2 px is accepted"),
            "{e}"
        );
        // A spurious blob exactly on top of... a copy of marker 0's blob (a double detection):
        // swapping the two fits equally well.
        let mut doubled = blobs.clone();
        doubled.push(blobs[0]);
        let e = err(&doubled, &settings);
        assert!(
            e.starts_with("marker identification is ambiguous: the best assignment fits with 0.")
                && e.ends_with(
                    "the runner-up must be at least 3 times worse than max(best, 0.5 px)"
                ),
            "{e}"
        );
        for (s, message) in [
            (
                IdentificationSettings {
                    max_residual_px: 0.0,
                    ..settings
                },
                "identification setting max_residual_px = 0 is not accepted: it must be finite and > 0",
            ),
            (
                IdentificationSettings {
                    ambiguity_ratio: 0.5,
                    ..settings
                },
                "identification setting ambiguity_ratio = 0.5 is not accepted: it must be finite and >= 1",
            ),
            (
                IdentificationSettings {
                    pixel_noise_px: f64::NAN,
                    ..settings
                },
                "identification setting pixel_noise_px = NaN is not accepted: it must be finite and > 0",
            ),
            (
                IdentificationSettings {
                    size_weight: -1.0,
                    ..settings
                },
                "identification setting size_weight = -1 is not accepted: it must be finite and >= 0",
            ),
            (
                IdentificationSettings {
                    max_candidates: 3,
                    ..settings
                },
                "identification setting max_candidates = 3 is not accepted: it must be finite and >= 4",
            ),
            (
                IdentificationSettings {
                    max_missing_markers: 1,
                    ..settings
                },
                "identification setting max_missing_markers = 1 is not accepted: it must be finite and at most the layout's marker count minus 4",
            ),
        ] {
            assert_eq!(err(&blobs, &s), message);
        }
        // With five markers of which one may be missing, three blobs are still too few.
        let mut five = four_markers();
        five.push(marker(14, 45.0, 35.0, 15.0, 8.5));
        let five = MarkerLayout::new(five).unwrap();
        let one_missing = IdentificationSettings {
            max_missing_markers: 1,
            ..settings
        };
        assert_eq!(
            identify_markers(&five, &blobs[..3], &one_missing)
                .unwrap_err()
                .to_string(),
            "3 candidate blobs are too few: at least 4 of the 5 markers must be seen"
        );
    }

    #[test]
    fn markers_rendered_detected_and_identified_end_to_end() {
        // Flat bright disks (a marker's radius times the view scale) on a shaded, noisy
        // background, plus a stray round reflection; detect, then identify.
        use crate::vision::blob::{BlobDetector, DetectorSettings};
        use crate::vision::synthetic::{Disk, Shading, render};
        let markers = four_markers();
        let layout = MarkerLayout::new(markers.clone()).unwrap();
        let detector = BlobDetector::new(DetectorSettings::for_markers()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(27);
        let (mut identified, mut views) = (0, 0);
        while views < 12 {
            let mut view = random_view(&mut rng);
            view.t = Vector2::new(
                rng.random_range(280.0..360.0),
                rng.random_range(200.0..280.0),
            );
            let Some(_) = project(&markers, &view, 0.0, &mut rng) else {
                continue;
            };
            views += 1;
            let mut disks: Vec<Disk> = markers
                .iter()
                .map(|m| {
                    let p = view.rows * m.position_in_flange.coords + view.t;
                    Disk {
                        u_px: p.x,
                        v_px: p.y,
                        radius_px: view.scale * m.radius_mm,
                        amplitude_gray: 150.0,
                    }
                })
                .collect();
            disks.push(Disk {
                u_px: 600.0,
                v_px: 440.0,
                radius_px: 9.0,
                amplitude_gray: 120.0,
            });
            let frame = render(640, 480, Shading::Shaded, &[], &disks, 2.0, &mut rng);
            let detection = detector.detect(&frame).unwrap();
            assert_eq!(detection.blobs.len(), 5, "{:?}", detection.rejection_counts);
            let found = identify_markers(
                &layout,
                &detection.blobs,
                &IdentificationSettings::default(),
            )
            .unwrap();
            for (obs, disk) in found.observations.iter().zip(&disks) {
                let error_px = (obs.pixel_px - Point2::new(disk.u_px, disk.v_px)).norm();
                assert!(
                    error_px < 0.1,
                    "marker {} off by {error_px} px",
                    obs.marker_id
                );
            }
            assert_eq!(found.unused_blob_indices.len(), 1);
            identified += 1;
        }
        assert_eq!(identified, views);
    }
}
