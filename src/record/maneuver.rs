//! A recording of the whole maneuver: [`RecordingObserver`] is the [`ManeuverObserver`] that
//! writes what the planner sees and computes (camera frames and blobs, located spots (eq 3),
//! the fitted surface (eq 6), the start, the mapped paths (eq 7 to 9)), and the `record_twin_*`
//! functions write what only the twin knows, taken from [`SimTruth`] and the twin's evaluator:
//! the cell's meshes, the true camera poses, the true joint readings and tool poses over time,
//! the executed tool path and the metrics (DESIGN section 8).
//!
//! Ground truth never passes through the planner: the observer only receives the maneuver's
//! own data, and the truth functions take the twin's [`SimTruth`] directly.
//!
//! The observer's hooks cannot fail the maneuver; it keeps the first [`RecordError`] and
//! returns it from [`RecordingObserver::finish`].

use nalgebra::{Isometry3, Point2, Point3};

use super::{
    BASE_EXECUTED, BASE_SPOTS, BASE_SURFACE, PATH_FINAL, PATH_FORWARD, PATH_INTERPOLATED,
    PATH_REVERSE, RecordError, Recorder, blobs_entity, frame_entity, scalar_entity,
};
use crate::cell::{ExecutionReport, Frame, JointsRad};
use crate::maneuver::{
    Calibration, LocatedSpot, ManeuverObserver, ManeuverReport, PlannedMotion, Step, SurfaceFit,
};
use crate::plan::{MappedPath, PathVertex};
use crate::sim::SimTruth;
use crate::sim::arm::TcpSample;
use crate::sim::truth::evaluate::{Evaluation, ExecutedPath};
use crate::sim::world::{BodyKind, Mesh};
use crate::surface::SurfaceModel;
use crate::vision::{Blob, Detection, StartSelection};

/// The start point picked on the fitted surface, base frame.
pub const BASE_START: &str = "base/start";
/// The reference direction at the start, a short line from the start point, base frame.
pub const BASE_START_DIRECTION: &str = "base/start/direction";
/// The nominal tool points of the planned path waypoints, base frame.
pub const BASE_PLANNED: &str = "base/planned";
/// The blobs kept inside a camera's region in its laser frame: `cameras/<cam>/in_region`.
pub const IN_REGION: &str = "in_region";

/// Samples along each side of the fitted surface's mesh.
pub const SURFACE_SAMPLES_PER_SIDE: usize = 41;
/// How far the fitted surface's mesh reaches beyond the spots' footprint, mm.
pub const SURFACE_MARGIN_MM: f64 = 10.0;
/// Spacing of the recorded joint and tool-pose series, simulated seconds (the twin samples at
/// 500 Hz; the recording keeps 50 Hz).
pub const TIME_SERIES_PERIOD_S: f64 = 0.02;
/// Length of the drawn reference direction at the start, mm.
pub const START_DIRECTION_LENGTH_MM: f64 = 15.0;

/// The name of camera `index` in entity paths: `cam0`, `cam1`, ...
pub fn camera_name(index: usize) -> String {
    format!("cam{index}")
}

/// `cameras/<cam>/in_region`: the blobs kept inside a camera's region.
pub fn in_region_entity(camera: &str) -> String {
    format!("{}/{camera}/{IN_REGION}", super::CAMERAS)
}

/// Records the maneuver's own data as it runs (pass it to
/// [`crate::maneuver::run_maneuver`]). The `step` timeline advances at every maneuver step
/// and at every calibration pose, so that each captured frame has its own step.
#[derive(Debug)]
pub struct RecordingObserver<'r> {
    recorder: &'r Recorder,
    next_step: i64,
    spots_in_base: Vec<Point3<f64>>,
    first_error: Option<RecordError>,
}

impl<'r> RecordingObserver<'r> {
    /// An observer writing to `recorder`, starting its steps after the recorder's current one
    /// (so that what [`record_twin_cell`] wrote before stays at its own step).
    pub fn new(recorder: &'r Recorder) -> RecordingObserver<'r> {
        RecordingObserver {
            recorder,
            next_step: recorder.step() + 1,
            spots_in_base: Vec::new(),
            first_error: None,
        }
    }

    /// The first error a hook met (later hooks went on writing what they could).
    pub fn finish(self) -> Result<(), RecordError> {
        match self.first_error {
            Some(error) => Err(error),
            None => Ok(()),
        }
    }

    fn advance(&mut self) {
        self.recorder.set_step(self.next_step);
        self.next_step += 1;
    }

    fn keep(&mut self, result: Result<(), RecordError>) {
        if let Err(error) = result
            && self.first_error.is_none()
        {
            self.first_error = Some(error);
        }
    }

    fn frame_and_blobs(
        &self,
        camera: usize,
        frame: &Frame,
        blobs: &[Blob],
    ) -> Result<(), RecordError> {
        let name = camera_name(camera);
        self.recorder.log_frame(&frame_entity(&name), frame)?;
        self.recorder
            .log_points2d(&blobs_entity(&name), &centroids(blobs), BLOB_RADIUS_PX)
    }

    fn record_surface(&self, fit: &SurfaceFit) -> Result<(), RecordError> {
        let (x_range_mm, y_range_mm) =
            footprint_in_local(&fit.surface.base_from_local(), &self.spots_in_base)?;
        self.recorder
            .log_surface(
                BASE_SURFACE,
                &fit.surface,
                x_range_mm,
                y_range_mm,
                SURFACE_SAMPLES_PER_SIDE,
                SURFACE_COLOR,
            )
            .map(|_triangles| ())?;
        self.recorder
            .log_scalar(&scalar_entity("fit_rms_mm"), fit.rms_mm)
    }

    fn record_start(&self, start: &StartSelection) -> Result<(), RecordError> {
        self.recorder
            .log_points3d(BASE_START, &[start.start_in_base], 1.5, START_COLOR)?;
        let tip_in_base =
            start.start_in_base + start.direction_in_base.into_inner() * START_DIRECTION_LENGTH_MM;
        self.recorder
            .log_path(BASE_START_DIRECTION, &[start.start_in_base, tip_in_base])
    }

    fn record_mapped(&self, mapped: &MappedPath) -> Result<(), RecordError> {
        let dense: Vec<Point3<f64>> = mapped.points.iter().map(|point| point.in_base).collect();
        self.recorder.log_path(PATH_FINAL, &dense)?;
        if let Some(paper) = &mapped.paper {
            for (entity, vertices) in [
                (PATH_FORWARD, &paper.forward),
                (PATH_REVERSE, &paper.reverse),
                (PATH_INTERPOLATED, &paper.interpolated),
            ] {
                self.recorder.log_path(entity, &in_base(vertices))?;
            }
        }
        self.recorder.log_scalar(
            &scalar_entity("planned_closure_gap_mm"),
            mapped.closure_gap_mm,
        )
    }

    fn record_views(&self, calibration: &Calibration) -> Result<(), RecordError> {
        for (camera, view) in calibration.views.iter().enumerate() {
            self.recorder.log_scalar(
                &scalar_entity(&format!("view_rms_px/{}", camera_name(camera))),
                view.estimate().rms_residual_px,
            )?;
        }
        Ok(())
    }
}

impl ManeuverObserver for RecordingObserver<'_> {
    fn step_started(&mut self, _step: Step) {
        self.advance();
    }

    fn calibration_frame(
        &mut self,
        pose: usize,
        camera: usize,
        _joints_rad: &JointsRad,
        frame: &Frame,
        detection: &Detection,
    ) {
        // The calibration step itself has a step; each pose after the first gets a new one.
        if camera == 0 && pose > 0 {
            self.advance();
        }
        let result = self.frame_and_blobs(camera, frame, &detection.blobs);
        self.keep(result);
    }

    fn views(&mut self, calibration: &Calibration) {
        let result = self.record_views(calibration);
        self.keep(result);
    }

    fn spot_frame(
        &mut self,
        camera: usize,
        frame: &Frame,
        detection: &Detection,
        in_region: &[Blob],
    ) {
        let result = self
            .frame_and_blobs(camera, frame, &detection.blobs)
            .and_then(|()| {
                self.recorder.log_points2d(
                    &in_region_entity(&camera_name(camera)),
                    &centroids(in_region),
                    BLOB_RADIUS_PX * 2.0,
                )
            });
        self.keep(result);
    }

    fn scan_patch(&mut self, index: usize, patch: &crate::maneuver::scan::ScanPatch) {
        let points: Vec<Point3<f64>> = patch.spots.iter().map(|s| s.point_in_base).collect();
        let color = PATCH_COLORS[index % PATCH_COLORS.len()];
        let result = self
            .recorder
            .log_points3d(
                &format!("{BASE_SPOTS}/patch_{:02}", index + 1),
                &points,
                SPOT_RADIUS_MM,
                color,
            )
            .and_then(|()| {
                self.recorder.log_points3d(
                    &format!("{BASE_SPOTS}/patch_{:02}/aim", index + 1),
                    &[patch.target_in_base],
                    2.0 * SPOT_RADIUS_MM,
                    color,
                )
            });
        self.keep(result);
    }

    fn located_spots(&mut self, spots: &[LocatedSpot]) {
        self.spots_in_base = spots.iter().map(|spot| spot.point_in_base).collect();
        let result =
            self.recorder
                .log_points3d(BASE_SPOTS, &self.spots_in_base, SPOT_RADIUS_MM, SPOT_COLOR);
        self.keep(result);
    }

    fn surface(&mut self, fit: &SurfaceFit) {
        let result = self.record_surface(fit);
        self.keep(result);
    }

    fn start(&mut self, start: &StartSelection) {
        let result = self.record_start(start);
        self.keep(result);
    }

    fn mapped_path(&mut self, mapped: &MappedPath) {
        let result = self.record_mapped(mapped);
        self.keep(result);
    }

    fn trajectory(&mut self, motion: &PlannedMotion) {
        let planned: Vec<Point3<f64>> = motion
            .path_indices()
            .into_iter()
            .filter_map(|index| motion.base_from_tcp.get(index))
            .map(|base_from_tcp| Point3::from(base_from_tcp.translation.vector))
            .collect();
        let result = self.recorder.log_path(BASE_PLANNED, &planned);
        self.keep(result);
    }

    fn execution(&mut self, report: &ExecutionReport) {
        let result = self.recorder.log_scalar(
            &scalar_entity("waypoints_done"),
            report.waypoints_done as f64,
        );
        self.keep(result);
    }
}

/// The twin's cell, from its ground truth: the workpiece and table meshes (world frame),
/// `world_from_base`, and every camera's true pose and lens under `truth/cameras/cam<i>`.
/// Call it once before the maneuver; it writes at the recorder's current step.
pub fn record_twin_cell(recorder: &Recorder, truth: &SimTruth<'_>) -> Result<(), RecordError> {
    for (entity, kind, color) in [
        (super::WORLD_WORKPIECE, BodyKind::Workpiece, WORKPIECE_COLOR),
        (super::WORLD_TABLE, BodyKind::Table, TABLE_COLOR),
    ] {
        let meshes: Vec<&Mesh> = truth
            .world
            .bodies
            .iter()
            .filter(|body| body.kind == kind)
            .map(|body| &body.mesh_in_world)
            .collect();
        if meshes.is_empty() {
            continue;
        }
        let (positions_mm, normals, indices) = merge_meshes(&meshes);
        recorder.log_mesh(entity, &positions_mm, Some(&normals), &indices, color)?;
    }
    recorder.log_base_in_world(&truth.world_from_base)?;
    for (index, camera) in truth.cameras.iter().enumerate() {
        recorder.log_camera(
            &camera_name(index),
            &camera.world_from_camera,
            camera.width_px,
            camera.height_px,
            camera.focal_px,
        )?;
    }
    Ok(())
}

/// The execution as the twin saw it: the true joint readings (`arm/joints/J1..J6`, degrees)
/// and true tool pose (`base/tool`, from the true arm geometry) over simulated time, at
/// [`TIME_SERIES_PERIOD_S`], from the twin's samples of the last trajectory; and the executed
/// tool path ([`BASE_EXECUTED`]) that the evaluator measured. Writes at a new step.
pub fn record_twin_execution(
    recorder: &Recorder,
    truth: &SimTruth<'_>,
    executed: &ExecutedPath,
) -> Result<(), RecordError> {
    recorder.set_step(recorder.step() + 1);
    let mut next_time_s = f64::NEG_INFINITY;
    for sample in truth.tcp_samples {
        if sample.time_s < next_time_s {
            continue;
        }
        next_time_s = sample.time_s + TIME_SERIES_PERIOD_S;
        record_sample(recorder, truth, sample)?;
    }
    if let Some(last) = truth.tcp_samples.last()
        && next_time_s - TIME_SERIES_PERIOD_S < last.time_s
    {
        record_sample(recorder, truth, last)?;
    }
    let executed_in_base: Vec<Point3<f64>> = executed
        .base_from_tcp
        .iter()
        .map(|base_from_tcp| Point3::from(base_from_tcp.translation.vector))
        .collect();
    recorder.log_path(BASE_EXECUTED, &executed_in_base)
}

fn record_sample(
    recorder: &Recorder,
    truth: &SimTruth<'_>,
    sample: &TcpSample,
) -> Result<(), RecordError> {
    let time_s = sample.time_s.max(0.0);
    recorder.log_joints(time_s, &sample.joints_rad)?;
    let base_from_tcp = truth
        .true_geometry
        .base_from_tcp(&sample.joints_rad, truth.tool);
    recorder.log_tool_pose(time_s, &base_from_tcp)
}

/// The metrics: one scalar per figure at `metrics/<name>` and a markdown table at `metrics`.
/// Writes at a new step.
pub fn record_metrics(
    recorder: &Recorder,
    report: &ManeuverReport,
    evaluation: &Evaluation,
) -> Result<(), RecordError> {
    recorder.set_step(recorder.step() + 1);
    let mut figures: Vec<(String, f64)> = vec![
        ("closure_gap_mm".into(), evaluation.closure_gap_mm),
        (
            "max_orientation_error_deg".into(),
            evaluation.max_orientation_error_deg,
        ),
        ("max_height_error_mm".into(), evaluation.max_height_error_mm),
        ("spots_used".into(), report.spots_used() as f64),
        ("fit_rms_mm".into(), report.fit.rms_mm),
    ];
    if let Some(trace_error_mm) = evaluation.trace_error_mm {
        figures.push(("trace_error_mm".into(), trace_error_mm));
    }
    if let Some(start_error_mm) = evaluation.start_error_mm {
        figures.push(("start_error_mm".into(), start_error_mm));
    }
    if let Some(placement_error_mm) = evaluation.placement_error_mm {
        figures.push(("placement_error_mm".into(), placement_error_mm));
    }
    if let Some(heading_error_deg) = evaluation.heading_error_deg {
        figures.push(("heading_error_deg".into(), heading_error_deg));
    }
    for (camera, rms_px) in report.view_rms_px().iter().enumerate() {
        figures.push((format!("view_rms_px/{}", camera_name(camera)), *rms_px));
    }
    for (side, error_mm) in evaluation.side_errors_mm.iter().enumerate() {
        figures.push((format!("side_errors_mm/{}", side + 1), *error_mm));
    }
    for (corner, error_deg) in evaluation.turn_errors_deg.iter().enumerate() {
        figures.push((format!("turn_errors_deg/{}", corner + 1), *error_deg));
    }
    let mut markdown = format!(
        "# {} ({})\n\n| metric | value |\n|---|---|\n",
        report.name, report.strategy
    );
    for (name, value) in &figures {
        recorder.log_metric(name, *value)?;
        markdown.push_str(&format!("| {name} | {value:.4} |\n"));
    }
    recorder.log_metrics_markdown(&markdown)
}

/// Blob marker radius in recorded frames, px.
const BLOB_RADIUS_PX: f64 = 3.0;
/// Located spot radius, mm.
const SPOT_RADIUS_MM: f64 = 1.0;
const SPOT_COLOR: [u8; 4] = [255, 40, 40, 255];
/// A scan's patches, in turn: neighbours differ, so the overlaps show.
const PATCH_COLORS: [[u8; 4]; 4] = [
    [255, 120, 40, 255],
    [40, 160, 255, 255],
    [120, 220, 60, 255],
    [220, 80, 220, 255],
];
const START_COLOR: [u8; 4] = [255, 220, 0, 255];
const SURFACE_COLOR: [u8; 4] = [64, 160, 255, 110];
const WORKPIECE_COLOR: [u8; 4] = [219, 158, 115, 255];
const TABLE_COLOR: [u8; 4] = [204, 204, 204, 255];

fn centroids(blobs: &[Blob]) -> Vec<Point2<f64>> {
    blobs.iter().map(|blob| blob.centroid_px).collect()
}

fn in_base(vertices: &[PathVertex]) -> Vec<Point3<f64>> {
    vertices.iter().map(|vertex| vertex.in_base).collect()
}

/// A closed interval (low, high), mm.
type RangeMm = (f64, f64);

/// The rectangle of the surface's local x-y plane that holds the points, grown by
/// [`SURFACE_MARGIN_MM`].
pub(super) fn footprint_in_local(
    base_from_local: &Isometry3<f64>,
    points_in_base: &[Point3<f64>],
) -> Result<(RangeMm, RangeMm), RecordError> {
    let mut x_range_mm = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y_range_mm = (f64::INFINITY, f64::NEG_INFINITY);
    for point_in_base in points_in_base {
        let point_in_local = base_from_local.inverse_transform_point(point_in_base);
        x_range_mm = (
            x_range_mm.0.min(point_in_local.x),
            x_range_mm.1.max(point_in_local.x),
        );
        y_range_mm = (
            y_range_mm.0.min(point_in_local.y),
            y_range_mm.1.max(point_in_local.y),
        );
    }
    if !(x_range_mm.0 <= x_range_mm.1 && y_range_mm.0 <= y_range_mm.1) {
        return Err(RecordError::Tessellate {
            reason: "no located spots to bound the fitted surface's mesh".to_owned(),
        });
    }
    let grow = |(low, high): (f64, f64)| (low - SURFACE_MARGIN_MM, high + SURFACE_MARGIN_MM);
    Ok((grow(x_range_mm), grow(y_range_mm)))
}

/// Several meshes as one vertex and index list (f32, ready to log).
pub(super) fn merge_meshes(meshes: &[&Mesh]) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>) {
    let mut positions_mm = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    for mesh in meshes {
        let offset = positions_mm.len() as u32;
        positions_mm.extend(
            mesh.vertices
                .iter()
                .map(|p| [p.x as f32, p.y as f32, p.z as f32]),
        );
        normals.extend(
            mesh.normals
                .iter()
                .map(|n| [n.x as f32, n.y as f32, n.z as f32]),
        );
        indices.extend(mesh.triangles.iter().flatten().map(|index| index + offset));
    }
    (positions_mm, normals, indices)
}
