//! The job's `[scan]` table: where the laser head sits, as written and validated.

use super::*;

/// How the laser head is mounted, as written (`[scan]`; default: `mount = "fixed"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanFile {
    /// fixed (in the cell: one patch where the head points) or tool (carried by the arm:
    /// patches along the outline).
    pub mount: String,
    /// tool: the head's origin in the flange frame, mm (its nominal mounting).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laser_in_flange_mm: Option<[f64; 3]>,
    /// tool: the central beam's direction in the flange frame (default +z, along the torch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laser_direction_in_flange: Option<[f64; 3]>,
    /// tool: the head's distance to the part along its central beam at each patch, mm
    /// (default 300).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standoff_mm: Option<f64>,
    /// tool: the most patches a run may take (default 64).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_patches: Option<usize>,
    /// tool: the surface over the patches: blend (default: each patch's spline, blended) or
    /// spline (one fit over every spot, as `[surface]` says).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
}

/// The `[scan]` table, validated.
pub(super) fn scan(c: &Check, raw: Option<&ScanFile>) -> Result<ScanSpec, SceneError> {
    let Some(raw) = raw else {
        return Ok(ScanSpec::Fixed);
    };
    let tool_keys = raw.laser_in_flange_mm.is_some()
        || raw.laser_direction_in_flange.is_some()
        || raw.standoff_mm.is_some()
        || raw.max_patches.is_some()
        || raw.surface.is_some();
    match raw.mount.as_str() {
        "fixed" if tool_keys => Err(c.err(
            "scan",
            "laser_in_flange_mm, laser_direction_in_flange, standoff_mm, max_patches or surface",
            "only mount = \"tool\" takes them: a fixed head is where the cell put it",
        )),
        "fixed" => Ok(ScanSpec::Fixed),
        "tool" => {
            let origin = raw.laser_in_flange_mm.ok_or_else(|| {
                c.err(
                    "scan.laser_in_flange_mm",
                    "missing",
                    "a tool-mounted head needs its origin in the flange frame, mm, e.g. [90.0, 0.0, 60.0]",
                )
            })?;
            if origin.iter().any(|v| !v.is_finite() || v.abs() > 2000.0) {
                return Err(c.err(
                    "scan.laser_in_flange_mm",
                    format!("{origin:?}"),
                    "must be finite and within 2000 mm of the flange",
                ));
            }
            let direction = raw.laser_direction_in_flange.unwrap_or([0.0, 0.0, 1.0]);
            let direction = nalgebra::Vector3::from(direction);
            let direction = (direction.iter().all(|v| v.is_finite()))
                .then(|| nalgebra::Unit::try_new(direction, 1e-9))
                .flatten()
                .ok_or_else(|| {
                    c.err(
                        "scan.laser_direction_in_flange",
                        format!("{:?}", raw.laser_direction_in_flange.unwrap_or_default()),
                        "must be a finite direction, not zero",
                    )
                })?;
            let standoff_mm = c.range(
                "scan.standoff_mm",
                raw.standoff_mm.unwrap_or(DEFAULT_STANDOFF_MM),
                20.0,
                3000.0,
                false,
            )?;
            let max_patches = raw.max_patches.unwrap_or(DEFAULT_MAX_PATCHES);
            if !(1..=500).contains(&max_patches) {
                return Err(c.err("scan.max_patches", max_patches, "must be 1 ..= 500"));
            }
            let surface = match raw.surface.as_deref() {
                None | Some("blend") => ScanSurface::Blend,
                Some("spline") => ScanSurface::Spline,
                Some(other) => {
                    return Err(c.err(
                        "scan.surface",
                        format!("\"{other}\""),
                        "must be blend (each patch's spline, blended) or spline (one fit over every spot)",
                    ));
                }
            };
            Ok(ScanSpec::Tool(ToolScan {
                origin_in_flange: origin.into(),
                direction_in_flange: direction,
                standoff_mm,
                max_patches,
                surface,
            }))
        }
        other => Err(c.err(
            "scan.mount",
            format!("\"{other}\""),
            "must be fixed (a head in the cell) or tool (carried by the arm)",
        )),
    }
}

/// The `[scan]` table as the job file writes it (`None` for a fixed head).
pub(super) fn scan_file(scan: &ScanSpec) -> Option<ScanFile> {
    match scan {
        ScanSpec::Fixed => None,
        ScanSpec::Tool(tool) => Some(ScanFile {
            mount: "tool".into(),
            laser_in_flange_mm: Some(tool.origin_in_flange.coords.into()),
            laser_direction_in_flange: Some(tool.direction_in_flange.into_inner().into()),
            standoff_mm: Some(tool.standoff_mm),
            max_patches: Some(tool.max_patches),
            surface: (tool.surface != ScanSurface::Blend).then(|| tool.surface.name().to_owned()),
        }),
    }
}
