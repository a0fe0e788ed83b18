//! The whole outline laid on the part the way [`super::clicks`] lays its corners: the planar
//! path centred on the work point, in the tangent plane there, dropped onto the part along
//! -z, with the surface normal and the direction of travel at every point; and a band of half
//! a patch either side of it, whose picture in each camera is a tool-mounted head's region.

use nalgebra::{Point2, Point3, UnitQuaternion, Vector2, Vector3};

use super::{FromAbove, PathLayout, cannot_see};
use crate::author::operator::REGION_MARGIN_PX;
use crate::author::{AuthorError, CameraPlacement};
use crate::scene::Scene;
use crate::scene::schema::RegionFile;
use crate::sim::render::PinholeCamera;
use crate::sim::world::{Visibility, World};

/// One point of the outline laid on the part, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::author) struct OutlinePoint {
    /// Arc length from the path's start along the planar path, mm.
    pub arc_mm: f64,
    /// The segment it lies on, from 0.
    pub segment: usize,
    pub point_in_world: Point3<f64>,
    /// The unit outward surface normal there.
    pub normal_in_world: Vector3<f64>,
    /// The unit direction of travel, in the surface's tangent plane.
    pub travel_in_world: Vector3<f64>,
}

/// The part's tangent plane at the work point, as the path is laid in it.
struct TangentPlane<'a> {
    part: &'a FromAbove<'a>,
    work_point: Point3<f64>,
    /// Turns the plane's +z onto the normal at the work point.
    tilt: UnitQuaternion<f64>,
}

impl<'a> TangentPlane<'a> {
    fn new(part: &'a FromAbove<'a>, work_point: &Point3<f64>, normal: &Vector3<f64>) -> Self {
        Self {
            part,
            work_point: *work_point,
            tilt: UnitQuaternion::rotation_between(&Vector3::z(), normal)
                .unwrap_or_else(UnitQuaternion::identity),
        }
    }

    /// The point `offset_mm` from the work point in the plane, dropped onto the part, with
    /// its normal; `None` off the part.
    fn drop(&self, offset_mm: &Vector2<f64>) -> Option<(Point3<f64>, Vector3<f64>)> {
        let p = self.work_point + self.tilt * Vector3::new(offset_mm.x, offset_mm.y, 0.0);
        self.part.surface(p.x, p.y)
    }
}

/// The outline of `path` laid on the part around the work point: a point every
/// `OUTLINE_SPACING_MM` or less along it (both ends of every segment), those that fall off the
/// part left out (the corners' check refuses a path that does).
pub(in crate::author) fn lay_outline(
    part: &FromAbove,
    path: &PathLayout,
    work_point: &Point3<f64>,
    normal: &Vector3<f64>,
) -> Vec<OutlinePoint> {
    let plane = TangentPlane::new(part, work_point, normal);
    path.outline
        .iter()
        .filter_map(|sample| {
            let (point, normal) = plane.drop(&sample.position_mm)?;
            let heading = Vector3::new(sample.heading_rad.cos(), sample.heading_rad.sin(), 0.0);
            let travel = plane.tilt * heading;
            let travel = (travel - normal * normal.dot(&travel)).try_normalize(1e-9)?;
            Some(OutlinePoint {
                arc_mm: sample.arc_mm,
                segment: sample.segment,
                point_in_world: point,
                normal_in_world: normal,
                travel_in_world: travel,
            })
        })
        .collect()
}

/// The outline's points and those `half_width_mm` either side of it (across the planar path),
/// laid on the part as [`lay_outline`] lays the outline; points off the part left out.
fn band(
    part: &FromAbove,
    path: &PathLayout,
    work_point: &Point3<f64>,
    normal: &Vector3<f64>,
    half_width_mm: f64,
) -> Vec<Point3<f64>> {
    let plane = TangentPlane::new(part, work_point, normal);
    path.outline
        .iter()
        .flat_map(|sample| {
            let left = Vector2::new(-sample.heading_rad.sin(), sample.heading_rad.cos());
            [-half_width_mm, 0.0, half_width_mm]
                .map(|across_mm| plane.drop(&(sample.position_mm + left * across_mm)))
        })
        .flatten()
        .map(|(point, _)| point)
        .collect()
}

/// A tool-mounted head's regions: in each camera, the rectangle around the outline and half
/// a patch (`half_patch_mm`) either side of it as the camera pictures it, widened by
/// [`REGION_MARGIN_PX`] and kept inside the frame (the scan's patches fall along the outline;
/// the region keeps their spots and leaves the table's out).
pub(in crate::author) fn outline_regions(
    part: &FromAbove,
    scene: &Scene,
    placements: &[CameraPlacement],
    path: &PathLayout,
    work_point: &Point3<f64>,
    normal: &Vector3<f64>,
    half_patch_mm: f64,
) -> Result<Vec<RegionFile>, AuthorError> {
    let points = band(part, path, work_point, normal, half_patch_mm);
    let mut files = Vec::new();
    for (camera, (spec, placement)) in scene.cameras.iter().zip(placements).enumerate() {
        let pinhole = PinholeCamera::from(spec);
        let pixels: Vec<Point2<f64>> = points.iter().filter_map(|p| pinhole.project(p)).collect();
        let first = *pixels
            .first()
            .ok_or_else(|| cannot_see(camera, placement, "outline", Visibility::OutOfFrame))?;
        let (low, high) = pixels
            .iter()
            .fold((first, first), |(low, high), p| (low.inf(p), high.sup(p)));
        let (width_px, height_px) = (f64::from(spec.width_px), f64::from(spec.height_px));
        let u0 = (low.x - REGION_MARGIN_PX).clamp(0.0, width_px).floor();
        let v0 = (low.y - REGION_MARGIN_PX).clamp(0.0, height_px).floor();
        let u1 = (high.x + REGION_MARGIN_PX).clamp(0.0, width_px).ceil();
        let v1 = (high.y + REGION_MARGIN_PX).clamp(0.0, height_px).ceil();
        if u1 - u0 < 1.0 || v1 - v0 < 1.0 {
            return Err(cannot_see(
                camera,
                placement,
                "outline",
                Visibility::OutOfFrame,
            ));
        }
        files.push(RegionFile {
            camera,
            polygon_px: vec![[u0, v0], [u1, v0], [u1, v1], [u0, v1]],
        });
    }
    Ok(files)
}

/// Refuse a layout where a camera does not see some point of the outline (outside its
/// picture, on a side facing away, or hidden), naming where along the outline.
pub(in crate::author) fn check_cameras_see_outline(
    world: &World,
    scene: &Scene,
    placements: &[CameraPlacement],
    outline: &[OutlinePoint],
    length_mm: f64,
) -> Result<(), AuthorError> {
    for (camera, (spec, placement)) in scene.cameras.iter().zip(placements).enumerate() {
        let pinhole = PinholeCamera::from(spec);
        for p in outline {
            let seen = world.visibility(&pinhole, &p.point_in_world, &p.normal_in_world);
            if seen != Visibility::Visible {
                let what = match seen {
                    Visibility::OutOfFrame => "whole outline",
                    _ => "whole outline's surface",
                };
                let mut refusal = cannot_see(camera, placement, what, seen);
                if let AuthorError::CameraCannotSee { why, .. } = &mut refusal {
                    why.push_str(&format!(" at {:.0} mm of its {length_mm:.0} mm", p.arc_mm));
                }
                return Err(refusal);
            }
        }
    }
    Ok(())
}
