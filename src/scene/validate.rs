//! Validation: the raw [`SceneFile`] to the validated [`Scene`]. Every check names the file, the
//! field, the value and what is accepted (`scenes/x.toml: camera[1].width_px = 0: must be at
//! least 16`). Degrees become radians here; rpy is R = Rz(yaw) Ry(pitch) Rx(roll).

use std::path::Path;

use nalgebra::{
    Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3,
};

use super::job::{JobFile, LensFile, OutputsFile, validate_job};
use super::realism::{
    DEFAULT_MARKER_PEAK, DEFAULT_SENSOR, DEFAULT_SPECKLE_CONTRAST, DEFAULT_SPOT_HALO_FRACTION,
    DEFAULT_SPOT_HALO_SIGMA_RATIO, DEFAULT_SPOT_INTENSITY_SPREAD, DEFAULT_SPOT_PEAK,
    DEFAULT_WORKSHOP_AMBIENT, default_lens,
};
use super::schema::{
    CalibrationFile, CameraBumpFile, CameraDriftFile, CameraFile, LaserFile, PoseFile, RegionFile,
    SceneFile, ToolFile,
};
use super::{
    CalibrationSpec, CameraBump, CameraDrift, CameraSpec, Job, LaserMount, LaserSpec, LightingSpec,
    MarkerSpec, RegionSpec, RobotSpec, Scene, SceneError, TableSpec, ToolSpec, flange_from_head,
};
use crate::maneuver::scan::ScanSpec;
use crate::optics::{BrownConrady, Lens, Sensor};

mod arm_motion;
mod controller;
mod laser_head;
mod principal_point;
use laser_head::laser;
pub(super) use laser_head::pan_tilt_drive;
use principal_point::principal_point_offset;
mod workpiece;

use workpiece::workpiece;

/// Largest coordinate accepted anywhere, mm (a cell is a few metres).
const MAX_COORD_MM: f64 = 100_000.0;

pub(super) struct Check<'a> {
    pub(super) file: &'a Path,
}

impl Check<'_> {
    pub(super) fn err(
        &self,
        field: &str,
        value: impl std::fmt::Display,
        accepted: &str,
    ) -> SceneError {
        SceneError::Invalid {
            file: self.file.to_path_buf(),
            field: field.to_string(),
            value: value.to_string(),
            accepted: accepted.to_string(),
        }
    }

    pub(super) fn point(&self, field: &str, v: [f64; 3]) -> Result<Point3<f64>, SceneError> {
        if v.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORD_MM) {
            Ok(Point3::new(v[0], v[1], v[2]))
        } else {
            Err(self.err(
                field,
                fmt3(v),
                "each coordinate must be finite and within +-100000 mm",
            ))
        }
    }

    fn angles(&self, field: &str, v: [f64; 3]) -> Result<Vector3<f64>, SceneError> {
        if v.iter().all(|c| c.is_finite() && c.abs() <= 720.0) {
            Ok(Vector3::new(v[0], v[1], v[2]).map(f64::to_radians))
        } else {
            Err(self.err(
                field,
                fmt3(v),
                "each angle must be finite and within +-720 deg",
            ))
        }
    }

    /// `lo < v <= hi` (open below) or `lo <= v <= hi` (closed).
    pub(super) fn range(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
        open_lo: bool,
    ) -> Result<f64, SceneError> {
        let ok = v.is_finite() && v <= hi && if open_lo { v > lo } else { v >= lo };
        if ok {
            Ok(v)
        } else {
            let accepted = if open_lo {
                format!("must be greater than {lo} and at most {hi}")
            } else {
                format!("must be between {lo} and {hi}")
            };
            Err(self.err(field, v, &accepted))
        }
    }

    fn pose(&self, field: &str, p: &PoseFile) -> Result<Isometry3<f64>, SceneError> {
        let t = self.point(&format!("{field}.position_mm"), p.position_mm)?;
        let rpy = self.angles(&format!("{field}.rpy_deg"), p.rpy_deg)?;
        Ok(pose_from_rpy(t, rpy))
    }

    /// A frame at `eye` looking at `target` (+z), x right, y down, `up` appearing up.
    fn look_at(
        &self,
        field: &str,
        eye: Point3<f64>,
        target: Point3<f64>,
        up: [f64; 3],
    ) -> Result<Isometry3<f64>, SceneError> {
        let forward = target - eye;
        if forward.norm() < 1e-6 {
            return Err(self.err(
                &format!("{field}.look_at_mm"),
                fmt3([target.x, target.y, target.z]),
                "must differ from position_mm",
            ));
        }
        let up_v = Vector3::new(up[0], up[1], up[2]);
        if !up_v.iter().all(|c| c.is_finite()) || up_v.norm() < 1e-9 {
            return Err(self.err(
                &format!("{field}.up"),
                fmt3(up),
                "must be a finite non-zero vector",
            ));
        }
        look_at_frame(eye, target, up_v).ok_or_else(|| {
            self.err(
                &format!("{field}.up"),
                fmt3(up),
                "must not be parallel to the viewing direction (look_at_mm - position_mm)",
            )
        })
    }
}

/// Rotation R = Rz(yaw) Ry(pitch) Rx(roll) and translation `t`, angles in radians.
pub fn pose_from_rpy(t: Point3<f64>, rpy_rad: Vector3<f64>) -> Isometry3<f64> {
    let r = UnitQuaternion::from_euler_angles(rpy_rad.x, rpy_rad.y, rpy_rad.z);
    Isometry3::from_parts(Translation3::from(t.coords), r)
}

/// The frame at `eye` with +z towards `target`, x right and y down in the picture when `up`
/// points up; `None` when `up` is parallel to the view direction or the points coincide.
pub fn look_at_frame(
    eye: Point3<f64>,
    target: Point3<f64>,
    up: Vector3<f64>,
) -> Option<Isometry3<f64>> {
    let z = (target - eye).try_normalize(1e-9)?;
    let x = z.cross(&up).try_normalize(1e-6 * up.norm().max(1e-300))?;
    let y = z.cross(&x);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Some(Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

pub(super) fn fmt3(v: [f64; 3]) -> String {
    format!("[{}, {}, {}]", v[0], v[1], v[2])
}

pub(super) fn fmt2(v: [f64; 2]) -> String {
    format!("[{}, {}]", v[0], v[1])
}

/// Validate a parsed scene; `file` names it in errors and anchors relative paths.
pub fn validate(raw: &SceneFile, file: &Path) -> Result<Scene, SceneError> {
    validate_with_job(raw, file, None)
}

/// [`validate`] with the job the scene names already loaded (`job`: a built-in scene whose
/// job file is embedded too); `None`: loaded from the file the scene names.
pub fn validate_with_job(
    raw: &SceneFile,
    file: &Path,
    job: Option<Job>,
) -> Result<Scene, SceneError> {
    let c = Check { file };
    let folder = file.parent().unwrap_or(Path::new(""));

    let workpiece = workpiece(&c, &raw.workpiece, folder)?;
    let table = match &raw.table {
        None => None,
        Some(t) => {
            let top = c.point("table.top_center_mm", t.top_center_mm)?;
            let s = t.size_mm;
            if !s
                .iter()
                .all(|v| v.is_finite() && *v > 0.0 && *v <= 20_000.0)
            {
                return Err(c.err(
                    "table.size_mm",
                    fmt3(s),
                    "each size must be greater than 0 and at most 20000 mm",
                ));
            }
            let albedo = c.range("table.albedo", t.albedo.unwrap_or(0.5), 0.0, 1.0, false)?;
            Some(TableSpec {
                top_center_in_world: top,
                size_mm: Vector3::new(s[0], s[1], s[2]),
                albedo,
            })
        }
    };
    if raw.cameras.is_empty() {
        return Err(c.err("camera", "[]", "at least one [[camera]] table is needed"));
    }
    let cameras = raw
        .cameras
        .iter()
        .enumerate()
        .map(|(i, cam)| camera(&c, i, cam))
        .collect::<Result<Vec<_>, _>>()?;
    let laser = laser(&c, &raw.laser, raw.seed)?;
    let lighting = LightingSpec {
        workshop_ambient: c.range(
            "lighting.workshop_ambient",
            raw.lighting
                .and_then(|l| l.workshop_ambient)
                .unwrap_or(DEFAULT_WORKSHOP_AMBIENT),
            0.0,
            1.0,
            false,
        )?,
        marker_peak: c.range(
            "lighting.marker_peak",
            raw.lighting
                .and_then(|l| l.marker_peak)
                .unwrap_or(DEFAULT_MARKER_PEAK),
            0.5,
            100.0,
            false,
        )?,
    };
    let job = scene_job(&c, raw, folder, &cameras, &laser, job)?;
    let controller = controller::controller(&c, raw.controller.as_ref())?;
    let robot = RobotSpec {
        world_from_base: c.pose("robot.world_from_base", &raw.robot.world_from_base)?,
        error_seed: raw.robot.error_seed,
        link_error_mm: c.range(
            "robot.link_error_mm",
            raw.robot.link_error_mm,
            0.0,
            10.0,
            false,
        )?,
        zero_offset_rad: c
            .range(
                "robot.zero_offset_deg",
                raw.robot.zero_offset_deg,
                0.0,
                5.0,
                false,
            )?
            .to_radians(),
        home_joints_rad: match raw.robot.home_joints_deg {
            None => None,
            Some(deg) => {
                let limits = &job.arm.limits;
                let mut rad = [0.0; 6];
                for (j, value) in deg.iter().enumerate() {
                    rad[j] = c
                        .range(
                            &format!("robot.home_joints_deg[{j}]"),
                            *value,
                            limits.min_rad[j].to_degrees(),
                            limits.max_rad[j].to_degrees(),
                            false,
                        )?
                        .to_radians();
                }
                Some(rad)
            }
        },
        motion: arm_motion::arm_motion(&c, &raw.robot, &job.arm.name)?,
    };
    Ok(Scene {
        file: file.to_path_buf(),
        seed: raw.seed,
        job,
        workpiece,
        table,
        robot,
        cameras,
        laser,
        lighting,
        controller,
    })
}

/// The scene's job: the file `job` names (and nothing of the job inline), or the inline keys
/// with the lenses of the scene's cameras and the laser's output. A named job must describe
/// the scene's cameras (count and frame sizes) and its laser output.
fn scene_job(
    c: &Check,
    raw: &SceneFile,
    folder: &Path,
    cameras: &[CameraSpec],
    laser: &LaserSpec,
    preloaded: Option<Job>,
) -> Result<Job, SceneError> {
    let Some(job_file) = &raw.job else {
        let missing = |key: &str, example: &str| {
            c.err(
                key,
                "missing",
                &format!("give {key} ({example}) or name a job file with job = \"jobs/x.toml\""),
            )
        };
        let inline = JobFile {
            arm: raw.arm.clone(),
            path: raw
                .path
                .clone()
                .ok_or_else(|| missing("path", "path = \"paths/square30.toml\""))?,
            drawing: None,
            strategy: raw.strategy.clone(),
            tool: raw
                .tool
                .clone()
                .ok_or_else(|| missing("tool", "a [tool] table with its markers"))?,
            start: raw
                .start
                .ok_or_else(|| missing("start", "a [start] table: pixel, direction_pixel"))?,
            regions: raw.regions.clone(),
            calibration: raw.calibration,
            cameras: cameras
                .iter()
                .map(|cam| LensFile {
                    width_px: cam.width_px,
                    height_px: cam.height_px,
                    focal_px: Some(cam.focal_px),
                    fov_deg: None,
                })
                .collect(),
            outputs: raw.outputs.unwrap_or(OutputsFile {
                laser_dout: laser.dout,
                process_dout: None,
            }),
            speeds: raw.speeds,
            surface: raw.surface.clone(),
            tolerance: raw.tolerance,
            capture: raw.capture,
            scan: raw.scan.clone(),
        };
        let job = validate_job(&inline, c.file)?;
        laser_mount_agrees(c, &job, laser, "the scene file")?;
        return Ok(job);
    };
    let inline_keys = [
        ("arm", raw.arm.is_some()),
        ("path", raw.path.is_some()),
        ("strategy", raw.strategy.is_some()),
        ("tool", raw.tool.is_some()),
        ("start", raw.start.is_some()),
        ("region", !raw.regions.is_empty()),
        ("calibration", raw.calibration.is_some()),
        ("outputs", raw.outputs.is_some()),
        ("speeds", raw.speeds.is_some()),
        ("surface", raw.surface.is_some()),
        ("tolerance", raw.tolerance.is_some()),
        ("capture", raw.capture.is_some()),
        ("scan", raw.scan.is_some()),
    ];
    if let Some((key, _)) = inline_keys.iter().find(|(_, given)| *given) {
        return Err(c.err(
            key,
            "given",
            &format!(
                "the scene names the job {job_file}: the job's keys belong there, not in the scene"
            ),
        ));
    }
    let job = match preloaded {
        Some(job) => job,
        None => Job::load(folder.join(job_file))?,
    };
    if job.cameras.len() != cameras.len() {
        return Err(c.err(
            "job",
            job_file,
            &format!(
                "the job describes {} camera(s), the scene has {}: one [[camera]] each, in order",
                job.cameras.len(),
                cameras.len()
            ),
        ));
    }
    for (i, (lens, cam)) in job.cameras.iter().zip(cameras).enumerate() {
        if (lens.width_px, lens.height_px) != (cam.width_px, cam.height_px) {
            return Err(c.err(
                &format!("camera[{i}].width_px"),
                format!("{}x{}", cam.width_px, cam.height_px),
                &format!(
                    "the job {job_file} says camera {i} gives {}x{} frames",
                    lens.width_px, lens.height_px
                ),
            ));
        }
    }
    if job.laser_dout != laser.dout {
        return Err(c.err(
            "laser.dout",
            laser.dout,
            &format!(
                "the job {job_file} switches the laser on DOUT {}: wire the twin's laser to it",
                job.laser_dout
            ),
        ));
    }
    laser_mount_agrees(c, &job, laser, &format!("the job {job_file}"))?;
    Ok(job)
}

/// The scene's laser and its job's `[scan]` must agree on how the head is mounted: the planner
/// plans patches only for a head the arm carries, and a twin that held the head elsewhere than
/// the job says would run a maneuver that cannot work. Only the kind is compared: the job's
/// in-flange pose is the nominal one the planner knows, the scene's the twin's truth, and they
/// may differ as a real bracket differs from its drawing. `scan_in` names the file the job's
/// `[scan]` belongs in, for the message.
fn laser_mount_agrees(
    c: &Check,
    job: &Job,
    laser: &LaserSpec,
    scan_in: &str,
) -> Result<(), SceneError> {
    let job_mount = match &job.scan {
        ScanSpec::Fixed => "fixed",
        ScanSpec::Tool(_) => "tool",
        ScanSpec::PanTilt(_) => "pan_tilt",
    };
    if laser.mount.name() == job_mount {
        return Ok(());
    }
    let remedy = match &job.scan {
        ScanSpec::Fixed => format!(
            "give the job a [scan] table with mount = \"{}\" and {} (no [scan] table, or mount = \"fixed\", in {scan_in}), or set [laser] mount = \"fixed\" with position_mm and look_at_mm",
            laser.mount.name(),
            match laser.mount {
                LaserMount::PanTilt { .. } => "pivot_in_base_mm",
                _ => "laser_in_flange_mm",
            }
        ),
        ScanSpec::Tool(_) => format!(
            "set [laser] mount = \"tool\" with position_in_flange_mm, or give the [scan] table in {scan_in} the scene's mount (drop the [scan] table from {scan_in} for a fixed head)"
        ),
        ScanSpec::PanTilt(_) => format!(
            "set [laser] mount = \"pan_tilt\" with position_mm (its pivot), or give the [scan] table in {scan_in} the scene's mount (drop the [scan] table from {scan_in} for a fixed head)"
        ),
    };
    Err(c.err(
        "laser.mount",
        format!("\"{}\"", laser.mount.name()),
        &format!(
            "the scene's laser is mounted {} but its job's [scan] says {job_mount}: {remedy}",
            match laser.mount {
                LaserMount::Fixed => "fixed in the cell",
                LaserMount::Tool { .. } => "on the tool",
                LaserMount::PanTilt { .. } => "on a pan-tilt unit",
            }
        ),
    ))
}

/// The camera-space regions, each checked against the camera count.
pub(super) fn regions(
    c: &Check,
    raw: &[RegionFile],
    cameras: usize,
) -> Result<Vec<RegionSpec>, SceneError> {
    let mut regions = Vec::new();
    for (i, r) in raw.iter().enumerate() {
        if r.camera >= cameras {
            return Err(c.err(
                &format!("region[{i}].camera"),
                r.camera,
                &format!("must be a camera index below {}", cameras),
            ));
        }
        let field = format!("region[{i}].polygon_px");
        if r.polygon_px.len() < 3 {
            return Err(c.err(
                &field,
                format!("{} vertices", r.polygon_px.len()),
                "needs at least 3 vertices",
            ));
        }
        if let Some(p) = r
            .polygon_px
            .iter()
            .find(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(c.err(&field, fmt2(*p), "every vertex must be finite"));
        }
        let poly: Vec<Point2<f64>> = r
            .polygon_px
            .iter()
            .map(|p| Point2::new(p[0], p[1]))
            .collect();
        let area = polygon_area_px2(&poly);
        if area.abs() < 1.0 {
            return Err(c.err(
                &field,
                format!("area {area} px^2"),
                "must enclose at least 1 px^2",
            ));
        }
        regions.push(RegionSpec {
            camera: r.camera,
            polygon_px: poly,
        });
    }
    Ok(regions)
}

/// The view-calibration work region.
pub(super) fn calibration(c: &Check, cal: &CalibrationFile) -> Result<CalibrationSpec, SceneError> {
    let centre_in_base = c.point("calibration.centre_in_base_mm", cal.centre_in_base_mm)?;
    let s = cal.size_mm;
    if !s.iter().all(|v| v.is_finite() && *v >= 0.0 && *v <= 2000.0) {
        return Err(c.err(
            "calibration.size_mm",
            fmt3(s),
            "each size must be finite, at least 0 and at most 2000 mm",
        ));
    }
    if !(6..=200).contains(&cal.poses) {
        return Err(c.err(
            "calibration.poses",
            cal.poses,
            "must be 6 ..= 200 sample poses",
        ));
    }
    Ok(CalibrationSpec {
        centre_in_base,
        size_mm: Vector3::new(s[0], s[1], s[2]),
        poses: cal.poses,
        estimate_distortion: cal.estimate_distortion.unwrap_or(true),
    })
}

/// Signed area (shoelace) of a polygon in pixels^2.
pub fn polygon_area_px2(poly: &[Point2<f64>]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        / 2.0
}

fn camera(c: &Check, i: usize, cam: &CameraFile) -> Result<CameraSpec, SceneError> {
    let f = format!("camera[{i}]");
    let eye = c.point(&format!("{f}.position_mm"), cam.position_mm)?;
    let target = c.point(&format!("{f}.look_at_mm"), cam.look_at_mm)?;
    let world_from_camera = c.look_at(&f, eye, target, cam.up)?;
    for (name, v) in [("width_px", cam.width_px), ("height_px", cam.height_px)] {
        if v < 16 {
            return Err(c.err(&format!("{f}.{name}"), v, "must be at least 16"));
        }
        if v > 8192 {
            return Err(c.err(&format!("{f}.{name}"), v, "must be at most 8192"));
        }
    }
    let half_w = cam.width_px as f64 / 2.0;
    let focal_px = match (cam.fov_deg, cam.focal_px) {
        (Some(fov), None) => {
            let fov = c.range(&format!("{f}.fov_deg"), fov, 1.0, 170.0, false)?;
            half_w / (fov.to_radians() / 2.0).tan()
        }
        (None, Some(fp)) => c.range(&format!("{f}.focal_px"), fp, 1.0, 1e6, false)?,
        (Some(fov), Some(_)) => {
            return Err(c.err(
                &format!("{f}.fov_deg"),
                fov,
                "give either fov_deg or focal_px, not both",
            ));
        }
        (None, None) => {
            return Err(c.err(
                &format!("{f}.fov_deg"),
                "missing",
                "give fov_deg (horizontal field of view) or focal_px",
            ));
        }
    };
    let noise_sigma = c.range(
        &format!("{f}.noise_sigma"),
        cam.noise_sigma,
        0.0,
        64.0,
        false,
    )?;
    let (lens, sensor) = if cam.ideal {
        if cam.lens.is_some() || cam.sensor.is_some() {
            return Err(c.err(
                &format!("{f}.ideal"),
                "true with [lens] or [sensor]",
                "an ideal camera has neither: drop ideal = true, or the tables",
            ));
        }
        (Lens::IDEAL, Sensor::IDEAL)
    } else {
        let defaults = default_lens();
        let l = cam.lens.unwrap_or_default();
        let lens = Lens {
            distortion: BrownConrady {
                k1: l.k1.unwrap_or(defaults.distortion.k1),
                k2: l.k2.unwrap_or(defaults.distortion.k2),
                k3: l.k3.unwrap_or(defaults.distortion.k3),
                p1: l.p1.unwrap_or(defaults.distortion.p1),
                p2: l.p2.unwrap_or(defaults.distortion.p2),
            },
            vignetting_exponent: l
                .vignetting_exponent
                .unwrap_or(defaults.vignetting_exponent),
        };
        let s = cam.sensor.unwrap_or_default();
        let sensor = Sensor {
            exposure: s.exposure.unwrap_or(DEFAULT_SENSOR.exposure),
            full_well_e: s.full_well_e.unwrap_or(DEFAULT_SENSOR.full_well_e),
            read_noise_gray: noise_sigma,
            bloom_fraction: s.bloom_fraction.unwrap_or(DEFAULT_SENSOR.bloom_fraction),
            bloom_sigma_px: s.bloom_sigma_px.unwrap_or(DEFAULT_SENSOR.bloom_sigma_px),
        };
        (lens, sensor)
    };
    // The lens and the sensor are checked by the renderer's own rules, named for the scene:
    // the lens out to the frame's corners (normalized: the half diagonal over the focal length).
    let offset_px = principal_point_offset(c, &f, cam)?;
    let corner_radius = (0.5 * f64::from(cam.width_px) + offset_px.x.abs())
        .hypot(0.5 * f64::from(cam.height_px) + offset_px.y.abs())
        / focal_px;
    lens.validate(corner_radius).map_err(|e| {
        c.err(
            &format!("{f}.lens"),
            format!("{:?}", lens.distortion),
            &e.to_string(),
        )
    })?;
    sensor.validate().map_err(|e| {
        c.err(
            &format!("{f}.sensor"),
            format!("{sensor:?}"),
            &e.to_string(),
        )
    })?;
    Ok(CameraSpec {
        world_from_camera,
        width_px: cam.width_px,
        height_px: cam.height_px,
        focal_px,
        noise_sigma,
        seed: cam.seed,
        lens,
        sensor,
        bump: cam.bump.map(|b| camera_bump(c, &f, &b)).transpose()?,
        drift: cam.drift.map(|d| camera_drift(c, &f, &d)).transpose()?,
        principal_point_offset_px: offset_px,
    })
}

/// A finite vector at most `limit` long at `field`, else the refusal saying `accepted`.
fn bounded(
    c: &Check,
    field: &str,
    value: [f64; 3],
    limit: f64,
    accepted: &str,
) -> Result<Vector3<f64>, SceneError> {
    let v = Vector3::from(value);
    if v.iter().all(|x| x.is_finite()) && v.norm() <= limit {
        Ok(v)
    } else {
        Err(c.err(field, fmt3(value), accepted))
    }
}

/// `[camera.bump]`: a time from 0 on, a shift within 100 mm, a turn within 10 degrees.
fn camera_bump(c: &Check, f: &str, b: &CameraBumpFile) -> Result<CameraBump, SceneError> {
    let after_s = c.range(&format!("{f}.bump.after_s"), b.after_s, 0.0, 1e6, false)?;
    let shift_mm = bounded(
        c,
        &format!("{f}.bump.shift_mm"),
        b.shift_mm,
        100.0,
        "must be finite and at most 100 mm long",
    )?;
    let rotation_deg = bounded(
        c,
        &format!("{f}.bump.rotation_deg"),
        b.rotation_deg,
        10.0,
        "must be a finite rotation vector of at most 10 degrees",
    )?;
    Ok(CameraBump {
        after_s,
        shift_mm,
        rotation_rad: rotation_deg.map(f64::to_radians),
    })
}

/// `[camera.drift]`: a time from 0 on, at most 10 mm and 1 degree per minute (a mount that
/// creeps faster is loose, not drifting).
fn camera_drift(c: &Check, f: &str, d: &CameraDriftFile) -> Result<CameraDrift, SceneError> {
    let after_s = c.range(&format!("{f}.drift.after_s"), d.after_s, 0.0, 1e6, false)?;
    let shift_mm_per_min = bounded(
        c,
        &format!("{f}.drift.shift_mm_per_min"),
        d.shift_mm_per_min,
        10.0,
        "must be finite and at most 10 mm per minute",
    )?;
    let rotation_deg_per_min = bounded(
        c,
        &format!("{f}.drift.rotation_deg_per_min"),
        d.rotation_deg_per_min,
        1.0,
        "must be a finite rotation vector of at most 1 degree per minute",
    )?;
    Ok(CameraDrift {
        after_s,
        shift_mm_per_min,
        rotation_rad_per_min: rotation_deg_per_min.map(f64::to_radians),
    })
}

pub(super) fn tool(c: &Check, t: &ToolFile) -> Result<ToolSpec, SceneError> {
    let tcp = c.point("tool.tcp_in_flange_mm", t.tcp_in_flange_mm)?;
    if tcp.coords.norm() > 2000.0 {
        return Err(c.err(
            "tool.tcp_in_flange_mm",
            fmt3(t.tcp_in_flange_mm),
            "must lie within 2000 mm of the flange",
        ));
    }
    let body_radius_mm = c.range(
        "tool.body_radius_mm",
        t.body_radius_mm.unwrap_or(15.0),
        0.0,
        200.0,
        true,
    )?;
    let mut markers = Vec::new();
    for (i, m) in t.markers.iter().enumerate() {
        let f = format!("tool.marker[{i}]");
        if t.markers[..i].iter().any(|o| o.id == m.id) {
            return Err(c.err(
                &format!("{f}.id"),
                m.id,
                "must be unique among the tool's markers",
            ));
        }
        let p = c.point(
            &format!("{f}.position_in_flange_mm"),
            m.position_in_flange_mm,
        )?;
        let r = c.range(&format!("{f}.radius_mm"), m.radius_mm, 0.0, 50.0, true)?;
        markers.push(MarkerSpec {
            id: m.id,
            position_in_flange: p,
            radius_mm: r,
        });
    }
    if markers.is_empty() {
        return Err(c.err(
            "tool.marker",
            "[]",
            "at least one [[tool.marker]] is needed for view calibration",
        ));
    }
    Ok(ToolSpec {
        tcp_in_flange: tcp.coords,
        body_radius_mm,
        markers,
    })
}
