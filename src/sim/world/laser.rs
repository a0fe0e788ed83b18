//! The laser diffraction head: a grid x grid (7 x 7) matrix of beams cast against everything in
//! the world (workpiece, table, arm, tool); each beam's first hit is a spot centre, and a beam
//! may miss.
//!
//! Beam model (a crossed diffraction grating): the beam of column i and row j (both counted
//! from the centre, -3..=3 for a 7x7 head) has direction cosines
//! (sin(i * pitch), sin(j * pitch), sqrt(1 - ...)) along the head's x, y and z axes; the
//! central beam runs along the head's +z.
//!
//! The beams start from [`LaserSpec::world_from_head`]: where the cell put a fixed head, or,
//! for a head the arm carries, where [`World::carry_laser`] (called by [`World::set_arm`])
//! last put it for the flange pose.

use nalgebra::{Unit, Vector3};

use super::{RayHit, World};
use crate::scene::LaserSpec;

/// The longest beam considered, mm.
pub const MAX_RANGE_MM: f64 = 20_000.0;

/// One beam of the grid and what it hit.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserBeam {
    /// Row (head y, 0 at the most negative) and column (head x), 0..grid.
    pub row: usize,
    pub col: usize,
    pub direction_in_world: Unit<Vector3<f64>>,
    /// The spot centre: the beam's first hit; `None` when it hits nothing.
    pub hit: Option<RayHit>,
}

/// The beam directions in the head frame, row-major (row = head y index, col = head x index).
pub fn beam_directions_in_head(
    grid: u32,
    pitch_rad: f64,
) -> Vec<(usize, usize, Unit<Vector3<f64>>)> {
    let n = grid as usize;
    let c = (grid as f64 - 1.0) / 2.0;
    let mut out = Vec::with_capacity(n * n);
    for row in 0..n {
        for col in 0..n {
            let kx = ((col as f64 - c) * pitch_rad).sin();
            let ky = ((row as f64 - c) * pitch_rad).sin();
            let kz = (1.0 - kx * kx - ky * ky).max(0.0).sqrt();
            out.push((row, col, Unit::new_normalize(Vector3::new(kx, ky, kz))));
        }
    }
    out
}

/// Cast every beam of `laser` into `world`: grid^2 beams, row-major. The renderer's spots
/// come from the hits ([`World::laser_spots`]).
pub fn cast_laser(world: &World, laser: &LaserSpec) -> Vec<LaserBeam> {
    let origin = laser.world_from_head.translation.vector.into();
    beam_directions_in_head(laser.grid, laser.pitch_rad)
        .into_iter()
        .map(|(row, col, d_head)| {
            let d = laser.world_from_head.rotation * d_head;
            LaserBeam {
                row,
                col,
                direction_in_world: d,
                hit: world.cast_ray(&origin, &d, MAX_RANGE_MM),
            }
        })
        .collect()
}
