//! The rigid motion that best carries one set of points onto another (Kabsch's least squares),
//! for the twin's planner frame and the local correction's visits.

use nalgebra::{Isometry3, Point3, Vector3};

/// The rigid motion `T` minimising the sum of |T a - b|^2 over the pairs (a, b); `None` for
/// fewer than three pairs or a degenerate set.
pub fn best_rigid_motion(pairs: &[(Point3<f64>, Point3<f64>)]) -> Option<Isometry3<f64>> {
    if pairs.len() < 3 {
        return None;
    }
    let n = pairs.len() as f64;
    let ca = pairs.iter().map(|(a, _)| a.coords).sum::<Vector3<f64>>() / n;
    let cb = pairs.iter().map(|(_, b)| b.coords).sum::<Vector3<f64>>() / n;
    let h = pairs
        .iter()
        .map(|(a, b)| (a.coords - ca) * (b.coords - cb).transpose())
        .sum::<nalgebra::Matrix3<f64>>();
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut d = nalgebra::Matrix3::identity();
    if (v_t.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = v_t.transpose() * d * u.transpose();
    let rotation = nalgebra::UnitQuaternion::from_matrix(&r);
    let translation = cb - rotation * ca;
    Some(Isometry3::from_parts(translation.into(), rotation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kabsch_recovers_a_rigid_motion() {
        let motion = Isometry3::new(
            Vector3::new(1.2, -0.4, 0.7),
            Vector3::new(0.01, -0.02, 0.015),
        );
        let points = [
            Point3::new(900.0, 0.0, 100.0),
            Point3::new(950.0, 40.0, 120.0),
            Point3::new(870.0, -30.0, 160.0),
            Point3::new(920.0, 25.0, 90.0),
        ];
        let pairs: Vec<_> = points.iter().map(|p| (*p, motion * p)).collect();
        let found = best_rigid_motion(&pairs).unwrap();
        for p in &points {
            assert!((found * p - motion * p).norm() < 1e-9);
        }
        assert!(best_rigid_motion(&pairs[..2]).is_none());
    }
}
