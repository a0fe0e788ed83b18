//! The strain of the nominal kinematics, from the tool's markers at the calibration poses
//! ([`crate::robot::FlangeCorrection`]).
//!
//! The markers' layout on the tool is rigid and known in millimetres: within one pose, the
//! offsets of the markers from their centroid are the layout turned by the faceplate's
//! rotation, whatever the arm's link errors. Across poses, the centroids lie where the
//! nominal kinematics put the faceplate, and so carry the strain of the link errors. Each
//! camera sees both in its flattened (orthographic-equivalent) pixels:
//!
//! ```text
//! pixel offsets within a pose       d = L_j (N_k - c)                 (true millimetres)
//! faceplate origins across poses    p - L_j (c - F) = G_j F + g_j     (nominal millimetres)
//! ```
//!
//! (`N_k` a marker's nominal position, `c` and `p` the seen markers' centroid and their
//! pixels', `F` the faceplate's nominal origin: the strain moves the faceplate, and the
//! markers ride on it rigidly, so the centroid's own offset from the faceplate is taken off
//! by the first map before the second is fitted), two affine fits per camera, each linear
//! least squares. A nominal millimetre is `S` true
//! ones, `G_j = L_j S`: stacking the cameras' rows (each camera gives two rows of the 3x3
//! system, two or more cameras seeing from different directions give all three) gives `S` in
//! least squares. Its symmetric part is the strain (its antisymmetric part is a rotation of
//! the faceplate's orientation against its position, which the views absorb). No view
//! parameter enters it, so the views' own fit, which spreads the strain over the poses'
//! spread and the markers' alike, does not bias it.

use nalgebra::{DMatrix, DVector, Matrix2x3, Matrix3, Point2, Point3, Vector2, Vector3};

use super::{CameraView, MarkerPose};
use crate::robot::FlangeCorrection;

/// Fewest markers a pose must show in a camera to give offsets (three span a plane).
const MIN_MARKERS: usize = 3;

/// Fewest poses a camera must give for its two fits (the centroids' affine fit has four
/// unknowns per row).
const MIN_POSES: usize = 6;

/// A strain beyond this is refused, parts per million: a real arm's link errors strain its
/// kinematics by a few tenths of a per mille (the shipped arms' 0.5 mm errors: up to 2000
/// ppm over a calibration box), and a larger figure means a camera's markers were
/// identified wrongly.
pub const MAX_STRAIN_PPM: f64 = 10_000.0;

/// Smallest ratio of the stacked offsets' normal matrix eigenvalues: the cameras must see the
/// tool from different directions for all three axes.
const MIN_EIGEN_RATIO: f64 = 1e-4;

/// The correction of the nominal kinematics that the markers at the calibration poses show
/// (about `centre_in_base`); `None` where the cameras do not determine it (fewer than two
/// giving enough poses, or all seeing along one direction) or it is beyond
/// [`MAX_STRAIN_PPM`].
pub fn estimate_flange_correction(
    poses: &[MarkerPose],
    views: &[CameraView],
    markers_in_flange: &[Point3<f64>],
    centre_in_base: Point3<f64>,
) -> Option<FlangeCorrection> {
    let mut offsets_rows: Vec<[f64; 3]> = Vec::new();
    let mut spread_rows: Vec<[f64; 3]> = Vec::new();
    for (camera, view) in views.iter().enumerate() {
        let Some((offsets, spread)) =
            camera_maps(poses, camera, view, markers_in_flange, &centre_in_base)
        else {
            continue;
        };
        for r in 0..2 {
            offsets_rows.push([offsets[(r, 0)], offsets[(r, 1)], offsets[(r, 2)]]);
            spread_rows.push([spread[(r, 0)], spread[(r, 1)], spread[(r, 2)]]);
        }
    }
    if offsets_rows.len() < 4 {
        return None;
    }
    let l = DMatrix::from_fn(offsets_rows.len(), 3, |i, j| offsets_rows[i][j]);
    let g = DMatrix::from_fn(spread_rows.len(), 3, |i, j| spread_rows[i][j]);
    let normal = l.transpose() * &l;
    let eigen = normal.clone().symmetric_eigenvalues();
    let (low, high) = (eigen.min(), eigen.max());
    if !(high > 0.0 && low / high > MIN_EIGEN_RATIO) {
        return None;
    }
    let s = normal.try_inverse()? * l.transpose() * g;
    let s = Matrix3::from_fn(|i, j| s[(i, j)]);
    let symmetric = (s + s.transpose()) / 2.0;
    let correction = FlangeCorrection::new(centre_in_base, symmetric)?;
    (correction.largest_strain_ppm() <= MAX_STRAIN_PPM).then_some(correction)
}

/// One camera's two maps, flattened pixels per millimetre: the markers' offsets within a pose
/// (2 x 3) and the faceplate's origins across poses (the 2 x 3 part of the affine fit),
/// `None` with too few poses.
fn camera_maps(
    poses: &[MarkerPose],
    camera: usize,
    view: &CameraView,
    markers_in_flange: &[Point3<f64>],
    centre_in_base: &Point3<f64>,
) -> Option<(Matrix2x3<f64>, Matrix2x3<f64>)> {
    let (mut offsets, mut offset_pixels) = (Vec::new(), Vec::new());
    // Per pose: the seen markers' centroid, their pixels' centroid, the faceplate's origin.
    let mut centroids: Vec<(Vector3<f64>, Vector2<f64>, Vector3<f64>)> = Vec::new();
    for pose in poses {
        let seen: Vec<(Point3<f64>, Point2<f64>)> = pose
            .pixels
            .get(camera)?
            .iter()
            .zip(markers_in_flange)
            .filter_map(|(pixel, marker)| {
                let point = pose.base_from_flange * marker;
                pixel.map(|p| (point, view.flatten(&p, &point)))
            })
            .collect();
        if seen.len() < MIN_MARKERS {
            continue;
        }
        let n = seen.len() as f64;
        let c = seen.iter().map(|(x, _)| x.coords).sum::<Vector3<f64>>() / n;
        let p = seen.iter().map(|(_, q)| q.coords).sum::<Vector2<f64>>() / n;
        for (x, q) in &seen {
            offsets.push(x.coords - c);
            offset_pixels.push(q.coords - p);
        }
        let origin = pose.base_from_flange.translation.vector - centre_in_base.coords;
        centroids.push((c - pose.base_from_flange.translation.vector, p, origin));
    }
    if centroids.len() < MIN_POSES {
        return None;
    }
    // Each map's two rows by least squares, the first three unknowns of each kept.
    let fit_rows = |a: &DMatrix<f64>, target: &dyn Fn(usize, usize) -> f64| {
        let svd = a.clone().svd(true, true);
        let mut rows = Matrix2x3::zeros();
        for (r, mut row) in rows.row_iter_mut().enumerate() {
            let b = DVector::from_fn(a.nrows(), |i, _| target(i, r));
            let x = svd.solve(&b, 1e-12).ok()?;
            for (j, value) in row.iter_mut().enumerate() {
                *value = x[j];
            }
        }
        Some(rows)
    };
    let a = DMatrix::from_fn(offsets.len(), 3, |i, j| offsets[i][j]);
    let within = fit_rows(&a, &|i, r| offset_pixels[i][r])?;
    let spread = DMatrix::from_fn(centroids.len(), 4, |i, j| {
        if j < 3 { centroids[i].2[j] } else { 1.0 }
    });
    let across = fit_rows(&spread, &|i, r| {
        let (from_origin, pixel, _) = &centroids[i];
        pixel[r] - within.row(r).dot(&from_origin.transpose())
    })?;
    Some((within, across))
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    use super::*;
    use crate::vision::{ViewEstimate, ViewParams};

    /// Orthographic cameras at 1.5 px/mm, 24 poses over a 300 x 200 x 60 mm box,
    /// the torch yawed and tilted, four markers of a tool's layout; the true faceplate at
    /// `x0 + s_true (nominal - x0)`; pixels with `noise_px` of Gaussian noise.
    fn poses_seen(
        s_true: &Matrix3<f64>,
        cameras: &[Vector3<f64>],
        noise_px: f64,
    ) -> (
        Vec<MarkerPose>,
        Vec<CameraView>,
        Vec<Point3<f64>>,
        Point3<f64>,
    ) {
        let centre = Point3::new(850.0, 0.0, 60.0);
        let markers = vec![
            Point3::new(50.0, 0.0, 160.0),
            Point3::new(0.0, 50.0, 190.0),
            Point3::new(-40.0, 0.0, 130.0),
            Point3::new(0.0, -50.0, 150.0),
        ];
        let models: Vec<ViewParams> = cameras
            .iter()
            .map(|d| ViewParams::looking_at(&centre, d, 1.5, &Point2::new(640.0, 512.0)).unwrap())
            .collect();
        let views = models
            .iter()
            .map(|params| {
                CameraView::Orthographic(ViewEstimate {
                    params: *params,
                    rms_residual_px: 0.0,
                    max_residual_px: 0.0,
                    condition_number: 1.0,
                    layout_ratio: 1.0,
                    iterations: 0,
                })
            })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, noise_px.max(1e-300)).unwrap();
        let mut poses = Vec::new();
        for k in 0..24 {
            // A 4 x 3 x 2 grid over the box.
            let (i, j, l) = ((k % 4) as f64, ((k / 4) % 3) as f64, (k / 12) as f64);
            let nominal_at =
                centre + Vector3::new(100.0 * i - 150.0, 100.0 * j - 100.0, 60.0 * l - 30.0);
            let rotation = UnitQuaternion::from_euler_angles(
                std::f64::consts::PI + 0.1 * (j - 1.0),
                0.1 * (i - 1.5),
                0.9 * k as f64,
            );
            let nominal = Isometry3::from_parts(Translation3::from(nominal_at.coords), rotation);
            let true_at = centre + s_true * (nominal_at - centre);
            let truly = Isometry3::from_parts(Translation3::from(true_at.coords), rotation);
            let pixels = models
                .iter()
                .map(|model| {
                    markers
                        .iter()
                        .map(|m| {
                            let p = model.project(&(truly * m));
                            let jitter = if noise_px > 0.0 {
                                Vector3::new(noise.sample(&mut rng), noise.sample(&mut rng), 0.0)
                            } else {
                                Vector3::zeros()
                            };
                            Some(p + jitter.xy())
                        })
                        .collect()
                })
                .collect();
            poses.push(MarkerPose {
                joints_rad: [0.0; 6],
                base_from_flange: nominal,
                pixels,
            });
        }
        (poses, views, markers, centre)
    }

    fn ppm_off(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        (a - b).abs().max() * 1e6
    }

    #[test]
    fn the_strain_put_between_the_nominal_and_the_true_faceplate_is_found() {
        // Stretched 1500 ppm along x, shrunk 800 along y, sheared 400 between y and z.
        let s_true = Matrix3::new(1.0015, 0.0, 0.0, 0.0, 0.9992, 4e-4, 0.0, 4e-4, 1.0003);
        let two = [
            Vector3::new(-0.3, 0.6, -0.75),
            Vector3::new(-0.3, -0.6, -0.75),
        ];
        let (poses, views, markers, centre) = poses_seen(&s_true, &two, 0.0);
        let found = estimate_flange_correction(&poses, &views, &markers, centre).unwrap();
        assert!(ppm_off(&found.strain, &s_true) < 1.0, "{}", found.strain);
        // With 0.15 px of noise on every marker, four cameras: within 500 ppm (a third of the
        // largest put in).
        let four = [
            two[0],
            two[1],
            Vector3::new(0.6, 0.3, -0.75),
            Vector3::new(0.6, -0.3, -0.75),
        ];
        let (poses, views, markers, centre) = poses_seen(&s_true, &four, 0.15);
        let found = estimate_flange_correction(&poses, &views, &markers, centre).unwrap();
        assert!(ppm_off(&found.strain, &s_true) < 500.0, "{}", found.strain);
        // No strain, none found.
        let (poses, views, markers, centre) = poses_seen(&Matrix3::identity(), &four, 0.0);
        let found = estimate_flange_correction(&poses, &views, &markers, centre).unwrap();
        assert!(ppm_off(&found.strain, &Matrix3::identity()) < 1.0);
    }

    #[test]
    fn one_camera_or_cameras_along_one_direction_determine_no_strain() {
        let s = Matrix3::identity();
        let one = [Vector3::new(-0.3, 0.6, -0.75)];
        let (poses, views, markers, centre) = poses_seen(&s, &one, 0.0);
        assert!(estimate_flange_correction(&poses, &views, &markers, centre).is_none());
        let parallel = [one[0], one[0]];
        let (poses, views, markers, centre) = poses_seen(&s, &parallel, 0.0);
        assert!(estimate_flange_correction(&poses, &views, &markers, centre).is_none());
    }

    #[test]
    fn a_strain_beyond_a_real_arms_is_refused() {
        let s = Matrix3::new(1.02, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let two = [
            Vector3::new(-0.3, 0.6, -0.75),
            Vector3::new(-0.3, -0.6, -0.75),
        ];
        let (poses, views, markers, centre) = poses_seen(&s, &two, 0.0);
        assert!(estimate_flange_correction(&poses, &views, &markers, centre).is_none());
    }
}
