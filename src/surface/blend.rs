//! One surface over many laser patches: each patch's smoothing spline
//! ([`super::spline_fit`]), all in one local frame, blended with partition-of-unity weights,
//!
//! z(x, y) = sum_k w_k(x, y) z_k(x, y) / sum_k w_k(x, y),
//!
//! w_k = (1 - d_k² / R_k²)³ inside the disk of radius R_k about patch k's centre (d_k the
//! distance to it across the frame's x-y plane), 0 outside. R_k is the patch's inradius (the
//! largest disk about its centre inside the hull of its spots) plus the fit's support margin,
//! so a patch speaks only where its own spots surround the point, and its weight falls to
//! zero, with its first and second derivatives, where its spots end. The weights are C², so
//! the blend's jet is continuous in height, slope and curvature: a geodesic walks across two
//! patches' seam as across one spline.
//!
//! Why not one spline over every spot: its solve is cubic in the spots (1200 spots of a
//! 1.3 m outline: an eigen decomposition of a 1200 x 1200 matrix per fit, and each of its
//! evaluations sums over every spot), while the blend is linear in the patches, and each
//! patch's smoothing is chosen by its own spots' leave-one-out error, as a single patch's is.
//!
//! The blend is a linear smoother of the spots' heights, like each spline: its influence rows
//! are the patches' rows weighted by the partition ([`PatchBlend::influence_at`]), and its
//! leave-one-out residuals each spot's own patch's, so the self-check's jackknife reads it
//! as it reads one spline.

use nalgebra::{DVector, Isometry3, Point2, Point3};

use super::quadratic_fit::{Footprint, QuadraticFit};
use super::spline_fit::{SplineFit, SplineFitOptions, fit_smoothing_spline_in_frame};
use super::{SurfaceError, SurfaceJet, SurfaceModel};

/// One patch of the blend.
#[derive(Debug, Clone, PartialEq)]
pub struct BlendedPatch {
    /// The patch's spline, in the blend's frame.
    pub spline: SplineFit,
    /// The centre of its spots' hull, local x-y, mm (the centroid of the hull's vertices).
    pub centre_mm: Point2<f64>,
    /// The radius of its weight's disk, mm.
    pub radius_mm: f64,
    /// The spots its spline was fitted to, as indices into every patch's spots in order: its
    /// own, and its neighbours' within [`SUPPORT_REACH`] times its disk's radius.
    pub members: Vec<usize>,
}

/// A patch's spline is fitted to every spot within this many times its disk's radius of its
/// centre, its neighbours' too: so that it is carried by spots out to its disk's rim, where
/// its own grid ends and its weight is still not zero (fitted to its own spots only, the
/// splines bent apart at the rims: 0.28 mm between two patches' fits in their overlap on a
/// bent plate, 0.7 degrees of tilt along the path).
pub const SUPPORT_REACH: f64 = 1.25;

/// The patches' splines blended by a partition of unity.
#[derive(Debug, Clone, PartialEq)]
pub struct PatchBlend {
    /// Eq 6 over every spot: the frame, the support (its hull) and the fallback of the checks.
    global: QuadraticFit,
    patches: Vec<BlendedPatch>,
    /// Per spot (every patch's, in order), the patch that captured it.
    owner: Vec<usize>,
    /// RMS of each spot's height minus the blend's there, mm.
    rms_mm: f64,
}

/// The weight w = (1 - d²/R²)³ of a patch and its derivatives
/// [w, w_x, w_y, w_xx, w_xy, w_yy] at offset (dx, dy) from its centre.
fn weight_jet(dx: f64, dy: f64, radius_mm: f64) -> [f64; 6] {
    let r2 = radius_mm * radius_mm;
    let q = 1.0 - (dx * dx + dy * dy) / r2;
    if q <= 0.0 {
        return [0.0; 6];
    }
    [
        q * q * q,
        -6.0 * q * q * dx / r2,
        -6.0 * q * q * dy / r2,
        -6.0 / r2 * (q * q - 4.0 * q * dx * dx / r2),
        24.0 * q * dx * dy / (r2 * r2),
        -6.0 / r2 * (q * q - 4.0 * q * dy * dy / r2),
    ]
}

/// The largest distance from `centre` to the hull's edges that stays inside (the inradius
/// about `centre`), mm; 0 for a degenerate hull.
fn inradius_mm(hull: &[Point2<f64>], centre: &Point2<f64>) -> f64 {
    let n = hull.len();
    if n < 3 {
        return 0.0;
    }
    (0..n)
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            let edge = b - a;
            let length = edge.norm();
            if length <= 0.0 {
                return f64::INFINITY;
            }
            // Counter-clockwise hull: the inside lies to the left of each edge.
            (edge.x * (centre.y - a.y) - edge.y * (centre.x - a.x)) / length
        })
        .fold(f64::INFINITY, f64::min)
        .max(0.0)
}

impl PatchBlend {
    /// Fit each patch's spots (`patches`, base frame) with a smoothing spline in one frame
    /// (the least-squares plane of all the spots, z to `options.global.up_in_base`, as a single
    /// fit's) and blend them. At least one patch; each with the six spots a spline needs.
    pub fn fit(
        patches: &[Vec<Point3<f64>>],
        options: &SplineFitOptions,
    ) -> Result<PatchBlend, SurfaceError> {
        let all: Vec<Point3<f64>> = patches.iter().flatten().copied().collect();
        let global = super::quadratic_fit::fit_quadratic(&all, &options.global)?;
        Self::fit_in_frame(patches, global.base_from_local(), options)
    }

    /// [`PatchBlend::fit`] in a given frame.
    pub fn fit_in_frame(
        patches: &[Vec<Point3<f64>>],
        base_from_local: Isometry3<f64>,
        options: &SplineFitOptions,
    ) -> Result<PatchBlend, SurfaceError> {
        if patches.is_empty() {
            return Err(SurfaceError::TooFewPoints {
                what: "patch blend".into(),
                got: 0,
                needed: super::quadratic_fit::MIN_FIT_POINTS,
            });
        }
        let all: Vec<Point3<f64>> = patches.iter().flatten().copied().collect();
        let global = QuadraticFit::in_frame(&all, base_from_local, &options.global)?;
        let local: Vec<Point2<f64>> = global.points_in_local().iter().map(|p| p.xy()).collect();
        // Each patch's spline over eq 6's quadratic alone: the blend weighs a patch out to its
        // disk's rim, beyond its spots, where a quartic bends fast (on the pan-tilt panel a
        // scan's geodesic integration stalled on such a rim, 2 of 12 draws), and every point of
        // a blend has its neighbours' spots besides its own.
        let options = &SplineFitOptions {
            quartic: false,
            ..*options
        };
        let mut fitted = Vec::with_capacity(patches.len());
        let mut first = 0;
        for spots in patches {
            let range = first..first + spots.len();
            first += spots.len();
            let own_hull = Footprint::new(&local[range.clone()], options.global.support_margin_mm);
            let (centre_mm, inradius) = hull_centre(&own_hull);
            let radius_mm = inradius + own_hull.margin_mm;
            let members: Vec<usize> = (0..all.len())
                .filter(|&i| {
                    range.contains(&i) || (local[i] - centre_mm).norm() <= SUPPORT_REACH * radius_mm
                })
                .collect();
            let points: Vec<Point3<f64>> = members.iter().map(|&i| all[i]).collect();
            fitted.push(BlendedPatch {
                spline: fit_smoothing_spline_in_frame(&points, base_from_local, options)?,
                centre_mm,
                radius_mm,
                members,
            });
        }
        let mut blend = PatchBlend {
            global,
            patches: fitted,
            owner: patches
                .iter()
                .enumerate()
                .flat_map(|(k, spots)| std::iter::repeat_n(k, spots.len()))
                .collect(),
            rms_mm: 0.0,
        };
        let residuals: Vec<f64> = all
            .iter()
            .filter_map(|p| {
                let local = base_from_local.inverse_transform_point(p);
                blend.jet(local.x, local.y).ok().map(|j| local.z - j.z_mm)
            })
            .collect();
        blend.rms_mm =
            (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len().max(1) as f64).sqrt();
        Ok(blend)
    }

    /// The global quadratic over every spot: the frame and the support.
    pub fn global(&self) -> &QuadraticFit {
        &self.global
    }

    /// The patches, in the order fitted.
    pub fn patches(&self) -> &[BlendedPatch] {
        &self.patches
    }

    /// RMS of the spots' height residuals against the blend, mm.
    pub fn rms_mm(&self) -> f64 {
        self.rms_mm
    }

    /// The root mean square of the patches' leave-one-out errors, each at its chosen
    /// smoothing, over every spot, mm.
    pub fn loo_mm(&self) -> f64 {
        let (sum, count) = self.patches.iter().fold((0.0, 0usize), |(s, c), p| {
            let loo = p.spline.loo_mm();
            let n = p.spline.global().points_in_local().len();
            (s + loo * loo * n as f64, c + n)
        });
        (sum / count.max(1) as f64).sqrt()
    }

    /// The smallest leave-one-out error each patch's smoothing grid reaches, pooled as
    /// [`Self::loo_mm`], mm.
    pub fn best_loo_mm(&self) -> f64 {
        let (sum, count) = self.patches.iter().fold((0.0, 0usize), |(s, c), p| {
            let loo = p.spline.best_loo_mm();
            let n = p.spline.global().points_in_local().len();
            (s + loo * loo * n as f64, c + n)
        });
        (sum / count.max(1) as f64).sqrt()
    }

    /// The patches that weigh at (x, y), with their weight jets, and the weights' sum's jet.
    fn weights_at(&self, x_mm: f64, y_mm: f64) -> (Vec<(usize, [f64; 6])>, [f64; 6]) {
        let mut total = [0.0; 6];
        let mut weighing = Vec::new();
        for (k, patch) in self.patches.iter().enumerate() {
            let (dx, dy) = (x_mm - patch.centre_mm.x, y_mm - patch.centre_mm.y);
            if dx * dx + dy * dy >= patch.radius_mm * patch.radius_mm {
                continue;
            }
            let w = weight_jet(dx, dy, patch.radius_mm);
            for (t, wi) in total.iter_mut().zip(w) {
                *t += wi;
            }
            weighing.push((k, w));
        }
        (weighing, total)
    }

    /// The normalised weights ŵ_k and their first derivatives at (x, y):
    /// (patch, [ŵ, ŵ_x, ŵ_y]); empty where no patch weighs.
    fn partition_at(&self, x_mm: f64, y_mm: f64) -> Vec<(usize, [f64; 3])> {
        let (weighing, total) = self.weights_at(x_mm, y_mm);
        if total[0] <= 0.0 {
            return Vec::new();
        }
        weighing
            .into_iter()
            .map(|(k, w)| {
                let share = w[0] / total[0];
                (
                    k,
                    [
                        share,
                        (w[1] - share * total[1]) / total[0],
                        (w[2] - share * total[2]) / total[0],
                    ],
                )
            })
            .collect()
    }

    /// How far (x, y) lies inside the patches' disks: the smallest d_k / R_k over the patches
    /// (0 at a centre, 1 on a disk's rim, above 1 outside every disk).
    pub fn depth_at(&self, x_mm: f64, y_mm: f64) -> f64 {
        self.patches
            .iter()
            .map(|p| (Point2::new(x_mm, y_mm) - p.centre_mm).norm() / p.radius_mm.max(1e-9))
            .fold(f64::INFINITY, f64::min)
    }

    /// How each spot's height moves the blend at local (x, y): the rows of the linear smoother
    /// for [z, dz/dx, dz/dy], one entry per spot in the patches' order (zero rows where no
    /// patch weighs).
    pub fn influence_at(&self, x_mm: f64, y_mm: f64) -> [DVector<f64>; 3] {
        self.blended_rows(x_mm, y_mm, |spline| spline.influence_at(x_mm, y_mm))
    }

    /// The rows of [`Self::influence_at`] for the difference of the patches' least-smoothed
    /// splines and their chosen ones, blended alike
    /// ([`SplineFit::least_minus_chosen_influence_at`]).
    pub fn least_minus_chosen_influence_at(&self, x_mm: f64, y_mm: f64) -> [DVector<f64>; 3] {
        self.blended_rows(x_mm, y_mm, |spline| {
            spline.least_minus_chosen_influence_at(x_mm, y_mm)
        })
    }

    /// Each weighing patch's rows [z, dz/dx, dz/dy] (`rows_of` its spline), blended by the
    /// partition of unity into rows over every spot.
    fn blended_rows(
        &self,
        x_mm: f64,
        y_mm: f64,
        rows_of: impl Fn(&SplineFit) -> [DVector<f64>; 3],
    ) -> [DVector<f64>; 3] {
        let n = self.owner.len();
        let mut rows = [DVector::zeros(n), DVector::zeros(n), DVector::zeros(n)];
        for (k, w) in self.partition_at(x_mm, y_mm) {
            let patch = &self.patches[k];
            let own = rows_of(&patch.spline);
            // z = sum ŵ z_k; dz/dx = sum (ŵ dz_k/dx + ŵ_x z_k).
            for (m, &i) in patch.members.iter().enumerate() {
                rows[0][i] += w[0] * own[0][m];
                rows[1][i] += w[0] * own[1][m] + w[1] * own[0][m];
                rows[2][i] += w[0] * own[2][m] + w[2] * own[0][m];
            }
        }
        rows
    }

    /// Each spot's leave-one-out residual, from the spline of the patch that captured it, in
    /// the patches' order, mm.
    pub fn loo_residuals_mm(&self) -> Vec<f64> {
        self.owner
            .iter()
            .enumerate()
            .map(|(i, &k)| {
                let patch = &self.patches[k];
                patch
                    .members
                    .iter()
                    .position(|&m| m == i)
                    .map_or(0.0, |m| patch.spline.loo_residuals_mm()[m])
            })
            .collect()
    }

    /// [z, dz/dx, dz/dy] of the blend at local (x, y), of the patches' chosen splines and of
    /// their least-smoothed ones ([`SplineFit::chosen_and_least_smoothed_at`]), blended alike;
    /// zeros where no patch weighs.
    pub fn chosen_and_least_smoothed_at(&self, x_mm: f64, y_mm: f64) -> [[f64; 3]; 2] {
        let mut out = [[0.0; 3]; 2];
        for (k, w) in self.partition_at(x_mm, y_mm) {
            let both = self.patches[k]
                .spline
                .chosen_and_least_smoothed_at(x_mm, y_mm);
            for (o, f) in out.iter_mut().zip(both) {
                o[0] += w[0] * f[0];
                o[1] += w[0] * f[1] + w[1] * f[0];
                o[2] += w[0] * f[2] + w[2] * f[0];
            }
        }
        out
    }
}

/// The centroid of the hull's vertices and the inradius about it, mm.
fn hull_centre(footprint: &Footprint) -> (Point2<f64>, f64) {
    let hull = &footprint.hull;
    let centre = hull.iter().fold(Point2::origin(), |acc, p| {
        acc + p.coords / hull.len().max(1) as f64
    });
    (centre, inradius_mm(hull, &centre))
}

impl SurfaceModel for PatchBlend {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.global.base_from_local()
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        let (weighing, total) = self.weights_at(x_mm, y_mm);
        if total[0] <= 0.0 {
            return Err(SurfaceError::OutsideSupport {
                x_mm,
                y_mm,
                support: format!(
                    "the disks of the {} patches' spots (radius {:.1} mm and up)",
                    self.patches.len(),
                    self.patches
                        .iter()
                        .map(|p| p.radius_mm)
                        .fold(f64::INFINITY, f64::min)
                ),
            });
        }
        // N = sum w_k z_k and its derivatives; z = N / W.
        let mut n = [0.0; 6];
        for (k, w) in &weighing {
            let j = self.patches[*k].spline.jet_anywhere(x_mm, y_mm);
            n[0] += w[0] * j.z_mm;
            n[1] += w[1] * j.z_mm + w[0] * j.p;
            n[2] += w[2] * j.z_mm + w[0] * j.q;
            n[3] += w[3] * j.z_mm + 2.0 * w[1] * j.p + w[0] * j.r;
            n[4] += w[4] * j.z_mm + w[1] * j.q + w[2] * j.p + w[0] * j.s;
            n[5] += w[5] * j.z_mm + 2.0 * w[2] * j.q + w[0] * j.t;
        }
        let wt = total;
        let z = n[0] / wt[0];
        let p = (n[1] - z * wt[1]) / wt[0];
        let q = (n[2] - z * wt[2]) / wt[0];
        Ok(SurfaceJet {
            z_mm: z,
            p,
            q,
            r: (n[3] - 2.0 * p * wt[1] - z * wt[3]) / wt[0],
            s: (n[4] - p * wt[2] - q * wt[1] - z * wt[4]) / wt[0],
            t: (n[5] - 2.0 * q * wt[2] - z * wt[5]) / wt[0],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A surface whose jet is known: z = 0.002 x² - 0.001 x y + 0.0015 y² + c x³.
    fn height(x: f64, y: f64, c: f64) -> [f64; 6] {
        [
            0.002 * x * x - 0.001 * x * y + 0.0015 * y * y + c * x * x * x,
            0.004 * x - 0.001 * y + 3.0 * c * x * x,
            -0.001 * x + 0.003 * y,
            0.004 + 6.0 * c * x,
            -0.001,
            0.003,
        ]
    }

    /// A 7x7 grid of spots 12 mm apart about (cx, cy), on [`height`], base = local.
    fn patch(cx: f64, cy: f64, c: f64) -> Vec<Point3<f64>> {
        let mut out = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                let (x, y) = (cx + 12.0 * f64::from(i), cy + 12.0 * f64::from(j));
                out.push(Point3::new(x, y, height(x, y, c)[0]));
            }
        }
        out
    }

    /// Three patches along x, the cubic term `c`.
    fn patches(c: f64) -> Vec<Vec<Point3<f64>>> {
        vec![
            patch(0.0, 0.0, c),
            patch(45.0, 0.0, c),
            patch(90.0, 10.0, c),
        ]
    }

    fn blend(c: f64) -> PatchBlend {
        PatchBlend::fit_in_frame(
            &patches(c),
            Isometry3::identity(),
            &SplineFitOptions::default(),
        )
        .unwrap()
    }

    #[test]
    fn the_weights_derivatives_are_the_weights_slopes() {
        let h = 1e-5;
        for (dx, dy) in [(3.0, -4.0), (10.0, 7.0), (-15.0, 2.0)] {
            let w = weight_jet(dx, dy, 25.0);
            let at = |x: f64, y: f64| weight_jet(x, y, 25.0);
            let wx = (at(dx + h, dy)[0] - at(dx - h, dy)[0]) / (2.0 * h);
            let wy = (at(dx, dy + h)[0] - at(dx, dy - h)[0]) / (2.0 * h);
            let wxx = (at(dx + h, dy)[1] - at(dx - h, dy)[1]) / (2.0 * h);
            let wxy = (at(dx, dy + h)[1] - at(dx, dy - h)[1]) / (2.0 * h);
            let wyy = (at(dx, dy + h)[2] - at(dx, dy - h)[2]) / (2.0 * h);
            for (got, want) in [
                (w[1], wx),
                (w[2], wy),
                (w[3], wxx),
                (w[4], wxy),
                (w[5], wyy),
            ] {
                assert!((got - want).abs() < 1e-7, "{got} vs {want}");
            }
        }
        // Zero, with its derivatives, on the rim and beyond.
        assert_eq!(weight_jet(25.0, 0.0, 25.0), [0.0; 6]);
    }

    #[test]
    fn the_blend_reproduces_a_quadratic_across_the_seams() {
        // Each patch's spline holds a quadratic exactly, so the blend must, seams included:
        // what the partition's weights add cancels only if they sum to one in every derivative.
        let blend = blend(0.0);
        for k in 0..=90 {
            let (x, y) = (f64::from(k), 0.1 * f64::from(k) / 9.0);
            let jet = blend.jet(x, y).unwrap();
            let want = height(x, y, 0.0);
            let got = [jet.z_mm, jet.p, jet.q, jet.r, jet.s, jet.t];
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 1e-8, "at {x}: {got:?} vs {want:?}");
            }
        }
        assert!(blend.rms_mm() < 1e-8);
    }

    #[test]
    fn the_jet_is_the_heights_derivatives() {
        // A cubic: the patches' splines differ, and the seams carry the weights' derivatives.
        let blend = blend(1e-5);
        let h = 1e-4;
        // At a seam, where two weights change fastest.
        for (x, y) in [(22.0, 3.0), (67.0, 5.0), (40.0, -8.0)] {
            let j = blend.jet(x, y).unwrap();
            let z = |x: f64, y: f64| blend.jet(x, y).unwrap();
            let p = (z(x + h, y).z_mm - z(x - h, y).z_mm) / (2.0 * h);
            let q = (z(x, y + h).z_mm - z(x, y - h).z_mm) / (2.0 * h);
            let r = (z(x + h, y).p - z(x - h, y).p) / (2.0 * h);
            let s = (z(x, y + h).p - z(x, y - h).p) / (2.0 * h);
            let t = (z(x, y + h).q - z(x, y - h).q) / (2.0 * h);
            for (got, want) in [(j.p, p), (j.q, q), (j.r, r), (j.s, s), (j.t, t)] {
                assert!((got - want).abs() < 1e-6, "at ({x}, {y}): {got} vs {want}");
            }
        }
    }

    #[test]
    fn the_influence_rows_give_the_blend() {
        let blend = blend(1e-5);
        let heights = DVector::from_iterator(147, patches(1e-5).iter().flatten().map(|p| p.z));
        for (x, y) in [(22.0, 3.0), (67.0, 5.0), (5.0, -20.0)] {
            let rows = blend.influence_at(x, y);
            let jet = blend.jet(x, y).unwrap();
            assert!((rows[0].dot(&heights) - jet.z_mm).abs() < 1e-9);
            assert!((rows[1].dot(&heights) - jet.p).abs() < 1e-9);
            assert!((rows[2].dot(&heights) - jet.q).abs() < 1e-9);
        }
        assert_eq!(blend.loo_residuals_mm().len(), 147);
    }

    #[test]
    fn beyond_every_patch_the_blend_refuses() {
        let blend = blend(0.0);
        assert!(blend.jet(0.0, 80.0).is_err());
        assert!(blend.depth_at(0.0, 0.0) < 0.05);
        assert!(blend.depth_at(0.0, 80.0) > 1.0);
    }
}
