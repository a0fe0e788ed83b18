//! Mapping a CAD path onto a surface model: the `naive`, `paper` (eq 7, 8, 9) and `balanced`
//! strategies, and tool poses along the mapped path.
//!
//! Map of the module:
//! - [`map_path`]: one entry point for every [`Strategy`] on a surface model, returning a
//!   [`MappedPath`]; [`map_path_on`]: the same on any [`SurfaceWalker`] (the strategies are
//!   generic over it: a surface model's chart, or the twin's exact mesh tracer);
//! - `chain`: tracing a sequence of (length, turn) legs as geodesics (every strategy uses it);
//! - `naive`: trace the CAD path once (the earlier method; it cannot close on a
//!   non-developable surface);
//! - `paper`: forward and reversed (eq 7) traces, vertices blended with K_i = (i-1)/n
//!   (eq 8, 9) and moved onto the surface, then each side shot as a boundary value problem, the last
//!   one to the start;
//! - `balanced`: the closed geodesic polygon nearest the CAD path in weighted least squares,
//!   closure a hard constraint;
//! - `circle`: a full circle alone, closed by its length (`paper` and `balanced` both);
//! - `measure`: vertices, side lengths, turns at all n corners, closure gap, dense points;
//! - `tool_pose`: `base_from_tcp` poses along the dense points.
//!
//! All geometry is computed in the surface model's local frame and reported in both the local
//! and the base frame. Corners are numbered as in `CadPath::corner_turns_rad`: vertices 1 ..
//! n-1, then the closing corner at the start vertex.

mod balanced;
mod chain;
mod circle;
mod measure;
mod naive;
mod paper;
mod tool_pose;

use std::fmt;
use std::str::FromStr;

use nalgebra::{Isometry3, Point3, Unit, Vector3};

pub use balanced::BalancedSettings;
pub use tool_pose::ToolPose;

use crate::cad::{CadError, CadPath, normalize_turn_rad};
use crate::geodesic::{ChartWalker, GeodesicError, Integrator, ShootingSettings, SurfaceWalker};
use crate::surface::SurfaceModel;

/// How a CAD path is mapped onto the surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Strategy {
    /// Trace once; does not close on non-developable surfaces.
    Naive,
    /// The paper's closure: forward and reverse traces, blended vertices, shooting.
    Paper,
    /// The closed geodesic polygon nearest the CAD path (weighted least squares).
    Balanced,
}

impl Strategy {
    /// Every strategy, in the order above.
    pub const ALL: [Strategy; 3] = [Strategy::Naive, Strategy::Paper, Strategy::Balanced];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Naive => "naive",
            Strategy::Paper => "paper",
            Strategy::Balanced => "balanced",
        }
    }
}

impl fmt::Display for Strategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Strategy {
    type Err = PlanError;
    fn from_str(text: &str) -> Result<Strategy, PlanError> {
        Strategy::ALL
            .into_iter()
            .find(|strategy| strategy.name() == text)
            .ok_or_else(|| PlanError::UnknownStrategy { name: text.into() })
    }
}

/// Settings shared by the strategies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanSettings {
    pub integrator: Integrator,
    pub shooting: ShootingSettings,
    /// Largest arc length between two dense path points, mm (at most 1 mm by default).
    pub point_spacing_mm: f64,
    pub balanced: BalancedSettings,
}

impl Default for PlanSettings {
    fn default() -> Self {
        PlanSettings {
            integrator: Integrator::default(),
            shooting: ShootingSettings::default(),
            point_spacing_mm: 1.0,
            balanced: BalancedSettings::default(),
        }
    }
}

/// What can go wrong while mapping a path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The CAD path is invalid, or does not close in the plane while the strategy must close
    /// it. Fix the path file.
    #[error(transparent)]
    Cad(#[from] CadError),
    /// The start point or reference direction cannot be used (outside the model's support,
    /// direction along the normal). Pick another start or direction.
    #[error("start point ({x_mm:.3}, {y_mm:.3}) mm: {source}")]
    Start {
        x_mm: f64,
        y_mm: f64,
        source: GeodesicError,
    },
    /// A geodesic of one segment failed (it left the model's support, or shooting did not
    /// converge). Keep the path inside the supported region or use a smaller path.
    #[error("{stage}, segment {segment}: {source}")]
    Segment {
        /// Which step of the strategy: "trace", "reverse trace", "shooting", ...
        stage: &'static str,
        /// Segment number, from 1.
        segment: usize,
        source: GeodesicError,
    },
    /// The balanced least squares did not converge. The path may be too large for the surface
    /// (turns would have to change by tens of degrees); try `paper`.
    #[error(
        "balanced: no convergence after {iterations} iterations (closure gap {gap_mm:.3e} mm, last step {step:.3e}); accepted: a gap below {tolerance_mm:.0e} mm"
    )]
    BalancedDidNotConverge {
        iterations: usize,
        gap_mm: f64,
        step: f64,
        tolerance_mm: f64,
    },
    /// A planner setting is out of range. Use the accepted values.
    #[error("invalid plan setting {name} = {value}; accepted: {accepted}")]
    InvalidSetting {
        name: String,
        value: f64,
        accepted: String,
    },
    /// A strategy name that does not exist. Use one of the accepted names.
    #[error("unknown strategy `{name}`; accepted: naive, paper, balanced")]
    UnknownStrategy { name: String },
}

/// A vertex of the mapped polygon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathVertex {
    pub in_local: Point3<f64>,
    pub in_base: Point3<f64>,
}

/// A dense point of the mapped path (on the surface).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Index of the side it belongs to, from 0.
    pub side: usize,
    /// Arc length from the start of its side, mm.
    pub s_mm: f64,
    pub in_local: Point3<f64>,
    pub in_base: Point3<f64>,
    /// Unit direction of travel, base frame.
    pub tangent_in_base: Unit<Vector3<f64>>,
    /// Unit surface normal (outside), base frame.
    pub normal_in_base: Unit<Vector3<f64>>,
}

/// The intermediate vertices of the `paper` strategy (n + 1 each, start first).
#[derive(Debug, Clone, PartialEq)]
pub struct PaperVertices {
    /// The CAD path traced once, forwards.
    pub forward: Vec<PathVertex>,
    /// The reversed path of eq 7, as traced (its vertex n - i matches forward vertex i).
    pub reverse: Vec<PathVertex>,
    /// Eq 8 blends, moved onto the surface: forward vertex i and reversed vertex n - i with
    /// K_i = (i-1)/n (eq 9); the first and the last are the start.
    pub interpolated: Vec<PathVertex>,
}

/// A CAD path mapped onto a surface.
#[derive(Debug, Clone, PartialEq)]
pub struct MappedPath {
    pub strategy: Strategy,
    /// The CAD path that was mapped.
    pub cad: CadPath,
    /// n + 1 vertices: the start first, the end of the last side last.
    pub vertices: Vec<PathVertex>,
    /// Geodesic length of each side, mm (n values).
    pub side_lengths_mm: Vec<f64>,
    /// Geodesic curvature of each side, 1/mm (0 for a geodesic; an arc's as traced).
    pub side_curvatures_per_mm: Vec<f64>,
    /// Turns at the n corners (vertices 1 .. n-1, then the closing corner), radians.
    pub turns_rad: Vec<f64>,
    /// The CAD turns at the same corners (`CadPath::corner_turns_rad`).
    pub cad_turns_rad: Vec<f64>,
    /// Heading of the first side relative to the reference direction, minus theta_1, radians.
    pub start_heading_error_rad: f64,
    /// 3D distance between the end of the last side and the start, mm.
    pub closure_gap_mm: f64,
    /// Dense points along every side, at most `point_spacing_mm` apart (both ends of every
    /// side included, so each corner appears twice with the two directions).
    pub points: Vec<PathPoint>,
    /// Forward, reverse and interpolated vertices (the `paper` strategy only).
    pub paper: Option<PaperVertices>,
}

impl MappedPath {
    /// The same path moved rigidly by `frame` (base-frame points and directions; the local
    /// coordinates stay those of the surface it was mapped on).
    pub fn transformed(&self, frame: &Isometry3<f64>) -> MappedPath {
        let vertex = |v: &PathVertex| PathVertex {
            in_local: v.in_local,
            in_base: frame * v.in_base,
        };
        let vertices = |list: &[PathVertex]| list.iter().map(vertex).collect::<Vec<_>>();
        MappedPath {
            vertices: vertices(&self.vertices),
            points: self
                .points
                .iter()
                .map(|p| PathPoint {
                    in_base: frame * p.in_base,
                    tangent_in_base: frame * p.tangent_in_base,
                    normal_in_base: frame * p.normal_in_base,
                    ..*p
                })
                .collect(),
            paper: self.paper.as_ref().map(|paper| PaperVertices {
                forward: vertices(&paper.forward),
                reverse: vertices(&paper.reverse),
                interpolated: vertices(&paper.interpolated),
            }),
            ..self.clone()
        }
    }

    /// Side length minus CAD length, mm, per side.
    pub fn side_errors_mm(&self) -> Vec<f64> {
        self.side_lengths_mm
            .iter()
            .zip(&self.cad.segments)
            .map(|(length, segment)| length - segment.length_mm)
            .collect()
    }

    /// Side curvature minus CAD curvature (signed 1/R, 0 for lines), 1/mm, per side.
    pub fn curvature_errors_per_mm(&self) -> Vec<f64> {
        self.side_curvatures_per_mm
            .iter()
            .zip(&self.cad.segments)
            .map(|(curvature, segment)| curvature - segment.curvature_per_mm())
            .collect()
    }

    /// Turn minus CAD turn, radians in (-pi, pi], per corner.
    pub fn turn_errors_rad(&self) -> Vec<f64> {
        self.turns_rad
            .iter()
            .zip(&self.cad_turns_rad)
            .map(|(turn, cad)| normalize_turn_rad(turn - cad))
            .collect()
    }

    /// Largest |side error|, mm.
    pub fn max_side_error_mm(&self) -> f64 {
        self.side_errors_mm()
            .iter()
            .fold(0.0, |max, e| max.max(e.abs()))
    }

    /// Largest |turn error| over all n corners, degrees.
    pub fn max_turn_error_deg(&self) -> f64 {
        self.turn_errors_rad()
            .iter()
            .fold(0.0_f64, |max, e| max.max(e.abs()))
            .to_degrees()
    }
}

/// Map `cad` onto `surface` from the local point `start_xy_mm`, with theta_1 measured from
/// `reference_in_local` (a local-frame direction, projected onto the tangent plane).
/// `paper` and `balanced` refuse a path that does not close in the plane.
pub fn map_path(
    surface: &(impl SurfaceModel + ?Sized),
    start_xy_mm: [f64; 2],
    reference_in_local: &Vector3<f64>,
    cad: &CadPath,
    strategy: Strategy,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    map_path_on(
        &ChartWalker::new(surface, settings.integrator),
        &Point3::new(start_xy_mm[0], start_xy_mm[1], 0.0),
        reference_in_local,
        cad,
        strategy,
        settings,
    )
}

/// [`map_path`] with the start point and reference direction given in the base frame (as the
/// start selection lifts them from a camera): the point is expressed in the model's local frame
/// and its local (x, y) used; the direction is rotated into the local frame.
pub fn map_path_in_base(
    surface: &(impl SurfaceModel + ?Sized),
    start_in_base: &Point3<f64>,
    reference_in_base: &Vector3<f64>,
    cad: &CadPath,
    strategy: Strategy,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    let base_from_local = surface.base_from_local();
    let start_in_local = base_from_local.inverse_transform_point(start_in_base);
    let reference_in_local = base_from_local.inverse_transform_vector(reference_in_base);
    map_path(
        surface,
        [start_in_local.x, start_in_local.y],
        &reference_in_local,
        cad,
        strategy,
        settings,
    )
}

/// Map `cad` on any [`SurfaceWalker`] from the surface point that stands for `start_in_local`
/// (the walker's `onto_surface`: on a surface model the point above its local (x, y)), with
/// theta_1 measured from `reference_in_local`. The walker traces with its own integrator
/// (`settings.integrator` is only read by [`map_path`]'s chart walker).
pub fn map_path_on<W: SurfaceWalker + ?Sized>(
    walker: &W,
    start_in_local: &Point3<f64>,
    reference_in_local: &Vector3<f64>,
    cad: &CadPath,
    strategy: Strategy,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    cad.validate("in-memory path")?;
    if !(settings.point_spacing_mm.is_finite() && settings.point_spacing_mm > 0.0) {
        return Err(PlanError::InvalidSetting {
            name: "point_spacing_mm".into(),
            value: settings.point_spacing_mm,
            accepted: "a finite spacing > 0 mm".into(),
        });
    }
    let reference = walker
        .onto_surface(start_in_local)
        .and_then(|start| walker.state_from_direction(&start, reference_in_local))
        .map_err(|source| PlanError::Start {
            x_mm: start_in_local.x,
            y_mm: start_in_local.y,
            source,
        })?;
    match strategy {
        Strategy::Naive => naive::map(walker, &reference, cad, settings),
        Strategy::Paper => paper::map(walker, &reference, cad, settings),
        Strategy::Balanced => balanced::map(walker, &reference, cad, settings),
    }
}

/// [`map_path_on`] with the start point and reference direction in the base frame.
pub fn map_path_on_in_base<W: SurfaceWalker + ?Sized>(
    walker: &W,
    start_in_base: &Point3<f64>,
    reference_in_base: &Vector3<f64>,
    cad: &CadPath,
    strategy: Strategy,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    let base_from_local = walker.base_from_local();
    map_path_on(
        walker,
        &base_from_local.inverse_transform_point(start_in_base),
        &base_from_local.inverse_transform_vector(reference_in_base),
        cad,
        strategy,
        settings,
    )
}
