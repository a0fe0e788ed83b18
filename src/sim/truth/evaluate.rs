//! The twin's evaluation of an executed maneuver (DESIGN section 8): the
//! tool path the *true* arm executed, against the *true* surface.
//!
//! The executed path: the simulated (rapier) arm's true tool samples during the trace
//! ([`executed_path_from_samples`], from [`crate::sim::SimTruth::tool_samples`]), or, as a
//! reference, the true arm's FK of the commanded path waypoints
//! ([`executed_path_from_waypoints`]). Every figure below is computed from it.
//!
//! - closure gap: distance between the tool point where the path starts and where it ends;
//! - side-length error per segment: executed geodesic length (the polyline of the tool points'
//!   feet on the true surface, chords of at least 0.5 mm) minus r_i;
//! - turn error per vertex: executed turn (incoming and outgoing chords of the feet, projected
//!   onto the true tangent plane, signed about the true normal) minus the CAD turn, at
//!   vertices 1 .. n-1 and the closing corner (`CadPath::corner_turns_rad`);
//! - orientation error: angle between the tool axis and the true inward normal (maximum);
//! - height error: tool height above the true surface minus z_i (maximum of the magnitude);
//! - trace error: the same strategy run on the exact surface ([`super::exact_surface`]; on a
//!   mesh workpiece the smooth surface through the true mesh's vertices,
//!   [`super::smooth_mesh`], or, where no face faces the start's normal, the mesh itself walked
//!   by [`super::mesh_walker`]) from the executed
//!   start and initial heading (the ideal path); the largest distance between the executed feet
//!   and the ideal path, both ways (the paper's "+-0.5 mm"). The executed initial heading is
//!   the one the whole executed path has: the heading of its first 3 mm, turned to fit every
//!   sample in the least-squares sense (`trace_heading_fit_deg` says by how much; see
//!   `best_fit_heading_offset_rad`);
//! - start error: the executed start against the point the start pixel's true camera ray hits
//!   on the true surface (placement, kept apart from shape);
//! - placement error and heading error ([`super::placement`]): the executed path against the
//!   intended one, the same strategy on the exact surface from the true lift of the clicked
//!   start in the true lift of the clicked direction (no heading refit): what a user measures
//!   on the part.

use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};

use crate::cad::{CadPath, normalize_turn_rad};
use crate::geodesic::ChartWalker;
use crate::maneuver::{ManeuverReport, ManeuverSettings, PlannedMotion, WaypointRole};
use crate::plan::{MappedPath, PlanError, PlanSettings, Strategy, map_path_on_in_base};
use crate::robot::{ArmGeometry, Tool};
use crate::scene::{Scene, WorkpieceShape};
use crate::sim::TrueToolSample;
use crate::sim::render::PinholeCamera;
use crate::sim::world::{BodyKind, SurfacePoint, World, WorldError};
use crate::surface::{SurfaceError, SurfaceModel};

use super::exact_surface::exact_surface_in_base;
use super::mesh_geodesic::{MeshGeodesicError, MeshSurface};
use super::mesh_walker::MeshWalker;
use super::placement::{Placement, placement};
use super::smooth_mesh::SmoothMesh;

/// Arc length along the first side over which the executed initial heading is first
/// estimated, mm (then refined over the whole path: [`best_fit_heading_offset_rad`]).
const HEADING_BASE_MM: f64 = 3.0;

/// How far the whole-path heading fit searches either side of the first 3 mm's heading, rad.
const HEADING_SEARCH_RAD: f64 = 0.035;

/// The fit stops when the heading bracket is narrower than this, rad (2e-5 degrees).
const HEADING_TOLERANCE_RAD: f64 = 3.5e-7;

/// The executed path's initial heading, as the whole path has it: the turn (about the start's
/// normal, from the heading of the first [`HEADING_BASE_MM`]) of the ideal path from the
/// executed start that lies nearest the executed feet in the least-squares sense (golden
/// section search on the RMS distance, within +-[`HEADING_SEARCH_RAD`]). The first 3 mm of a
/// servoing arm's samples wobble by hundredths of a millimetre, which turns their heading by a
/// few tenths of a degree and the far side of a 60 mm path by several hundredths of a
/// millimetre (the GL and Vulkan frames' 0.01 mm apart executions gave trace errors
/// 0.04 mm apart); a heading fitted to every sample does not.
fn best_fit_heading_offset_rad(
    feet: &[Point3<f64>],
    ideal_at: &dyn Fn(f64) -> Result<MappedPath, EvaluationError>,
) -> Result<f64, EvaluationError> {
    let rms = |offset_rad: f64| -> Result<f64, EvaluationError> {
        let ideal = ideal_at(offset_rad)?;
        let points: Vec<Point3<f64>> = ideal.points.iter().map(|p| p.in_base).collect();
        Ok(rms_to_mm(feet, &points))
    };
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut low, mut high) = (-HEADING_SEARCH_RAD, HEADING_SEARCH_RAD);
    let mut a = high - ratio * (high - low);
    let mut b = low + ratio * (high - low);
    let (mut fa, mut fb) = (rms(a)?, rms(b)?);
    while high - low > HEADING_TOLERANCE_RAD {
        if fa <= fb {
            high = b;
            b = a;
            fb = fa;
            a = high - ratio * (high - low);
            fa = rms(a)?;
        } else {
            low = a;
            a = b;
            fa = fb;
            b = low + ratio * (high - low);
            fb = rms(b)?;
        }
    }
    Ok(0.5 * (low + high))
}

/// Arc length either side of a vertex over which the executed turn is measured, mm.
const TURN_BASE_MM: f64 = 2.0;

/// The tool path the true arm executed: one true `base_from_tcp` per path sample, with its
/// side (from 0).
#[derive(Debug, Clone, PartialEq)]
pub struct ExecutedPath {
    pub base_from_tcp: Vec<Isometry3<f64>>,
    pub side: Vec<usize>,
}

/// The executed path from the planned path waypoints through the true arm's forward
/// kinematics: what the arm would do if it reached every waypoint exactly and moved straight
/// between them. [`executed_path_from_samples`] gives what the simulated arm actually did.
pub fn executed_path_from_waypoints(
    true_arm: &ArmGeometry,
    tool: &Tool,
    motion: &PlannedMotion,
) -> ExecutedPath {
    let mut out = ExecutedPath {
        base_from_tcp: Vec::new(),
        side: Vec::new(),
    };
    for (waypoint, role) in motion.trajectory.waypoints.iter().zip(&motion.roles) {
        if let WaypointRole::Path { side } = role {
            out.base_from_tcp
                .push(true_arm.base_from_tcp(&waypoint.joints_rad, tool));
            out.side.push(*side);
        }
    }
    out
}

/// The executed path from the twin's true tool samples of the execution of `motion` (what the
/// rapier arm did, 500 Hz), each on the trajectory segment the controller was executing
/// ([`TrueToolSample::segment`]: segment k ends at waypoint k): the last sample of the move
/// into the start (the arm settled there, FINE), then every sample of the moves between path
/// waypoints up to the end's settling, each tagged with its waypoint's side. Empty when
/// `motion` has no path or no sample reached it.
pub fn executed_path_from_samples(
    samples: &[TrueToolSample],
    motion: &PlannedMotion,
) -> ExecutedPath {
    let mut out = ExecutedPath {
        base_from_tcp: Vec::new(),
        side: Vec::new(),
    };
    let path = motion.path_indices();
    let (Some(&first), Some(&last)) = (path.first(), path.last()) else {
        return out;
    };
    let side_of = |k: usize| match motion.roles.get(k) {
        Some(WaypointRole::Path { side }) => Some(*side),
        _ => None,
    };
    let mut at_start: Option<Isometry3<f64>> = None;
    for sample in samples {
        let k = sample.segment;
        if k == first {
            at_start = Some(sample.base_from_tcp);
        } else if k > first
            && k <= last
            && let Some(side) = side_of(k)
        {
            if let Some(start) = at_start.take() {
                out.base_from_tcp.push(start);
                out.side.push(side_of(first).unwrap_or(0));
            }
            out.base_from_tcp.push(sample.base_from_tcp);
            out.side.push(side);
        }
    }
    out
}

/// What can go wrong in the evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvaluationError {
    /// The executed path has fewer than two samples, or a side has none. Execute a path first.
    #[error(
        "evaluation: the executed path has {samples} samples over {sides} sides, at least 2 per side are needed for {segments} segments"
    )]
    TooFewSamples {
        samples: usize,
        sides: usize,
        segments: usize,
    },
    /// The twin's world could not be built from the scene.
    #[error("evaluation: {0}")]
    World(#[from] WorldError),
    /// The exact surface could not be built.
    #[error("evaluation: exact surface: {0}")]
    Surface(#[from] SurfaceError),
    /// The true mesh of a mesh workpiece cannot be walked (not a manifold, ...): repair the
    /// mesh file.
    #[error("evaluation: true mesh: {0}")]
    Mesh(#[from] MeshGeodesicError),
    /// The ideal path could not be mapped on the exact surface.
    #[error("evaluation: ideal path ({strategy}): {source}")]
    Ideal {
        strategy: Strategy,
        source: PlanError,
    },
}

/// The figures of DESIGN section 8.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub closure_gap_mm: f64,
    /// Executed geodesic length minus r_i, per segment.
    pub side_errors_mm: Vec<f64>,
    /// Executed turn minus CAD turn, per corner (vertices 1 .. n-1, then the closing corner).
    pub turn_errors_deg: Vec<f64>,
    pub max_orientation_error_deg: f64,
    /// Largest |tool height above the true surface - z_i|.
    pub max_height_error_mm: f64,
    /// Largest distance between the executed and the ideal path (`None` without an exact
    /// surface).
    pub trace_error_mm: Option<f64>,
    /// How far the ideal path's heading was turned from the heading of the executed path's
    /// first 3 mm to fit the whole executed path, degrees (`None` without an exact surface).
    pub trace_heading_fit_deg: Option<f64>,
    /// Executed start against the start pixel's true ray on the true surface.
    pub start_error_mm: Option<f64>,
    /// Largest distance between the executed path and the intended one (from the true lift of
    /// the clicked start and direction, no heading refit), both ways, mm (`None` without an
    /// exact surface or where a click's true ray misses the workpiece).
    pub placement_error_mm: Option<f64>,
    /// RMS distance of the executed feet from the intended path, mm.
    pub placement_rms_mm: Option<f64>,
    /// The executed outline's rotation about its start against the intended one, degrees,
    /// counter-clockwise seen from outside the surface: the executed heading (the trace error's
    /// fitted one) against the true lift of the clicked direction.
    pub heading_error_deg: Option<f64>,
    /// The ideal path, base frame (`None` without an exact surface).
    pub ideal: Option<MappedPath>,
    /// The intended path, base frame (`None` where placement error is).
    pub intended: Option<MappedPath>,
    /// The feet of the executed tool points on the true surface, base frame.
    pub executed_feet_in_base: Vec<Point3<f64>>,
}

/// The true surface, asked in the base frame.
struct TrueSurface<'a> {
    world: &'a World,
    world_from_base: Isometry3<f64>,
}

impl TrueSurface<'_> {
    fn project(&self, point_in_base: &Point3<f64>) -> SurfacePoint {
        let in_world = self
            .world
            .workpiece_surface_point(&(self.world_from_base * point_in_base));
        let base_from_world = self.world_from_base.inverse();
        SurfacePoint {
            foot: base_from_world * in_world.foot,
            normal: base_from_world * in_world.normal,
            height_mm: in_world.height_mm,
        }
    }
}

/// A unit vector projected onto the plane normal to `normal`.
fn tangent(v: &Vector3<f64>, normal: &Vector3<f64>) -> Option<Unit<Vector3<f64>>> {
    Unit::try_new(v - normal * normal.dot(v), 1e-12)
}

/// Index of the sample `base_mm` of foot polyline length away from `from`, stepping `step`
/// (+1 or -1) inside `range`.
fn sample_at_length(
    feet: &[Point3<f64>],
    from: usize,
    forward: bool,
    range: std::ops::RangeInclusive<usize>,
    base_mm: f64,
) -> usize {
    let mut length = 0.0;
    let mut index = from;
    loop {
        let next = if forward {
            index + 1
        } else {
            match index.checked_sub(1) {
                Some(n) => n,
                None => return index,
            }
        };
        if !range.contains(&next) {
            return index;
        }
        length += (feet[next] - feet[index]).norm();
        index = next;
        if length >= base_mm {
            return index;
        }
    }
}

/// Chord length of the side-length polyline, mm: consecutive points closer than this are
/// merged, so that a densely sampled path's micrometre servo jitter (500 Hz samples, 0.02 to
/// 0.1 mm apart) does not add to its length. The chords' own shortfall on a 120 mm sphere is
/// about L^3 / (24 R^2) per chord: 4e-7 mm.
const LENGTH_CHORD_MM: f64 = 0.5;

/// Length of the polyline through `points` with chords of at least [`LENGTH_CHORD_MM`] (the
/// last point always ends it), mm.
fn arc_length_mm(points: &[Point3<f64>]) -> f64 {
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return 0.0;
    };
    let mut length = 0.0;
    let mut kept = first;
    for point in points {
        let chord = (point - kept).norm();
        if chord >= LENGTH_CHORD_MM {
            length += chord;
            kept = point;
        }
    }
    length + (last - kept).norm()
}

/// Distances from points to one polyline, each the least over its segments (as if every segment were
/// measured): a segment whose bounding ball lies farther than the best so far is skipped, and
/// the search starts at the segment nearest the previous point (`hint`), as points along a
/// path come one after another.
struct PolylineDistance<'a> {
    line: &'a [Point3<f64>],
    /// Each segment's midpoint and half length.
    balls: Vec<(Point3<f64>, f64)>,
}

impl<'a> PolylineDistance<'a> {
    fn new(line: &'a [Point3<f64>]) -> Self {
        let balls = line
            .windows(2)
            .map(|w| (nalgebra::center(&w[0], &w[1]), 0.5 * (w[1] - w[0]).norm()))
            .collect();
        Self { line, balls }
    }

    /// The distance of segment `k` from `point`, squared.
    fn squared(&self, point: &Point3<f64>, k: usize) -> f64 {
        let (a, b) = (self.line[k], self.line[k + 1]);
        let d = b - a;
        let t = if d.norm_squared() > 0.0 {
            ((point - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (point - (a + d * t)).norm_squared()
    }

    /// The distance from `point` to the polyline; `hint` is the segment to try first, and
    /// becomes the nearest.
    fn to(&self, point: &Point3<f64>, hint: &mut usize) -> f64 {
        if self.balls.is_empty() {
            return self
                .line
                .first()
                .map_or(f64::INFINITY, |only| (point - only).norm());
        }
        let first = (*hint).min(self.balls.len() - 1);
        let mut best = self.squared(point, first);
        let mut nearest = first;
        // Skipped only when beyond the best by far more than rounding: the least is the one
        // every segment's measure gives (the square root is monotone).
        let margin = |best: f64| best.sqrt() * (1.0 + 1e-9) + 1e-9;
        let mut best_mm = margin(best);
        for (k, (centre, half_length)) in self.balls.iter().enumerate() {
            if k == first {
                continue;
            }
            let reach = best_mm + half_length;
            if (point - centre).norm_squared() > reach * reach {
                continue;
            }
            let squared = self.squared(point, k);
            // As `f64::min`, a NaN gives way to any number.
            if squared < best || best.is_nan() {
                best = squared;
                best_mm = margin(best);
                nearest = k;
            }
        }
        *hint = nearest;
        best.sqrt()
    }
}

/// The true surface the ideal path is mapped on.
#[derive(Clone, Copy)]
pub enum ExactSurface<'a> {
    /// An analytic workpiece's exact surface model, base frame.
    Model(&'a dyn SurfaceModel),
    /// A mesh workpiece's true mesh, placed in the base frame.
    Mesh(&'a MeshWalker<'a>),
}

/// The inputs of [`evaluate`] that are not the executed path.
pub struct EvaluationInputs<'a> {
    pub world: &'a World,
    pub world_from_base: Isometry3<f64>,
    /// The exact surface in the base frame (`None`: no trace error).
    pub exact: Option<ExactSurface<'a>>,
    pub cad: &'a CadPath,
    pub strategy: Strategy,
    pub plan: &'a PlanSettings,
    /// The start pixel's true viewing ray in camera 0, world frame.
    pub start_ray_in_world: Option<(Point3<f64>, Unit<Vector3<f64>>)>,
    /// The direction pixel's true viewing ray in camera 0, world frame (`None`: no placement
    /// error).
    pub direction_ray_in_world: Option<(Point3<f64>, Unit<Vector3<f64>>)>,
}

/// Evaluate an executed path against the truth.
pub fn evaluate(
    inputs: &EvaluationInputs<'_>,
    executed: &ExecutedPath,
) -> Result<Evaluation, EvaluationError> {
    let n = inputs.cad.len();
    let samples = executed.base_from_tcp.len();
    let ranges = side_ranges(executed, n, samples)?;
    let truth = TrueSurface {
        world: inputs.world,
        world_from_base: inputs.world_from_base,
    };
    let tool_points: Vec<Point3<f64>> = executed
        .base_from_tcp
        .iter()
        .map(|pose| Point3::from(pose.translation.vector))
        .collect();
    let projected: Vec<SurfacePoint> = tool_points.iter().map(|p| truth.project(p)).collect();
    let feet: Vec<Point3<f64>> = projected.iter().map(|s| s.foot).collect();

    let closure_gap_mm = (tool_points[samples - 1] - tool_points[0]).norm();
    let side_errors_mm = ranges
        .iter()
        .zip(&inputs.cad.segments)
        .map(|(&(first, last), segment)| arc_length_mm(&feet[first..=last]) - segment.length_mm)
        .collect();

    let (max_orientation_error_deg, max_height_error_mm) =
        orientation_and_height_errors(inputs, executed, &projected);
    let turn_errors_deg = turn_errors_deg(inputs, &ranges, &feet, &projected);
    let start_error_mm = start_error_mm(inputs, &feet);
    // A mesh's ideal paths run on the smooth surface through its vertices, in the frame of
    // the executed start ([`SmoothMesh`]); the mesh itself where no face faces that way.
    let smooth = match inputs.exact {
        Some(ExactSurface::Mesh(walker)) => SmoothMesh::new(
            walker.surface(),
            &walker.base_from_mesh(),
            &feet[0],
            &projected[0].normal,
        )
        .ok(),
        _ => None,
    };
    let exact = match (&smooth, inputs.exact) {
        (Some(smooth), Some(ExactSurface::Mesh(_))) => Some(ExactSurface::Model(smooth)),
        (_, exact) => exact,
    };
    let (trace, placed) = match exact {
        None => (None, None),
        Some(exact) => {
            let trace = trace_error(inputs, exact, ranges[0], &feet, &projected)?;
            let placed = placement(inputs, exact, &feet, &trace)?;
            (Some(trace), placed)
        }
    };
    let placed = placed.unwrap_or(Placement::NONE);

    Ok(Evaluation {
        closure_gap_mm,
        side_errors_mm,
        turn_errors_deg,
        max_orientation_error_deg,
        max_height_error_mm,
        trace_error_mm: trace.as_ref().map(|t| t.error_mm),
        trace_heading_fit_deg: trace.as_ref().map(|t| t.heading_fit_deg),
        start_error_mm,
        placement_error_mm: placed.max_mm,
        placement_rms_mm: placed.rms_mm,
        heading_error_deg: placed.heading_error_deg,
        ideal: trace.map(|t| t.ideal),
        intended: placed.intended,
        executed_feet_in_base: feet,
    })
}

/// Each side's first and last sample, each side from the corner where the previous one ended;
/// too few samples, or a side without two, is refused.
fn side_ranges(
    executed: &ExecutedPath,
    n: usize,
    samples: usize,
) -> Result<Vec<(usize, usize)>, EvaluationError> {
    let sides_seen = executed.side.iter().max().map_or(0, |s| s + 1);
    let side_ranges: Vec<Option<(usize, usize)>> = (0..n)
        .map(|side| {
            let first = executed.side.iter().position(|s| *s == side)?;
            let last = executed.side.iter().rposition(|s| *s == side)?;
            (last > first).then_some((first, last))
        })
        .collect();
    if samples < 2 || side_ranges.iter().any(Option::is_none) {
        return Err(EvaluationError::TooFewSamples {
            samples,
            sides: sides_seen,
            segments: n,
        });
    }
    // A side starts at the corner where the previous one ended (a corner sample whose pose
    // repeats is sent once, tagged with the earlier side).
    Ok(side_ranges
        .into_iter()
        .flatten()
        .enumerate()
        .map(|(side, (first, last))| (if side > 0 { first - 1 } else { first }, last))
        .collect())
}

/// The largest angle between the tool axis and the true inward normal, degrees, and the
/// largest |tool height above the true surface - z_i|, mm.
fn orientation_and_height_errors(
    inputs: &EvaluationInputs<'_>,
    executed: &ExecutedPath,
    projected: &[SurfacePoint],
) -> (f64, f64) {
    let mut max_orientation_error_deg: f64 = 0.0;
    let mut max_height_error_mm: f64 = 0.0;
    for ((pose, surface), side) in executed
        .base_from_tcp
        .iter()
        .zip(projected)
        .zip(&executed.side)
    {
        let axis = pose.rotation * Vector3::z();
        let angle = axis.angle(&-surface.normal.into_inner());
        max_orientation_error_deg = max_orientation_error_deg.max(angle.to_degrees());
        let height = inputs.cad.segments.get(*side).map_or(0.0, |s| s.height_mm);
        max_height_error_mm = max_height_error_mm.max((surface.height_mm - height).abs());
    }
    (max_orientation_error_deg, max_height_error_mm)
}

/// Executed turn minus CAD turn at each corner, degrees: vertices 1 .. n-1 (end of side i,
/// start of side i + 1), then the closing corner (end of the last side, start of the first).
fn turn_errors_deg(
    inputs: &EvaluationInputs<'_>,
    ranges: &[(usize, usize)],
    feet: &[Point3<f64>],
    projected: &[SurfacePoint],
) -> Vec<f64> {
    let n = inputs.cad.len();
    let cad_turns = inputs.cad.corner_turns_rad();
    let mut turn_errors_deg = Vec::with_capacity(n);
    for corner in 0..n {
        let (incoming, outgoing) = (ranges[corner], ranges[(corner + 1) % n]);
        let vertex = incoming.1;
        let before = sample_at_length(feet, vertex, false, incoming.0..=incoming.1, TURN_BASE_MM);
        let after = sample_at_length(
            feet,
            outgoing.0,
            true,
            outgoing.0..=outgoing.1,
            TURN_BASE_MM,
        );
        let normal = projected[vertex].normal.into_inner();
        let a = tangent(&(feet[vertex] - feet[before]), &normal);
        let b = tangent(&(feet[after] - feet[outgoing.0]), &normal);
        let mut turn = match (a, b) {
            (Some(a), Some(b)) => a.cross(&b).dot(&normal).atan2(a.dot(&b)),
            _ => f64::NAN,
        };
        // Along an arc a chord leaves the tangent by half the heading it sweeps: the chords
        // either side of the corner turn by that much more than the tangents at it.
        let (k_in, k_out) = (
            inputs.cad.segments[corner].curvature_per_mm(),
            inputs.cad.segments[(corner + 1) % n].curvature_per_mm(),
        );
        if k_in != 0.0 || k_out != 0.0 {
            turn -= (k_in * (feet[vertex] - feet[before]).norm()
                + k_out * (feet[after] - feet[outgoing.0]).norm())
                / 2.0;
        }
        let cad = cad_turns.get(corner).copied().unwrap_or(0.0);
        turn_errors_deg.push(normalize_turn_rad(turn - cad).to_degrees());
    }
    turn_errors_deg
}

/// The executed start against the point the start pixel's true ray hits on the true surface
/// (`None` without a ray, or where it misses the workpiece).
fn start_error_mm(inputs: &EvaluationInputs<'_>, feet: &[Point3<f64>]) -> Option<f64> {
    inputs.start_ray_in_world.and_then(|(origin, direction)| {
        let hit = inputs.world.cast_ray(&origin, &direction, 1e5)?;
        (hit.body == BodyKind::Workpiece).then(|| {
            let hit_in_base = inputs.world_from_base.inverse() * hit.point_in_world;
            (feet[0] - hit_in_base).norm()
        })
    })
}

/// The trace error's figures and the executed heading it fitted.
pub(super) struct TraceFit {
    /// Largest distance between the executed feet and the ideal path, both ways, mm.
    pub error_mm: f64,
    /// The heading refit from the first 3 mm's heading, degrees.
    pub heading_fit_deg: f64,
    /// The ideal path from the executed start with the fitted heading, base frame.
    pub ideal: MappedPath,
    /// The fitted reference direction (before theta_1) at the executed start, base frame.
    pub reference_in_base: Unit<Vector3<f64>>,
    /// The true outward normal at the executed start, base frame.
    pub normal_in_base: Unit<Vector3<f64>>,
}

/// The same strategy mapped on the exact surface from `start` in the reference direction
/// `reference` (base frame).
pub(super) fn map_on_exact(
    inputs: &EvaluationInputs<'_>,
    exact: ExactSurface<'_>,
    start: &Point3<f64>,
    reference: &Vector3<f64>,
) -> Result<MappedPath, EvaluationError> {
    let (cad, strategy, plan) = (inputs.cad, inputs.strategy, inputs.plan);
    match exact {
        ExactSurface::Model(model) => map_path_on_in_base(
            &ChartWalker::new(model, plan.integrator),
            start,
            reference,
            cad,
            strategy,
            plan,
        ),
        ExactSurface::Mesh(mesh) => {
            map_path_on_in_base(mesh, start, reference, cad, strategy, plan)
        }
    }
    .map_err(|source| EvaluationError::Ideal { strategy, source })
}

/// The largest distance between `feet` and the polyline through `points`, both ways, mm.
pub(super) fn two_way_max_mm(feet: &[Point3<f64>], points: &[Point3<f64>]) -> f64 {
    let (to_points, to_feet) = (PolylineDistance::new(points), PolylineDistance::new(feet));
    let mut hint = 0;
    let forward = feet
        .iter()
        .map(|f| to_points.to(f, &mut hint))
        .fold(0.0, f64::max);
    let mut hint = 0;
    let backward = points
        .iter()
        .map(|p| to_feet.to(p, &mut hint))
        .fold(0.0, f64::max);
    forward.max(backward)
}

/// The RMS distance of `feet` from the polyline through `points`, mm.
pub(super) fn rms_to_mm(feet: &[Point3<f64>], points: &[Point3<f64>]) -> f64 {
    let line = PolylineDistance::new(points);
    let mut hint = 0;
    let sum: f64 = feet.iter().map(|f| line.to(f, &mut hint).powi(2)).sum();
    (sum / feet.len().max(1) as f64).sqrt()
}

/// The trace error on the exact surface: the same strategy run from the executed start, its
/// heading fitted to the whole executed path (`first_side`: the first side's samples); the
/// largest distance between the executed feet and the ideal path, both ways.
fn trace_error(
    inputs: &EvaluationInputs<'_>,
    exact: ExactSurface<'_>,
    first_side: (usize, usize),
    feet: &[Point3<f64>],
    projected: &[SurfacePoint],
) -> Result<TraceFit, EvaluationError> {
    let start = feet[0];
    let normal = projected[0].normal;
    let ahead = sample_at_length(feet, 0, true, first_side.0..=first_side.1, HEADING_BASE_MM);
    let mut heading =
        tangent(&(feet[ahead] - start), &normal).map_or(Vector3::x(), |h| h.into_inner());
    // On an arc the chord of the first 3 mm leaves the start tangent by half its sweep.
    let k_1 = inputs
        .cad
        .segments
        .first()
        .map_or(0.0, |s| s.curvature_per_mm());
    if k_1 != 0.0 {
        let half_sweep = k_1 * (feet[ahead] - start).norm() / 2.0;
        heading = UnitQuaternion::from_axis_angle(&normal, -half_sweep) * heading;
    }
    let theta_1 = inputs.cad.segments.first().map_or(0.0, |s| s.turn_rad);
    // The reference direction turned by `offset_rad` about the normal from the heading of
    // the first 3 mm.
    let reference_at =
        |offset_rad: f64| UnitQuaternion::from_axis_angle(&normal, -theta_1 + offset_rad) * heading;
    let ideal_at = |offset_rad: f64| map_on_exact(inputs, exact, &start, &reference_at(offset_rad));
    let offset_rad = best_fit_heading_offset_rad(feet, &ideal_at)?;
    let ideal = ideal_at(offset_rad)?;
    let ideal_points: Vec<Point3<f64>> = ideal.points.iter().map(|p| p.in_base).collect();
    Ok(TraceFit {
        error_mm: two_way_max_mm(feet, &ideal_points),
        heading_fit_deg: offset_rad.to_degrees(),
        ideal,
        reference_in_base: Unit::new_normalize(reference_at(offset_rad)),
        normal_in_base: normal,
    })
}

/// A mesh workpiece's true mesh, ready to walk, and where it lies in the base frame (`None`
/// for an analytic workpiece).
pub fn true_mesh_in_base(
    scene: &Scene,
    world: &World,
) -> Result<Option<(MeshSurface, Isometry3<f64>)>, MeshGeodesicError> {
    Ok(match scene.workpiece.shape {
        WorkpieceShape::Mesh { ref file } => Some((
            MeshSurface::new(
                &world.workpiece.mesh_in_workpiece,
                &file.display().to_string(),
            )?,
            scene.robot.world_from_base.inverse() * scene.workpiece.world_from_workpiece,
        )),
        _ => None,
    })
}

/// Evaluate a maneuver run on the twin of `scene`: builds the world, the exact surface and the
/// start pixel's true ray from the scene (ground truth the planner never saw).
pub fn evaluate_on_twin(
    scene: &Scene,
    settings: &ManeuverSettings,
    report: &ManeuverReport,
    executed: &ExecutedPath,
) -> Result<Evaluation, EvaluationError> {
    let world = World::from_scene(scene)?;
    let exact = exact_surface_in_base(scene)?;
    let true_mesh = true_mesh_in_base(scene, &world)?;
    let mesh_walker = true_mesh
        .as_ref()
        .map(|(mesh, base_from_mesh)| MeshWalker::new(mesh, *base_from_mesh));
    let start_ray_in_world = scene.cameras.first().map(|spec| {
        let camera = PinholeCamera::from(spec);
        // The pixel the planner was given (the job's, or the operator's click in the console).
        camera.ray_through(&settings.start_pixel)
    });
    let direction_ray_in_world = scene
        .cameras
        .first()
        .map(|spec| PinholeCamera::from(spec).ray_through(&settings.direction_pixel));
    evaluate(
        &EvaluationInputs {
            world: &world,
            world_from_base: scene.robot.world_from_base,
            exact: match (exact.as_deref(), &mesh_walker) {
                (Some(model), _) => Some(ExactSurface::Model(model)),
                (None, Some(walker)) => Some(ExactSurface::Mesh(walker)),
                (None, None) => None,
            },
            cad: &settings.cad,
            strategy: report.strategy,
            plan: &settings.plan,
            start_ray_in_world,
            direction_ray_in_world,
        },
        executed,
    )
}

/// The true arm of the scene's twin (the job's nominal arm with the scene's seeded errors, each
/// scaled by `error_scale`: 2 doubles them).
pub fn true_arm(scene: &Scene, error_scale: f64) -> ArmGeometry {
    scene.job.arm.geometry.perturbed(
        scene.robot.error_seed,
        scene.robot.link_error_mm * error_scale,
        scene.robot.zero_offset_rad.to_degrees() * error_scale,
    )
}

#[cfg(test)]
mod executed_path_tests {
    use super::*;
    use crate::cell::{JointTrajectory, JointWaypoint};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn side_length_ignores_micrometre_jitter_of_dense_samples() {
        // A 30 mm arc of a 120 mm circle at 0.02 mm spacing, each point moved up to 5 um
        // sideways at random: the raw polyline is long by far more than the chords are.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (radius, length) = (120.0, 30.0);
        let points: Vec<Point3<f64>> = (0..=1500)
            .map(|i| {
                let angle = length / radius * f64::from(i) / 1500.0;
                let r = radius + rng.random_range(-0.005..0.005);
                Point3::new(r * angle.cos(), r * angle.sin(), 0.0)
            })
            .collect();
        let raw: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let chords = arc_length_mm(&points);
        println!("raw {raw:.4} mm, chords {chords:.4} mm, arc {length} mm");
        assert!(raw - length > 0.1, "{raw}");
        assert!((chords - length).abs() < 0.01, "{chords}");
        assert_eq!(arc_length_mm(&points[..1]), 0.0);
    }

    fn sample(segment: usize, x_mm: f64) -> TrueToolSample {
        TrueToolSample {
            time_s: 0.0,
            joints_rad: [0.0; 6],
            commanded_rad: [0.0; 6],
            base_from_tcp: Isometry3::translation(x_mm, 0.0, 0.0),
            process_on: false,
            segment,
        }
    }

    #[test]
    fn the_trace_runs_from_the_settled_start_to_the_settled_end() {
        // Waypoints: free 0, start 1, path 2 (side 0), 3 (side 1), retreat 4. The tool's x
        // (mm) is the sample's index.
        let at = |j1: f64| [j1, 0.0, 0.0, 0.0, 0.0, 0.0];
        let waypoint = |j1: f64, process: bool| JointWaypoint {
            joints_rad: at(j1),
            duration_s: 1.0,
            process,
        };
        let motion = PlannedMotion {
            trajectory: JointTrajectory {
                waypoints: vec![
                    waypoint(1.0, false),
                    waypoint(2.0, false),
                    waypoint(3.0, true),
                    waypoint(4.0, true),
                    waypoint(5.0, false),
                ],
            },
            base_from_tcp: vec![Isometry3::identity(); 5],
            roles: vec![
                WaypointRole::Free,
                WaypointRole::Path { side: 0 },
                WaypointRole::Path { side: 0 },
                WaypointRole::Path { side: 1 },
                WaypointRole::Retreat,
            ],
        };
        let segments = [0, 0, 0, 1, 1, 1, 1, 2, 2, 3, 3, 3, 4, 5];
        let samples: Vec<TrueToolSample> = segments
            .iter()
            .enumerate()
            .map(|(i, &k)| sample(k, i as f64))
            .collect();
        let executed = executed_path_from_samples(&samples, &motion);
        let xs: Vec<f64> = executed
            .base_from_tcp
            .iter()
            .map(|p| p.translation.vector.x)
            .collect();
        // The last sample of the move into the start (6), the moves to 2 and 3 (to 11).
        assert_eq!(xs, vec![6.0, 7.0, 8.0, 9.0, 10.0, 11.0]);
        assert_eq!(executed.side, vec![0, 0, 0, 1, 1, 1]);
        assert!(
            executed_path_from_samples(&[], &motion)
                .base_from_tcp
                .is_empty()
        );
    }
}
