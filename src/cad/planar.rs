//! The CAD path traced in the plane: vertices, the closedness check, and the turn the planar
//! path implies at its closing corner (where the last segment meets the first).

use std::f64::consts::PI;

use nalgebra::Vector2;

use super::{CLOSED_TOLERANCE_MM, CadError, CadPath};

/// An angle brought into (-pi, pi].
pub fn normalize_turn_rad(angle_rad: f64) -> f64 {
    let wrapped = angle_rad.rem_euclid(2.0 * PI);
    if wrapped > PI {
        wrapped - 2.0 * PI
    } else {
        wrapped
    }
}

impl CadPath {
    /// The vertices of the path traced in the plane from the origin, the reference direction
    /// at `heading_rad` from +x (counter-clockwise): n + 1 points, the start first.
    pub fn planar_vertices(&self, heading_rad: f64) -> Vec<Vector2<f64>> {
        let mut vertices = Vec::with_capacity(self.segments.len() + 1);
        let mut vertex = Vector2::zeros();
        let mut heading = heading_rad;
        vertices.push(vertex);
        for segment in &self.segments {
            heading += segment.turn_rad;
            vertex += segment.length_mm * Vector2::new(heading.cos(), heading.sin());
            vertices.push(vertex);
        }
        vertices
    }

    /// Distance in the plane between the end of the path and its start, mm.
    pub fn planar_closure_gap_mm(&self) -> f64 {
        self.planar_vertices(0.0)
            .last()
            .map_or(0.0, |end| end.norm())
    }

    /// Whether the path closes in the plane within [`CLOSED_TOLERANCE_MM`].
    pub fn is_closed(&self) -> bool {
        self.planar_closure_gap_mm() <= CLOSED_TOLERANCE_MM
    }

    /// [`CadError::NotClosed`] unless the path closes in the plane.
    pub fn check_closed(&self) -> Result<(), CadError> {
        let gap_mm = self.planar_closure_gap_mm();
        if gap_mm <= CLOSED_TOLERANCE_MM {
            Ok(())
        } else {
            Err(CadError::NotClosed {
                gap_mm,
                tolerance_mm: CLOSED_TOLERANCE_MM,
            })
        }
    }

    /// The CAD turns at the n corners of the closed polygon, radians in (-pi, pi]: theta_2 ..
    /// theta_n at vertices 1 .. n-1, then the closing corner at the start vertex, where the
    /// planar path turns from the last segment's heading back to the first's (theta_1 minus the
    /// sum of all turns).
    pub fn corner_turns_rad(&self) -> Vec<f64> {
        let mut turns: Vec<f64> = self
            .segments
            .iter()
            .skip(1)
            .map(|segment| normalize_turn_rad(segment.turn_rad))
            .collect();
        if let Some(first) = self.segments.first() {
            let total: f64 = self.segments.iter().map(|segment| segment.turn_rad).sum();
            turns.push(normalize_turn_rad(first.turn_rad - total));
        }
        turns
    }
}
