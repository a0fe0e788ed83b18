//! The paper's closure (section IV, eq 7, 8, 9): trace the CAD path forwards and its reversal
//! (eq 7) backwards from the same start; blend matching vertices,
//! P_j = F_j + K (R_{n-j} - F_j) (eq 8); move each blend onto the surface; then shoot each side
//! as a boundary value problem from the previous point to the next, the last one to the start,
//! so the path closes.
//!
//! Eq 9 as DESIGN section 4 reads it: forward vertex i (i = 1 .. n-1, the end of segment i)
//! is blended with reversed vertex n - i using K_i = (i-1)/n, so P_1 is the forward vertex 1
//! itself and later vertices lean more and more towards the reverse trace. (Vertex 0 and
//! vertex n are the start.)
//!
//! "Moved onto the surface": along the local z axis of the model (its frame's normal
//! direction), i.e. the blend's local (x, y) with z = f(x, y); on another walker, its own
//! `onto_surface` (a mesh: the closest point).

use super::chain::{TracedSide, cad_legs, trace_chain};
use super::measure::{assemble, vertex};
use super::{MappedPath, PaperVertices, PathVertex, PlanError, PlanSettings, Strategy};
use crate::cad::CadPath;
use crate::geodesic::{SurfaceWalker, shoot_between};

fn vertices_of<W: SurfaceWalker + ?Sized>(
    walker: &W,
    start: &W::State,
    sides: &[TracedSide<W::State>],
    stage: &'static str,
) -> Result<Vec<PathVertex>, PlanError> {
    std::iter::once(start)
        .chain(sides.iter().map(|side| &side.end))
        .enumerate()
        .map(|(index, state)| {
            vertex(walker, &walker.point_of(state)).map_err(|source| PlanError::Segment {
                stage,
                segment: index.max(1),
                source,
            })
        })
        .collect()
}

pub(crate) fn map<W: SurfaceWalker + ?Sized>(
    walker: &W,
    reference: &W::State,
    cad: &CadPath,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    cad.check_closed()?;
    let n = cad.len();
    let forward_sides = trace_chain(walker, reference, &cad_legs(cad), None, "forward trace", 1)?;
    let reverse_sides = trace_chain(
        walker,
        reference,
        &cad_legs(&cad.reversed()),
        None,
        "reverse trace",
        1,
    )?;
    let forward = vertices_of(walker, reference, &forward_sides, "forward trace")?;
    let reverse = vertices_of(walker, reference, &reverse_sides, "reverse trace")?;
    let start_point = walker.point_of(reference);
    let mut interpolated = Vec::with_capacity(n + 1);
    let mut interpolated_points = Vec::with_capacity(n + 1);
    interpolated.push(forward[0]);
    interpolated_points.push(start_point);
    for j in 1..n {
        let k = (j - 1) as f64 / n as f64;
        let blend = forward[j].in_local + (reverse[n - j].in_local - forward[j].in_local) * k;
        let interpolation_error = |source| PlanError::Segment {
            stage: "interpolation",
            segment: j,
            source,
        };
        let point = walker.onto_surface(&blend).map_err(interpolation_error)?;
        interpolated.push(vertex(walker, &point).map_err(interpolation_error)?);
        interpolated_points.push(point);
    }
    interpolated.push(forward[0]);
    interpolated_points.push(start_point);

    let mut sides = Vec::with_capacity(n);
    for i in 0..n {
        let shot_error = |source| PlanError::Segment {
            stage: "shooting",
            segment: i + 1,
            source,
        };
        let shot = shoot_between(
            walker,
            &interpolated_points[i],
            &interpolated_points[i + 1],
            None,
            &settings.shooting,
        )
        .map_err(shot_error)?;
        let dense = walker
            .trace(&shot.start, shot.length_mm, Some(settings.point_spacing_mm))
            .map_err(shot_error)?;
        sides.push(TracedSide {
            start: shot.start,
            length_mm: shot.length_mm,
            end: dense.end,
            samples: dense.samples,
        });
    }
    let paper = PaperVertices {
        forward,
        reverse,
        interpolated,
    };
    assemble(walker, Strategy::Paper, cad, reference, &sides, Some(paper))
}
