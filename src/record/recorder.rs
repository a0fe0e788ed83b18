//! The [`Recorder`]: one method per kind of maneuver data, plain types in, validated and turned
//! into plain arrays here, then written by the backend (rerun with the `record` feature, a
//! stub that refuses to start without it).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI64, Ordering};

use image::GrayImage;
use nalgebra::{Isometry3, Point2, Point3};

use super::backend;
use super::tessellate::tessellate_surface;
use super::{
    BASE, BASE_TOOL, METRICS, RecordError, joint_entity, metric_entity, truth_camera_entity,
};
use crate::surface::SurfaceModel;

/// How far in front of a recorded camera its image plane is drawn, mm.
pub const CAMERA_PLANE_DISTANCE_MM: f32 = 60.0;
/// Length of the tool's drawn axes, mm.
pub const TOOL_AXIS_LENGTH_MM: f32 = 30.0;

/// Writes one `.rrd` recording. See the module docs for the entity layout and timelines.
///
/// Every call validates its input (finite numbers, consistent meshes, well-formed entity
/// paths) and returns a [`RecordError`] instead of writing bad data. Call
/// [`Recorder::finish`] at the end to flush the file and learn about write errors; dropping a
/// `Recorder` also flushes, silently.
pub struct Recorder {
    stream: backend::Stream,
    path: PathBuf,
    step: AtomicI64,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter
            .debug_struct("Recorder")
            .field("path", &self.path)
            .field("step", &self.step.load(Ordering::Relaxed))
            .finish()
    }
}

impl Recorder {
    /// Creates (or truncates) the `.rrd` file at `path` for the application `application_id`
    /// (e.g. `"geoloop"`), and sets the 3D view's up axis to +Z. Without the `record` feature:
    /// [`RecordError::NotBuilt`].
    pub fn create(path: impl AsRef<Path>, application_id: &str) -> Result<Recorder, RecordError> {
        let path = path.as_ref().to_path_buf();
        let stream = backend::Stream::create(&path, application_id)?;
        Ok(Recorder {
            stream,
            path,
            step: AtomicI64::new(0),
        })
    }

    /// The file this recorder writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Sets the `step` timeline for the calls that follow (from any thread).
    pub fn set_step(&self, step: i64) {
        self.step.store(step, Ordering::Relaxed);
    }

    /// The current value of the `step` timeline.
    pub fn step(&self) -> i64 {
        self.step.load(Ordering::Relaxed)
    }

    /// Flushes everything to disk and closes the file.
    pub fn finish(self) -> Result<(), RecordError> {
        self.stream.finish(&self.path)
    }

    /// A triangle mesh: vertex positions (mm, in the frame of the entity's branch), optional
    /// unit normals (one per vertex), triangle indices (three per triangle, counter-clockwise
    /// seen from outside) and an RGBA colour.
    pub fn log_mesh(
        &self,
        entity: &str,
        positions_mm: &[[f32; 3]],
        normals: Option<&[[f32; 3]]>,
        indices: &[u32],
        color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        check_entity(entity)?;
        let invalid = |reason: String| RecordError::InvalidMesh {
            entity: entity.to_owned(),
            reason,
        };
        if positions_mm.is_empty() {
            return Err(invalid("no vertex positions given".to_owned()));
        }
        check_finite(entity, "positions_mm", positions_mm)?;
        if let Some(normals) = normals {
            if normals.len() != positions_mm.len() {
                return Err(invalid(format!(
                    "{} normals for {} vertices; give one normal per vertex or none",
                    normals.len(),
                    positions_mm.len()
                )));
            }
            check_finite(entity, "normals", normals)?;
        }
        if indices.is_empty() || !indices.len().is_multiple_of(3) {
            return Err(invalid(format!(
                "{} triangle indices; accepted: a non-zero multiple of 3",
                indices.len()
            )));
        }
        if let Some((position, index)) = indices
            .iter()
            .enumerate()
            .find(|(_, index)| **index as usize >= positions_mm.len())
        {
            return Err(invalid(format!(
                "indices[{position}] = {index} points past the {} vertices",
                positions_mm.len()
            )));
        }
        let triangles: Vec<[u32; 3]> = indices
            .chunks_exact(3)
            .map(|triangle| [triangle[0], triangle[1], triangle[2]])
            .collect();
        self.stream.mesh(
            self.stamp(None),
            entity,
            positions_mm,
            normals,
            &triangles,
            color_rgba,
        )
    }

    /// The fitted (or any) surface model as a mesh: tessellated over the local-frame rectangle
    /// `x_range_mm` by `y_range_mm` with `samples_per_side` samples along each side, placed
    /// in the base frame (log it under `base/`, e.g. [`super::BASE_SURFACE`]). Returns the
    /// number of triangles logged.
    pub fn log_surface(
        &self,
        entity: &str,
        surface: &dyn SurfaceModel,
        x_range_mm: (f64, f64),
        y_range_mm: (f64, f64),
        samples_per_side: usize,
        color_rgba: [u8; 4],
    ) -> Result<usize, RecordError> {
        check_entity(entity)?;
        let mesh = tessellate_surface(
            surface,
            x_range_mm,
            y_range_mm,
            samples_per_side,
            samples_per_side,
        )?;
        self.log_mesh(
            entity,
            &mesh.positions_mm,
            Some(&mesh.normals),
            &mesh.indices,
            color_rgba,
        )?;
        Ok(mesh.triangle_count())
    }

    /// `world_from_base`: places the robot's base frame (and every `base/...` entity) in the
    /// twin's world frame.
    pub fn log_base_in_world(&self, world_from_base: &Isometry3<f64>) -> Result<(), RecordError> {
        self.log_pose(BASE, world_from_base, None)
    }

    /// A camera's true pose and intrinsics under `truth/cameras/<camera>`: `world_from_camera`
    /// (OpenCV convention: +z forward, x right, y down), image size and focal length in px
    /// (principal point at the image centre). Twin only.
    pub fn log_camera(
        &self,
        camera: &str,
        world_from_camera: &Isometry3<f64>,
        width_px: u32,
        height_px: u32,
        focal_px: f64,
    ) -> Result<(), RecordError> {
        let entity = truth_camera_entity(camera);
        check_entity(&entity)?;
        for (name, value) in [("width_px", width_px), ("height_px", height_px)] {
            if value == 0 {
                return Err(invalid_value(&entity, name, 0.0, "at least 1 px"));
            }
        }
        if !(focal_px.is_finite() && focal_px > 0.0) {
            return Err(invalid_value(
                &entity,
                "focal_px",
                focal_px,
                "a finite focal length > 0 px",
            ));
        }
        self.log_pose(&entity, world_from_camera, None)?;
        self.stream.pinhole(
            self.stamp(None),
            &entity,
            focal_px as f32,
            [width_px, height_px],
            CAMERA_PLANE_DISTANCE_MM,
        )
    }

    /// A captured grey frame, e.g. at [`super::frame_entity`]`("cam0")`.
    pub fn log_frame(&self, entity: &str, frame: &GrayImage) -> Result<(), RecordError> {
        check_entity(entity)?;
        let (width_px, height_px) = frame.dimensions();
        if width_px == 0 || height_px == 0 {
            return Err(invalid_value(
                entity,
                "frame size (width_px * height_px)",
                f64::from(width_px) * f64::from(height_px),
                "an image of at least 1 x 1 px",
            ));
        }
        self.stream.image_l8(
            self.stamp(None),
            entity,
            frame.as_raw().clone(),
            [width_px, height_px],
        )
    }

    /// Image points (px, u right, v down), e.g. the detected blobs at
    /// [`super::blobs_entity`]`("cam0")`, drawn with `radius_px`.
    pub fn log_points2d(
        &self,
        entity: &str,
        points_px: &[Point2<f64>],
        radius_px: f64,
    ) -> Result<(), RecordError> {
        check_entity(entity)?;
        check_radius(entity, "radius_px", radius_px)?;
        let positions: Vec<[f32; 2]> = points_px
            .iter()
            .map(|point| [point.x as f32, point.y as f32])
            .collect();
        check_finite(entity, "points_px", &positions)?;
        self.stream.points2d(
            self.stamp(None),
            entity,
            &positions,
            radius_px as f32,
            [255, 64, 64, 255],
        )
    }

    /// 3D points (mm), e.g. the located spots at [`super::BASE_SPOTS`].
    pub fn log_points3d(
        &self,
        entity: &str,
        points_mm: &[Point3<f64>],
        radius_mm: f64,
        color_rgba: [u8; 4],
    ) -> Result<(), RecordError> {
        check_entity(entity)?;
        check_radius(entity, "radius_mm", radius_mm)?;
        let positions = to_f32(points_mm);
        check_finite(entity, "points_mm", &positions)?;
        self.stream.points3d(
            self.stamp(None),
            entity,
            &positions,
            radius_mm as f32,
            color_rgba,
        )
    }

    /// A path as one line strip (mm), e.g. [`super::PATH_FINAL`] or [`super::BASE_EXECUTED`];
    /// drawn in the colour that [`path_color`] gives the entity.
    pub fn log_path(&self, entity: &str, points_mm: &[Point3<f64>]) -> Result<(), RecordError> {
        check_entity(entity)?;
        let positions = to_f32(points_mm);
        check_finite(entity, "points_mm", &positions)?;
        self.stream.line_strip(
            self.stamp(None),
            entity,
            &positions,
            PATH_RADIUS_MM,
            path_color(entity),
        )
    }

    /// The six joint angles (radians, J1..J6) at `t_s` simulated seconds; written in degrees
    /// to `arm/joints/J1` .. `arm/joints/J6`.
    pub fn log_joints(&self, t_s: f64, joints_rad: &[f64; 6]) -> Result<(), RecordError> {
        check_time(super::ARM_JOINTS, t_s)?;
        for (index, angle_rad) in joints_rad.iter().enumerate() {
            let entity = joint_entity(index);
            if !angle_rad.is_finite() {
                return Err(invalid_value(
                    &entity,
                    "angle_rad",
                    *angle_rad,
                    "a finite angle",
                ));
            }
            self.stream
                .scalar(self.stamp(Some(t_s)), &entity, angle_rad.to_degrees())?;
        }
        Ok(())
    }

    /// The tool pose `base_from_tcp` at `t_s` simulated seconds, at `base/tool`.
    pub fn log_tool_pose(
        &self,
        t_s: f64,
        base_from_tcp: &Isometry3<f64>,
    ) -> Result<(), RecordError> {
        check_time(BASE_TOOL, t_s)?;
        self.log_pose(BASE_TOOL, base_from_tcp, Some(t_s))?;
        self.stream
            .axes(self.stamp(Some(t_s)), BASE_TOOL, TOOL_AXIS_LENGTH_MM)
    }

    /// One value of a scalar series at the current step, e.g. at [`super::scalar_entity`].
    pub fn log_scalar(&self, entity: &str, value: f64) -> Result<(), RecordError> {
        check_entity(entity)?;
        check_scalar(entity, value)?;
        self.stream.scalar(self.stamp(None), entity, value)
    }

    /// One value of a scalar series at `t_s` simulated seconds.
    pub fn log_scalar_at(&self, entity: &str, t_s: f64, value: f64) -> Result<(), RecordError> {
        check_entity(entity)?;
        check_time(entity, t_s)?;
        check_scalar(entity, value)?;
        self.stream.scalar(self.stamp(Some(t_s)), entity, value)
    }

    /// One metric as a scalar at `metrics/<name>` (name it with its unit: `closure_gap_mm`).
    pub fn log_metric(&self, name: &str, value: f64) -> Result<(), RecordError> {
        self.log_scalar(&metric_entity(name), value)
    }

    /// The run's report as a markdown document at `metrics`.
    pub fn log_metrics_markdown(&self, markdown: &str) -> Result<(), RecordError> {
        self.stream.markdown(self.stamp(None), METRICS, markdown)
    }

    /// Any markdown document at `entity`.
    pub fn log_markdown(&self, entity: &str, markdown: &str) -> Result<(), RecordError> {
        check_entity(entity)?;
        self.stream.markdown(self.stamp(None), entity, markdown)
    }

    fn log_pose(
        &self,
        entity: &str,
        parent_from_child: &Isometry3<f64>,
        t_s: Option<f64>,
    ) -> Result<(), RecordError> {
        let translation = parent_from_child.translation.vector.map(|c| c as f32);
        // nalgebra stores a unit quaternion as (i, j, k, w) = (x, y, z, w).
        let quaternion = parent_from_child.rotation.coords.map(|c| c as f32);
        let translation_mm = [translation.x, translation.y, translation.z];
        let quaternion_xyzw = [quaternion.x, quaternion.y, quaternion.z, quaternion.w];
        if !translation_mm
            .iter()
            .chain(&quaternion_xyzw)
            .all(|c| c.is_finite())
        {
            return Err(invalid_value(
                entity,
                "pose",
                f64::NAN,
                "a pose with finite translation and rotation",
            ));
        }
        self.stream
            .transform(self.stamp(t_s), entity, translation_mm, quaternion_xyzw)
    }

    fn stamp(&self, time_s: Option<f64>) -> Stamp {
        Stamp {
            step: self.step(),
            time_s,
        }
    }
}

/// The timeline values one log call is stamped with.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(not(feature = "record"), allow(dead_code))]
pub(super) struct Stamp {
    pub(super) step: i64,
    pub(super) time_s: Option<f64>,
}

/// Line radius of recorded paths, mm.
const PATH_RADIUS_MM: f32 = 0.4;

/// The colour a path entity is drawn in: forward blue, reverse orange, interpolated green,
/// final white, executed red, any other grey.
pub fn path_color(entity: &str) -> [u8; 4] {
    match entity {
        super::PATH_FORWARD => [64, 128, 255, 255],
        super::PATH_REVERSE => [255, 160, 32, 255],
        super::PATH_INTERPOLATED => [64, 220, 96, 255],
        super::PATH_FINAL => [255, 255, 255, 255],
        super::BASE_EXECUTED => [255, 48, 48, 255],
        _ => [160, 160, 160, 255],
    }
}

/// What a recording holds, as read back by [`read_recording`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordingSummary {
    /// The application id the recording was created with.
    pub application_id: Option<String>,
    /// Every entity path with data (without the leading `/`), and what it holds.
    pub entities: BTreeMap<String, EntitySummary>,
}

/// What one entity of a recording holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EntitySummary {
    /// Short archetype names logged there (`Mesh3D`, `Points3D`, ...).
    pub archetypes: BTreeSet<String>,
    /// Timelines the entity's data is indexed by (`step`, `time`); empty for static data.
    pub timelines: BTreeSet<String>,
    /// Number of rows (log calls, after batching) written to the entity.
    pub rows: usize,
}

/// Decodes the `.rrd` file at `path` with rerun's own decoder and lists its entities.
/// Without the `record` feature: [`RecordError::NotBuilt`].
pub fn read_recording(path: impl AsRef<Path>) -> Result<RecordingSummary, RecordError> {
    backend::read(path.as_ref())
}

/// Checks an entity path: non-empty `/`-separated parts of ASCII letters, digits, `_`, `-`, `.`.
fn check_entity(entity: &str) -> Result<(), RecordError> {
    let invalid = |reason: &str| RecordError::InvalidEntity {
        entity: entity.to_owned(),
        reason: reason.to_owned(),
    };
    if entity.is_empty() {
        return Err(invalid("the path is empty"));
    }
    if entity.split('/').any(str::is_empty) {
        return Err(invalid(
            "it has an empty part (leading, trailing or doubled `/`)",
        ));
    }
    if !entity
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
    {
        return Err(invalid(
            "only ASCII letters, digits, `_`, `-`, `.` and `/` are accepted",
        ));
    }
    Ok(())
}

fn invalid_value(entity: &str, name: &str, value: f64, accepted: &str) -> RecordError {
    RecordError::InvalidValue {
        entity: entity.to_owned(),
        name: name.to_owned(),
        value,
        accepted: accepted.to_owned(),
    }
}

fn check_radius(entity: &str, name: &str, radius: f64) -> Result<(), RecordError> {
    if radius.is_finite() && radius > 0.0 {
        Ok(())
    } else {
        Err(invalid_value(entity, name, radius, "a finite radius > 0"))
    }
}

fn check_time(entity: &str, t_s: f64) -> Result<(), RecordError> {
    if t_s.is_finite() && t_s >= 0.0 {
        Ok(())
    } else {
        Err(invalid_value(entity, "t_s", t_s, "a finite time >= 0 s"))
    }
}

fn check_scalar(entity: &str, value: f64) -> Result<(), RecordError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid_value(entity, "value", value, "a finite number"))
    }
}

/// Checks that every coordinate is finite (f64 values beyond f32's range became infinite).
fn check_finite<const N: usize>(
    entity: &str,
    name: &str,
    values: &[[f32; N]],
) -> Result<(), RecordError> {
    match values
        .iter()
        .enumerate()
        .find_map(|(index, v)| v.iter().find(|c| !c.is_finite()).map(|c| (index, *c)))
    {
        Some((index, value)) => Err(invalid_value(
            entity,
            &format!("{name}[{index}]"),
            f64::from(value),
            "finite coordinates (within f32 range)",
        )),
        None => Ok(()),
    }
}

fn to_f32(points_mm: &[Point3<f64>]) -> Vec<[f32; 3]> {
    points_mm
        .iter()
        .map(|point| [point.x as f32, point.y as f32, point.z as f32])
        .collect()
}
