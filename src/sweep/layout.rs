//! Camera layouts around a scene's work point: the same part, path and laser with the cameras
//! moved to given azimuths and elevations, the operator's clicks and regions redone for them
//! (the twin plays the operator). The layout grid (camera pairs all around the
//! R120 sphere) is built from these.

use nalgebra::{Point3, Vector3};

use crate::author::CameraPlacement;
use crate::scene::Scene;
use crate::scene::validate::look_at_frame;

use super::perturb::{OperatorIntent, PerturbError, redraw_regions};

/// The scene with its cameras replaced by cameras at `placements` looking at
/// `work_point_in_world` (image up towards world +z), each a copy of the scene's camera 0
/// (size, focal length, noise) with its own noise seed; the start and direction clicks redone
/// in the new camera 0 on the same points of the part, and every camera's region redrawn
/// around the laser spots it sees (scenes without regions keep none).
pub fn scene_with_cameras(
    scene: &Scene,
    work_point_in_world: &Point3<f64>,
    placements: &[CameraPlacement],
) -> Result<Scene, PerturbError> {
    let intent = OperatorIntent::of(scene)?;
    let template = scene.cameras[0].clone();
    let mut out = scene.clone();
    out.cameras = placements
        .iter()
        .enumerate()
        .map(|(index, placement)| {
            let eye = placement.eye(work_point_in_world);
            let world_from_camera = look_at_frame(eye, *work_point_in_world, Vector3::z()).ok_or(
                PerturbError::BehindCamera {
                    camera: index,
                    what: "work point (the camera looks straight down)".into(),
                },
            )?;
            let mut camera = template.clone();
            camera.world_from_camera = world_from_camera;
            camera.seed = template.seed + index as u64;
            Ok(camera)
        })
        .collect::<Result<_, PerturbError>>()?;
    let had_regions = !scene.job.regions.is_empty();
    out.job.regions = if had_regions {
        (0..placements.len())
            .map(|camera| crate::scene::RegionSpec {
                camera,
                polygon_px: Vec::new(),
            })
            .collect()
    } else {
        Vec::new()
    };
    intent.redo(&mut out)?;
    redraw_regions(&mut out)?;
    out.job.regions.retain(|r| r.polygon_px.len() >= 3);
    Ok(out)
}

/// One pair of the layout grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayoutPair {
    pub first_azimuth_deg: f64,
    pub second_azimuth_deg: f64,
    pub elevation_deg: f64,
}

impl LayoutPair {
    /// The two placements, `distance_mm` from the work point.
    pub fn placements(&self, distance_mm: f64) -> [CameraPlacement; 2] {
        [self.first_azimuth_deg, self.second_azimuth_deg].map(|azimuth_deg| CameraPlacement {
            azimuth_deg,
            elevation_deg: self.elevation_deg,
            distance_mm,
        })
    }
}

/// The layout grid: camera pairs at azimuths every 30 degrees from -150 to +150, 60, 90 or 120
/// degrees apart, at elevations 40, 55 and 70 degrees (72 pairs).
pub fn layout_grid() -> Vec<LayoutPair> {
    let azimuths: Vec<f64> = (-5..=5).map(|k| 30.0 * f64::from(k)).collect();
    let mut out = Vec::new();
    for elevation_deg in [40.0, 55.0, 70.0] {
        for apart in [60.0, 90.0, 120.0] {
            for &first in &azimuths {
                let second = first + apart;
                if second <= 150.0 + 1e-9 {
                    out.push(LayoutPair {
                        first_azimuth_deg: first,
                        second_azimuth_deg: second,
                        elevation_deg,
                    });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_has_72_pairs_inside_the_azimuth_range() {
        let grid = layout_grid();
        assert_eq!(grid.len(), 72);
        for pair in &grid {
            let apart = pair.second_azimuth_deg - pair.first_azimuth_deg;
            assert!([60.0, 90.0, 120.0].contains(&apart));
            assert!(pair.first_azimuth_deg >= -150.0 && pair.second_azimuth_deg <= 150.0);
        }
    }
}
