//! What the renderer draws: triangle meshes as plain data ([`RenderMesh`]), uploaded once
//! ([`MeshId`]) and placed per frame by a pose ([`Draw`]), so a moving tool is never re-uploaded.

use nalgebra::Isometry3;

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
            color_rgb: [1.0, 1.0, 1.0],
        }
    }

    /// The same mesh with another albedo.
    pub fn with_albedo(mut self, albedo: f32) -> Self {
        self.albedo = albedo;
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
        if self.indices.is_empty() || self.indices.len() % 3 != 0 {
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
