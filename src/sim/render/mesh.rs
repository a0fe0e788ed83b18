//! What the renderer draws: triangle meshes as plain data ([`RenderMesh`]), uploaded once
//! ([`MeshId`]) and placed per frame by a pose ([`Draw`]), so a moving tool is never re-uploaded.

use std::collections::HashMap;

use nalgebra::{Isometry3, Vector3};

use super::RenderError;

/// A triangle mesh in its own frame, in millimetres, with per-vertex normals and a matte
/// material: Lambert-shaded with albedo `albedo`, plus `emissive` (self-lit, e.g. markers).
#[derive(Debug, Clone, PartialEq)]
pub struct RenderMesh {
    /// Vertex positions in the mesh frame, mm (the world frame when drawn with the identity
    /// pose).
    pub positions_in_mesh_mm: Vec<[f32; 3]>,
    /// Vertex normals in the mesh frame, pointing out of the body; any non-zero length.
    pub normals_in_mesh: Vec<[f32; 3]>,
    /// Triangles, three vertex indices each.
    pub indices: Vec<u32>,
    /// Diffuse reflectance, 0..=1: the gray value of a surface lit head-on by the full light.
    pub albedo: f32,
    /// Light emitted, in gray levels / 255 added to the shading (>= 0; 1 saturates). Markers
    /// are bright: 1.
    pub emissive: f32,
    /// Colour of the surface for RGB frames (recordings), each 0..=1; the gray frame ignores
    /// it. White by default.
    pub color_rgb: [f32; 3],
    /// Specular reflectance (Blinn-Phong), 0..=1: the peak of a highlight under the full
    /// light (0: matte).
    pub specular: f32,
    /// Blinn-Phong exponent of the highlight (larger: smaller, sharper), >= 1.
    pub shininess: f32,
}

impl RenderMesh {
    /// A mesh with albedo 0.8, no emission and white colour.
    pub fn new(
        positions_in_mesh_mm: Vec<[f32; 3]>,
        normals_in_mesh: Vec<[f32; 3]>,
        indices: Vec<u32>,
    ) -> Self {
        Self {
            positions_in_mesh_mm,
            normals_in_mesh,
            indices,
            albedo: 0.8,
            emissive: 0.0,
            specular: 0.0,
            shininess: 1.0,
            color_rgb: [1.0, 1.0, 1.0],
        }
    }

    /// The same mesh with another albedo.
    pub fn with_albedo(mut self, albedo: f32) -> Self {
        self.albedo = albedo;
        self
    }

    /// The same mesh with a specular highlight (Blinn-Phong: `specular` 0..=1, `shininess`
    /// >= 1).
    pub fn with_specular(mut self, specular: f32, shininess: f32) -> Self {
        self.specular = specular;
        self.shininess = shininess;
        self
    }

    /// The same mesh with another emission.
    pub fn with_emissive(mut self, emissive: f32) -> Self {
        self.emissive = emissive;
        self
    }

    /// The same mesh with another colour for RGB frames.
    pub fn with_color_rgb(mut self, color_rgb: [f32; 3]) -> Self {
        self.color_rgb = color_rgb;
        self
    }

    /// Checks the mesh; [`super::Renderer::upload_mesh`] calls it.
    pub fn validate(&self) -> Result<(), RenderError> {
        let vertex_count = self.positions_in_mesh_mm.len();
        if vertex_count == 0 {
            return Err(RenderError::InvalidMesh {
                field: "positions_in_mesh_mm",
                value: "no vertices".into(),
                accepted: "at least 3 vertices",
            });
        }
        if self.normals_in_mesh.len() != vertex_count {
            return Err(RenderError::InvalidMesh {
                field: "normals_in_mesh",
                value: format!(
                    "{} normals for {vertex_count} vertices",
                    self.normals_in_mesh.len()
                ),
                accepted: "one normal per vertex",
            });
        }
        if let Some((i, p)) = self
            .positions_in_mesh_mm
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|v| v.is_finite()))
        {
            return Err(RenderError::InvalidMesh {
                field: "positions_in_mesh_mm",
                value: format!("vertex {i} at {p:?}"),
                accepted: "finite coordinates",
            });
        }
        if let Some((i, n)) = self.normals_in_mesh.iter().enumerate().find(|(_, n)| {
            let norm2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
            !(norm2.is_finite() && norm2 > 1e-12)
        }) {
            return Err(RenderError::InvalidMesh {
                field: "normals_in_mesh",
                value: format!("normal {i} = {n:?}"),
                accepted: "finite, non-zero normals",
            });
        }
        if self.indices.is_empty() || !self.indices.len().is_multiple_of(3) {
            return Err(RenderError::InvalidMesh {
                field: "indices",
                value: format!("{} indices", self.indices.len()),
                accepted: "a positive multiple of 3 (whole triangles)",
            });
        }
        if let Some((i, index)) = self
            .indices
            .iter()
            .enumerate()
            .find(|(_, index)| **index as usize >= vertex_count)
        {
            return Err(RenderError::InvalidMesh {
                field: "indices",
                value: format!("index {i} = {index}"),
                accepted: "vertex indices below the vertex count",
            });
        }
        if !(0.0..=1.0).contains(&self.albedo) {
            return Err(RenderError::InvalidMesh {
                field: "albedo",
                value: format!("{}", self.albedo),
                accepted: "0..=1",
            });
        }
        if !(self.emissive.is_finite() && self.emissive >= 0.0) {
            return Err(RenderError::InvalidMesh {
                field: "emissive",
                value: format!("{}", self.emissive),
                accepted: "a finite value >= 0",
            });
        }
        if !self.color_rgb.iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err(RenderError::InvalidMesh {
                field: "color_rgb",
                value: format!("{:?}", self.color_rgb),
                accepted: "each channel 0..=1",
            });
        }
        Ok(())
    }
}

/// How the renderer may draw a mesh: closed meshes are drawn with back faces culled (half the
/// rasterizing work), in the winding that makes the given normals point outwards; open or
/// inconsistently wound meshes (a single sheet, a table top) are drawn two-sided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sidedness {
    /// Closed, counter-clockwise seen from outside (the normals' side).
    ClosedCcw,
    /// Closed, clockwise seen from outside: draw with the triangles reversed.
    ClosedCw,
    /// Open or not consistently wound.
    TwoSided,
}

impl RenderMesh {
    /// Finds whether the mesh is closed and consistently wound (vertices welded by position,
    /// degenerate triangles ignored), and which winding faces the normals' side.
    pub(crate) fn sidedness(&self) -> Sidedness {
        // Welded on a 1 micrometre grid: seams and poles of generated meshes repeat a vertex
        // with rounding noise.
        let mut welded: HashMap<[i64; 3], u32> = HashMap::new();
        let ids: Vec<u32> = self
            .positions_in_mesh_mm
            .iter()
            .map(|p| {
                let key = p.map(|v| (f64::from(v) * 1e3).round() as i64);
                let next = welded.len() as u32;
                *welded.entry(key).or_insert(next)
            })
            .collect();
        // Each undirected edge: (times seen a->b with a < b) - (times seen b->a), and count.
        let mut edges: HashMap<(u32, u32), (i32, u32)> = HashMap::new();
        let (mut agree, mut disagree) = (0usize, 0usize);
        for triangle in self.indices.chunks_exact(3) {
            let [a, b, c] = [triangle[0], triangle[1], triangle[2]].map(|i| i as usize);
            let (Some(&ia), Some(&ib), Some(&ic)) = (ids.get(a), ids.get(b), ids.get(c)) else {
                return Sidedness::TwoSided;
            };
            if ia == ib || ib == ic || ic == ia {
                continue;
            }
            for (from, to) in [(ia, ib), (ib, ic), (ic, ia)] {
                let key = (from.min(to), from.max(to));
                let entry = edges.entry(key).or_insert((0, 0));
                entry.0 += if from < to { 1 } else { -1 };
                entry.1 += 1;
            }
            let p = |i: usize| Vector3::from(self.positions_in_mesh_mm[i].map(f64::from));
            let n = |i: usize| Vector3::from(self.normals_in_mesh[i].map(f64::from));
            let geometric = (p(b) - p(a)).cross(&(p(c) - p(a)));
            if geometric.dot(&(n(a) + n(b) + n(c))) >= 0.0 {
                agree += 1;
            } else {
                disagree += 1;
            }
        }
        let closed = !edges.is_empty()
            && edges
                .values()
                .all(|&(balance, count)| balance == 0 && count == 2);
        match (closed, agree >= disagree) {
            (false, _) => Sidedness::TwoSided,
            (true, true) => Sidedness::ClosedCcw,
            (true, false) => Sidedness::ClosedCw,
        }
    }
}

/// A mesh uploaded to one [`super::Renderer`]; valid only on that renderer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MeshId(pub(crate) usize);

impl MeshId {
    /// The position of the mesh in upload order (0, 1, ...).
    pub fn index(self) -> usize {
        self.0
    }
}

/// One uploaded mesh placed in the world for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    /// Which mesh.
    pub mesh: MeshId,
    /// Its pose: `point_in_world = world_from_mesh * point_in_mesh`.
    pub world_from_mesh: Isometry3<f64>,
}

impl Draw {
    /// A mesh drawn where its vertices are (identity pose).
    pub fn at_rest(mesh: MeshId) -> Self {
        Self {
            mesh,
            world_from_mesh: Isometry3::identity(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle() -> RenderMesh {
        RenderMesh::new(
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            vec![[0.0, 0.0, 1.0]; 3],
            vec![0, 1, 2],
        )
    }

    /// A tetrahedron, counter-clockwise seen from outside, normals outwards from its centroid.
    fn tetrahedron() -> RenderMesh {
        let positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let normals = positions
            .iter()
            .map(|p: &[f32; 3]| [p[0] - 0.25, p[1] - 0.25, p[2] - 0.25])
            .collect();
        RenderMesh::new(positions, normals, vec![0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3])
    }

    #[test]
    fn closed_meshes_are_culled_in_the_outward_winding_and_sheets_are_two_sided() {
        let tetra = tetrahedron();
        assert_eq!(tetra.validate(), Ok(()));
        assert_eq!(tetra.sidedness(), Sidedness::ClosedCcw);
        let mut reversed = tetra.clone();
        for triangle in reversed.indices.chunks_exact_mut(3) {
            triangle.swap(1, 2);
        }
        assert_eq!(reversed.sidedness(), Sidedness::ClosedCw);
        // One face missing: open.
        let mut open = tetra.clone();
        open.indices.truncate(9);
        assert_eq!(open.sidedness(), Sidedness::TwoSided);
        // One face flipped: closed but inconsistently wound.
        let mut inconsistent = tetra;
        inconsistent.indices.swap(10, 11);
        assert_eq!(inconsistent.sidedness(), Sidedness::TwoSided);
        assert_eq!(triangle().sidedness(), Sidedness::TwoSided);
    }

    #[test]
    fn a_seam_vertex_repeated_with_rounding_noise_still_closes_the_mesh() {
        // As at the seam of a generated UV sphere: vertex 0 repeated as vertex 4, 1e-7 mm off,
        // used by one face.
        let mut tetra = tetrahedron();
        tetra.positions_in_mesh_mm.push([1e-7, 0.0, -1e-7]);
        tetra.normals_in_mesh.push(tetra.normals_in_mesh[0]);
        tetra.indices[3] = 4;
        assert_eq!(tetra.sidedness(), Sidedness::ClosedCcw);
    }

    #[test]
    fn a_triangle_is_valid() {
        assert_eq!(triangle().validate(), Ok(()));
    }

    #[test]
    fn broken_meshes_are_refused_with_the_field_and_value() {
        let mut mesh = triangle();
        mesh.indices = vec![0, 1, 3];
        assert_eq!(
            mesh.validate().unwrap_err().to_string(),
            "render mesh indices = index 2 = 3 is invalid; accepted: vertex indices below the vertex count"
        );
        let mut mesh = triangle();
        mesh.indices = vec![0, 1];
        assert_eq!(
            mesh.validate().unwrap_err().to_string(),
            "render mesh indices = 2 indices is invalid; accepted: a positive multiple of 3 (whole triangles)"
        );
        let mut mesh = triangle();
        mesh.normals_in_mesh.pop();
        assert_eq!(
            mesh.validate().unwrap_err().to_string(),
            "render mesh normals_in_mesh = 2 normals for 3 vertices is invalid; accepted: one normal per vertex"
        );
        let mut mesh = triangle();
        mesh.positions_in_mesh_mm[1][2] = f32::NAN;
        assert_eq!(
            mesh.validate().unwrap_err().to_string(),
            "render mesh positions_in_mesh_mm = vertex 1 at [1.0, 0.0, NaN] is invalid; accepted: finite coordinates"
        );
        let mut mesh = triangle();
        mesh.normals_in_mesh[0] = [0.0; 3];
        assert!(
            mesh.validate()
                .unwrap_err()
                .to_string()
                .contains("normal 0 = [0.0, 0.0, 0.0]")
        );
        assert_eq!(
            triangle()
                .with_albedo(1.5)
                .validate()
                .unwrap_err()
                .to_string(),
            "render mesh albedo = 1.5 is invalid; accepted: 0..=1"
        );
        assert_eq!(
            triangle()
                .with_emissive(-1.0)
                .validate()
                .unwrap_err()
                .to_string(),
            "render mesh emissive = -1 is invalid; accepted: a finite value >= 0"
        );
        assert!(
            triangle()
                .with_color_rgb([0.5, 2.0, 0.0])
                .validate()
                .unwrap_err()
                .to_string()
                .contains("color_rgb")
        );
        let empty = RenderMesh::new(vec![], vec![], vec![]);
        assert!(
            empty
                .validate()
                .unwrap_err()
                .to_string()
                .contains("no vertices")
        );
    }
}
