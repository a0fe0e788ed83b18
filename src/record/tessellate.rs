//! Triangle meshes of a surface model z = f(x, y) (eq 5, 6): a regular grid over a rectangle of
//! the model's local frame, lifted onto the surface and placed in the base frame.
//!
//! Plain geometry, independent of rerun, so it also builds without the `record` feature.

use super::RecordError;
use crate::surface::SurfaceModel;

/// The most samples accepted along one side of the rectangle.
pub const MAX_SAMPLES_PER_SIDE: usize = 1024;

/// A triangle mesh in plain arrays, ready to log: base-frame positions (mm), unit normals and
/// counter-clockwise triangles seen from the surface's +z side.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceMesh {
    /// Vertex positions in the base frame, mm.
    pub positions_mm: Vec<[f32; 3]>,
    /// Unit vertex normals in the base frame, one per position.
    pub normals: Vec<[f32; 3]>,
    /// Vertex indices, three per triangle.
    pub indices: Vec<u32>,
}

impl SurfaceMesh {
    /// The number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
}

/// Samples `surface` on a `samples_x` by `samples_y` grid over the local-frame rectangle
/// `[x_range_mm.0, x_range_mm.1] x [y_range_mm.0, y_range_mm.1]` and joins the samples into
/// triangles. Grid points the model does not support (outside its region) are left out with
/// every triangle that touches them, so a rectangle larger than a round support gives a round
/// mesh. Errors when the rectangle or the sample counts are invalid, or no triangle remains.
pub fn tessellate_surface(
    surface: &dyn SurfaceModel,
    x_range_mm: (f64, f64),
    y_range_mm: (f64, f64),
    samples_x: usize,
    samples_y: usize,
) -> Result<SurfaceMesh, RecordError> {
    for (name, (low, high)) in [("x", x_range_mm), ("y", y_range_mm)] {
        if !(low.is_finite() && high.is_finite() && low < high) {
            return Err(RecordError::Tessellate {
                reason: format!(
                    "{name} range ({low}, {high}) mm is not a finite interval with low < high"
                ),
            });
        }
    }
    for (name, samples) in [("samples_x", samples_x), ("samples_y", samples_y)] {
        if !(2..=MAX_SAMPLES_PER_SIDE).contains(&samples) {
            return Err(RecordError::Tessellate {
                reason: format!(
                    "{name} = {samples}; accepted: 2 to {MAX_SAMPLES_PER_SIDE} samples per side"
                ),
            });
        }
    }

    let base_from_local = surface.base_from_local();
    let mut positions_mm = Vec::new();
    let mut normals = Vec::new();
    // Index of each grid sample in `positions_mm`, None where the model gave no point.
    let mut vertex_of_sample: Vec<Option<u32>> = Vec::with_capacity(samples_x * samples_y);
    let mut first_error = None;
    for j in 0..samples_y {
        let y_mm = lerp(y_range_mm, j, samples_y);
        for i in 0..samples_x {
            let x_mm = lerp(x_range_mm, i, samples_x);
            let sample = surface.jet(x_mm, y_mm).map(|jet| {
                let point_in_local = nalgebra::Point3::new(x_mm, y_mm, jet.z_mm);
                (point_in_local, jet.normal_in_local())
            });
            match sample {
                Ok((point_in_local, normal_in_local))
                    if point_in_local.coords.iter().all(|c| c.is_finite())
                        && normal_in_local.iter().all(|c| c.is_finite()) =>
                {
                    let point_in_base = base_from_local * point_in_local;
                    let normal_in_base = base_from_local.rotation * normal_in_local.into_inner();
                    // Bounded by MAX_SAMPLES_PER_SIDE^2 = 2^20 < u32::MAX.
                    vertex_of_sample.push(Some(positions_mm.len() as u32));
                    positions_mm.push(point_in_base.coords.map(|c| c as f32).into());
                    normals.push(normal_in_base.map(|c| c as f32).into());
                }
                Ok(_) => vertex_of_sample.push(None),
                Err(error) => {
                    first_error.get_or_insert(error);
                    vertex_of_sample.push(None);
                }
            }
        }
    }

    let mut indices = Vec::new();
    for j in 0..samples_y - 1 {
        for i in 0..samples_x - 1 {
            let at = |di: usize, dj: usize| vertex_of_sample[(j + dj) * samples_x + i + di];
            let (v00, v10, v11, v01) = (at(0, 0), at(1, 0), at(1, 1), at(0, 1));
            for triangle in [[v00, v10, v11], [v00, v11, v01]] {
                if let [Some(a), Some(b), Some(c)] = triangle {
                    indices.extend([a, b, c]);
                }
            }
        }
    }
    if indices.is_empty() {
        let why = first_error.map_or_else(
            || "the surface gave no finite points".to_owned(),
            |error| format!("first failure: {error}"),
        );
        return Err(RecordError::Tessellate {
            reason: format!(
                "no triangle of the {samples_x} x {samples_y} grid over x {x_range_mm:?} mm, y {y_range_mm:?} mm lies inside the model's support ({why})"
            ),
        });
    }
    Ok(SurfaceMesh {
        positions_mm,
        normals,
        indices,
    })
}

/// The `index`-th of `count` evenly spaced values from `range.0` to `range.1` inclusive.
fn lerp(range: (f64, f64), index: usize, count: usize) -> f64 {
    let fraction = index as f64 / (count - 1) as f64;
    range.0 + (range.1 - range.0) * fraction
}
