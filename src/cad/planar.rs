//! The CAD path traced in the plane: vertices, dense points along lines and arcs, the
//! closedness check, and the turn the planar path implies at its closing corner (where the
//! last segment meets the first).

use std::f64::consts::PI;

use nalgebra::Vector2;

use super::{CLOSED_TOLERANCE_MM, CadError, CadPath, Segment};

/// A point of the path traced in the plane, with its heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarPoint {
    /// Index of the segment it lies on, from 0.
    pub segment: usize,
    /// Arc length from the start of its segment, mm.
    pub s_mm: f64,
    pub position_mm: Vector2<f64>,
    /// Heading, radians counter-clockwise from +x.
    pub heading_rad: f64,
}

/// Where a segment run for `s_mm` from `start` with heading `heading_rad` (after its turn)
/// ends: the exact planar line or circular arc.
fn planar_advance(
    segment: &Segment,
    start: Vector2<f64>,
    heading_rad: f64,
    s_mm: f64,
) -> Vector2<f64> {
    let curvature = segment.curvature_per_mm();
    if curvature == 0.0 {
        return start + s_mm * Vector2::new(heading_rad.cos(), heading_rad.sin());
    }
    let end_heading = heading_rad + curvature * s_mm;
    start
        + Vector2::new(
            end_heading.sin() - heading_rad.sin(),
            heading_rad.cos() - end_heading.cos(),
        ) / curvature
}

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
            vertex = planar_advance(segment, vertex, heading, segment.length_mm);
            heading += segment.sweep_rad();
            vertices.push(vertex);
        }
        vertices
    }

    /// Points along the path traced in the plane as [`Self::planar_vertices`] does, at most
    /// `spacing_mm` apart along every segment (both ends of every segment included): the
    /// outline's footprint, arcs included.
    pub fn planar_points(&self, heading_rad: f64, spacing_mm: f64) -> Vec<PlanarPoint> {
        let spacing_mm = if spacing_mm.is_finite() && spacing_mm > 0.0 {
            spacing_mm
        } else {
            1.0
        };
        let mut points = Vec::new();
        let mut vertex = Vector2::zeros();
        let mut heading = heading_rad;
        for (index, segment) in self.segments.iter().enumerate() {
            heading += segment.turn_rad;
            let steps = (segment.length_mm / spacing_mm).ceil().max(1.0) as usize;
            for step in 0..=steps {
                let s_mm = segment.length_mm * step as f64 / steps as f64;
                points.push(PlanarPoint {
                    segment: index,
                    s_mm,
                    position_mm: planar_advance(segment, vertex, heading, s_mm),
                    heading_rad: heading + segment.curvature_per_mm() * s_mm,
                });
            }
            vertex = planar_advance(segment, vertex, heading, segment.length_mm);
            heading += segment.sweep_rad();
        }
        points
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
    /// sum of all turns and arc sweeps).
    pub fn corner_turns_rad(&self) -> Vec<f64> {
        let mut turns: Vec<f64> = self
            .segments
            .iter()
            .skip(1)
            .map(|segment| normalize_turn_rad(segment.turn_rad))
            .collect();
        if let Some(first) = self.segments.first() {
            let total = self.total_heading_change_rad();
            turns.push(normalize_turn_rad(first.turn_rad - total));
        }
        turns
    }
}
