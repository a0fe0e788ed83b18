//! The exact polyhedral tracer ([`super::mesh_geodesic`]) as a [`SurfaceWalker`], so that the
//! planner's own `naive`, `paper` (eq 7, 8, 9, shooting included) and `balanced` run on the
//! true mesh of a workpiece: the twin's ideal path on mesh scenes.
//!
//! - A state is a point on a face, the unit direction it arrived along (in that face's plane)
//!   and the turn still to apply: a turn is applied when the next trace leaves, by the tracer's
//!   rule (a rotation about the face normal; at a mesh vertex, the straightest rule with
//!   normalised angles), so a CAD path walked through the walker is exactly
//!   [`MeshSurface::walk_cad`]. Its tangent is the arriving direction turned about the face
//!   normal (at a vertex, where the straightest rule decides, that is the tangent in the face the
//!   state lies on).
//! - "Onto the surface" is the closest point of the mesh; the normal is the face normal.
//! - Offsets (shooting and `balanced` drive them to zero) are taken in the plane of the target's
//!   face: the 3D offset along two orthonormal in-plane axes.
//! - Resolution: neighbouring geodesics separate where one passes a vertex on the other side
//!   (by the vertex's angle defect: about 1e-4 rad on a sphere of radius 120 mm with 1.5 mm
//!   edges), so a target behind a vertex may be reachable only within micrometres. Shooting and
//!   `balanced` accept a result within [`DEFAULT_RESOLUTION_MM`] when they cannot do better.
//!   A path that runs exactly along an edge into a vertex sits on such a jump at its very start
//!   (measured: a 0.04 mm gap that `balanced` cannot close from the pole of the 200k-triangle
//!   sphere of `benches/truth.rs`, heading along the edge there); the strategies then fail with
//!   their non-convergence errors. Starts measured on a real part never line up so exactly.

use nalgebra::{Isometry3, Point3, Unit, Vector2, Vector3};

use super::mesh_geodesic::{MeshGeodesicError, MeshPoint, MeshSurface, MeshTrace};
use crate::geodesic::{GeodesicError, GeodesicSample, SurfaceWalker, Trace};

/// The closure a mesh walker promises by default, mm (module doc; ten times below the 0.1 mm
/// closure the strategies must reach on meshes). A leg of length L passing a vertex of angle
/// defect d on the other side moves by about d L; with d about (edge / R)^2 that is 1.7e-3 mm
/// for 1.5 mm edges, R 200 mm and a 30 mm leg (an ellipsoid cap of 16,640
/// triangles stalled at 3.7e-3 mm under a 1e-3 mm promise).
pub const DEFAULT_RESOLUTION_MM: f64 = 1e-2;

/// A state on the mesh (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshState {
    pub face: u32,
    /// In the face's plane, mesh frame.
    pub point: Point3<f64>,
    /// Unit direction the state arrived along, in the face's plane.
    pub arriving: Unit<Vector3<f64>>,
    /// Turn applied when the next trace leaves, radians (counter-clockwise seen from outside).
    pub turn_rad: f64,
}

/// A mesh (in its own frame) placed in the base frame, walked by the exact polyhedral tracer.
#[derive(Debug, Clone, Copy)]
pub struct MeshWalker<'a> {
    surface: &'a MeshSurface,
    base_from_mesh: Isometry3<f64>,
    resolution_mm: f64,
}

impl<'a> MeshWalker<'a> {
    /// The walker of `surface`, placed by `base_from_mesh`, with [`DEFAULT_RESOLUTION_MM`].
    pub fn new(surface: &'a MeshSurface, base_from_mesh: Isometry3<f64>) -> Self {
        MeshWalker {
            surface,
            base_from_mesh,
            resolution_mm: DEFAULT_RESOLUTION_MM,
        }
    }

    /// The same walker promising `resolution_mm` instead (a finite value >= 0; others are
    /// ignored).
    pub fn with_resolution_mm(mut self, resolution_mm: f64) -> Self {
        if resolution_mm.is_finite() && resolution_mm >= 0.0 {
            self.resolution_mm = resolution_mm;
        }
        self
    }

    /// The mesh walked on.
    pub fn surface(&self) -> &MeshSurface {
        self.surface
    }

    /// Where the mesh lies in the base frame.
    pub fn base_from_mesh(&self) -> Isometry3<f64> {
        self.base_from_mesh
    }

    /// The state a mesh trace ends in (no turn pending).
    fn end_state(trace: &MeshTrace) -> MeshState {
        MeshState {
            face: trace.end.face,
            point: trace.end.point,
            arriving: trace.end_dir,
            turn_rad: 0.0,
        }
    }
}

fn walker_error(error: MeshGeodesicError) -> GeodesicError {
    GeodesicError::Walker {
        message: format!("mesh geodesic: {error}"),
    }
}

/// The state `s_mm` along a trace: on the straight piece that holds it.
fn state_along(trace: &MeshTrace, s_mm: f64) -> MeshState {
    let mut travelled = 0.0;
    let last = trace.faces.len().saturating_sub(1);
    for (i, (face, dir)) in trace.faces.iter().zip(&trace.dirs).enumerate() {
        let piece = (trace.points[i + 1] - trace.points[i]).norm();
        if s_mm <= travelled + piece || i == last {
            let along = (s_mm - travelled).clamp(0.0, piece);
            return MeshState {
                face: *face,
                point: trace.points[i] + dir.into_inner() * along,
                arriving: *dir,
                turn_rad: 0.0,
            };
        }
        travelled += piece;
    }
    MeshState {
        face: trace.start.face,
        point: trace.start.point,
        arriving: trace.start_dir,
        turn_rad: 0.0,
    }
}

impl SurfaceWalker for MeshWalker<'_> {
    type Point = MeshPoint;
    type State = MeshState;

    fn base_from_local(&self) -> Isometry3<f64> {
        self.base_from_mesh
    }

    fn onto_surface(&self, point_in_local: &Point3<f64>) -> Result<MeshPoint, GeodesicError> {
        Ok(self.surface.project(point_in_local))
    }

    fn point_of(&self, state: &MeshState) -> MeshPoint {
        MeshPoint {
            face: state.face,
            point: state.point,
        }
    }

    fn position_in_local(&self, point: &MeshPoint) -> Result<Point3<f64>, GeodesicError> {
        Ok(point.point)
    }

    fn normal_in_local(&self, point: &MeshPoint) -> Result<Unit<Vector3<f64>>, GeodesicError> {
        self.surface.face_normal(point.face).map_err(walker_error)
    }

    fn tangent_in_local(&self, state: &MeshState) -> Result<Vector3<f64>, GeodesicError> {
        let n = self.surface.face_normal(state.face).map_err(walker_error)?;
        let d = state.arriving.into_inner();
        Ok(d * state.turn_rad.cos() + n.cross(&d) * state.turn_rad.sin())
    }

    fn state_from_direction(
        &self,
        point: &MeshPoint,
        direction_in_local: &Vector3<f64>,
    ) -> Result<MeshState, GeodesicError> {
        let arriving = self
            .surface
            .tangent_direction(point.face, direction_in_local)
            .map_err(walker_error)?;
        Ok(MeshState {
            face: point.face,
            point: self
                .surface
                .onto_face_plane(point.face, &point.point)
                .map_err(walker_error)?,
            arriving,
            turn_rad: 0.0,
        })
    }

    fn rotate_about_normal(
        &self,
        state: &MeshState,
        angle_rad: f64,
    ) -> Result<MeshState, GeodesicError> {
        Ok(MeshState {
            turn_rad: state.turn_rad + angle_rad,
            ..*state
        })
    }

    fn trace(
        &self,
        start: &MeshState,
        length_mm: f64,
        sample_spacing_mm: Option<f64>,
    ) -> Result<Trace<MeshState>, GeodesicError> {
        if let Some(spacing) = sample_spacing_mm
            && !(spacing.is_finite() && spacing > 0.0)
        {
            return Err(GeodesicError::InvalidSetting {
                name: "sample_spacing_mm".into(),
                value: spacing,
                accepted: "a finite spacing > 0 mm".into(),
            });
        }
        let traced = self
            .surface
            .trace_turned(
                &self.point_of(start),
                &start.arriving.into_inner(),
                start.turn_rad,
                length_mm,
            )
            .map_err(walker_error)?;
        let end = Self::end_state(&traced);
        let samples = match sample_spacing_mm {
            None => Vec::new(),
            Some(spacing) => {
                let count = (length_mm / spacing).ceil().max(1.0) as usize;
                (0..=count)
                    .map(|k| {
                        let s_mm = length_mm * k as f64 / count as f64;
                        let state = if k == count {
                            end
                        } else {
                            state_along(&traced, s_mm)
                        };
                        GeodesicSample { s_mm, state }
                    })
                    .collect()
            }
        };
        Ok(Trace {
            end,
            samples,
            evaluations: traced.faces.len(),
        })
    }

    fn offset(&self, target: &MeshPoint, state: &MeshState) -> (Vector2<f64>, Vector2<f64>) {
        let (e1, e2) = match (
            self.surface.face_corners(target.face),
            self.surface.face_normal(target.face),
        ) {
            (Ok(c), Ok(n)) => {
                let e1 = (c[1] - c[0]).normalize();
                (e1, n.cross(&e1))
            }
            _ => (Vector3::x(), Vector3::y()),
        };
        let d = state.point - target.point;
        let tangent = self
            .tangent_in_local(state)
            .unwrap_or_else(|_| state.arriving.into_inner());
        (
            Vector2::new(d.dot(&e1), d.dot(&e2)),
            Vector2::new(tangent.dot(&e1), tangent.dot(&e2)),
        )
    }

    fn resolution_mm(&self) -> f64 {
        self.resolution_mm
    }
}
