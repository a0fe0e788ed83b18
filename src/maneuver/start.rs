//! Start selection (paper Fig. 6): the scene's start and direction pixels of camera 0 lifted
//! onto the fitted surface ([`crate::vision::select_start`]). With a flattened view the pixels
//! are flattened at the depth of the point they lift to, and lifted again, until they settle.

use nalgebra::{Point2, Point3, Unit, Vector3};

use crate::surface::SurfaceModel;
use crate::vision::{StartError, StartSelection, lift_pixel, select_start};

use super::calibrate::CameraView;
use super::ideal::{IdealStage, StageTruth, start_from_points};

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
