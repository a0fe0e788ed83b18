//! Measuring a mapped polygon: vertices in both frames, side lengths, the turns at all n
//! corners (DESIGN section 8), the closure gap and the dense points.
//!
//! The turn at a corner is the signed angle about the unit normal there from the incoming
//! side's end direction to the outgoing side's start direction (counter-clockwise seen from
//! outside positive). At the closing corner the incoming direction is the last side's end
//! direction, carried to the start and projected onto its tangent plane: exact for a closed
//! polygon, and the natural reading for the naive path, which ends a closure gap away.

use nalgebra::Unit;

use super::chain::TracedSide;
use super::{MappedPath, PaperVertices, PathPoint, PathVertex, PlanError, Strategy};
use crate::cad::{CadPath, normalize_turn_rad};
use crate::geodesic::{GeodesicError, SurfaceWalker, signed_turn_rad};

fn measure_error(source: GeodesicError, segment: usize) -> PlanError {
    PlanError::Segment {
        stage: "measuring",
        segment,
        source,
    }
}

/// The vertex of a surface point, in both frames.
pub(crate) fn vertex<W: SurfaceWalker + ?Sized>(
    walker: &W,
    point: &W::Point,
) -> Result<PathVertex, GeodesicError> {
    let in_local = walker.position_in_local(point)?;
    Ok(PathVertex {
        in_local,
        in_base: walker.base_from_local() * in_local,
    })
}

/// The turn at the closing corner and the heading error at the start, radians.
pub(crate) fn closing_turn_rad<W: SurfaceWalker + ?Sized>(
    walker: &W,
    reference: &W::State,
    first_start: &W::State,
    last_end: &W::State,
) -> Result<(f64, f64), GeodesicError> {
    let normal = walker
        .normal_in_local(&walker.point_of(reference))?
        .into_inner();
    let first = walker.tangent_in_local(first_start)?;
    let incoming = walker.tangent_in_local(last_end)?;
    let reference_tangent = walker.tangent_in_local(reference)?;
    Ok((
        signed_turn_rad(&incoming, &first, &normal),
        signed_turn_rad(&reference_tangent, &first, &normal),
    ))
}

/// Assemble the [`MappedPath`] of traced (or shot) sides that carry dense samples.
pub(crate) fn assemble<W: SurfaceWalker + ?Sized>(
    walker: &W,
    strategy: Strategy,
    cad: &CadPath,
    reference: &W::State,
    sides: &[TracedSide<W::State>],
    paper: Option<PaperVertices>,
) -> Result<MappedPath, PlanError> {
    let n = sides.len();
    let base_from_local = walker.base_from_local();
    let mut vertices = Vec::with_capacity(n + 1);
    let mut turns_rad = Vec::with_capacity(n);
    let mut points = Vec::new();
    let first = sides.first().map(|side| side.start).unwrap_or(*reference);
    vertices.push(vertex(walker, &walker.point_of(&first)).map_err(|e| measure_error(e, 1))?);
    for (index, side) in sides.iter().enumerate() {
        let to_error = |e| measure_error(e, index + 1);
        vertices.push(vertex(walker, &walker.point_of(&side.end)).map_err(to_error)?);
        if let Some(next) = sides.get(index + 1) {
            let normal = walker
                .normal_in_local(&walker.point_of(&next.start))
                .map_err(to_error)?
                .into_inner();
            let incoming = walker.tangent_in_local(&side.end).map_err(to_error)?;
            let outgoing = walker.tangent_in_local(&next.start).map_err(to_error)?;
            turns_rad.push(signed_turn_rad(&incoming, &outgoing, &normal));
        }
        for sample in &side.samples {
            let (in_local, normal, tangent) =
                walker.frame_in_local(&sample.state).map_err(to_error)?;
            points.push(PathPoint {
                side: index,
                s_mm: sample.s_mm,
                in_local,
                in_base: base_from_local * in_local,
                tangent_in_base: Unit::new_normalize(base_from_local.rotation * tangent),
                normal_in_base: base_from_local.rotation * normal,
            });
        }
    }
    let mut start_heading_error_rad = 0.0;
    if let (Some(first_side), Some(last_side)) = (sides.first(), sides.last()) {
        let (closing, heading) =
            closing_turn_rad(walker, reference, &first_side.start, &last_side.end)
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
        side_curvatures_per_mm: sides.iter().map(|side| side.curvature_per_mm).collect(),
        turns_rad,
        cad_turns_rad: cad.corner_turns_rad(),
        start_heading_error_rad,
        closure_gap_mm,
        points,
        paper,
    })
}
