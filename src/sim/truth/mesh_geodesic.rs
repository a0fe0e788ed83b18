//! Exact polyhedral geodesics on triangle meshes (the twin's ground truth on mesh workpieces),
//! and CAD paths walked on a mesh the way the `naive` strategy walks them on a surface model
//! (DESIGN section 5: a turn rotates the unit tangent about the unit normal).
//!
//! A geodesic on a polyhedral surface is a straight line in each face. Where it crosses an edge
//! the next face is unfolded about the shared edge (a rotation about the edge line, an
//! isometry): the direction keeps its components along the edge and across it, so the path is
//! exactly straight in the unfolded strip and its length is exact. At a vertex "straight" needs
//! a rule: the *straightest geodesic* of Polthier and Schmies ("Straightest geodesics on
//! polyhedral surfaces", 1998) leaves the vertex so that the total angle Theta around the vertex
//! (the sum of its corner angles) is split in half between the two sides. On a flat vertex
//! (Theta = 2 pi) this is the straight continuation. A path that comes within
//! [`VERTEX_SNAP`] (a fraction of the edge length) of a vertex is treated as passing through
//! it.
//!
//! Turns of a CAD path (`walk_cad`): at a point inside a face or on an edge the direction is
//! rotated by theta about the face normal (counter-clockwise seen from outside); at a corner
//! that lies on a mesh vertex the rule is the straightest one with normalised angles: the
//! outgoing direction leaves (pi + theta) Theta / (2 pi) counter-clockwise from the backward
//! ray of the incoming direction (theta = 0 is the straightest continuation above).
//!
//! The mesh must be a manifold surface: every edge in one triangle (a boundary edge) or two
//! triangles of consistent orientation. Vertices with bit-identical coordinates are welded
//! first (STL files, and generators that repeat boundary vertices). A path that reaches a
//! boundary edge or a boundary vertex leaves the part: [`MeshGeodesicError::LeftMesh`].

use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

use nalgebra::{Point3, Unit, Vector3};
use parry3d_f64::query::PointQueryWithLocation;
use parry3d_f64::shape::TriMesh;

use crate::cad::CadPath;
use crate::sim::world::mesh::{Mesh, MeshError, to_dvec, to_point};

/// A path passing within this fraction of an edge's length of one of the edge's vertices
/// passes through the vertex.
pub const VERTEX_SNAP: f64 = 1e-9;

/// What can go wrong building a mesh surface or tracing on it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshGeodesicError {
    /// The mesh itself is broken (empty, degenerate triangles, ...): see the message.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// More than two triangles share an edge: repair the mesh into a manifold surface (each
    /// edge in one or two triangles).
    #[error(
        "{source_name}: the edge from vertex {a} ({a_x}, {a_y}, {a_z}) to vertex {b} is shared by {count} triangles; accepted: a manifold surface, each edge in one or two triangles"
    )]
    NonManifoldEdge {
        source_name: String,
        a: u32,
        b: u32,
        a_x: f64,
        a_y: f64,
        a_z: f64,
        count: usize,
    },
    /// Two neighbouring triangles run their shared edge the same way: their orientations
    /// disagree. Re-orient the mesh so that every triangle is counter-clockwise from outside.
    #[error(
        "{source_name}: triangles {first} and {second} both run the edge from vertex {a} to vertex {b} the same way; accepted: consistently oriented triangles (counter-clockwise seen from outside)"
    )]
    InconsistentOrientation {
        source_name: String,
        first: u32,
        second: u32,
        a: u32,
        b: u32,
    },
    /// A face index beyond the mesh. Use a face of this mesh (from [`MeshSurface::project`]).
    #[error("face {face} does not exist: the mesh has {face_count} triangles")]
    BadFace { face: u32, face_count: usize },
    /// A length that is negative or not finite. Give a finite length >= 0 mm.
    #[error("invalid geodesic length {length_mm} mm; accepted: a finite length >= 0 mm")]
    InvalidLength { length_mm: f64 },
    /// The start direction has no component in the face's plane. Give a direction that is not
    /// parallel to the surface normal.
    #[error(
        "direction ({x}, {y}, {z}) at face {face} has no component in the face's plane; accepted: a finite direction not parallel to the face normal ({n_x:.6}, {n_y:.6}, {n_z:.6})"
    )]
    DirectionAlongNormal {
        face: u32,
        x: f64,
        y: f64,
        z: f64,
        n_x: f64,
        n_y: f64,
        n_z: f64,
    },
    /// The geodesic reached the mesh boundary (an open edge or a boundary vertex): the path
    /// leaves the part. Shorten the path or start elsewhere.
    #[error(
        "the geodesic leaves the mesh at ({x_mm:.4}, {y_mm:.4}, {z_mm:.4}) mm after {travelled_mm:.4} mm of {length_mm:.4} mm: it reached the mesh boundary; accepted: a path that stays on the part"
    )]
    LeftMesh {
        x_mm: f64,
        y_mm: f64,
        z_mm: f64,
        travelled_mm: f64,
        length_mm: f64,
    },
    /// The tracer found no way out of a face (a numerical dead end) or crossed more faces than
    /// any path of this length can. Report the mesh and the start: this is a defect.
    #[error(
        "the geodesic is stuck in face {face} at ({x_mm:.4}, {y_mm:.4}, {z_mm:.4}) mm after {travelled_mm:.4} mm and {steps} faces"
    )]
    Stuck {
        face: u32,
        x_mm: f64,
        y_mm: f64,
        z_mm: f64,
        travelled_mm: f64,
        steps: usize,
    },
    /// One segment of a CAD path failed: see the cause.
    #[error("segment {segment}: {source}")]
    Segment {
        /// From 1.
        segment: usize,
        source: Box<MeshGeodesicError>,
    },
}

/// A point on the mesh: the face it lies on and its position (in that face's plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshPoint {
    pub face: u32,
    pub point: Point3<f64>,
}

/// One traced geodesic.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshTrace {
    /// Where it starts (the face of the first step).
    pub start: MeshPoint,
    /// Unit start direction, in the start face's plane.
    pub start_dir: Unit<Vector3<f64>>,
    pub end: MeshPoint,
    /// Unit end direction, in the end face's plane.
    pub end_dir: Unit<Vector3<f64>>,
    /// The start, every edge (or vertex) crossing, the end.
    pub points: Vec<Point3<f64>>,
    /// The face of each straight piece between consecutive points (one fewer than points).
    pub faces: Vec<u32>,
    /// The unit direction of each straight piece, in its face's plane.
    pub dirs: Vec<Unit<Vector3<f64>>>,
    pub length_mm: f64,
}

/// A CAD path walked on a mesh (the `naive` mapping).
#[derive(Debug, Clone, PartialEq)]
pub struct MeshWalk {
    /// n + 1 vertices: the start, then the end of each side.
    pub vertices: Vec<Point3<f64>>,
    /// The traced sides.
    pub sides: Vec<MeshTrace>,
    /// Distance from the end of the last side to the start, mm.
    pub closure_gap_mm: f64,
}

/// Leaving a vertex: (face, the vertex point, unit direction, the vertex's corner in that
/// face).
type VertexExit = (u32, Point3<f64>, Unit<Vector3<f64>>, u8);

/// The face across an edge: (face, the edge's index in that face).
type Neighbour = Option<(u32, u8)>;

/// A triangle mesh ready for geodesic tracing: welded vertices, face normals, the face
/// neighbour across each edge, and parry's mesh for projections.
#[derive(Clone)]
pub struct MeshSurface {
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    face_normals: Vec<Unit<Vector3<f64>>>,
    /// `neighbours[f][k]`: across edge k of face f (from corner k to corner k + 1).
    neighbours: Vec<[Neighbour; 3]>,
    trimesh: TriMesh,
}

impl std::fmt::Debug for MeshSurface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshSurface")
            .field("vertices", &self.vertices.len())
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

/// Where a trace starts inside its first face.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Entry {
    /// Anywhere (inside, or on an edge: every edge is a candidate exit).
    Free,
    /// Through edge k (it is not an exit).
    Edge(u8),
    /// From corner k (only the opposite edge is an exit).
    Corner(u8),
}

impl MeshSurface {
    /// Weld, check and index `mesh`. `source_name` names the mesh in errors.
    pub fn new(mesh: &Mesh, source_name: &str) -> Result<MeshSurface, MeshGeodesicError> {
        let name = || source_name.to_string();
        if mesh.triangles.is_empty() {
            return Err(MeshError::Empty {
                source_name: name(),
            }
            .into());
        }
        let vertex_count = mesh.vertices.len();
        for (t, tri) in mesh.triangles.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= vertex_count) {
                return Err(MeshError::BadIndex {
                    source_name: name(),
                    triangle: t,
                    index: i as i64,
                    vertex_count,
                }
                .into());
            }
        }
        if let Some((i, v)) = mesh
            .vertices
            .iter()
            .enumerate()
            .find(|(_, v)| !v.iter().all(|c| c.is_finite()))
        {
            return Err(MeshError::NonFinite {
                source_name: name(),
                vertex: i,
                x: v.x,
                y: v.y,
                z: v.z,
            }
            .into());
        }
        let (vertices, index) = Mesh::weld(&mesh.vertices);
        let triangles: Vec<[u32; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| index[i as usize] as u32))
            .collect();
        let diag = mesh
            .bounding_box()
            .map(|(lo, hi)| (hi - lo).norm())
            .unwrap_or(0.0);
        let min_area_mm2 = (1e-12 * diag * diag).max(1e-18);
        let mut face_normals = Vec::with_capacity(triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|i| vertices[i as usize]);
            let cross = (b - a).cross(&(c - a));
            let area_mm2 = cross.norm() / 2.0;
            if area_mm2 <= min_area_mm2 {
                return Err(MeshError::Degenerate {
                    source_name: name(),
                    triangle: t,
                    area_mm2,
                    min_area_mm2,
                }
                .into());
            }
            face_normals.push(Unit::new_normalize(cross));
        }
        let neighbours = face_neighbours(&vertices, &triangles, source_name)?;
        let trimesh = TriMesh::new(vertices.iter().map(to_dvec).collect(), triangles.clone())
            .map_err(|e| MeshError::Parry {
                source_name: name(),
                message: e.to_string(),
            })?;
        Ok(MeshSurface {
            vertices,
            triangles,
            face_normals,
            neighbours,
            trimesh,
        })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Number of boundary edges (edges of one triangle only); 0 for a closed surface.
    pub fn boundary_edge_count(&self) -> usize {
        self.neighbours
            .iter()
            .flatten()
            .filter(|n| n.is_none())
            .count()
    }

    /// The welded vertices.
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// The triangles (indices into [`MeshSurface::vertices`], same order as the source mesh).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Unit outward normal of a face.
    pub fn face_normal(&self, face: u32) -> Result<Unit<Vector3<f64>>, MeshGeodesicError> {
        self.check_face(face)?;
        Ok(self.face_normals[face as usize])
    }

    fn check_face(&self, face: u32) -> Result<(), MeshGeodesicError> {
        if face as usize >= self.triangles.len() {
            return Err(MeshGeodesicError::BadFace {
                face,
                face_count: self.triangles.len(),
            });
        }
        Ok(())
    }

    fn corners(&self, face: u32) -> [Point3<f64>; 3] {
        self.triangles[face as usize].map(|i| self.vertices[i as usize])
    }

    /// The closest point of the mesh to `point`.
    pub fn project(&self, point: &Point3<f64>) -> MeshPoint {
        let (proj, (face, _)) = self
            .trimesh
            .project_local_point_and_get_location(to_dvec(point), false);
        MeshPoint {
            face,
            point: to_point(proj.point),
        }
    }

    /// `direction` projected onto the plane of `face`, unit.
    pub fn tangent_direction(
        &self,
        face: u32,
        direction: &Vector3<f64>,
    ) -> Result<Unit<Vector3<f64>>, MeshGeodesicError> {
        self.check_face(face)?;
        let n = self.face_normals[face as usize];
        let in_plane = direction - n.into_inner() * n.dot(direction);
        let norm = in_plane.norm();
        if !(norm.is_finite() && norm > 1e-9 * direction.norm()) {
            return Err(MeshGeodesicError::DirectionAlongNormal {
                face,
                x: direction.x,
                y: direction.y,
                z: direction.z,
                n_x: n.x,
                n_y: n.y,
                n_z: n.z,
            });
        }
        Ok(Unit::new_unchecked(in_plane / norm))
    }

    /// The corner of `face` that `point` lies on (within [`VERTEX_SNAP`] of the shorter edge
    /// at that corner), if any.
    fn corner_at(&self, face: u32, point: &Point3<f64>) -> Option<u8> {
        let p = self.corners(face);
        (0..3u8).find(|&k| {
            let k = k as usize;
            let shorter = (p[(k + 1) % 3] - p[k])
                .norm()
                .min((p[(k + 2) % 3] - p[k]).norm());
            (point - p[k]).norm() <= VERTEX_SNAP * shorter
        })
    }

    /// Trace the geodesic from `start` along `direction` (projected onto the start face's
    /// plane) for `length_mm`. A start on a vertex leaves it by the straightest rule, as if the
    /// path had arrived there along `direction`.
    pub fn trace(
        &self,
        start: &MeshPoint,
        direction: &Vector3<f64>,
        length_mm: f64,
    ) -> Result<MeshTrace, MeshGeodesicError> {
        if !(length_mm.is_finite() && length_mm >= 0.0) {
            return Err(MeshGeodesicError::InvalidLength { length_mm });
        }
        let d = self.tangent_direction(start.face, direction)?;
        let point = self.onto_face(start.face, &start.point);
        match self.corner_at(start.face, &point) {
            Some(corner) => {
                let (g, v, out, c) = self
                    .leave_vertex(start.face, corner, &-d.into_inner(), None)
                    .ok_or_else(|| left_mesh_at(&point, 0.0, length_mm))?;
                self.trace_from(g, v, out, Entry::Corner(c), length_mm)
            }
            None => self.trace_from(start.face, point, d, Entry::Free, length_mm),
        }
    }

    /// `point` moved along the face normal into the face's plane.
    fn onto_face(&self, face: u32, point: &Point3<f64>) -> Point3<f64> {
        let a = self.corners(face)[0];
        let n = self.face_normals[face as usize];
        point - n.into_inner() * n.dot(&(point - a))
    }

    /// The core tracer: from `point` in `face` along the unit in-plane `dir`.
    fn trace_from(
        &self,
        face: u32,
        point: Point3<f64>,
        dir: Unit<Vector3<f64>>,
        mut entry: Entry,
        length_mm: f64,
    ) -> Result<MeshTrace, MeshGeodesicError> {
        let start = MeshPoint { face, point };
        let (mut f, mut p, mut d) = (face, point, dir.into_inner());
        let mut travelled_mm = 0.0;
        let mut points = vec![p];
        let mut faces = Vec::new();
        let mut dirs = Vec::new();
        let max_steps = 1000 + 100 * self.triangles.len().min(1 << 20);
        let left_mesh =
            |q: &Point3<f64>, travelled_mm: f64| left_mesh_at(q, travelled_mm, length_mm);
        for steps in 0..max_steps {
            let corners = self.corners(f);
            let n = self.face_normals[f as usize].into_inner();
            let remaining = length_mm - travelled_mm;
            let exit = exit_edge(&corners, &n, &p, &d, entry)
                .or_else(|| exit_edge(&corners, &n, &p, &d, Entry::Free));
            let Some((t, k)) = exit else {
                return Err(MeshGeodesicError::Stuck {
                    face: f,
                    x_mm: p.x,
                    y_mm: p.y,
                    z_mm: p.z,
                    travelled_mm,
                    steps,
                });
            };
            if t >= remaining {
                p += d * remaining;
                points.push(p);
                faces.push(f);
                dirs.push(Unit::new_normalize(d));
                return Ok(MeshTrace {
                    start,
                    start_dir: dir,
                    end: MeshPoint { face: f, point: p },
                    end_dir: Unit::new_normalize(d),
                    points,
                    faces,
                    dirs,
                    length_mm,
                });
            }
            let (a, b) = (corners[k as usize], corners[(k as usize + 1) % 3]);
            let e = b - a;
            let q = p + d * t;
            let s = ((q - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            if s <= VERTEX_SNAP || s >= 1.0 - VERTEX_SNAP {
                // Through a vertex: the straightest rule.
                let corner = if s <= VERTEX_SNAP { k } else { (k + 1) % 3 };
                let v = corners[corner as usize];
                travelled_mm += (v - p).norm();
                p = v;
                points.push(p);
                faces.push(f);
                dirs.push(Unit::new_normalize(d));
                if length_mm - travelled_mm <= 0.0 {
                    return Ok(MeshTrace {
                        start,
                        start_dir: dir,
                        end: MeshPoint { face: f, point: p },
                        end_dir: Unit::new_normalize(d),
                        points,
                        faces,
                        dirs,
                        length_mm,
                    });
                }
                let (g, _, out, corner_g) = self
                    .leave_vertex(f, corner, &-d, None)
                    .ok_or_else(|| left_mesh(&p, travelled_mm))?;
                f = g;
                d = out.into_inner();
                entry = Entry::Corner(corner_g);
                continue;
            }
            let q = a + e * s;
            travelled_mm += t;
            points.push(q);
            faces.push(f);
            dirs.push(Unit::new_normalize(d));
            let Some((g, j)) = self.neighbours[f as usize][k as usize] else {
                return Err(left_mesh(&q, travelled_mm));
            };
            // Unfold about the edge: keep the components along the edge and across it.
            let along = e.normalize();
            let across_f = n.cross(&along);
            let across_g = self.face_normals[g as usize].cross(&along);
            d = (along * d.dot(&along) + across_g * d.dot(&across_f)).normalize();
            f = g;
            p = q;
            entry = Entry::Edge(j);
        }
        Err(MeshGeodesicError::Stuck {
            face: f,
            x_mm: p.x,
            y_mm: p.y,
            z_mm: p.z,
            travelled_mm,
            steps: max_steps,
        })
    }

    /// Leave the vertex at `corner` of `face`: the fan of faces around it counter-clockwise
    /// (seen from outside) from `face`, the backward ray `back` (in `face`'s plane) at fan
    /// angle phi0, and the outgoing direction at fan angle phi0 + psi, where psi is Theta / 2
    /// (`turn_rad` None: straightest) or (pi + theta) Theta / (2 pi) (a turn theta). Returns
    /// (face, the vertex point, unit direction, the vertex's corner in that face); `None` on a
    /// boundary vertex.
    fn leave_vertex(
        &self,
        face: u32,
        corner: u8,
        back: &Vector3<f64>,
        turn_rad: Option<f64>,
    ) -> Option<VertexExit> {
        // The fan: (face, corner, corner angle).
        let mut fan: Vec<(u32, u8, f64)> = Vec::new();
        let (mut g, mut c) = (face, corner);
        let vertex = self.corners(face)[corner as usize];
        loop {
            let p = self.corners(g);
            let ci = c as usize;
            let angle = (p[(ci + 1) % 3] - p[ci]).angle(&(p[(ci + 2) % 3] - p[ci]));
            fan.push((g, c, angle));
            // The next face counter-clockwise shares the edge from corner c + 2 to corner c;
            // in that face the edge runs from the vertex, so its index is the vertex's corner.
            let (h, j) = self.neighbours[g as usize][(ci + 2) % 3]?;
            if h == face || fan.len() > 4096 {
                break;
            }
            (g, c) = (h, j);
        }
        let total: f64 = fan.iter().map(|x| x.2).sum();
        let p = self.corners(face);
        let ci = corner as usize;
        let u1 = (p[(ci + 1) % 3] - p[ci]).normalize();
        let n = self.face_normals[face as usize];
        let phi0 = n.dot(&u1.cross(back)).atan2(u1.dot(back)).rem_euclid(total);
        let psi = match turn_rad {
            None => total / 2.0,
            Some(theta) => (PI + theta) * total / TAU,
        };
        let mut target = (phi0 + psi).rem_euclid(total);
        let last = fan.len() - 1;
        for (i, &(g, c, angle)) in fan.iter().enumerate() {
            if target <= angle || i == last {
                let q = self.corners(g);
                let ci = c as usize;
                let u = (q[(ci + 1) % 3] - q[ci]).normalize();
                let ng = self.face_normals[g as usize];
                let local = target.min(angle);
                let dir = Unit::new_normalize(u * local.cos() + ng.cross(&u) * local.sin());
                return Some((g, vertex, dir, c));
            }
            target -= angle;
        }
        None
    }

    /// Turn by `turn_rad` at `start`, having arrived along `arriving` (projected onto the start
    /// face's plane), then trace `length_mm`: the turn rule of the module doc (a rotation about
    /// the face normal; at a vertex, the straightest rule with normalised angles). One segment
    /// of [`MeshSurface::walk_cad`].
    pub fn trace_turned(
        &self,
        start: &MeshPoint,
        arriving: &Vector3<f64>,
        turn_rad: f64,
        length_mm: f64,
    ) -> Result<MeshTrace, MeshGeodesicError> {
        let arriving = self.tangent_direction(start.face, arriving)?;
        let point = self.onto_face(start.face, &start.point);
        self.trace_after_turn(start.face, point, arriving, turn_rad, length_mm)
    }

    fn trace_after_turn(
        &self,
        face: u32,
        point: Point3<f64>,
        arriving: Unit<Vector3<f64>>,
        turn_rad: f64,
        length_mm: f64,
    ) -> Result<MeshTrace, MeshGeodesicError> {
        if !(length_mm.is_finite() && length_mm >= 0.0) {
            return Err(MeshGeodesicError::InvalidLength { length_mm });
        }
        match self.corner_at(face, &point) {
            Some(corner) => {
                let (g, v, out, c) = self
                    .leave_vertex(face, corner, &-arriving.into_inner(), Some(turn_rad))
                    .ok_or_else(|| left_mesh_at(&point, 0.0, length_mm))?;
                self.trace_from(g, v, out, Entry::Corner(c), length_mm)
            }
            None => {
                let n = self.face_normals[face as usize];
                let d = arriving.into_inner();
                let out = Unit::new_normalize(d * turn_rad.cos() + n.cross(&d) * turn_rad.sin());
                self.trace_from(face, point, out, Entry::Free, length_mm)
            }
        }
    }

    /// `point` moved along the normal of `face` into the face's plane.
    pub fn onto_face_plane(
        &self,
        face: u32,
        point: &Point3<f64>,
    ) -> Result<Point3<f64>, MeshGeodesicError> {
        self.check_face(face)?;
        Ok(self.onto_face(face, point))
    }

    /// The three corners of `face`, counter-clockwise seen from outside.
    pub fn face_corners(&self, face: u32) -> Result<[Point3<f64>; 3], MeshGeodesicError> {
        self.check_face(face)?;
        Ok(self.corners(face))
    }

    /// Walk a CAD path on the mesh as the `naive` strategy does: from `start`, theta_1 measured
    /// from `reference` (projected onto the start face's plane), each segment a geodesic of its
    /// length after its turn (module doc: the turn rule at faces, edges and vertices).
    pub fn walk_cad(
        &self,
        start: &MeshPoint,
        reference: &Vector3<f64>,
        cad: &CadPath,
    ) -> Result<MeshWalk, MeshGeodesicError> {
        let segment_error = |segment: usize| {
            move |e: MeshGeodesicError| MeshGeodesicError::Segment {
                segment,
                source: Box::new(e),
            }
        };
        let mut face = start.face;
        let mut point = self.onto_face(start.face, &start.point);
        let mut arriving = self
            .tangent_direction(start.face, reference)
            .map_err(segment_error(1))?;
        let mut vertices = vec![point];
        let mut sides = Vec::with_capacity(cad.len());
        for (index, segment) in cad.segments.iter().enumerate() {
            let side = self
                .trace_after_turn(face, point, arriving, segment.turn_rad, segment.length_mm)
                .map_err(segment_error(index + 1))?;
            face = side.end.face;
            point = side.end.point;
            arriving = side.end_dir;
            vertices.push(point);
            sides.push(side);
        }
        let closure_gap_mm = (point - vertices[0]).norm();
        Ok(MeshWalk {
            vertices,
            sides,
            closure_gap_mm,
        })
    }
}

fn left_mesh_at(q: &Point3<f64>, travelled_mm: f64, length_mm: f64) -> MeshGeodesicError {
    MeshGeodesicError::LeftMesh {
        x_mm: q.x,
        y_mm: q.y,
        z_mm: q.z,
        travelled_mm,
        length_mm,
    }
}

/// The edge through which the ray p + t d (t >= 0) leaves the triangle, and t: among the
/// candidate edges (all, all but the entry edge, or the edge opposite the entry corner) those
/// the ray moves outward through (the triangle lies left of each edge seen from the normal),
/// the nearest.
fn exit_edge(
    corners: &[Point3<f64>; 3],
    n: &Vector3<f64>,
    p: &Point3<f64>,
    d: &Vector3<f64>,
    entry: Entry,
) -> Option<(f64, u8)> {
    let mut best: Option<(f64, u8)> = None;
    for k in 0..3u8 {
        let candidate = match entry {
            Entry::Free => true,
            Entry::Edge(j) => k != j,
            Entry::Corner(c) => k == (c + 1) % 3,
        };
        if !candidate {
            continue;
        }
        let a = corners[k as usize];
        let e = corners[(k as usize + 1) % 3] - a;
        let rate = n.dot(&e.cross(d));
        if rate >= 0.0 {
            continue;
        }
        let inside = n.dot(&e.cross(&(p - a)));
        let t = (inside / -rate).max(0.0);
        if best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, k));
        }
    }
    best
}

/// The neighbour across each edge, from a map keyed by the sorted vertex pair.
fn face_neighbours(
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
    source_name: &str,
) -> Result<Vec<[Neighbour; 3]>, MeshGeodesicError> {
    let mut edges: HashMap<(u32, u32), Vec<(u32, u8)>> =
        HashMap::with_capacity(triangles.len() * 2);
    for (f, tri) in triangles.iter().enumerate() {
        for k in 0..3u8 {
            let (a, b) = (tri[k as usize], tri[(k as usize + 1) % 3]);
            edges
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push((f as u32, k));
        }
    }
    let mut neighbours = vec![[None; 3]; triangles.len()];
    let mut sorted: Vec<_> = edges.into_iter().collect();
    sorted.sort_unstable_by_key(|(key, _)| *key);
    for ((a, b), sharing) in sorted {
        match sharing.as_slice() {
            [_] => {}
            [(f1, k1), (f2, k2)] => {
                let start = |f: u32, k: u8| triangles[f as usize][k as usize];
                if start(*f1, *k1) == start(*f2, *k2) {
                    let from = start(*f1, *k1);
                    let to = if from == a { b } else { a };
                    return Err(MeshGeodesicError::InconsistentOrientation {
                        source_name: source_name.to_string(),
                        first: *f1,
                        second: *f2,
                        a: from,
                        b: to,
                    });
                }
                neighbours[*f1 as usize][*k1 as usize] = Some((*f2, *k2));
                neighbours[*f2 as usize][*k2 as usize] = Some((*f1, *k1));
            }
            more => {
                let p = vertices[a as usize];
                return Err(MeshGeodesicError::NonManifoldEdge {
                    source_name: source_name.to_string(),
                    a,
                    b,
                    a_x: p.x,
                    a_y: p.y,
                    a_z: p.z,
                    count: more.len(),
                });
            }
        }
    }
    Ok(neighbours)
}
