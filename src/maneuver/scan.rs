//! Scanning an outline larger than one laser patch: where the laser head sits (the job's
//! `[scan]`) and, for a head the arm carries, the patches taken along the outline.

/// Where the laser head sits, validated from `[scan]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScanSpec {
    /// In the cell, pointed at the work region once: one patch, and an outline beyond it is
    /// refused.
    Fixed,
    /// Carried by the arm: the maneuver takes patches along the outline.
    Tool(ToolScan),
}

/// A laser head carried by the arm, as the job knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolScan {
    /// The head's origin in the flange frame, mm.
    pub origin_in_flange: nalgebra::Point3<f64>,
    /// The central beam's direction in the flange frame (unit).
    pub direction_in_flange: nalgebra::Unit<nalgebra::Vector3<f64>>,
    /// Head to part along the central beam at each patch, mm.
    pub standoff_mm: f64,
    /// The most patches a run may take.
    pub max_patches: usize,
}

/// The default head-to-part distance of a tool-mounted laser, mm.
pub const DEFAULT_STANDOFF_MM: f64 = 300.0;

/// The default largest number of patches.
pub const DEFAULT_MAX_PATCHES: usize = 64;
