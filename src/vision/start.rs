//! Start selection (Fig. 6): a start pixel and a direction pixel clicked in one camera, lifted
//! onto a surface model.
//!
//! Under the orthographic model (eq 1) the base points that project onto a pixel form a line,
//! the pixel's line of sight ([`ViewParams::line_of_sight`]). In the surface's local frame the
//! line is o + λ k and the surface z = f(x, y); the intersection solves
//! g(λ) = o_z + λ k_z - f(o_x + λ k_x, o_y + λ k_y) = 0. The cameras see the patch from its
//! local +z side, so the point they see is the line's first crossing coming down from above
//! the patch: g is sampled along the line from [`SEARCH_ABOVE_MM`] above the local x-y plane
//! down to as far below, every [`SEARCH_STEP_MM`] of height, the first sign change inside the
//! model's support is bracketed, and Newton's method (g' = k_z - p k_x - q k_y, p and q from
//! the model's jet, eq 5) finishes it, safeguarded by bisection. A camera that sees a curved
//! patch obliquely crosses it twice (a dome's far slope, seen from 40 degrees up, is met again
//! behind the point seen); Newton's method alone, started where the line crosses the plane,
//! can converge to the second, hidden crossing.
//!
//! The reference direction is the chord from the start point to the lifted direction point,
//! projected onto the tangent plane at the start point and normalised; its heading is measured
//! in the local x-y plane from local +x, counter-clockwise seen from local +z (the convention
//! of a plan file's `heading_deg`).

use nalgebra::{Point2, Point3, Unit, Vector3};

use super::camera_model::ViewParams;
use crate::surface::{SurfaceError, SurfaceModel};

/// Smallest accepted |cos| between the line of sight and the local z axis: below it the line
/// grazes the surface patch.
const MIN_SIGHT_COS: f64 = 0.05;

/// How far above (and below) the local x-y plane the search for the first crossing starts
/// (ends), mm of local height.
pub const SEARCH_ABOVE_MM: f64 = 150.0;

/// Height step of that search, mm (finer than any patch the 7x7 grid resolves).
pub const SEARCH_STEP_MM: f64 = 1.0;

/// The start point and reference direction on the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartSelection {
    /// The start point on the surface, base frame, mm.
    pub start_in_base: Point3<f64>,
    /// The start point's (x, y) in the surface model's local frame, mm.
    pub start_in_local: Point2<f64>,
    /// Unit reference direction in the tangent plane at the start, base frame.
    pub direction_in_base: Unit<Vector3<f64>>,
    /// The same direction's heading in the local x-y plane, radians from local +x,
    /// counter-clockwise seen from local +z.
    pub heading_in_local_rad: f64,
    /// Unit surface normal at the start, base frame.
    pub normal_in_base: Unit<Vector3<f64>>,
}

/// What can go wrong in start selection.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StartError {
    /// The camera's view model has zero or non-finite scale. Estimate its view parameters again.
    #[error(
        "start selection: the camera's view model is degenerate (scale {scale_px_per_mm} px/mm)"
    )]
    DegenerateView { scale_px_per_mm: f64 },
    /// A pixel is NaN or infinite.
    #[error("start selection: pixel ({u}, {v}) is not finite")]
    NonFinitePixel { u: f64, v: f64 },
    /// The pixel's line of sight misses the surface model (grazing, or Newton's method found no
    /// intersection). Click on the surface, inside the characterized region.
    #[error(
        "start selection: the line of sight of pixel ({u:.2}, {v:.2}) does not meet the surface ({detail})"
    )]
    NoIntersection { u: f64, v: f64, detail: String },
    /// The pixel's line of sight meets the model only outside its support. Click inside the
    /// region covered by the laser spots.
    #[error("start selection: pixel ({u:.2}, {v:.2}) lies outside the surface model: {source}")]
    OutsideSupport {
        u: f64,
        v: f64,
        #[source]
        source: SurfaceError,
    },
    /// The start lifts onto the fit beyond the located spots' hull, where the fit extrapolates
    /// (within its support margin): click inside the region the laser spots cover, or aim the
    /// laser at the start.
    #[error(
        "start selection: pixel ({u:.2}, {v:.2}) lifts {distance_mm:.1} mm beyond the hull of the {spots} located spots, where the fit only extrapolates: click inside the region the laser spots cover, or aim the laser grid at the start"
    )]
    BeyondSpots {
        u: f64,
        v: f64,
        distance_mm: f64,
        spots: usize,
    },
    /// The direction pixel lifts onto the start point (or along the normal from it). Click the
    /// direction pixel some distance away from the start pixel.
    #[error(
        "start selection: the direction pixel gives no direction on the surface ({distance_mm:.4} mm from the start along the tangent plane)"
    )]
    NoDirection { distance_mm: f64 },
}

/// The point of the surface (local frame) that the pixel's line of sight meets.
pub fn lift_pixel<S: SurfaceModel + ?Sized>(
    view: &ViewParams,
    pixel: &Point2<f64>,
    surface: &S,
) -> Result<Point3<f64>, StartError> {
    let (u, v) = (pixel.x, pixel.y);
    if !(u.is_finite() && v.is_finite()) {
        return Err(StartError::NonFinitePixel { u, v });
    }
    let scale_px_per_mm = view.scale_px_per_mm();
    let Some((origin_in_base, direction_in_base)) = view
        .line_of_sight(pixel)
        .filter(|_| view.is_finite() && scale_px_per_mm.is_finite())
    else {
        return Err(StartError::DegenerateView { scale_px_per_mm });
    };
    let base_from_local = surface.base_from_local();
    let origin = base_from_local.inverse_transform_point(&origin_in_base);
    let direction = base_from_local.inverse_transform_vector(&direction_in_base);
    let no_intersection = |detail: String| StartError::NoIntersection { u, v, detail };
    if direction.z.abs() < MIN_SIGHT_COS {
        return Err(no_intersection(format!(
            "the line of sight is {:.1} deg from the patch's tangent plane, at least {:.1} deg needed",
            direction.z.abs().asin().to_degrees(),
            MIN_SIGHT_COS.asin().to_degrees()
        )));
    }
    // g along the line at local height z (λ = (z - o_z) / k_z); None outside the support.
    let g_at = |lambda: f64| {
        let point = origin + direction * lambda;
        surface
            .jet(point.x, point.y)
            .ok()
            .map(|jet| (point.z - jet.z_mm, jet))
    };
    let lambda_at_height = |z: f64| (z - origin.z) / direction.z;
    let steps = (2.0 * SEARCH_ABOVE_MM / SEARCH_STEP_MM).ceil() as usize;
    let mut above: Option<f64> = None;
    let mut bracket = None;
    for k in 0..=steps {
        let lambda = lambda_at_height(SEARCH_ABOVE_MM - k as f64 * SEARCH_STEP_MM);
        match g_at(lambda) {
            Some((g, _)) if g > 0.0 => above = Some(lambda),
            Some((_, _)) => {
                if let Some(high) = above {
                    bracket = Some((high, lambda));
                    break;
                }
            }
            None => above = None,
        }
    }
    let Some((mut high, mut low)) = bracket else {
        // No crossing inside the support: say where the line meets the local plane.
        let lambda = -origin.z / direction.z;
        let point = origin + direction * lambda;
        return Err(match surface.jet(point.x, point.y) {
            Err(source) => StartError::OutsideSupport { u, v, source },
            Ok(_) => no_intersection(format!(
                "it does not cross the model within {SEARCH_ABOVE_MM} mm of the patch's plane"
            )),
        });
    };
    // g > 0 at `high`, g <= 0 at `low`: Newton's method, kept inside the bracket.
    let mut lambda = low;
    for _ in 0..100 {
        let Some((g, jet)) = g_at(lambda) else {
            lambda = 0.5 * (high + low);
            continue;
        };
        if g.abs() < 1e-10 {
            let point = origin + direction * lambda;
            return Ok(Point3::new(point.x, point.y, jet.z_mm));
        }
        if g > 0.0 {
            high = lambda;
        } else {
            low = lambda;
        }
        let slope = direction.z - jet.p * direction.x - jet.q * direction.y;
        let newton = lambda - g / slope;
        let inside = (newton - high) * (newton - low) < 0.0;
        lambda = if slope.abs() > 1e-12 && inside {
            newton
        } else {
            0.5 * (high + low)
        };
    }
    Err(no_intersection(
        "the search along the line of sight did not converge".to_string(),
    ))
}

/// Lift the start pixel and the direction pixel of one camera onto the surface model.
pub fn select_start<S: SurfaceModel + ?Sized>(
    view: &ViewParams,
    start_pixel: &Point2<f64>,
    direction_pixel: &Point2<f64>,
    surface: &S,
) -> Result<StartSelection, StartError> {
    let start = lift_pixel(view, start_pixel, surface)?;
    let towards = lift_pixel(view, direction_pixel, surface)?;
    let pixel = *start_pixel;
    let jet = surface
        .jet(start.x, start.y)
        .map_err(|source| StartError::OutsideSupport {
            u: pixel.x,
            v: pixel.y,
            source,
        })?;
    let normal_in_local = jet.normal_in_local();
    let chord = towards - start;
    let tangent = chord - normal_in_local.into_inner() * chord.dot(&normal_in_local);
    let distance_mm = tangent.norm();
    if distance_mm.is_nan() || distance_mm <= 1e-6 {
        return Err(StartError::NoDirection { distance_mm });
    }
    let direction_in_local = tangent / distance_mm;
    let base_from_local = surface.base_from_local();
    Ok(StartSelection {
        start_in_base: base_from_local * start,
        start_in_local: start.xy(),
        direction_in_base: Unit::new_normalize(base_from_local * direction_in_local),
        heading_in_local_rad: direction_in_local.y.atan2(direction_in_local.x),
        normal_in_base: Unit::new_normalize(base_from_local * normal_in_local.into_inner()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::quadratic_fit::{QuadraticFit, QuadraticFitOptions};
    use nalgebra::Isometry3;

    /// The paraboloid z = 0.01 (x² + y²) about (900, 0, 50) in the base frame, fitted exactly.
    fn paraboloid() -> QuadraticFit {
        let frame = Isometry3::translation(900.0, 0.0, 50.0);
        let mut points = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                let (x, y) = (i as f64 * 10.0, j as f64 * 10.0);
                points.push(frame * Point3::new(x, y, 0.01 * (x * x + y * y)));
            }
        }
        QuadraticFit::in_frame(&points, frame, &QuadraticFitOptions::default()).unwrap()
    }

    fn camera() -> ViewParams {
        crate::vision::location::camera_looking_at(Point3::new(900.0, 0.0, 50.0), 0.7, 2.9)
    }

    #[test]
    fn a_surface_point_seen_by_the_camera_is_lifted_back() {
        let surface = paraboloid();
        let view = camera();
        for (x, y) in [(0.0, 0.0), (12.0, -7.5), (-22.0, 18.0)] {
            let on_surface = surface.point_in_base(x, y).unwrap();
            let lifted = lift_pixel(&view, &view.project(&on_surface), &surface).unwrap();
            assert!((surface.base_from_local() * lifted - on_surface).norm() < 1e-8);
        }
    }

    #[test]
    fn an_oblique_view_of_a_dome_lifts_onto_the_slope_it_sees() {
        // z = 12 - 0.02 (x^2 + y^2) in a frame at (900, 0, 50), seen from 40 degrees up on the
        // +x side. The line of sight of (-15, 0, 7.5) meets the dome again at x = -26.95, behind
        // the point seen and inside the support; it crosses the local plane at x = -23.9, past
        // the middle of the two (-20.97), where Newton's method alone runs to the hidden one.
        let frame = Isometry3::translation(900.0, 0.0, 50.0);
        let mut points = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                let (x, y) = (i as f64 * 10.0, j as f64 * 10.0);
                points.push(frame * Point3::new(x, y, 12.0 - 0.02 * (x * x + y * y)));
            }
        }
        let dome = QuadraticFit::in_frame(&points, frame, &QuadraticFitOptions::default()).unwrap();
        let elevation = 40_f64.to_radians();
        let view = ViewParams::looking_at(
            &Point3::new(900.0, 0.0, 50.0),
            &Vector3::new(-elevation.cos(), 0.0, -elevation.sin()),
            2.0,
            &Point2::new(320.0, 240.0),
        )
        .unwrap();
        let seen = frame * Point3::new(-15.0, 0.0, 7.5);
        let lifted = lift_pixel(&view, &view.project(&seen), &dome).unwrap();
        assert!((frame * lifted - seen).norm() < 1e-8, "{lifted}");
    }

    #[test]
    fn heading_at_the_apex_follows_the_clicked_direction() {
        let surface = paraboloid();
        let view = camera();
        let apex = surface.point_in_base(0.0, 0.0).unwrap();
        let start_pixel = view.project(&apex);
        for (x, y, heading_deg) in [(10.0, 0.0, 0.0), (0.0, 10.0, 90.0), (-7.0, -7.0, -135.0)] {
            let towards = view.project(&surface.point_in_base(x, y).unwrap());
            let start = select_start(&view, &start_pixel, &towards, &surface).unwrap();
            assert!((start.start_in_base - apex).norm() < 1e-8);
            assert!((start.heading_in_local_rad.to_degrees() - heading_deg).abs() < 1e-6);
            assert!((start.normal_in_base.into_inner() - Vector3::z()).norm() < 1e-9);
            assert!(start.direction_in_base.dot(&start.normal_in_base).abs() < 1e-12);
        }
    }

    #[test]
    fn start_selection_errors() {
        let surface = paraboloid();
        let view = camera();
        let far = view.project(&Point3::new(900.0, 80.0, 50.0));
        let message = lift_pixel(&view, &far, &surface).unwrap_err().to_string();
        assert!(
            message.starts_with("start selection: pixel (")
                && message.ends_with("lies outside the surface model: point (0.000, 80.000) mm of the local frame lies outside the surface model's support (convex hull of the 49 fitted points plus a 5.0 mm margin)"),
            "{message}"
        );
        let pixel = view.project(&Point3::new(900.0, 0.0, 50.0));
        assert_eq!(
            select_start(&view, &pixel, &pixel, &surface)
                .unwrap_err()
                .to_string(),
            "start selection: the direction pixel gives no direction on the surface (0.0000 mm from the start along the tangent plane)"
        );
        let flat_view = ViewParams::looking_at(
            &Point3::new(900.0, 0.0, 50.0),
            &Vector3::new(1.0, 0.0, -0.01),
            2.9,
            &Point2::new(640.0, 480.0),
        )
        .unwrap();
        assert_eq!(
            lift_pixel(&flat_view, &Point2::new(640.0, 480.0), &surface)
                .unwrap_err()
                .to_string(),
            "start selection: the line of sight of pixel (640.00, 480.00) does not meet the surface (the line of sight is 0.6 deg from the patch's tangent plane, at least 2.9 deg needed)"
        );
        let zero = ViewParams::new([0.0; 6]);
        assert_eq!(
            lift_pixel(&zero, &pixel, &surface).unwrap_err().to_string(),
            "start selection: the camera's view model is degenerate (scale 0 px/mm)"
        );
        assert_eq!(
            lift_pixel(&view, &Point2::new(f64::NAN, 3.0), &surface)
                .unwrap_err()
                .to_string(),
            "start selection: pixel (NaN, 3) is not finite"
        );
    }
}
