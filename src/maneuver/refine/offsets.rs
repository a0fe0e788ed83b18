//! From the markers' offsets to the tool point's along the path: each visit's offset
//! separated from the markers' own biases, carried to the tool point by the linear map the
//! biases show, and smoothed along the path.

use nalgebra::{Matrix3, Point3, Vector3};

/// The offsets smoothed along the path: at each visit, the value at its arc length of a line
/// fitted by least squares to every visit's offset, weighted by a Gaussian of width
/// `sigma_mm` in arc length (a line, so that the first and last visits are not pulled
/// inward). With `sigma_mm` at 0 or fewer than three visits the offsets are returned as they
/// are.
pub(super) fn smooth_offsets(
    s_mm: &[f64],
    offsets: &[Vector3<f64>],
    sigma_mm: f64,
) -> Vec<Vector3<f64>> {
    if sigma_mm <= 0.0 || offsets.len() < 3 {
        return offsets.to_vec();
    }
    s_mm.iter()
        .enumerate()
        .map(|(i, &at)| {
            let (mut sw, mut sx, mut sxx) = (0.0, 0.0, 0.0);
            let (mut sy, mut sxy) = (Vector3::zeros(), Vector3::zeros());
            for (&s, offset) in s_mm.iter().zip(offsets) {
                let x = s - at;
                let w = (-0.5 * (x / sigma_mm).powi(2)).exp();
                sw += w;
                sx += w * x;
                sxx += w * x * x;
                sy += offset * w;
                sxy += offset * (w * x);
            }
            let det = sw * sxx - sx * sx;
            if det.abs() < 1e-12 * sw * sw.max(1.0) {
                return offsets[i];
            }
            // The line's value at x = 0.
            (sy * sxx - sxy * sx) / det
        })
        .collect()
}

/// Each visit's offset from its markers' offsets `d[v][k] = b[k] + c[v]`: `b` a bias of each
/// marker (the views' own error at that marker, the same at every visit, mean zero over the
/// markers) and `c` the visit's offset, by alternating least squares. Separating the biases
/// keeps a visit that sees a different subset of markers (one hidden by the torch) from
/// jumping by the difference of their biases.
pub(super) fn visit_offsets(
    offsets: &[Vec<Option<Vector3<f64>>>],
    markers: usize,
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let mut bias = vec![Vector3::zeros(); markers];
    let mut visit = vec![Vector3::zeros(); offsets.len()];
    for _ in 0..50 {
        for (c, row) in visit.iter_mut().zip(offsets) {
            let (sum, n) = row
                .iter()
                .zip(&bias)
                .filter_map(|(d, b)| d.map(|d| d - b))
                .fold((Vector3::zeros(), 0usize), |(s, n), d| (s + d, n + 1));
            *c = sum / n.max(1) as f64;
        }
        for (k, b) in bias.iter_mut().enumerate() {
            let (sum, n) = offsets
                .iter()
                .zip(&visit)
                .filter_map(|(row, c)| row[k].map(|d| d - c))
                .fold((Vector3::zeros(), 0usize), |(s, n), d| (s + d, n + 1));
            *b = sum / n.max(1) as f64;
        }
        let seen: Vec<usize> = (0..markers)
            .filter(|&k| offsets.iter().any(|row| row[k].is_some()))
            .collect();
        let mean = seen.iter().map(|&k| bias[k]).sum::<Vector3<f64>>() / seen.len().max(1) as f64;
        for &k in &seen {
            bias[k] -= mean;
        }
        for c in visit.iter_mut() {
            *c += mean;
        }
    }
    (visit, bias)
}

/// The offset at the tool point beyond what the visits measured at the markers' centroid: each
/// marker's bias `b_k` (its offset minus its visit's, the same at every visit) read as a
/// linear map of the layout about the centroid `m`, `L (m_k - m) = b_k` by least squares,
/// carried to the tool point: `L (tcp - m) = sum_k w_k b_k` ([`lever_weights`]); then each
/// component shrunk by its own noise (below).
///
/// Why: the views absorb the arm's errors over the calibration poses as one average map, whose
/// linear part is not the identity (the errors change with the pose); a point located with the
/// views, a laser spot, lies in that map's frame, and so must the tool point. The visits put
/// the markers where the views say; the tool point, 60 mm and more beyond them along the torch,
/// is carried there by the nominal layout, not by the map: a linear part of 0.3 % makes 0.2 mm
/// at the tool point (the pipe elbow's tool ran 0.22 mm low along its whole path). The
/// markers' spread shows the linear part: this is it, extrapolated.
///
/// The extrapolation multiplies the biases' noise (the weights' norm is 2.4 for the shipped
/// layout; a marker's depth from two cameras carries about 0.1 mm of noise per visit): each
/// component `x` with variance `v` (the residuals' variance over the rows, through the
/// weights) becomes `x max(0, 1 - v / x^2)`, so that an offset not above its noise is not
/// applied, and a clear one nearly whole. `rows[r][k]` is marker k's offset in row r,
/// `visits[r]` the row's offset. Zero with fewer than four markers seen or a flat layout.
pub(super) fn tool_offset(
    rows: &[Vec<Option<Vector3<f64>>>],
    visits: &[Vector3<f64>],
    biases: &[Vector3<f64>],
    markers_in_flange: &[Point3<f64>],
    tcp_in_flange: &Point3<f64>,
) -> Vector3<f64> {
    let seen_count: Vec<usize> = (0..markers_in_flange.len())
        .map(|k| rows.iter().filter(|row| row[k].is_some()).count())
        .collect();
    let seen: Vec<usize> = (0..markers_in_flange.len())
        .filter(|&k| seen_count[k] > 0)
        .collect();
    let layout: Vec<Point3<f64>> = seen.iter().map(|&k| markers_in_flange[k]).collect();
    let Some(weights) = lever_weights(&layout, tcp_in_flange) else {
        return Vector3::zeros();
    };
    let lever: Vector3<f64> = seen
        .iter()
        .zip(&weights)
        .map(|(&k, w)| biases[k] * *w)
        .sum();
    // The residuals' variance per component, with the degrees of freedom the fit used.
    let (mut squares, mut observations) = (Vector3::zeros(), 0usize);
    for (row, visit) in rows.iter().zip(visits) {
        for (offset, bias) in row.iter().zip(biases) {
            if let Some(offset) = offset {
                squares += (offset - visit - bias).component_mul(&(offset - visit - bias));
                observations += 1;
            }
        }
    }
    let freedom = observations.saturating_sub(rows.len() + seen.len().saturating_sub(1));
    if freedom == 0 {
        return lever;
    }
    let residual_variance = squares / freedom as f64;
    let spread: f64 = seen
        .iter()
        .zip(&weights)
        .map(|(&k, w)| w * w / seen_count[k] as f64)
        .sum();
    lever.zip_map(&(residual_variance * spread), |x, variance| {
        if x == 0.0 {
            0.0
        } else {
            x * (1.0 - variance / (x * x)).max(0.0)
        }
    })
}

/// The weights that carry the markers' biases to the tool point:
/// `w_k = (m_k - m)^T S^-1 (tcp - m)`, `S = sum_k (m_k - m)(m_k - m)^T`, so that `sum_k w_k b_k = L (tcp - m)` for the
/// least-squares `L` of `L (m_k - m) = b_k`. `None` with fewer than four markers or a flat
/// layout (the smallest spread under 1 % of the largest: nothing is known along its normal).
fn lever_weights(
    markers_in_flange: &[Point3<f64>],
    tcp_in_flange: &Point3<f64>,
) -> Option<Vec<f64>> {
    if markers_in_flange.len() < 4 {
        return None;
    }
    let centroid = markers_in_flange
        .iter()
        .map(|m| m.coords)
        .sum::<Vector3<f64>>()
        / markers_in_flange.len() as f64;
    let spread: Matrix3<f64> = markers_in_flange
        .iter()
        .map(|m| (m.coords - centroid) * (m.coords - centroid).transpose())
        .sum();
    let eigen = spread.symmetric_eigenvalues();
    if eigen.min() < 1e-2 * eigen.max() {
        return None;
    }
    let towards_tcp = spread.try_inverse()? * (tcp_in_flange.coords - centroid);
    Some(
        markers_in_flange
            .iter()
            .map(|m| (m.coords - centroid).dot(&towards_tcp))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_keeps_a_line_and_averages_alternating_noise() {
        let s: Vec<f64> = (0..20).map(|k| 5.0 * f64::from(k)).collect();
        let line: Vec<Vector3<f64>> = s
            .iter()
            .map(|&x| Vector3::new(0.01 * x, -0.3 + 0.002 * x, 0.1))
            .collect();
        for (a, b) in smooth_offsets(&s, &line, 7.5).iter().zip(&line) {
            assert!((a - b).norm() < 1e-9, "{a} {b}");
        }
        let noisy: Vec<Vector3<f64>> = (0..20)
            .map(|k| Vector3::new(if k % 2 == 0 { 0.1 } else { -0.1 }, 0.0, 0.0))
            .collect();
        let smoothed = smooth_offsets(&s, &noisy, 7.5);
        for value in &smoothed[2..18] {
            assert!(value.x.abs() < 0.02, "{value}");
        }
        assert_eq!(smooth_offsets(&s, &noisy, 0.0), noisy);
    }

    /// The shipped scenes' marker layout (flange frame, mm) and tool point.
    fn layout() -> (Vec<Point3<f64>>, Point3<f64>) {
        (
            vec![
                Point3::new(50.0, 0.0, 160.0),
                Point3::new(0.0, 50.0, 190.0),
                Point3::new(-40.0, 0.0, 130.0),
                Point3::new(0.0, -50.0, 150.0),
            ],
            Point3::new(0.0, 0.0, 220.0),
        )
    }

    #[test]
    fn a_linear_map_of_the_markers_is_carried_to_the_tool_point() {
        let (markers, tcp) = layout();
        // A 0.3 % stretch along the torch with a small shear and turn.
        let map = Matrix3::new(
            0.001, -0.0005, 0.0002, 0.0004, -0.0008, 0.0011, 0.0003, 0.0002, 0.003,
        );
        let centroid = Point3::new(2.5, 0.0, 157.5);
        // Visits at three offsets, each marker offset by the map about the centroid; the
        // second visit does not see marker 3.
        let visits = [
            Vector3::new(0.4, -1.2, 0.9),
            Vector3::new(0.5, -1.1, 0.8),
            Vector3::new(0.3, -1.3, 1.0),
        ];
        let rows: Vec<Vec<Option<Vector3<f64>>>> = visits
            .iter()
            .enumerate()
            .map(|(v, c)| {
                markers
                    .iter()
                    .enumerate()
                    .map(|(k, m)| (v != 1 || k != 3).then(|| c + map * (m - centroid)))
                    .collect()
            })
            .collect();
        let (per_visit, biases) = visit_offsets(&rows, markers.len());
        for (got, want) in per_visit.iter().zip(&visits) {
            assert!((got - want).norm() < 1e-9, "{got} {want}");
        }
        // No residuals: nothing to shrink, the map's value at the tool point.
        let want = map * (tcp - centroid);
        let got = tool_offset(&rows, &per_visit, &biases, &markers, &tcp);
        assert!((got - want).norm() < 1e-9, "{got} {want}");
        // 0.3 % of the 62.5 mm from the centroid to the tool point, along the torch.
        assert!((want.z - (0.003 * 62.5 + 0.0003 * -2.5)).abs() < 1e-12);
        // Three markers, or four in one plane, say nothing beyond their plane.
        assert_eq!(lever_weights(&markers[..3], &tcp), None);
        let flat: Vec<_> = markers
            .iter()
            .map(|m| Point3::new(m.x, m.y, 160.0))
            .collect();
        assert_eq!(lever_weights(&flat, &tcp), None);
    }

    #[test]
    fn an_offset_within_the_markers_noise_is_not_carried_to_the_tool_point() {
        let (markers, tcp) = layout();
        // 24 visits, each marker's offset the visit's plus 0.1 mm of noise in depth, no
        // pattern: the biases are noise, and so is their extrapolation.
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.1).unwrap();
        let rows: Vec<Vec<Option<Vector3<f64>>>> = (0..24)
            .map(|_| {
                (0..markers.len())
                    .map(|_| Some(Vector3::new(0.2, -0.4, 0.3 + noise.sample(&mut rng))))
                    .collect()
            })
            .collect();
        let (per_visit, biases) = visit_offsets(&rows, markers.len());
        let weights = lever_weights(&markers, &tcp).unwrap();
        let raw: f64 = weights.iter().zip(&biases).map(|(w, b)| w * b.z).sum();
        let shrunk = tool_offset(&rows, &per_visit, &biases, &markers, &tcp);
        assert!(shrunk.z.abs() < raw.abs(), "{shrunk} against {raw}");
        // A clear pattern (0.2 mm at the tool point, over the same noise) is kept nearly whole.
        let map = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2 / 62.5);
        let centroid = Point3::new(2.5, 0.0, 157.5);
        let patterned: Vec<Vec<Option<Vector3<f64>>>> = rows
            .iter()
            .map(|row| {
                row.iter()
                    .zip(&markers)
                    .map(|(d, m)| d.map(|d| d + map * (m - centroid)))
                    .collect()
            })
            .collect();
        let (per_visit, biases) = visit_offsets(&patterned, markers.len());
        let raw: f64 = weights.iter().zip(&biases).map(|(w, b)| w * b.z).sum();
        let kept = tool_offset(&patterned, &per_visit, &biases, &markers, &tcp);
        assert!(kept.z > 0.85 * raw && kept.z <= raw, "{kept} of {raw}");
        assert!(kept.z > 0.15, "{kept}");
    }
}
