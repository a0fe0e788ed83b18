//! Meshes onto the GPU: each uploaded once (vertices and indices, clockwise closed meshes
//! turned counter-clockwise, its bounding sphere for the shadow map's reach) and drawn by its
//! [`MeshId`] at any pose.

use std::borrow::Cow;

use wgpu::util::DeviceExt;

use super::shader_data::Vertex;
use super::{GpuMesh, Renderer};
use crate::sim::render::mesh::Sidedness;
use crate::sim::render::{MeshId, RenderError, RenderMesh};

impl Renderer {
    /// Uploads a mesh once; draw it any number of times, at any pose, with the id returned.
    pub fn upload_mesh(&mut self, mesh: &RenderMesh) -> Result<MeshId, RenderError> {
        mesh.validate()?;
        let index_count =
            u32::try_from(mesh.indices.len()).map_err(|_| RenderError::InvalidMesh {
                field: "indices",
                value: format!("{} indices", mesh.indices.len()),
                accepted: "at most u32::MAX indices",
            })?;
        let vertices: Vec<Vertex> = mesh
            .positions_in_mesh_mm
            .iter()
            .zip(&mesh.normals_in_mesh)
            .map(|(p, n)| Vertex {
                point_in_mesh_mm: *p,
                normal_in_mesh: *n,
            })
            .collect();
        let sidedness = mesh.sidedness();
        let (bound_centre_in_mesh_mm, bound_radius_mm) =
            bounding_sphere(&mesh.positions_in_mesh_mm);
        let indices: Cow<[u32]> = match sidedness {
            Sidedness::ClosedCw => Cow::Owned(
                mesh.indices
                    .chunks_exact(3)
                    .flat_map(|t| [t[0], t[2], t[1]])
                    .collect(),
            ),
            Sidedness::ClosedCcw | Sidedness::TwoSided => Cow::Borrowed(&mesh.indices),
        };
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let vertex_buffer = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("mesh vertices"),
                contents: bytemuck::cast_slice(&vertices),
                usage: wgpu::BufferUsages::VERTEX,
            });
        let index_buffer = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("mesh indices"),
                contents: bytemuck::cast_slice(&indices),
                usage: wgpu::BufferUsages::INDEX,
            });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(self.gpu_error("mesh upload", err.to_string()));
        }
        let c = mesh.color_rgb;
        let a = mesh.albedo;
        self.meshes.push(GpuMesh {
            vertices: vertex_buffer,
            indices: index_buffer,
            index_count,
            culled: sidedness != Sidedness::TwoSided,
            surface_rgb_albedo: [c[0] * a, c[1] * a, c[2] * a, a],
            emissive: mesh.emissive,
            specular: [mesh.specular, mesh.shininess],
            bound_centre_in_mesh_mm,
            bound_radius_mm,
        });
        Ok(MeshId(self.meshes.len() - 1))
    }

    /// Forgets every uploaded mesh (and the fixed layers drawn from them), keeping the device,
    /// the pipelines, the targets and the lens remaps: a renderer made once serves one twin
    /// after another (a sweep's runs), each uploading its own meshes from id 0.
    pub fn clear_meshes(&mut self) {
        self.meshes.clear();
        self.fixed_layers.clear();
    }
}

/// Centre (of the bounding box) and radius of a sphere holding all `positions`, mm.
fn bounding_sphere(positions: &[[f32; 3]]) -> (nalgebra::Point3<f64>, f64) {
    let mut lo = nalgebra::Vector3::repeat(f64::INFINITY);
    let mut hi = nalgebra::Vector3::repeat(f64::NEG_INFINITY);
    for p in positions {
        let p = nalgebra::Vector3::from(p.map(f64::from));
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    let centre = nalgebra::Point3::from(0.5 * (lo + hi));
    let radius = positions
        .iter()
        .map(|p| (nalgebra::Point3::from(p.map(f64::from)) - centre).norm())
        .fold(0.0, f64::max);
    (centre, radius)
}
