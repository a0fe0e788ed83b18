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
//! direction), i.e. the blend's local (x, y) with z = f(x, y).

use super::chain::{TracedSide, cad_legs, trace_chain};
use super::measure::{assemble, vertex};
use super::{MappedPath, PaperVertices, PathVertex, PlanError, PlanSettings, Strategy};
use crate::cad::CadPath;
use crate::geodesic::{GeodesicState, shoot, trace};
use crate::surface::SurfaceModel;

fn vertices_of(
    surface: &(impl SurfaceModel + ?Sized),
    start: &GeodesicState,
    sides: &[TracedSide],
    stage: &'static str,
) -> Result<Vec<PathVertex>, PlanError> {
    std::iter::once(start)
        .chain(sides.iter().map(|side| &side.end))
        .enumerate()
        .map(|(index, state)| {
            vertex(surface, state.x_mm, state.y_mm).map_err(|source| PlanError::Segment {
                stage,
                segment: index.max(1),
                source: source.into(),
            })
        })
        .collect()
}

pub(crate) fn map(
    surface: &(impl SurfaceModel + ?Sized),
    reference: &GeodesicState,
    cad: &CadPath,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    cad.check_closed()?;
    let n = cad.len();
    let integrator = &settings.integrator;
    let forward_sides = trace_chain(
        surface,
        reference,
        &cad_legs(cad),
        integrator,
        None,
        "forward trace",
        1,
    )?;
    let reverse_sides = trace_chain(
        surface,
        reference,
        &cad_legs(&cad.reversed()),
        integrator,
        None,
        "reverse trace",
        1,
    )?;
    let forward = vertices_of(surface, reference, &forward_sides, "forward trace")?;
    let reverse = vertices_of(surface, reference, &reverse_sides, "reverse trace")?;
    let mut interpolated = Vec::with_capacity(n + 1);
    interpolated.push(forward[0]);
    for j in 1..n {
        let k = (j - 1) as f64 / n as f64;
        let blend = forward[j].in_local + (reverse[n - j].in_local - forward[j].in_local) * k;
        interpolated.push(vertex(surface, blend.x, blend.y).map_err(|source| {
            PlanError::Segment {
                stage: "interpolation",
                segment: j,
                source: source.into(),
            }
        })?);
    }
    interpolated.push(forward[0]);

    let mut sides = Vec::with_capacity(n);
    for i in 0..n {
        let from = interpolated[i].in_local;
        let target = interpolated[i + 1].in_local;
        let shot_error = |source| PlanError::Segment {
            stage: "shooting",
            segment: i + 1,
            source,
        };
        let shot = shoot(
            surface,
            [from.x, from.y],
            [target.x, target.y],
            None,
            integrator,
            &settings.shooting,
        )
        .map_err(shot_error)?;
        let dense = trace(
            surface,
            shot.start,
            shot.length_mm,
            integrator,
            Some(settings.point_spacing_mm),
        )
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
    assemble(
        surface,
        Strategy::Paper,
        cad,
        reference,
        &sides,
        Some(paper),
    )
}
