//! Placement on the part (DESIGN section 8): the executed outline against the *intended* one,
//! what a user measures with a ruler on the part.
//!
//! The intended outline is the same strategy mapped on the exact surface from the true lift of
//! the clicked start (where the start pixel's true ray in camera 0 meets the workpiece) in the
//! true lift of the clicked direction (the chord to where the direction pixel's true ray meets
//! it, projected onto the true tangent plane at the start: the planner's own rule,
//! `vision::select_start`, on the truth). Unlike the trace error, nothing is refitted:
//!
//! - placement error: the largest distance between the executed feet and the intended path,
//!   both ways (a Hausdorff distance), and the RMS distance of the feet from it, mm;
//! - heading error: the angle, about the true normal at the executed start, from the intended
//!   reference direction (carried onto the tangent plane there) to the executed one, the
//!   heading the trace error fits to the whole executed path; counter-clockwise seen from
//!   outside the surface, degrees. It is the rotation the trace error takes out.

use nalgebra::{Point3, Unit, Vector3};

use crate::plan::MappedPath;
use crate::sim::world::BodyKind;

use super::evaluate::{
    EvaluationError, EvaluationInputs, ExactSurface, TraceFit, map_on_exact, rms_to_mm,
    two_way_max_mm,
};

/// The placement figures of one run (all `None` where they cannot be measured).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Placement {
    pub max_mm: Option<f64>,
    pub rms_mm: Option<f64>,
    pub heading_error_deg: Option<f64>,
    pub intended: Option<MappedPath>,
}

impl Placement {
    pub const NONE: Placement = Placement {
        max_mm: None,
        rms_mm: None,
        heading_error_deg: None,
        intended: None,
    };
}

/// The true lift of a click: where its true ray meets the workpiece, and the true outward
/// normal there, base frame (`None` where the ray misses the workpiece).
fn true_lift(
    inputs: &EvaluationInputs<'_>,
    ray_in_world: &(Point3<f64>, Unit<Vector3<f64>>),
) -> Option<(Point3<f64>, Unit<Vector3<f64>>)> {
    let (origin, direction) = ray_in_world;
    let hit = inputs.world.cast_ray(origin, direction, 1e5)?;
    if hit.body != BodyKind::Workpiece {
        return None;
    }
    let surface = inputs.world.workpiece_surface_point(&hit.point_in_world);
    let base_from_world = inputs.world_from_base.inverse();
    Some((
        base_from_world * surface.foot,
        base_from_world * surface.normal,
    ))
}

/// The signed angle from `from` to `to` about `normal`, both projected onto the plane normal
/// to it, radians (`None` where either lies along the normal).
pub fn signed_angle_about_rad(
    from: &Vector3<f64>,
    to: &Vector3<f64>,
    normal: &Unit<Vector3<f64>>,
) -> Option<f64> {
    let flat = |v: &Vector3<f64>| Unit::try_new(v - normal.into_inner() * normal.dot(v), 1e-12);
    let (a, b) = (flat(from)?, flat(to)?);
    Some(a.cross(&b).dot(normal).atan2(a.dot(&b)))
}

/// The placement figures of the executed `feet` against the intended path (`Ok(None)` where a
/// click has no true ray, or it misses the workpiece, or the click's chord has no tangent
/// part); `trace`: the trace error's fit (its executed heading and normal).
pub(super) fn placement(
    inputs: &EvaluationInputs<'_>,
    exact: ExactSurface<'_>,
    feet: &[Point3<f64>],
    trace: &TraceFit,
) -> Result<Option<Placement>, EvaluationError> {
    let (Some(start_ray), Some(direction_ray)) =
        (inputs.start_ray_in_world, inputs.direction_ray_in_world)
    else {
        return Ok(None);
    };
    let (Some((start, normal)), Some((ahead, _))) = (
        true_lift(inputs, &start_ray),
        true_lift(inputs, &direction_ray),
    ) else {
        return Ok(None);
    };
    let chord = ahead - start;
    let Some(reference) = Unit::try_new(chord - normal.into_inner() * chord.dot(&normal), 1e-9)
    else {
        return Ok(None);
    };
    let intended = map_on_exact(inputs, exact, &start, &reference)?;
    let points: Vec<Point3<f64>> = intended.points.iter().map(|p| p.in_base).collect();
    let heading_error_deg =
        signed_angle_about_rad(&reference, &trace.reference_in_base, &trace.normal_in_base)
            .map(f64::to_degrees);
    Ok(Some(Placement {
        max_mm: Some(two_way_max_mm(feet, &points)),
        rms_mm: Some(rms_to_mm(feet, &points)),
        heading_error_deg,
        intended: Some(intended),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_signed_angle_is_counter_clockwise_about_the_normal_and_ignores_the_normal_part() {
        let up = Vector3::z_axis();
        let a = Vector3::new(1.0, 0.0, 0.3);
        let turn = 0.25f64;
        let b = Vector3::new(turn.cos(), turn.sin(), -2.0);
        assert!((signed_angle_about_rad(&a, &b, &up).unwrap() - turn).abs() < 1e-12);
        assert!((signed_angle_about_rad(&b, &a, &up).unwrap() + turn).abs() < 1e-12);
        assert!((signed_angle_about_rad(&a, &b, &-up).unwrap() + turn).abs() < 1e-12);
        assert!(signed_angle_about_rad(&Vector3::z(), &b, &up).is_none());
    }
}
