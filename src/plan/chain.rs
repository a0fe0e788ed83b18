//! Tracing a chain of legs (turn, then a geodesic of a length, or an arc's curve of constant
//! geodesic curvature) from a state: the naive mapping, the forward and reverse traces of
//! `paper`, and every evaluation of `balanced`.

use crate::geodesic::{GeodesicSample, SurfaceWalker};

use super::PlanError;

/// One leg: the heading change before it (radians, counter-clockwise seen from outside), its
/// length and its geodesic curvature (0: a geodesic; an arc's signed 1/R).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Leg {
    pub turn_rad: f64,
    pub length_mm: f64,
    pub curvature_per_mm: f64,
}

/// A traced side of the mapped polygon.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TracedSide<S> {
    /// Start point and unit direction (after the turn).
    pub start: S,
    pub length_mm: f64,
    /// The side's geodesic curvature (0: a geodesic), 1/mm.
    pub curvature_per_mm: f64,
    /// End point and unit direction.
    pub end: S,
    /// Dense samples (empty unless asked for).
    pub samples: Vec<GeodesicSample<S>>,
}

/// Trace `legs` from `arriving` (the state whose direction the first turn is measured from).
/// `first_segment` numbers the first leg in errors (from 1).
pub(crate) fn trace_chain<W: SurfaceWalker + ?Sized>(
    walker: &W,
    arriving: &W::State,
    legs: &[Leg],
    sample_spacing_mm: Option<f64>,
    stage: &'static str,
    first_segment: usize,
) -> Result<Vec<TracedSide<W::State>>, PlanError> {
    let mut sides = Vec::with_capacity(legs.len());
    let mut state = *arriving;
    for (offset, leg) in legs.iter().enumerate() {
        let segment_error = |source| PlanError::Segment {
            stage,
            segment: first_segment + offset,
            source,
        };
        let start = walker
            .rotate_about_normal(&state, leg.turn_rad)
            .map_err(segment_error)?;
        let traced = walker
            .trace_curve(
                &start,
                leg.length_mm,
                leg.curvature_per_mm,
                sample_spacing_mm,
            )
            .map_err(segment_error)?;
        state = traced.end;
        sides.push(TracedSide {
            start,
            length_mm: leg.length_mm,
            curvature_per_mm: leg.curvature_per_mm,
            end: traced.end,
            samples: traced.samples,
        });
    }
    Ok(sides)
}

/// The legs of a CAD path.
pub(crate) fn cad_legs(cad: &crate::cad::CadPath) -> Vec<Leg> {
    cad.segments
        .iter()
        .map(|segment| Leg {
            turn_rad: segment.turn_rad,
            length_mm: segment.length_mm,
            curvature_per_mm: segment.curvature_per_mm(),
        })
        .collect()
}
