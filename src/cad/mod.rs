//! CAD paths (paper Fig. 2): segments of length r_i, turn theta_i, height z_i, speed and
//! process flag, each a straight line or a circular arc; validation, the closedness check in
//! the plane, and reversal (eq 7).
//!
//! Map of the module:
//! - [`Segment`], [`Arc`], [`CadPath`]: the path as data (turns in radians inside, degrees in
//!   files);
//! - `load`: the TOML format (`[[segment]]` tables, optional `[defaults]`) and its errors;
//!   a path file ending in `.dxf` is read by [`dxf`] instead;
//! - [`dxf`]: one closed outline of a DXF drawing (lines, arcs, circles, polylines with
//!   bulges, ellipses and splines as arcs) as a CAD path;
//! - `planar`: tracing the path in the plane, the closedness check (1e-6 mm) and the turn the
//!   planar path implies at its closing corner;
//! - `reverse`: eq 7, the same closed path run backwards from the same start point.
//!
//! Conventions (DESIGN section 4): theta_i is the heading change *before* segment i,
//! counter-clockwise seen from outside the surface; theta_1 is relative to the selected
//! reference direction. Vertex 0 is the start, vertex i the end of segment i. An arc of
//! radius R bends left (counter-clockwise seen from outside) or right along its whole length:
//! on a surface it is the curve of constant geodesic curvature 1/R; its sweep is length / R,
//! and a tangent arc has turn 0 at its start.

pub mod dxf;
mod load;
mod planar;
mod reverse;

pub use load::{CLOSED_TOLERANCE_MM, CadError, is_dxf};
pub use planar::{PlanarPoint, normalize_turn_rad};

/// Which way an arc bends, seen from outside the surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArcSide {
    /// Counter-clockwise: the tangent turns towards the left.
    Left,
    /// Clockwise.
    Right,
}

impl ArcSide {
    /// The other side (an arc run backwards bends the other way).
    pub fn opposite(self) -> ArcSide {
        match self {
            ArcSide::Left => ArcSide::Right,
            ArcSide::Right => ArcSide::Left,
        }
    }

    /// The name used in files: "left" or "right".
    pub fn name(self) -> &'static str {
        match self {
            ArcSide::Left => "left",
            ArcSide::Right => "right",
        }
    }
}

/// The bend of an arc segment: its radius and the side it bends to. The sweep is the
/// segment's length over the radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    /// R: radius, mm (> 0); the geodesic curvature on the surface is 1 / R.
    pub radius_mm: f64,
    pub side: ArcSide,
}

/// One CAD segment (paper Fig. 2): a straight line, or a circular arc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// r_i: length, mm (> 0); for an arc its arc length, radius times sweep.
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
    /// `None` for a straight segment (a geodesic on the surface); an arc's radius and side.
    pub arc: Option<Arc>,
}

impl Segment {
    /// The signed geodesic curvature along the segment, 1/mm: 0 for a line, +1/R for an arc
    /// bending left, -1/R for one bending right.
    pub fn curvature_per_mm(&self) -> f64 {
        match self.arc {
            None => 0.0,
            Some(Arc {
                radius_mm,
                side: ArcSide::Left,
            }) => 1.0 / radius_mm,
            Some(Arc {
                radius_mm,
                side: ArcSide::Right,
            }) => -1.0 / radius_mm,
        }
    }

    /// The heading change along the segment, radians: the signed sweep of an arc, 0 for a line.
    pub fn sweep_rad(&self) -> f64 {
        match self.arc {
            None => 0.0,
            Some(arc) => {
                let sweep = self.length_mm / arc.radius_mm;
                match arc.side {
                    ArcSide::Left => sweep,
                    ArcSide::Right => -sweep,
                }
            }
        }
    }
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

    /// The heading change of the whole path in the plane, radians: every turn and every arc's
    /// sweep (2 pi for a closed outline run counter-clockwise once).
    pub fn total_heading_change_rad(&self) -> f64 {
        self.segments
            .iter()
            .map(|segment| segment.turn_rad + segment.sweep_rad())
            .sum()
    }

    /// Whether any segment is an arc.
    pub fn has_arcs(&self) -> bool {
        self.segments.iter().any(|segment| segment.arc.is_some())
    }
}
