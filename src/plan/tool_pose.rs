//! Tool poses along a mapped path (DESIGN section 1, step 7): the tool point at height z_i
//! above the surface along the unit normal, the tool z axis against the normal (into the
//! surface), x along the direction of travel, y = z x x: `base_from_tcp`.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

use super::MappedPath;

/// One tool pose of a mapped path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolPose {
    /// `point_in_base = base_from_tcp * point_in_tcp`.
    pub base_from_tcp: Isometry3<f64>,
    /// Side (segment) index, from 0.
    pub side: usize,
    /// Arc length from the start of the side, mm.
    pub s_mm: f64,
    /// Tool height above the surface (z_i), mm.
    pub height_mm: f64,
    /// Tool speed, mm/s.
    pub speed_mm_s: f64,
    /// Whether the process is on.
    pub process: bool,
}

impl MappedPath {
    /// A tool pose at every dense point, with the height, speed and process flag of its segment.
    pub fn tool_poses(&self) -> Vec<ToolPose> {
        self.points
            .iter()
            .filter_map(|point| {
                let segment = self.cad.segments.get(point.side)?;
                let z_axis = -point.normal_in_base.into_inner();
                let travel = point.tangent_in_base.into_inner();
                let x_axis = (travel - z_axis * z_axis.dot(&travel)).normalize();
                let y_axis = z_axis.cross(&x_axis);
                let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
                    x_axis, y_axis, z_axis,
                ]));
                let tool_point =
                    point.in_base + point.normal_in_base.into_inner() * segment.height_mm;
                Some(ToolPose {
                    base_from_tcp: Isometry3::from_parts(
                        Translation3::from(tool_point.coords),
                        UnitQuaternion::from_rotation_matrix(&rotation),
                    ),
                    side: point.side,
                    s_mm: point.s_mm,
                    height_mm: segment.height_mm,
                    speed_mm_s: segment.speed_mm_s,
                    process: segment.process,
                })
            })
            .collect()
    }
}
