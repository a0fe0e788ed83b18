//! Measuring a mapped polygon: vertices in both frames, side lengths, the turns at all n
//! corners (DESIGN section 8), the closure gap and the dense points.
//!
//! The turn at a corner is the signed angle about the unit normal there from the incoming
//! side's end direction to the outgoing side's start direction (counter-clockwise seen from
//! outside positive). At the closing corner the incoming direction is the last side's end
//! direction, carried to the start and projected onto its tangent plane: exact for a closed
//! polygon, and the natural reading for the naive path, which ends a closure gap away.

use nalgebra::{Point3, Unit};

use super::chain::TracedSide;
use super::{MappedPath, PaperVertices, PathPoint, PathVertex, PlanError, Strategy};
use crate::cad::{CadPath, normalize_turn_rad};
use crate::geodesic::{GeodesicError, GeodesicState, signed_turn_rad, tangent_in_local};
use crate::surface::SurfaceModel;

fn measure_error(source: GeodesicError, segment: usize) -> PlanError {
    PlanError::Segment {
        stage: "measuring",
        segment,
        source,
    }
}

/// The vertex of a state, in both frames.
pub(crate) fn vertex(
    surface: &(impl SurfaceModel + ?Sized),
    x_mm: f64,
    y_mm: f64,
) -> Result<PathVertex, crate::surface::SurfaceError> {
    let in_local = surface.point_in_local(x_mm, y_mm)?;
    Ok(PathVertex {
        in_local,
        in_base: surface.base_from_local() * in_local,
    })
}

/// The turn at the closing corner and the heading error at the start, radians.
pub(crate) fn closing_turn_rad(
    surface: &(impl SurfaceModel + ?Sized),
    reference: &GeodesicState,
    first_start: &GeodesicState,
    last_end: &GeodesicState,
) -> Result<(f64, f64), GeodesicError> {
    let normal = surface
        .jet(reference.x_mm, reference.y_mm)?
        .normal_in_local()
        .into_inner();
    let first = tangent_in_local(surface, first_start)?;
    let incoming = tangent_in_local(surface, last_end)?;
    let reference_tangent = tangent_in_local(surface, reference)?;
    Ok((
        signed_turn_rad(&incoming, &first, &normal),
        signed_turn_rad(&reference_tangent, &first, &normal),
    ))
}

/// Assemble the [`MappedPath`] of traced (or shot) sides that carry dense samples.
pub(crate) fn assemble(
    surface: &(impl SurfaceModel + ?Sized),
    strategy: Strategy,
    cad: &CadPath,
    reference: &GeodesicState,
    sides: &[TracedSide],
    paper: Option<PaperVertices>,
) -> Result<MappedPath, PlanError> {
    let n = sides.len();
    let base_from_local = surface.base_from_local();
    let mut vertices = Vec::with_capacity(n + 1);
    let mut turns_rad = Vec::with_capacity(n);
    let mut points = Vec::new();
    let first = sides.first().map(|side| side.start).unwrap_or(*reference);
    vertices.push(vertex(surface, first.x_mm, first.y_mm).map_err(|e| measure_error(e.into(), 1))?);
    for (index, side) in sides.iter().enumerate() {
        let to_error = |e| measure_error(e, index + 1);
        vertices
            .push(vertex(surface, side.end.x_mm, side.end.y_mm).map_err(|e| to_error(e.into()))?);
        if let Some(next) = sides.get(index + 1) {
            let normal = surface
                .jet(next.start.x_mm, next.start.y_mm)
                .map_err(|e| to_error(e.into()))?
                .normal_in_local()
                .into_inner();
            let incoming = tangent_in_local(surface, &side.end).map_err(to_error)?;
            let outgoing = tangent_in_local(surface, &next.start).map_err(to_error)?;
            turns_rad.push(signed_turn_rad(&incoming, &outgoing, &normal));
        }
        for sample in &side.samples {
            let state = &sample.state;
            let jet = surface
                .jet(state.x_mm, state.y_mm)
                .map_err(|e| to_error(e.into()))?;
            let in_local = Point3::new(state.x_mm, state.y_mm, jet.z_mm);
            let tangent = tangent_in_local(surface, state).map_err(to_error)?;
            points.push(PathPoint {
                side: index,
                s_mm: sample.s_mm,
                in_local,
                in_base: base_from_local * in_local,
                tangent_in_base: Unit::new_normalize(base_from_local.rotation * tangent),
                normal_in_base: base_from_local.rotation * jet.normal_in_local(),
            });
        }
    }
    let mut start_heading_error_rad = 0.0;
    if let (Some(first_side), Some(last_side)) = (sides.first(), sides.last()) {
        let (closing, heading) =
            closing_turn_rad(surface, reference, &first_side.start, &last_side.end)
                .map_err(|e| measure_error(e, n))?;
        turns_rad.push(closing);
        start_heading_error_rad = normalize_turn_rad(heading - cad.segments[0].turn_rad);
    }
    let closure_gap_mm = (vertices[n].in_local - vertices[0].in_local).norm();
    Ok(MappedPath {
        strategy,
        cad: cad.clone(),
        vertices,
        side_lengths_mm: sides.iter().map(|side| side.length_mm).collect(),
        turns_rad,
        cad_turns_rad: cad.corner_turns_rad(),
        start_heading_error_rad,
        closure_gap_mm,
        points,
        paper,
    })
}
