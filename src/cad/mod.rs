//! CAD paths (paper Fig. 2): segments of length r_i, turn theta_i, height z_i, speed and
//! process flag; validation, the closedness check in the plane, and reversal (eq 7).
//!
//! Map of the module:
//! - [`Segment`], [`CadPath`]: the path as data (turns in radians inside, degrees in files);
//! - `load`: the TOML format (`[[segment]]` tables, optional `[defaults]`) and its errors;
//! - `planar`: tracing the path in the plane, the closedness check (1e-6 mm) and the turn the
//!   planar path implies at its closing corner;
//! - `reverse`: eq 7, the same closed path run backwards from the same start point.
//!
//! Conventions (DESIGN section 4): theta_i is the heading change *before* segment i,
//! counter-clockwise seen from outside the surface; theta_1 is relative to the selected
//! reference direction. Vertex 0 is the start, vertex i the end of segment i.

mod load;
mod planar;
mod reverse;

pub use load::{CLOSED_TOLERANCE_MM, CadError};
pub use planar::normalize_turn_rad;

/// One straight CAD segment (paper Fig. 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// r_i: length, mm (> 0).
    pub length_mm: f64,
    /// theta_i: heading change before the segment, radians, counter-clockwise seen from outside
    /// the surface (`turn_deg` in files, in (-360, 360]).
    pub turn_rad: f64,
    /// z_i: tool height above the surface along the segment, mm.
    pub height_mm: f64,
    /// Tool speed along the segment, mm/s (> 0).
    pub speed_mm_s: f64,
    /// Whether the process (cut, weld) is on along the segment.
    pub process: bool,
}

/// A CAD path: segments traced one after the other from a start point and reference direction.
#[derive(Debug, Clone, PartialEq)]
pub struct CadPath {
    pub segments: Vec<Segment>,
}

impl CadPath {
    /// Number of segments n.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    /// Whether the path has no segments (a loaded path never is).
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// Sum of the segment lengths, mm.
    pub fn total_length_mm(&self) -> f64 {
        self.segments.iter().map(|segment| segment.length_mm).sum()
    }
}
