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
//!
//! Arcs: the matching points are the segment ends, as for lines, and an arc's side is shot as
//! a curve of constant geodesic curvature, first guessed from the CAD arc: the forward trace's
//! start direction on the first side (a closed circle starts and ends there), else the chord
//! turned back by half the CAD sweep. An arc of at most [`CURVATURE_FREE_SWEEP_DEG`], and a
//! full circle, keeps its curvature 1/R and its length is solved for, as a line's is (its side
//! error is its length error; a circle closes as the curve of constant geodesic curvature 1/R
//! does, on a sphere the small circle of circumference 2 pi R_s sin(r / R_s); a full circle
//! alone has nothing to blend, and its length closes it: `super::circle`); a longer arc
//! keeps its CAD length and its curvature is solved for
//! (`crate::geodesic::Freedom::Curvature`), because the chord of a fixed-curvature arc is
//! stationary in its length at a half circle (d chord / d L = cos(sweep / 2)): a slot's ends
//! would be out of reach on a curved surface. Its curvature error is then reported
//! (`MappedPath::curvature_errors_per_mm`).

use super::chain::{TracedSide, cad_legs, trace_chain};
use super::measure::{assemble, vertex};
use super::{MappedPath, PaperVertices, PathVertex, PlanError, PlanSettings, Strategy};
use crate::cad::{CadPath, Segment};
use crate::geodesic::{Freedom, GeodesicError, ShotGuess, SurfaceWalker, shoot_curve_between};

/// Arcs sweeping more than this keep their length and have their curvature solved for, degrees
/// (module doc): d chord / d L = cos(60 deg) = 0.5 at this sweep.
pub const CURVATURE_FREE_SWEEP_DEG: f64 = 120.0;

/// The first guess of an arc side's shot (module doc): from the start, the forward side's own
/// start direction (a closed circle's start and end are one point); elsewhere the chord to
/// the next point turned back by half the CAD sweep, as a planar arc's tangent is. The CAD
/// length either way.
fn arc_guess<W: SurfaceWalker + ?Sized>(
    walker: &W,
    forward_side: &TracedSide<W::State>,
    (from, to): (&W::Point, &W::Point),
    from_start: bool,
    segment: &Segment,
) -> Result<ShotGuess, GeodesicError> {
    let chord = walker.position_in_local(to)? - walker.position_in_local(from)?;
    let direction_in_local = if from_start || chord.norm() < 1e-6 {
        walker.tangent_in_local(&forward_side.start)?
    } else {
        let along_chord = walker.state_from_direction(from, &chord)?;
        let turned = walker.rotate_about_normal(&along_chord, -segment.sweep_rad() / 2.0)?;
        walker.tangent_in_local(&turned)?
    };
    Ok(ShotGuess {
        direction_in_local,
        length_mm: segment.length_mm,
    })
}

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
    if super::circle::is_single_circle(cad) {
        // One segment closing on itself: nothing to blend (`super::circle`).
        let mut mapped = super::circle::map(walker, reference, cad, Strategy::Paper, settings)?;
        mapped.paper = Some(PaperVertices {
            forward,
            reverse,
            interpolated,
        });
        return Ok(mapped);
    }

    let mut sides = Vec::with_capacity(n);
    for i in 0..n {
        let shot_error = |source| PlanError::Segment {
            stage: "shooting",
            segment: i + 1,
            source,
        };
        let segment = &cad.segments[i];
        let curvature = segment.curvature_per_mm();
        let guess = if curvature == 0.0 {
            None
        } else {
            let ends = (&interpolated_points[i], &interpolated_points[i + 1]);
            Some(arc_guess(walker, &forward_sides[i], ends, i == 0, segment).map_err(shot_error)?)
        };
        let sweep_deg = segment.sweep_rad().abs().to_degrees();
        let freedom = if sweep_deg <= CURVATURE_FREE_SWEEP_DEG || sweep_deg >= 360.0 - 1e-9 {
            Freedom::Length {
                curvature_per_mm: curvature,
            }
        } else {
            Freedom::Curvature {
                length_mm: segment.length_mm,
                curvature_guess_per_mm: curvature,
            }
        };
        let shot = shoot_curve_between(
            walker,
            &interpolated_points[i],
            &interpolated_points[i + 1],
            freedom,
            guess,
            &settings.shooting,
        )
        .map_err(shot_error)?;
        let dense = walker
            .trace_curve(
                &shot.start,
                shot.length_mm,
                shot.curvature_per_mm,
                Some(settings.point_spacing_mm),
            )
            .map_err(shot_error)?;
        sides.push(TracedSide {
            start: shot.start,
            length_mm: shot.length_mm,
            curvature_per_mm: shot.curvature_per_mm,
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
