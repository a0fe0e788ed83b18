//! Surface walkers: the narrowest interface the mapping strategies (`crate::plan`) need from a
//! surface, so that one implementation of `naive`, `paper` (eq 7, 8, 9) and `balanced` runs on
//! any surface that can trace geodesics.
//!
//! A walker has points on the surface and states (a point with a unit tangent heading). It
//! traces the geodesic from a state for a length (end state, optional dense samples), turns a
//! heading about the unit normal (counter-clockwise seen from outside, DESIGN section 5), and
//! measures points, normals and tangents in its local frame, placed in the base frame by
//! `base_from_local`. It also traces curves of constant geodesic curvature (CAD arcs,
//! [`SurfaceWalker::trace_curve`]): a chart integrates them, any other walker steps along them
//! in chords. Shooting ([`super::shoot_between`]) is written once over this trait.
//!
//! Implementations: [`ChartWalker`], a [`SurfaceModel`] z = f(x, y) whose geodesics are
//! integrated (eq 4 by arc length, `super::integrate`); the twin's exact polyhedral tracer on
//! triangle meshes (in `sim::truth`, for the ideal path on mesh workpieces; the planner never
//! sees it).

use std::fmt::Debug;

use nalgebra::{Isometry3, Point2, Point3, Unit, Vector2, Vector3};

use super::equations::{
    rotate_about_normal, state_from_direction, tangent_from_jet, tangent_in_local,
};
use super::{GeodesicError, GeodesicState, Integrator, Trace, trace, trace_curve};
use crate::surface::SurfaceModel;

/// A state's position, unit normal and unit tangent, local frame
/// ([`SurfaceWalker::frame_in_local`]).
pub type StateFrame = (Point3<f64>, Unit<Vector3<f64>>, Vector3<f64>);

/// A surface the strategies can walk on. Every position, normal and tangent is in the
/// walker's local frame: `point_in_base = base_from_local * point_in_local`.
pub trait SurfaceWalker {
    /// A point of the surface.
    type Point: Copy + Debug;
    /// A point of the surface and a unit tangent heading.
    type State: Copy + Debug;

    /// The local frame, placed in the base frame.
    fn base_from_local(&self) -> Isometry3<f64>;

    /// The surface point that stands for `point_in_local` (a chart: the point above its local
    /// (x, y); a mesh: the closest point of the mesh). Errors surface at the first query of a
    /// point outside the walker's support.
    fn onto_surface(&self, point_in_local: &Point3<f64>) -> Result<Self::Point, GeodesicError>;

    /// The point of a state.
    fn point_of(&self, state: &Self::State) -> Self::Point;

    /// A point's position, local frame.
    fn position_in_local(&self, point: &Self::Point) -> Result<Point3<f64>, GeodesicError>;

    /// The unit surface normal at a point (outside), local frame.
    fn normal_in_local(&self, point: &Self::Point) -> Result<Unit<Vector3<f64>>, GeodesicError>;

    /// The unit 3D tangent of a state's heading, local frame.
    fn tangent_in_local(&self, state: &Self::State) -> Result<Vector3<f64>, GeodesicError>;

    /// A state's position, unit normal and unit tangent, local frame: what a dense path point
    /// needs (one surface query where the walker can).
    fn frame_in_local(&self, state: &Self::State) -> Result<StateFrame, GeodesicError> {
        let point = self.point_of(state);
        Ok((
            self.position_in_local(&point)?,
            self.normal_in_local(&point)?,
            self.tangent_in_local(state)?,
        ))
    }

    /// The state at `point` heading along `direction_in_local` projected onto the tangent plane.
    fn state_from_direction(
        &self,
        point: &Self::Point,
        direction_in_local: &Vector3<f64>,
    ) -> Result<Self::State, GeodesicError>;

    /// The state's heading turned by `angle_rad` about the unit normal, counter-clockwise seen
    /// from outside.
    fn rotate_about_normal(
        &self,
        state: &Self::State,
        angle_rad: f64,
    ) -> Result<Self::State, GeodesicError>;

    /// The geodesic from `start` for `length_mm`: its end state and, with `sample_spacing_mm`,
    /// samples at most that far apart (start and end included).
    fn trace(
        &self,
        start: &Self::State,
        length_mm: f64,
        sample_spacing_mm: Option<f64>,
    ) -> Result<Trace<Self::State>, GeodesicError>;

    /// The curve of constant geodesic curvature `curvature_per_mm` (positive: turning
    /// counter-clockwise seen from outside; 0: [`Self::trace`]) from `start` for `length_mm`,
    /// as [`Self::trace`] gives it.
    ///
    /// The default steps along the curve in chords: each step of arc length h (at most the
    /// sample spacing, [`CHORD_STEP_MM`] and [`CHORD_STEP_RAD`] of turn) turns the heading by
    /// k h / 2, follows the geodesic chord of length 2 sin(k h / 2) / k and turns by k h / 2
    /// again: exact where the surface is developable along the step (a mesh's faces unfolded),
    /// the error of order k h^2 times the surface's curvature elsewhere.
    fn trace_curve(
        &self,
        start: &Self::State,
        length_mm: f64,
        curvature_per_mm: f64,
        sample_spacing_mm: Option<f64>,
    ) -> Result<Trace<Self::State>, GeodesicError> {
        if curvature_per_mm == 0.0 {
            return self.trace(start, length_mm, sample_spacing_mm);
        }
        trace_in_chords(self, start, length_mm, curvature_per_mm, sample_spacing_mm)
    }

    /// Where `state` lies relative to `target` in two coordinates of the surface about the
    /// target (a chart: local x, y; a mesh: the target face's plane), mm, and the rate of those
    /// coordinates per mm travelled along the state's heading. Shooting and `balanced` drive
    /// the first to zero.
    fn offset(&self, target: &Self::Point, state: &Self::State) -> (Vector2<f64>, Vector2<f64>);

    /// The closure a walker can promise when its geodesics are not smooth in their start (a
    /// polyhedral surface bends them at vertices, leaving gaps between neighbouring geodesics),
    /// mm: shooting and `balanced` accept a result within it when their own tolerance cannot be
    /// reached. 0 for a smooth surface model.
    fn resolution_mm(&self) -> f64 {
        0.0
    }
}

/// Longest arc length of one chord of [`SurfaceWalker::trace_curve`]'s default, mm.
pub const CHORD_STEP_MM: f64 = 0.5;

/// Largest turn along one chord of [`SurfaceWalker::trace_curve`]'s default, radians.
pub const CHORD_STEP_RAD: f64 = 0.02;

fn trace_in_chords<W: SurfaceWalker + ?Sized>(
    walker: &W,
    start: &W::State,
    length_mm: f64,
    curvature_per_mm: f64,
    sample_spacing_mm: Option<f64>,
) -> Result<Trace<W::State>, GeodesicError> {
    if !(length_mm.is_finite() && length_mm >= 0.0) {
        return Err(GeodesicError::InvalidLength { length_mm });
    }
    if !curvature_per_mm.is_finite() {
        return Err(GeodesicError::InvalidSetting {
            name: "curvature_per_mm".into(),
            value: curvature_per_mm,
            accepted: "a finite geodesic curvature".into(),
        });
    }
    if let Some(spacing) = sample_spacing_mm
        && !(spacing.is_finite() && spacing > 0.0)
    {
        return Err(GeodesicError::InvalidSetting {
            name: "sample_spacing_mm".into(),
            value: spacing,
            accepted: "a finite spacing > 0 mm".into(),
        });
    }
    let longest = sample_spacing_mm
        .unwrap_or(f64::INFINITY)
        .min(CHORD_STEP_MM)
        .min(CHORD_STEP_RAD / curvature_per_mm.abs());
    let steps = (length_mm / longest).ceil().max(1.0) as usize;
    let h = length_mm / steps as f64;
    let half_turn = curvature_per_mm * h / 2.0;
    let chord_mm = 2.0 * half_turn.sin() / curvature_per_mm;
    let mut samples = Vec::new();
    if sample_spacing_mm.is_some() {
        samples.push(super::GeodesicSample {
            s_mm: 0.0,
            state: *start,
        });
    }
    let mut state = *start;
    let mut evaluations = 0;
    for step in 1..=steps {
        let along = walker.rotate_about_normal(&state, half_turn)?;
        let chord = walker.trace(&along, chord_mm, None)?;
        evaluations += chord.evaluations;
        state = walker.rotate_about_normal(&chord.end, half_turn)?;
        if sample_spacing_mm.is_some() {
            samples.push(super::GeodesicSample {
                s_mm: h * step as f64,
                state,
            });
        }
    }
    Ok(Trace {
        end: state,
        samples,
        evaluations,
    })
}

/// A surface model z = f(x, y) as a walker: geodesics integrated with `integrator`.
#[derive(Debug, Clone, Copy)]
pub struct ChartWalker<'a, S: ?Sized> {
    pub surface: &'a S,
    pub integrator: Integrator,
}

impl<'a, S: SurfaceModel + ?Sized> ChartWalker<'a, S> {
    /// The walker of `surface`, tracing with `integrator`.
    pub fn new(surface: &'a S, integrator: Integrator) -> Self {
        ChartWalker {
            surface,
            integrator,
        }
    }
}

impl<S: SurfaceModel + ?Sized> SurfaceWalker for ChartWalker<'_, S> {
    /// Local (x, y) of the model.
    type Point = Point2<f64>;
    type State = GeodesicState;

    fn base_from_local(&self) -> Isometry3<f64> {
        self.surface.base_from_local()
    }

    fn onto_surface(&self, point_in_local: &Point3<f64>) -> Result<Point2<f64>, GeodesicError> {
        Ok(Point2::new(point_in_local.x, point_in_local.y))
    }

    fn point_of(&self, state: &GeodesicState) -> Point2<f64> {
        Point2::new(state.x_mm, state.y_mm)
    }

    fn position_in_local(&self, point: &Point2<f64>) -> Result<Point3<f64>, GeodesicError> {
        Ok(self.surface.point_in_local(point.x, point.y)?)
    }

    fn normal_in_local(&self, point: &Point2<f64>) -> Result<Unit<Vector3<f64>>, GeodesicError> {
        Ok(self.surface.jet(point.x, point.y)?.normal_in_local())
    }

    fn tangent_in_local(&self, state: &GeodesicState) -> Result<Vector3<f64>, GeodesicError> {
        tangent_in_local(self.surface, state)
    }

    fn frame_in_local(&self, state: &GeodesicState) -> Result<StateFrame, GeodesicError> {
        let jet = self.surface.jet(state.x_mm, state.y_mm)?;
        Ok((
            Point3::new(state.x_mm, state.y_mm, jet.z_mm),
            jet.normal_in_local(),
            tangent_from_jet(&jet, state.dx_ds, state.dy_ds),
        ))
    }

    fn state_from_direction(
        &self,
        point: &Point2<f64>,
        direction_in_local: &Vector3<f64>,
    ) -> Result<GeodesicState, GeodesicError> {
        state_from_direction(self.surface, point.x, point.y, direction_in_local)
    }

    fn rotate_about_normal(
        &self,
        state: &GeodesicState,
        angle_rad: f64,
    ) -> Result<GeodesicState, GeodesicError> {
        rotate_about_normal(self.surface, state, angle_rad)
    }

    fn trace(
        &self,
        start: &GeodesicState,
        length_mm: f64,
        sample_spacing_mm: Option<f64>,
    ) -> Result<Trace, GeodesicError> {
        trace(
            self.surface,
            *start,
            length_mm,
            &self.integrator,
            sample_spacing_mm,
        )
    }

    fn trace_curve(
        &self,
        start: &GeodesicState,
        length_mm: f64,
        curvature_per_mm: f64,
        sample_spacing_mm: Option<f64>,
    ) -> Result<Trace, GeodesicError> {
        trace_curve(
            self.surface,
            *start,
            length_mm,
            curvature_per_mm,
            &self.integrator,
            sample_spacing_mm,
        )
    }

    fn offset(&self, target: &Point2<f64>, state: &GeodesicState) -> (Vector2<f64>, Vector2<f64>) {
        (
            Vector2::new(state.x_mm - target.x, state.y_mm - target.y),
            Vector2::new(state.dx_ds, state.dy_ds),
        )
    }
}
