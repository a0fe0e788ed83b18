//! The laser head a composed scene gets: fixed in the cell above the work point, its pitch
//! covering the path with one patch, or carried by the arm beside the torch, its pitch making
//! one patch [`TOOL_PATCH_WIDTH_MM`] wide at the standoff, the scan taking patches along the
//! outline (the scene's `[laser] mount = "tool"` and the job's `[scan]`).

use nalgebra::{Point3, Unit, Vector3};

use super::{LASER_GRID, PathLayout, grid_half_span_mm, round_to};
use crate::author::{
    AuthorError, AuthorOptions, FIXED_PITCH_NOTE_DEG, HeadMount, LASER_ABOVE_WORK_POINT_MM,
    MAX_PITCH_DEG, TOOL_LASER_DIRECTION_IN_FLANGE, TOOL_LASER_IN_FLANGE_MM, TOOL_PATCH_WIDTH_MM,
};
use crate::cad::CadPath;
use crate::maneuver::scan::{DEFAULT_MAX_PATCHES, ToolScan};
use crate::scene::job::ScanFile;
use crate::scene::schema::{LaserFile, SceneFile};

/// The most patches a job allows, whatever its outline's length (the scene's rule).
const MOST_PATCHES: usize = 500;

/// Edge pitches from the grid's centre to its outermost row (3 for the 7x7 head).
fn edge_pitches() -> f64 {
    f64::from((LASER_GRID - 1) / 2)
}

/// The laser head of a composed scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::author) enum Head {
    /// In the cell, [`LASER_ABOVE_WORK_POINT_MM`] above the work point looking down.
    Fixed { pitch_deg: f64 },
    /// On the arm at [`TOOL_LASER_IN_FLANGE_MM`], its beam along
    /// [`TOOL_LASER_DIRECTION_IN_FLANGE`].
    Tool {
        pitch_deg: f64,
        standoff_mm: f64,
        /// One patch's width (6 pitches) at the standoff, mm.
        patch_width_mm: f64,
        max_patches: usize,
    },
}

impl Head {
    /// The head `options` ask for over `path`, and what the user may want to know about it:
    /// a fixed head whose pitch passes [`FIXED_PITCH_NOTE_DEG`] gets a suggestion, one that
    /// would pass [`MAX_PITCH_DEG`] is refused.
    pub fn new(
        options: &AuthorOptions,
        path: &PathLayout,
        cad: &CadPath,
    ) -> Result<(Head, Vec<String>), AuthorError> {
        match options.laser_mount {
            HeadMount::Fixed => {
                let pitch_deg = path.pitch_deg();
                if pitch_deg > MAX_PITCH_DEG {
                    return Err(AuthorError::TooLargeForFixedHead {
                        radius_mm: path.radius_mm,
                        above_mm: LASER_ABOVE_WORK_POINT_MM,
                        pitch_deg,
                        max_deg: MAX_PITCH_DEG,
                    });
                }
                let mut advice = Vec::new();
                if pitch_deg > FIXED_PITCH_NOTE_DEG {
                    let spacing_mm = LASER_ABOVE_WORK_POINT_MM * pitch_deg.to_radians().tan();
                    advice.push(format!(
                        "the path (up to {:.0} mm from its centre) is large for one patch of a fixed head: at pitch {pitch_deg} deg its spots stand {spacing_mm:.0} mm apart at the work point; --laser-mount tool carries the head on the arm and takes patches about {TOOL_PATCH_WIDTH_MM} mm wide along the outline",
                        path.radius_mm
                    ));
                }
                Ok((Head::Fixed { pitch_deg }, advice))
            }
            HeadMount::Tool => {
                let standoff_mm = options.standoff_mm;
                let half_angle_rad = (TOOL_PATCH_WIDTH_MM / 2.0 / standoff_mm).atan();
                let pitch_deg = ((half_angle_rad.to_degrees() / edge_pitches() * 100.0).ceil()
                    / 100.0)
                    .min(MAX_PITCH_DEG);
                let patch_width_mm =
                    2.0 * standoff_mm * (edge_pitches() * pitch_deg.to_radians()).tan();
                let max_patches = ((4.0 * cad.total_length_mm() / patch_width_mm).ceil() as usize)
                    .clamp(DEFAULT_MAX_PATCHES, MOST_PATCHES);
                Ok((
                    Head::Tool {
                        pitch_deg,
                        standoff_mm,
                        patch_width_mm,
                        max_patches,
                    },
                    Vec::new(),
                ))
            }
        }
    }

    /// Half the span of the grid where it meets the part (3 pitches), mm: at the work point
    /// for a fixed head, at the standoff for one on the arm.
    pub fn half_span_mm(&self) -> f64 {
        match *self {
            Head::Fixed { pitch_deg } => grid_half_span_mm(pitch_deg),
            Head::Tool { patch_width_mm, .. } => patch_width_mm / 2.0,
        }
    }

    /// The head the composition casts while it lays the scene out: a fixed head as it will
    /// be written; for one on the arm, the patch it takes at the work point (the head its
    /// standoff above it, looking down), which the regions' spot count checks.
    pub fn draft_laser(&self, work_point: &Point3<f64>) -> LaserFile {
        match *self {
            Head::Fixed { pitch_deg } => {
                super::laser_file(work_point, LASER_ABOVE_WORK_POINT_MM, pitch_deg)
            }
            Head::Tool {
                pitch_deg,
                standoff_mm,
                ..
            } => super::laser_file(work_point, standoff_mm, pitch_deg),
        }
    }

    /// The nominal mounting the job knows (`None` for a fixed head).
    pub fn tool_scan(&self) -> Option<ToolScan> {
        match *self {
            Head::Fixed { .. } => None,
            Head::Tool {
                standoff_mm,
                max_patches,
                ..
            } => Some(ToolScan {
                origin_in_flange: Point3::from(TOOL_LASER_IN_FLANGE_MM),
                direction_in_flange: Unit::new_normalize(Vector3::from(
                    TOOL_LASER_DIRECTION_IN_FLANGE,
                )),
                standoff_mm,
                max_patches,
                surface: crate::maneuver::scan::ScanSurface::Blend,
            }),
        }
    }

    /// Put the head into the scene file as it will be written: a head on the arm replaces
    /// the draft's fixed one, and the inline job gets its `[scan]`.
    pub fn mount_on(&self, file: &mut SceneFile) {
        if let Head::Tool {
            pitch_deg,
            standoff_mm,
            max_patches,
            ..
        } = *self
        {
            file.laser = LaserFile {
                mount: Some("tool".to_string()),
                position_mm: None,
                position_in_flange_mm: Some(TOOL_LASER_IN_FLANGE_MM),
                direction_in_flange: Some(TOOL_LASER_DIRECTION_IN_FLANGE),
                look_at_mm: None,
                rpy_deg: None,
                up: None,
                ..file.laser.clone()
            };
            file.laser.pitch_deg = pitch_deg;
            let mut scan = ScanFile::mount("tool");
            scan.laser_in_flange_mm = Some(TOOL_LASER_IN_FLANGE_MM);
            scan.laser_direction_in_flange = Some(TOOL_LASER_DIRECTION_IN_FLANGE);
            scan.standoff_mm = Some(round_to(standoff_mm, 3));
            scan.max_patches = Some(max_patches);
            file.scan = Some(scan);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::author::PartSource;

    #[test]
    fn a_tool_heads_patch_is_about_ninety_mm_wide_at_its_standoff() {
        let cad = CadPath::load(Path::new("scenes/paths/circle420.toml")).unwrap();
        let path = PathLayout::new(&cad, 0.0);
        let mut options = AuthorOptions::new(
            PartSource::Sphere { radius_mm: 120.0 },
            "scenes/paths/circle420.toml",
            "x.toml",
        );
        options.laser_mount = HeadMount::Tool;
        for standoff_mm in [300.0, 350.0, 400.0] {
            options.standoff_mm = standoff_mm;
            let (head, advice) = Head::new(&options, &path, &cad).unwrap();
            let Head::Tool {
                pitch_deg,
                patch_width_mm,
                max_patches,
                ..
            } = head
            else {
                panic!("{head:?}");
            };
            // Three pitches either side of the central beam: 2 d tan(3 p).
            let width_mm = 2.0 * standoff_mm * (3.0 * pitch_deg).to_radians().tan();
            assert!((width_mm - patch_width_mm).abs() < 1e-9);
            assert!((90.0..90.6).contains(&patch_width_mm), "{patch_width_mm}");
            // Four patches per patch width of the 1319.5 mm circle: 59, at least 64.
            assert_eq!(max_patches, 64);
            assert!(advice.is_empty());
        }
        // A fixed head cannot cover the circle with one patch.
        options.laser_mount = HeadMount::Fixed;
        assert!(matches!(
            Head::new(&options, &path, &cad),
            Err(AuthorError::TooLargeForFixedHead { .. })
        ));
    }
}
