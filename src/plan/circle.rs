//! A path of one segment that closes on itself (a full circle): its closure by its length.
//!
//! With one side there is nothing to blend (`paper`) and nothing to balance: the start heading
//! moves the end only by the heading times the end's distance from the start, which vanishes
//! as the curve closes, so the heading is no unknown for closure (a circle of constant
//! geodesic curvature on a sphere or a cylinder closes from any heading). The circle keeps the
//! CAD heading and curvature, and its length is solved by Newton iterations on the end's offset
//! along its own tangent (the rate of the end per mm of length), each iteration moving the end
//! on along the curve (or back along it, reversed with its curvature) by the step rather than
//! tracing the whole circle again. What is left across the tangent is the surface's own: 0 on a
//! sphere, a cylinder or any surface of revolution about the start's normal; it is reported as
//! the closure gap.

use std::f64::consts::PI;

use super::chain::{Leg, trace_chain};
use super::measure::assemble;
use super::{MappedPath, PlanError, PlanSettings, Strategy};
use crate::cad::CadPath;
use crate::geodesic::SurfaceWalker;

/// The length steps stop below this, mm.
const STEP_TOLERANCE_MM: f64 = 1e-12;

/// Newton iterations before giving up (a handful suffice).
const MAX_ITERATIONS: usize = 30;

/// Whether `cad` is one segment sweeping a full circle.
pub(crate) fn is_single_circle(cad: &CadPath) -> bool {
    cad.len() == 1 && cad.segments[0].sweep_rad().abs() >= 2.0 * std::f64::consts::PI - 1e-9
}

/// The closed circle (module doc), mapped as `strategy` reports it.
pub(crate) fn map<W: SurfaceWalker + ?Sized>(
    walker: &W,
    reference: &W::State,
    cad: &CadPath,
    strategy: Strategy,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    let segment = &cad.segments[0];
    let start_point = walker.point_of(reference);
    let curvature = segment.curvature_per_mm();
    let mut leg = Leg {
        turn_rad: segment.turn_rad,
        length_mm: segment.length_mm,
        curvature_per_mm: curvature,
    };
    let closure_error = |source| PlanError::Segment {
        stage: "closure",
        segment: 1,
        source,
    };
    let mut end = trace_chain(walker, reference, &[leg], None, "closure", 1)?[0].end;
    for _ in 0..MAX_ITERATIONS {
        let (offset, rate) = walker.offset(&start_point, &end);
        let step = -offset.dot(&rate) / rate.norm_squared().max(1e-300);
        // Never more than a quarter of the length at once.
        let step = step.clamp(-leg.length_mm / 4.0, leg.length_mm / 4.0);
        end = if step >= 0.0 {
            walker
                .trace_curve(&end, step, curvature, None)
                .map(|on| on.end)
        } else {
            // Back along the curve: the heading reversed, the curvature too.
            walker
                .rotate_about_normal(&end, PI)
                .and_then(|back| walker.trace_curve(&back, -step, -curvature, None))
                .and_then(|back| walker.rotate_about_normal(&back.end, PI))
        }
        .map_err(closure_error)?;
        leg.length_mm += step;
        if step.abs() < STEP_TOLERANCE_MM {
            break;
        }
    }
    let sides = trace_chain(
        walker,
        reference,
        &[leg],
        Some(settings.point_spacing_mm),
        "closure",
        1,
    )?;
    assemble(walker, strategy, cad, reference, &sides, None)
}
