//! Start selection (paper Fig. 6): the scene's start and direction pixels of camera 0 lifted
//! onto the fitted surface ([`crate::vision::select_start`]). With a flattened view the pixels
//! are flattened at the depth of the point they lift to, and lifted again, until they settle.

use nalgebra::Point2;

use crate::surface::SurfaceModel;
use crate::vision::{StartError, StartSelection, lift_pixel, select_start};

use super::calibrate::CameraView;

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
