//! The twin's perspective pinhole cameras (the renderer draws what they see; the planner never
//! reads them: it models cameras orthographically, eq 1 and 2, from marker observations).
//!
//! Camera frame: +z forward, x right, y down (OpenCV). A point (x, y, z) in the camera frame
//! lands at u = f x / z + cx, v = f y / z + cy with the principal point (cx, cy) = (W/2, H/2).
//! Pixel convention: pixel (i, j) covers u in [i, i+1) and v in [j, j+1), so its centre is at
//! (i + 0.5, j + 0.5) and the frame spans [0, W) x [0, H).

use nalgebra::{Isometry3, Point2, Point3, Unit, Vector3};

use crate::scene::CameraSpec;

/// Nearest depth the camera images, mm (points closer are "behind").
pub const NEAR_MM: f64 = 1.0;

/// A perspective pinhole camera with square pixels and a centred principal point.
#[derive(Debug, Clone, PartialEq)]
pub struct PinholeCamera {
    /// The camera frame in the world: +z forward, x right, y down.
    pub world_from_camera: Isometry3<f64>,
    pub width_px: u32,
    pub height_px: u32,
    pub focal_px: f64,
    /// Sensor noise, gray levels (0..255).
    pub noise_sigma: f64,
    pub seed: u64,
}

impl From<&CameraSpec> for PinholeCamera {
    fn from(s: &CameraSpec) -> PinholeCamera {
        PinholeCamera {
            world_from_camera: s.world_from_camera,
            width_px: s.width_px,
            height_px: s.height_px,
            focal_px: s.focal_px,
            noise_sigma: s.noise_sigma,
            seed: s.seed,
        }
    }
}

impl PinholeCamera {
    /// Principal point (W/2, H/2), pixels.
    pub fn principal_point(&self) -> Point2<f64> {
        Point2::new(self.width_px as f64 / 2.0, self.height_px as f64 / 2.0)
    }

    /// The optical centre in the world.
    pub fn centre_in_world(&self) -> Point3<f64> {
        Point3::from(self.world_from_camera.translation.vector)
    }

    /// Pixel position of a world point whatever the frame bounds; `None` behind the camera
    /// (depth below [`NEAR_MM`]).
    pub fn project_unbounded(&self, point_in_world: &Point3<f64>) -> Option<Point2<f64>> {
        let p = self
            .world_from_camera
            .inverse_transform_point(point_in_world);
        if p.z < NEAR_MM {
            return None;
        }
        let c = self.principal_point();
        Some(Point2::new(
            self.focal_px * p.x / p.z + c.x,
            self.focal_px * p.y / p.z + c.y,
        ))
    }

    /// Pixel position of a world point; `None` when behind the camera or outside
    /// [0, W) x [0, H).
    pub fn project(&self, point_in_world: &Point3<f64>) -> Option<Point2<f64>> {
        let uv = self.project_unbounded(point_in_world)?;
        let inside = (0.0..self.width_px as f64).contains(&uv.x)
            && (0.0..self.height_px as f64).contains(&uv.y);
        inside.then_some(uv)
    }

    /// The viewing ray through pixel position `uv`: (optical centre, unit direction), world.
    pub fn ray_through(&self, uv: &Point2<f64>) -> (Point3<f64>, Unit<Vector3<f64>>) {
        let c = self.principal_point();
        let d_cam = Vector3::new(
            (uv.x - c.x) / self.focal_px,
            (uv.y - c.y) / self.focal_px,
            1.0,
        );
        (
            self.centre_in_world(),
            Unit::new_normalize(self.world_from_camera * d_cam),
        )
    }

    /// Vertical field of view, radians (for renderers' projection matrices).
    pub fn fov_y_rad(&self) -> f64 {
        2.0 * (self.height_px as f64 / 2.0 / self.focal_px).atan()
    }
}
