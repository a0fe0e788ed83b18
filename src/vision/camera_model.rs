//! The orthographic camera-space model of the paper (eq 1, 2).
//!
//! Six view parameters C1..C6 map a point (x, y, z) of the robot base frame to the pixel
//! (u, v) it appears at:
//!
//! ```text
//! u = b1 x + b2 y + b3 z + b4        (eq 1)
//! v = b5 x + b6 y + b7 z + b8
//! ```
//!
//! with b1..b8 the functions of C of eq 2. C1..C4 form a scaled quaternion: (b1, b2, b3) and
//! (b5, b6, b7) are the first two rows of the rotation base -> camera, each scaled by
//! C1² + C2² + C3² + C4² (the image scale in px/mm); b4 = C5 and b8 = C6 are offsets in pixels.
//! q and -q give the same model, so [`ViewParams::canonical`] fixes the sign.
//!
//! This file holds the projection and its analytic Jacobians with respect to C and to the point,
//! the line of sight of a pixel (the base-frame line that projects onto it) and the construction
//! of a model from a rotation and scale (used by the view estimation's linear start).

use nalgebra::{
    Matrix2x3, Matrix3, Point2, Point3, Rotation3, SMatrix, Unit, UnitQuaternion, Vector2, Vector3,
};

/// Jacobian of the projection (u, v) with respect to C1..C6.
pub type ParamJacobian = SMatrix<f64, 2, 6>;

/// The six view parameters C1..C6 of one camera (eq 2). `c[0]` is C1.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ViewParams {
    /// C1..C6: C1..C4 a scaled quaternion (dimensionless, squared norm in px/mm), C5 and C6 in px.
    pub c: [f64; 6],
}

impl ViewParams {
    /// A model from its six parameters C1..C6.
    pub fn new(c: [f64; 6]) -> Self {
        Self { c }
    }

    /// The model whose camera axes are the rows of `camera_from_base` (x right, y down, z along
    /// the line of sight), with image scale `scale_px_per_mm` and the pixel `offset_px` that the
    /// base origin projects to (b4, b8).
    ///
    /// A non-positive or non-finite scale gives a degenerate model (scale 0): check the scale
    /// before calling where it comes from input.
    pub fn from_rotation(
        camera_from_base: &Rotation3<f64>,
        scale_px_per_mm: f64,
        offset_px: Vector2<f64>,
    ) -> Self {
        // Eq 2 writes the rows of the standard quaternion matrix R(q) transposed: the camera
        // rows are R(q)^T, so q is the quaternion of base_from_camera.
        let base_from_camera = camera_from_base.inverse();
        let quaternion = UnitQuaternion::from_rotation_matrix(&base_from_camera);
        let root_scale = if scale_px_per_mm.is_finite() && scale_px_per_mm > 0.0 {
            scale_px_per_mm.sqrt()
        } else {
            0.0
        };
        let q = quaternion.quaternion();
        Self {
            c: [
                root_scale * q.w,
                root_scale * q.i,
                root_scale * q.j,
                root_scale * q.k,
                offset_px.x,
                offset_px.y,
            ],
        }
        .canonical()
    }

    /// The model of a camera whose line of sight runs along `view_direction_in_base` (away
    /// from the camera) and that sees `target_in_base` at `target_pixel`. The camera's x axis is
    /// horizontal (perpendicular to base z; base x when looking straight up or down). `None`
    /// for a zero or non-finite direction or scale.
    pub fn looking_at(
        target_in_base: &Point3<f64>,
        view_direction_in_base: &Vector3<f64>,
        scale_px_per_mm: f64,
        target_pixel: &Point2<f64>,
    ) -> Option<Self> {
        let z_axis = view_direction_in_base.try_normalize(1e-12)?;
        if !(scale_px_per_mm.is_finite() && scale_px_per_mm > 0.0) {
            return None;
        }
        let x_axis = Vector3::z()
            .cross(&z_axis)
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::x);
        let y_axis = z_axis.cross(&x_axis);
        let x_axis = y_axis.cross(&z_axis);
        let camera_from_base = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
            x_axis.transpose(),
            y_axis.transpose(),
            z_axis.transpose(),
        ]));
        let linear = camera_from_base.matrix().fixed_rows::<2>(0) * scale_px_per_mm;
        let offset = target_pixel.coords - linear * target_in_base.coords;
        Some(Self::from_rotation(
            &camera_from_base,
            scale_px_per_mm,
            offset,
        ))
    }

    /// b1..b8 of eq 2 (`b[0]` is b1).
    pub fn b(&self) -> [f64; 8] {
        let [c1, c2, c3, c4, c5, c6] = self.c;
        [
            c1 * c1 + c2 * c2 - c3 * c3 - c4 * c4,
            2.0 * (c2 * c3 + c1 * c4),
            2.0 * (c2 * c4 - c1 * c3),
            c5,
            2.0 * (c2 * c3 - c1 * c4),
            c1 * c1 - c2 * c2 + c3 * c3 - c4 * c4,
            2.0 * (c3 * c4 + c1 * c2),
            c6,
        ]
    }

    /// The 2x3 linear part of eq 1: rows (b1, b2, b3) and (b5, b6, b7). This is also the
    /// Jacobian of the projection with respect to the point.
    pub fn jacobian_wrt_point(&self) -> Matrix2x3<f64> {
        let b = self.b();
        Matrix2x3::new(b[0], b[1], b[2], b[4], b[5], b[6])
    }

    /// The pixel offsets (b4, b8) = (C5, C6).
    pub fn offset_px(&self) -> Vector2<f64> {
        Vector2::new(self.c[4], self.c[5])
    }

    /// Eq 1: the pixel (u, v) at which a base-frame point appears.
    pub fn project(&self, point_in_base: &Point3<f64>) -> Point2<f64> {
        let b = self.b();
        let (x, y, z) = (point_in_base.x, point_in_base.y, point_in_base.z);
        Point2::new(
            b[0] * x + b[1] * y + b[2] * z + b[3],
            b[4] * x + b[5] * y + b[6] * z + b[7],
        )
    }

    /// Analytic Jacobian of eq 1 with respect to C1..C6 at a base-frame point.
    pub fn jacobian_wrt_params(&self, point_in_base: &Point3<f64>) -> ParamJacobian {
        let [c1, c2, c3, c4, _, _] = self.c;
        let (x, y, z) = (point_in_base.x, point_in_base.y, point_in_base.z);
        // Derivatives of b1, b2, b3 (row u) and b5, b6, b7 (row v) with respect to C1..C4.
        let db1 = [2.0 * c1, 2.0 * c2, -2.0 * c3, -2.0 * c4];
        let db2 = [2.0 * c4, 2.0 * c3, 2.0 * c2, 2.0 * c1];
        let db3 = [-2.0 * c3, 2.0 * c4, -2.0 * c1, 2.0 * c2];
        let db5 = [-2.0 * c4, 2.0 * c3, 2.0 * c2, -2.0 * c1];
        let db6 = [2.0 * c1, -2.0 * c2, 2.0 * c3, -2.0 * c4];
        let db7 = [2.0 * c2, 2.0 * c1, 2.0 * c4, 2.0 * c3];
        let mut jacobian = ParamJacobian::zeros();
        for k in 0..4 {
            jacobian[(0, k)] = db1[k] * x + db2[k] * y + db3[k] * z;
            jacobian[(1, k)] = db5[k] * x + db6[k] * y + db7[k] * z;
        }
        jacobian[(0, 4)] = 1.0;
        jacobian[(1, 5)] = 1.0;
        jacobian
    }

    /// The image scale C1² + C2² + C3² + C4² in px/mm (the norm of each row of eq 1).
    pub fn scale_px_per_mm(&self) -> f64 {
        self.c[..4].iter().map(|c| c * c).sum()
    }

    /// The rotation base -> camera that the model implies: rows camera x, camera y and their
    /// cross product (the line of sight, away from the camera). `None` for a zero scale.
    pub fn camera_from_base(&self) -> Option<Rotation3<f64>> {
        let scale = self.scale_px_per_mm();
        if !(scale.is_finite() && scale > 0.0) {
            return None;
        }
        let linear = self.jacobian_wrt_point() / scale;
        let x_axis = linear.row(0).transpose();
        let y_axis = linear.row(1).transpose();
        let z_axis = x_axis.cross(&y_axis);
        Some(Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
            x_axis.transpose(),
            y_axis.transpose(),
            z_axis.transpose(),
        ])))
    }

    /// The unit line-of-sight direction in the base frame, pointing away from the camera (the
    /// camera's +z: x right, y down, z forward). `None` for a zero scale.
    pub fn view_direction_in_base(&self) -> Option<Unit<Vector3<f64>>> {
        let rotation = self.camera_from_base()?;
        Some(Unit::new_normalize(
            rotation.matrix().row(2).transpose().into_owned(),
        ))
    }

    /// The base-frame line whose points all project onto `pixel`: the point of the line nearest
    /// the base origin and the unit direction away from the camera. `None` for a zero scale.
    pub fn line_of_sight(&self, pixel: &Point2<f64>) -> Option<(Point3<f64>, Unit<Vector3<f64>>)> {
        let scale = self.scale_px_per_mm();
        let direction = self.view_direction_in_base()?;
        let linear = self.jacobian_wrt_point();
        // Rows of `linear` are orthogonal with norm `scale`: the least-norm solution of
        // linear * X = pixel - offset is linear^T (pixel - offset) / scale².
        let rhs = pixel.coords - self.offset_px();
        let point = linear.transpose() * rhs / (scale * scale);
        Some((Point3::from(point), direction))
    }

    /// The same model with the quaternion sign fixed: the first nonzero of C1..C4 is positive.
    pub fn canonical(&self) -> Self {
        let first = self.c[..4].iter().copied().find(|c| *c != 0.0);
        match first {
            Some(value) if value < 0.0 => {
                let mut c = self.c;
                for value in c.iter_mut().take(4) {
                    *value = -*value;
                }
                Self { c }
            }
            _ => *self,
        }
    }

    /// Whether all six parameters are finite.
    pub fn is_finite(&self) -> bool {
        self.c.iter().all(|c| c.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_view() -> ViewParams {
        ViewParams::new([0.9, -0.7, 0.5, 1.1, 312.0, -145.0])
    }

    #[test]
    fn eq2_rows_are_orthogonal_with_norm_equal_to_the_scale() {
        let view = sample_view();
        let linear = view.jacobian_wrt_point();
        let scale = view.scale_px_per_mm();
        assert!((linear.row(0).norm() - scale).abs() < 1e-12);
        assert!((linear.row(1).norm() - scale).abs() < 1e-12);
        assert!(linear.row(0).dot(&linear.row(1)).abs() < 1e-12);
    }

    #[test]
    fn param_jacobian_matches_central_differences() {
        let view = sample_view();
        let point = Point3::new(812.0, -95.0, 233.0);
        let analytic = view.jacobian_wrt_params(&point);
        let h = 1e-6;
        for k in 0..6 {
            let mut plus = view;
            let mut minus = view;
            plus.c[k] += h;
            minus.c[k] -= h;
            let numeric = (plus.project(&point).coords - minus.project(&point).coords) / (2.0 * h);
            for row in 0..2 {
                let expected = numeric[row];
                assert!(
                    (analytic[(row, k)] - expected).abs() < 1e-5 * (1.0 + expected.abs()),
                    "d(row {row})/dC{} analytic {} numeric {expected}",
                    k + 1,
                    analytic[(row, k)]
                );
            }
        }
    }

    #[test]
    fn point_jacobian_matches_central_differences() {
        let view = sample_view();
        let point = Point3::new(812.0, -95.0, 233.0);
        let analytic = view.jacobian_wrt_point();
        for k in 0..3 {
            let mut step = Vector3::zeros();
            step[k] = 1e-3;
            let numeric = (view.project(&(point + step)).coords
                - view.project(&(point - step)).coords)
                / 2e-3;
            for row in 0..2 {
                assert!((analytic[(row, k)] - numeric[row]).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn from_rotation_reproduces_a_known_camera() {
        // Camera looking down -z of the base (its z axis = base -z), x along base +x.
        let camera_from_base = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, //
            0.0, -1.0, 0.0, //
            0.0, 0.0, -1.0,
        ));
        let view = ViewParams::from_rotation(&camera_from_base, 2.5, Vector2::new(640.0, 480.0));
        let pixel = view.project(&Point3::new(10.0, 20.0, 30.0));
        assert!((pixel.x - (640.0 + 25.0)).abs() < 1e-12);
        assert!((pixel.y - (480.0 - 50.0)).abs() < 1e-12);
        let direction = view.view_direction_in_base().unwrap();
        assert!((direction.z + 1.0).abs() < 1e-12);
        assert!((view.scale_px_per_mm() - 2.5).abs() < 1e-12);
    }

    #[test]
    fn looking_at_sees_the_target_at_the_pixel() {
        let target = Point3::new(900.0, 10.0, 50.0);
        let direction = Vector3::new(-0.3, 0.5, -1.0);
        let view =
            ViewParams::looking_at(&target, &direction, 2.9, &Point2::new(640.0, 480.0)).unwrap();
        assert!((view.project(&target) - Point2::new(640.0, 480.0)).norm() < 1e-9);
        let seen = view.view_direction_in_base().unwrap();
        assert!((seen.into_inner() - direction.normalize()).norm() < 1e-12);
        assert!(
            ViewParams::looking_at(&target, &Vector3::zeros(), 2.9, &Point2::origin()).is_none()
        );
    }

    #[test]
    fn line_of_sight_points_project_onto_the_pixel() {
        let view = sample_view();
        let pixel = Point2::new(431.5, 207.25);
        let (origin, direction) = view.line_of_sight(&pixel).unwrap();
        for lambda in [-500.0, 0.0, 250.0] {
            let projected = view.project(&(origin + direction.into_inner() * lambda));
            assert!((projected - pixel).norm() < 1e-9);
        }
    }

    #[test]
    fn canonical_keeps_the_model() {
        let view = ViewParams::new([-0.9, 0.7, -0.5, 1.1, 3.0, 4.0]);
        let canonical = view.canonical();
        assert!(canonical.c[0] > 0.0);
        assert_eq!(view.b(), canonical.b());
    }
}
