//! The twin playing the operator who draws a scene's camera-space regions (paper Fig. 5): with
//! the laser on, the operator looks at each camera's picture and draws a rectangle around the
//! laser spots on the part that camera shows, leaving a margin of [`REGION_MARGIN_PX`].
//!
//! The spots are the laser's true hits on the workpiece; a camera shows a spot when it is in
//! its frame, on a side of the part facing it, and nothing lies nearer on its viewing ray
//! ([`World::visibility`]). `geoloop new-scene` ([`crate::author`]) draws a new scene's
//! regions so, and a sweep redraws them so after it moved the set-up
//! ([`crate::sweep::redraw_regions`]).

use nalgebra::Point2;

use crate::scene::CameraSpec;
use crate::sim::render::PinholeCamera;
use crate::sim::world::{BodyKind, RayHit, Visibility, World};

/// The margin the operator leaves around the laser spots when drawing a region, px (the
/// shipped scenes' regions: "the laser grid's spots with a 20 px margin").
pub const REGION_MARGIN_PX: f64 = 20.0;

/// The laser's hits on the workpiece, as the world now is (beams that hit the table, the arm or
/// nothing are left out).
pub fn workpiece_spots(world: &World) -> Vec<RayHit> {
    world
        .laser_beams()
        .iter()
        .filter_map(|beam| beam.hit)
        .filter(|hit| hit.body == BodyKind::Workpiece)
        .collect()
}

/// The pixels at which `camera` shows the `spots` it sees (see the module doc).
pub fn seen_spot_pixels(world: &World, camera: &CameraSpec, spots: &[RayHit]) -> Vec<Point2<f64>> {
    let camera = PinholeCamera::from(camera);
    spots
        .iter()
        .filter(|hit| {
            world.visibility(&camera, &hit.point_in_world, &hit.normal_in_world)
                == Visibility::Visible
        })
        .filter_map(|hit| camera.project(&hit.point_in_world))
        .collect()
}

/// The region the operator draws in `camera`: the rectangle around the `spots` it sees,
/// widened by [`REGION_MARGIN_PX`] and kept inside the frame, corners clockwise from the top
/// left in the picture; `None` when the camera sees none of the spots.
pub fn region_around_seen_spots(
    world: &World,
    camera: &CameraSpec,
    spots: &[RayHit],
) -> Option<Vec<Point2<f64>>> {
    let pixels = seen_spot_pixels(world, camera, spots);
    let first = *pixels.first()?;
    let (low, high) = pixels
        .iter()
        .fold((first, first), |(low, high), p| (low.inf(p), high.sup(p)));
    let (width_px, height_px) = (f64::from(camera.width_px), f64::from(camera.height_px));
    let (u0, v0) = (
        (low.x - REGION_MARGIN_PX).max(0.0),
        (low.y - REGION_MARGIN_PX).max(0.0),
    );
    let (u1, v1) = (
        (high.x + REGION_MARGIN_PX).min(width_px),
        (high.y + REGION_MARGIN_PX).min(height_px),
    );
    Some(vec![
        Point2::new(u0, v0),
        Point2::new(u1, v0),
        Point2::new(u1, v1),
        Point2::new(u0, v1),
    ])
}
