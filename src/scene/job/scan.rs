//! The job's `[scan]` table: where the laser head sits, as written and validated.

use super::*;
use crate::robot::pan_tilt::PanTiltHead;
use crate::scene::validate::pan_tilt_drive;

/// How the laser head is mounted, as written (`[scan]`; default: `mount = "fixed"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanFile {
    /// fixed (in the cell: one patch where the head points), tool (carried by the arm:
    /// patches along the outline) or pan_tilt (on two axes in the cell, driven by group
    /// outputs: patches along the outline, the arm at home).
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
    /// pan_tilt: where the head's two axes meet, in the robot's base frame, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pivot_in_base_mm: Option<[f64; 3]>,
    /// pan_tilt: the group output (and input) of the pan axis (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pan_port: Option<u32>,
    /// pan_tilt: the group output (and input) of the tilt axis (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_port: Option<u32>,
    /// pan_tilt: the drive's counts per degree (default 100).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts_per_deg: Option<f64>,
    /// pan_tilt: the drive's count at an axis's zero (default 32768).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_count: Option<u32>,
    /// pan_tilt: the pan axis's range, degrees (default [-170, 170]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pan_limits_deg: Option<[f64; 2]>,
    /// pan_tilt: the tilt axis's range from straight down, degrees (default [-60, 60]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_limits_deg: Option<[f64; 2]>,
    /// tool, pan_tilt: the most patches a run may take (default 64).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_patches: Option<usize>,
    /// tool, pan_tilt: the surface over the patches: blend (default: each patch's spline, blended) or
    /// spline (one fit over every spot, as `[surface]` says).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
}

impl ScanFile {
    /// A `[scan]` of `mount` with every other key left to its default.
    pub fn mount(mount: &str) -> Self {
        ScanFile {
            mount: mount.into(),
            laser_in_flange_mm: None,
            laser_direction_in_flange: None,
            standoff_mm: None,
            pivot_in_base_mm: None,
            pan_port: None,
            tilt_port: None,
            counts_per_deg: None,
            zero_count: None,
            pan_limits_deg: None,
            tilt_limits_deg: None,
            max_patches: None,
            surface: None,
        }
    }
}

/// The `[scan]` table, validated.
pub(super) fn scan(c: &Check, raw: Option<&ScanFile>) -> Result<ScanSpec, SceneError> {
    let Some(raw) = raw else {
        return Ok(ScanSpec::Fixed);
    };
    let tool_keys = [
        ("laser_in_flange_mm", raw.laser_in_flange_mm.is_some()),
        (
            "laser_direction_in_flange",
            raw.laser_direction_in_flange.is_some(),
        ),
        ("standoff_mm", raw.standoff_mm.is_some()),
    ];
    let pan_tilt_keys = [
        ("pivot_in_base_mm", raw.pivot_in_base_mm.is_some()),
        ("pan_port", raw.pan_port.is_some()),
        ("tilt_port", raw.tilt_port.is_some()),
        ("counts_per_deg", raw.counts_per_deg.is_some()),
        ("zero_count", raw.zero_count.is_some()),
        ("pan_limits_deg", raw.pan_limits_deg.is_some()),
        ("tilt_limits_deg", raw.tilt_limits_deg.is_some()),
    ];
    let scan_keys = [
        ("max_patches", raw.max_patches.is_some()),
        ("surface", raw.surface.is_some()),
    ];
    let refuse = |keys: &[(&str, bool)], why: &str| match keys.iter().find(|(_, given)| *given) {
        Some((key, _)) => Err(c.err(&format!("scan.{key}"), "given", why)),
        None => Ok(()),
    };
    match raw.mount.as_str() {
        "fixed" => {
            let why = "a fixed head (mount = \"fixed\") takes none: it is where the cell put it";
            refuse(&tool_keys, why)?;
            refuse(&pan_tilt_keys, why)?;
            refuse(&scan_keys, why)?;
            Ok(ScanSpec::Fixed)
        }
        "pan_tilt" => {
            refuse(
                &tool_keys,
                "only mount = \"tool\" takes it: a pan-tilt head stands at pivot_in_base_mm",
            )?;
            pan_tilt(c, raw)
        }
        "tool" => {
            refuse(
                &pan_tilt_keys,
                "only mount = \"pan_tilt\" takes it: the arm carries a tool-mounted head",
            )?;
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
            let (max_patches, surface) = patches(c, raw)?;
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
            "must be fixed (a head in the cell), tool (carried by the arm) or pan_tilt (on two axes in the cell, driven by group outputs)",
        )),
    }
}

/// `max_patches` and `surface` of a scanning head.
fn patches(c: &Check, raw: &ScanFile) -> Result<(usize, ScanSurface), SceneError> {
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
    Ok((max_patches, surface))
}

/// A pan-tilt head's `[scan]`: its pivot in the base frame, its drive's ports and encoding,
/// its axes' ranges.
fn pan_tilt(c: &Check, raw: &ScanFile) -> Result<ScanSpec, SceneError> {
    let pivot = raw.pivot_in_base_mm.ok_or_else(|| {
        c.err(
            "scan.pivot_in_base_mm",
            "missing",
            "a pan-tilt head needs the point where its axes meet, in the robot's base frame, mm, e.g. [900.0, 0.0, 700.0]",
        )
    })?;
    let mut head = PanTiltHead::at(c.point("scan.pivot_in_base_mm", pivot)?);
    pan_tilt_drive(
        c,
        "scan",
        [raw.pan_port, raw.tilt_port],
        raw.counts_per_deg,
        raw.zero_count,
        &mut head,
    )?;
    let range = |key: &str, given: Option<[f64; 2]>, default: [f64; 2], widest: f64| {
        let [lo, hi] = given.unwrap_or(default);
        if lo.is_finite() && hi.is_finite() && -widest <= lo && lo < hi && hi <= widest {
            Ok([lo, hi])
        } else {
            Err(c.err(
                &format!("scan.{key}"),
                format!("[{lo}, {hi}]"),
                &format!(
                    "must be [lowest, highest] degrees, lowest below highest, within +-{widest}"
                ),
            ))
        }
    };
    head.pan_limits_deg = range(
        "pan_limits_deg",
        raw.pan_limits_deg,
        head.pan_limits_deg,
        180.0,
    )?;
    head.tilt_limits_deg = range(
        "tilt_limits_deg",
        raw.tilt_limits_deg,
        head.tilt_limits_deg,
        89.0,
    )?;
    let (max_patches, surface) = patches(c, raw)?;
    Ok(ScanSpec::PanTilt(PanTiltScan {
        head,
        max_patches,
        surface,
    }))
}

/// The `[scan]` table as the job file writes it (`None` for a fixed head).
pub(super) fn scan_file(scan: &ScanSpec) -> Option<ScanFile> {
    match scan {
        ScanSpec::Fixed => None,
        ScanSpec::Tool(tool) => Some(ScanFile {
            laser_in_flange_mm: Some(tool.origin_in_flange.coords.into()),
            laser_direction_in_flange: Some(tool.direction_in_flange.into_inner().into()),
            standoff_mm: Some(tool.standoff_mm),
            max_patches: Some(tool.max_patches),
            surface: (tool.surface != ScanSurface::Blend).then(|| tool.surface.name().to_owned()),
            ..ScanFile::mount("tool")
        }),
        ScanSpec::PanTilt(pan_tilt) => {
            let head = &pan_tilt.head;
            Some(ScanFile {
                pivot_in_base_mm: Some(head.pivot_mm.coords.into()),
                pan_port: Some(head.pan_port),
                tilt_port: Some(head.tilt_port),
                counts_per_deg: Some(head.counts_per_deg),
                zero_count: Some(head.zero_count),
                pan_limits_deg: Some(head.pan_limits_deg),
                tilt_limits_deg: Some(head.tilt_limits_deg),
                max_patches: Some(pan_tilt.max_patches),
                surface: (pan_tilt.surface != ScanSurface::Blend)
                    .then(|| pan_tilt.surface.name().to_owned()),
                ..ScanFile::mount("pan_tilt")
            })
        }
    }
}
