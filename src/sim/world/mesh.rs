//! Indexed triangle meshes (mm): the one mesh type of the twin's world, its checks (empty,
//! non-finite, bad indices, degenerate triangles), vertex normals, rigid transforms, and the
//! conversion to a parry3d-f64 [`TriMesh`] for ray casts and point projections.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::math::Vector as DVec3;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};

/// What can be wrong with a mesh (from a file or built in code).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read: check the path (relative to the scene file).
    #[error("{source_name}: cannot read the mesh file: {message}")]
    Read {
        source_name: String,
        message: String,
    },
    /// The file's extension is neither .stl nor .obj: convert the mesh to one of them.
    #[error("{source_name}: unknown mesh format: accepted are .stl (binary or ASCII) and .obj")]
    UnknownFormat { source_name: String },
    /// The file breaks its format's grammar at the given line: fix that line or re-export.
    #[error("{source_name}: line {line}: {message}")]
    Syntax {
        source_name: String,
        line: usize,
        message: String,
    },
    /// A binary STL whose size does not match its triangle count: the file is truncated.
    #[error(
        "{source_name}: binary STL declares {declared} triangles ({expected_bytes} bytes) but has {actual_bytes} bytes"
    )]
    Truncated {
        source_name: String,
        declared: u32,
        expected_bytes: u64,
        actual_bytes: u64,
    },
    /// No triangles at all: export the part as a closed surface mesh.
    #[error("{source_name}: the mesh has no triangles: at least one is needed")]
    Empty { source_name: String },
    /// A vertex coordinate is NaN or infinite: re-export the mesh.
    #[error("{source_name}: vertex {vertex} = ({x}, {y}, {z}): coordinates must be finite")]
    NonFinite {
        source_name: String,
        vertex: usize,
        x: f64,
        y: f64,
        z: f64,
    },
    /// A face refers to a vertex that does not exist: fix the face's indices.
    #[error(
        "{source_name}: triangle {triangle} uses vertex index {index}: the mesh has {vertex_count} vertices (indices 0..{vertex_count})"
    )]
    BadIndex {
        source_name: String,
        triangle: usize,
        index: i64,
        vertex_count: usize,
    },
    /// A triangle has (nearly) zero area: remove it or repair the mesh.
    #[error(
        "{source_name}: triangle {triangle} is degenerate (area {area_mm2:e} mm^2): every triangle must have an area above {min_area_mm2:e} mm^2"
    )]
    Degenerate {
        source_name: String,
        triangle: usize,
        area_mm2: f64,
        min_area_mm2: f64,
    },
    /// parry refused the mesh (should not happen after the checks above).
    #[error("{source_name}: the collision mesh could not be built: {message}")]
    Parry {
        source_name: String,
        message: String,
    },
}

/// An indexed triangle mesh with one normal per vertex. Triangles are counter-clockwise seen
/// from outside (the side the normals point to).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    pub vertices: Vec<Point3<f64>>,
    pub normals: Vec<Vector3<f64>>,
    pub triangles: Vec<[u32; 3]>,
}

/// nalgebra point to parry's glam vector.
pub fn to_dvec(p: &Point3<f64>) -> DVec3 {
    DVec3::new(p.x, p.y, p.z)
}

/// nalgebra vector to parry's glam vector.
pub fn vec_to_dvec(v: &Vector3<f64>) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

/// parry's glam vector to a nalgebra point.
pub fn to_point(v: DVec3) -> Point3<f64> {
    Point3::new(v.x, v.y, v.z)
}

/// parry's glam vector to a nalgebra vector.
pub fn to_vector(v: DVec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

impl Mesh {
    /// Check and assemble a mesh from raw vertices and (possibly out-of-range) indices; vertex
    /// normals are computed (angle-weighted). `source_name` names the mesh in errors.
    pub fn from_raw(
        source_name: &str,
        vertices: Vec<Point3<f64>>,
        faces: &[[i64; 3]],
    ) -> Result<Mesh, MeshError> {
        let name = || source_name.to_string();
        if faces.is_empty() {
            return Err(MeshError::Empty {
                source_name: name(),
            });
        }
        if let Some((i, v)) = vertices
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
            });
        }
        let n = vertices.len();
        let mut triangles = Vec::with_capacity(faces.len());
        for (t, f) in faces.iter().enumerate() {
            for &i in f {
                if i < 0 || i as u64 >= n as u64 || i > u32::MAX as i64 {
                    return Err(MeshError::BadIndex {
                        source_name: name(),
                        triangle: t,
                        index: i,
                        vertex_count: n,
                    });
                }
            }
            triangles.push([f[0] as u32, f[1] as u32, f[2] as u32]);
        }
        let mut mesh = Mesh {
            vertices,
            normals: Vec::new(),
            triangles,
        };
        mesh.check_degenerate(source_name)?;
        mesh.normals = mesh.vertex_normals();
        Ok(mesh)
    }

    /// Degenerate triangles: area below 1e-12 of the squared bounding-box diagonal (and below
    /// 1e-9 mm^2 in any case for tiny meshes).
    fn check_degenerate(&self, source_name: &str) -> Result<(), MeshError> {
        let diag = self
            .bounding_box()
            .map(|(lo, hi)| (hi - lo).norm())
            .unwrap_or(0.0);
        let min_area_mm2 = (1e-12 * diag * diag).max(1e-18);
        for (t, tri) in self.triangles.iter().enumerate() {
            let area_mm2 = self.triangle_area(tri);
            if area_mm2 <= min_area_mm2 {
                return Err(MeshError::Degenerate {
                    source_name: source_name.to_string(),
                    triangle: t,
                    area_mm2,
                    min_area_mm2,
                });
            }
        }
        Ok(())
    }

    fn triangle_area(&self, tri: &[u32; 3]) -> f64 {
        let [a, b, c] = tri.map(|i| self.vertices[i as usize]);
        (b - a).cross(&(c - a)).norm() / 2.0
    }

    /// Axis-aligned bounds, `None` for a mesh without vertices.
    pub fn bounding_box(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let first = *self.vertices.first()?;
        Some(
            self.vertices
                .iter()
                .fold((first, first), |(lo, hi), v| (lo.inf(v), hi.sup(v))),
        )
    }

    /// Angle-weighted vertex normals (unit; zero for unused vertices).
    pub fn vertex_normals(&self) -> Vec<Vector3<f64>> {
        let mut normals = vec![Vector3::zeros(); self.vertices.len()];
        for tri in &self.triangles {
            let p = tri.map(|i| self.vertices[i as usize]);
            let Some(face) = (p[1] - p[0]).cross(&(p[2] - p[0])).try_normalize(0.0) else {
                continue;
            };
            for k in 0..3 {
                let e1 = p[(k + 1) % 3] - p[k];
                let e2 = p[(k + 2) % 3] - p[k];
                let angle = e1.angle(&e2);
                normals[tri[k] as usize] += face * angle;
            }
        }
        normals
            .iter()
            .map(|n| n.try_normalize(0.0).unwrap_or_else(Vector3::zeros))
            .collect()
    }

    /// Merge vertices with bit-identical coordinates (STL stores each triangle's corners).
    pub fn weld(vertices: &[Point3<f64>]) -> (Vec<Point3<f64>>, Vec<i64>) {
        let mut map: HashMap<[u64; 3], i64> = HashMap::new();
        let mut out = Vec::new();
        let mut index = Vec::with_capacity(vertices.len());
        for v in vertices {
            // -0.0 and 0.0 are the same point.
            let key = [v.x + 0.0, v.y + 0.0, v.z + 0.0].map(f64::to_bits);
            let i = *map.entry(key).or_insert_with(|| {
                out.push(*v);
                out.len() as i64 - 1
            });
            index.push(i);
        }
        (out, index)
    }

    /// The same mesh moved rigidly by `a_from_b` (vertices and normals).
    pub fn transformed(&self, a_from_b: &Isometry3<f64>) -> Mesh {
        Mesh {
            vertices: self.vertices.iter().map(|v| a_from_b * v).collect(),
            normals: self.normals.iter().map(|n| a_from_b * n).collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Append another mesh.
    pub fn append(&mut self, other: &Mesh) {
        let offset = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.normals.extend_from_slice(&other.normals);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + offset)));
    }

    /// The parry collision mesh (oriented: pseudo-normals for inside tests).
    pub fn to_trimesh(&self, source_name: &str) -> Result<TriMesh, MeshError> {
        if self.triangles.is_empty() {
            return Err(MeshError::Empty {
                source_name: source_name.to_string(),
            });
        }
        let vertices = self.vertices.iter().map(to_dvec).collect();
        TriMesh::with_flags(vertices, self.triangles.clone(), TriMeshFlags::ORIENTED).map_err(|e| {
            MeshError::Parry {
                source_name: source_name.to_string(),
                message: e.to_string(),
            }
        })
    }
}
