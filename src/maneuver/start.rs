//! Start selection (paper Fig. 6): the scene's start and direction pixels of camera 0 lifted
//! onto the fitted surface ([`crate::vision::select_start`]). With a flattened view the pixels
//! are flattened at the depth of the point they lift to, and lifted again, until they settle.

use nalgebra::{Point2, Point3, Unit, Vector3};

use crate::surface::SurfaceModel;
use crate::vision::{StartError, StartSelection, lift_pixel, select_start};

use super::calibrate::CameraView;
use super::ideal::{IdealStage, StageTruth, start_from_points};

/// Refuses a start that lies beyond the hull of the spots `fit` was fitted to (the fit's
/// support margin lets it lift there, but no spot carries the surface there).
pub fn check_start_on_spots(
    selection: &StartSelection,
    start_pixel: &Point2<f64>,
    fit: &super::fit::FittedSurface,
) -> Result<(), StartError> {
    let local = fit.local_from_base_point(&selection.start_in_base);
    let footprint = fit.global().footprint();
    let distance_mm = footprint.distance_outside_mm(&Point2::new(local.x, local.y));
    if distance_mm > 0.0 {
        return Err(StartError::BeyondSpots {
            u: start_pixel.x,
            v: start_pixel.y,
            distance_mm,
            spots: footprint.point_count,
        });
    }
    Ok(())
}

/// Rounds of flatten-and-lift.
const FLATTEN_ROUNDS: usize = 20;

/// The orthographic-equivalent pixel of `pixel` on `surface`, seen through `view`.
fn settled_pixel<S: SurfaceModel + ?Sized>(
    view: &CameraView,
    pixel: &Point2<f64>,
    surface: &S,
) -> Result<Point2<f64>, StartError> {
    let mut flat = *pixel;
    for _ in 0..FLATTEN_ROUNDS {
        let on_surface = surface.base_from_local() * lift_pixel(view.params(), &flat, surface)?;
        let next = view.flatten(pixel, &on_surface);
        let moved_px = (next - flat).norm();
        flat = next;
        if moved_px < 1e-9 {
            break;
        }
    }
    Ok(flat)
}

/// Lift the start and direction pixels of `view`'s camera onto `surface`.
pub fn select_start_in_camera<S: SurfaceModel + ?Sized>(
    view: &CameraView,
    start_pixel: &Point2<f64>,
    direction_pixel: &Point2<f64>,
    surface: &S,
) -> Result<StartSelection, StartError> {
    let start = settled_pixel(view, start_pixel, surface)?;
    let direction = settled_pixel(view, direction_pixel, surface)?;
    select_start(view.params(), &start, &direction, surface)
}

/// Step of the numeric derivative of a view's projection, mm.
const LINE_OF_SIGHT_STEP_MM: f64 = 0.5;

/// The direction along which `view` sees every point as one pixel near `point_in_base` (the
/// null direction of its projection's derivative there), pointing away from the camera.
fn line_of_sight(view: &CameraView, point_in_base: &Point3<f64>) -> Option<Unit<Vector3<f64>>> {
    let h = LINE_OF_SIGHT_STEP_MM;
    let column = |axis: Vector3<f64>| {
        (view.project(&(point_in_base + axis * h)) - view.project(&(point_in_base - axis * h)))
            / (2.0 * h)
    };
    let (dx, dy, dz) = (
        column(Vector3::x()),
        column(Vector3::y()),
        column(Vector3::z()),
    );
    let rows = (
        Vector3::new(dx.x, dy.x, dz.x),
        Vector3::new(dx.y, dy.y, dz.y),
    );
    let line = Unit::try_new(rows.0.cross(&rows.1), 1e-12)?;
    // The camera looks down onto the part: the line of sight points down base z.
    Some(if line.z > 0.0 { -line } else { line })
}

/// [`select_start_in_camera`], with the stages `truth` replaces: `start` gives the true start
/// and heading; `surface` lifts the pixels onto the true surface along the view's lines of
/// sight (where the fit put them, moved along the line that the view sees as that pixel).
pub fn select_start_with_truth<S: SurfaceModel + ?Sized>(
    view: &CameraView,
    start_pixel: &Point2<f64>,
    direction_pixel: &Point2<f64>,
    surface: &S,
    truth: &dyn StageTruth,
) -> Result<StartSelection, StartError> {
    let frame = surface.base_from_local();
    if let Some(t) = truth.start()
        && let Some(selection) = start_from_points(
            &t.start_in_base,
            &t.normal_in_base,
            &t.ahead_in_base,
            &frame,
        )
    {
        return Ok(selection);
    }
    let on_fit = select_start_in_camera(view, start_pixel, direction_pixel, surface)?;
    if !truth.stages().contains(IdealStage::Surface) {
        return Ok(on_fit);
    }
    let ahead_on_fit = {
        let flat = settled_pixel(view, direction_pixel, surface)?;
        surface.base_from_local() * lift_pixel(view.params(), &flat, surface)?
    };
    let relift = |point: &Point3<f64>| {
        line_of_sight(view, point).and_then(|line| truth.surface_hit(point, &line))
    };
    match (relift(&on_fit.start_in_base), relift(&ahead_on_fit)) {
        (Some((start, normal)), Some((ahead, _))) => {
            Ok(start_from_points(&start, &normal, &ahead, &frame).unwrap_or(on_fit))
        }
        _ => Ok(on_fit),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maneuver::FitChoice;
    use crate::maneuver::fit::fit_surface;

    #[test]
    fn a_start_beyond_the_spots_hull_is_refused_and_one_inside_kept() {
        // A 7 x 7 grid, 10 mm apart, on a dome: the hull is the square of side 60 mm.
        let spots: Vec<Point3<f64>> = (-3..=3)
            .flat_map(|i| (-3..=3).map(move |j| (10.0 * i as f64, 10.0 * j as f64)))
            .map(|(x, y)| Point3::new(x, y, 300.0 - (x * x + y * y) / 400.0))
            .collect();
        let fit = fit_surface(&spots, &FitChoice::Spline).unwrap().surface;
        let at = |x: f64, y: f64| {
            let jet = fit.jet(x, y).unwrap();
            StartSelection {
                start_in_base: fit.base_from_local() * Point3::new(x, y, jet.z_mm),
                start_in_local: Point2::new(x, y),
                direction_in_base: Vector3::x_axis(),
                heading_in_local_rad: 0.0,
                normal_in_base: Vector3::z_axis(),
            }
        };
        let pixel = Point2::new(320.0, 240.0);
        // The local frame is centred on the spots, x along base x.
        assert_eq!(check_start_on_spots(&at(25.0, 0.0), &pixel, &fit), Ok(()));
        match check_start_on_spots(&at(33.0, 0.0), &pixel, &fit) {
            Err(StartError::BeyondSpots {
                distance_mm, spots, ..
            }) => {
                assert!((distance_mm - 3.0).abs() < 0.1, "{distance_mm}");
                assert_eq!(spots, 49);
            }
            other => panic!("{other:?}"),
        }
    }
}
