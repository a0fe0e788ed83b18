//! The tool on the faceplate: its tool point frame and the visual markers the cameras track
//! (camera-space manipulation, paper eq 1, 2, uses the markers' positions from nominal FK).

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

/// One visual marker fixed to the tool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Identifier the vision code uses to tell markers apart.
    pub id: u32,
    /// Centre of the marker in the faceplate frame, mm.
    pub position_in_flange_mm: Point3<f64>,
    /// Radius of the (spherical or disc) marker, mm.
    pub radius_mm: f64,
}

/// The tool: tool point frame (z along the tool axis) and markers, all in the faceplate frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tool {
    /// The tool point frame in the faceplate frame, mm.
    pub flange_from_tcp: Isometry3<f64>,
    /// Markers on the tool.
    pub markers: Vec<Marker>,
}

impl Default for Tool {
    /// No tool: the tool point is the faceplate centre, no markers.
    fn default() -> Self {
        Self {
            flange_from_tcp: Isometry3::identity(),
            markers: Vec::new(),
        }
    }
}
