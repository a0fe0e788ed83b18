//! Scanning an outline larger than one laser patch: where the laser head sits (the job's
//! `[scan]`) and, for a head the arm carries, the patches taken along the outline.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::calibrate::{CameraView, move_to};
use super::characterize::{LocatedSpot, SpotFrames};
use super::fit::{FittedSurface, Unbounded};
use super::ideal::StageTruth;
use super::motion::solve_tool_pose;
use super::settings::ManeuverSettings;
use super::{ManeuverError, ManeuverObserver, characterize, mapping, start};
use crate::cad::CadPath;
use crate::cell::{Active, Cell, CellSession, JointsRad};
use crate::geodesic::GeodesicError;
use crate::plan::{MappedPath, PathPoint, PlanError, Strategy};
use crate::robot::Tool;
use crate::robot::pan_tilt::PanTiltHead;
use crate::surface::blend::PatchBlend;
use crate::surface::spline_fit::SplineFitOptions;
use crate::surface::{SurfaceError, SurfaceModel};
use crate::vision::StartSelection;

/// Where the laser head sits, validated from `[scan]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScanSpec {
    /// In the cell, pointed at the work region once: one patch, and an outline beyond it is
    /// refused.
    Fixed,
    /// Carried by the arm: the maneuver takes patches along the outline.
    Tool(ToolScan),
    /// On two axes in the cell, driven by group outputs: the maneuver takes patches along the
    /// outline with the arm at home.
    PanTilt(PanTiltScan),
}

impl ScanSpec {
    /// The carried head's scan, `None` for another mount.
    pub fn tool(&self) -> Option<ToolScan> {
        match self {
            ScanSpec::Tool(tool) => Some(*tool),
            ScanSpec::Fixed | ScanSpec::PanTilt(_) => None,
        }
    }

    /// Whether the maneuver takes patches along the outline (a head the arm carries or a
    /// pan-tilt head), rather than one patch where a fixed head points.
    pub fn scans(&self) -> bool {
        !matches!(self, ScanSpec::Fixed)
    }

    /// The most patches a scan may take (`None`: a fixed head).
    pub fn max_patches(&self) -> Option<usize> {
        match self {
            ScanSpec::Fixed => None,
            ScanSpec::Tool(tool) => Some(tool.max_patches),
            ScanSpec::PanTilt(head) => Some(head.max_patches),
        }
    }

    /// The surface model over a scan's patches (`None`: a fixed head).
    pub fn surface(&self) -> Option<ScanSurface> {
        match self {
            ScanSpec::Fixed => None,
            ScanSpec::Tool(tool) => Some(tool.surface),
            ScanSpec::PanTilt(head) => Some(head.surface),
        }
    }
}

/// A pan-tilt laser head, as the job knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanTiltScan {
    /// The head: its pivot in the robot's base frame, its axes' group ports, its drive's
    /// encoding and ranges.
    pub head: PanTiltHead,
    /// The most patches a run may take.
    pub max_patches: usize,
    /// The surface model over the patches.
    pub surface: ScanSurface,
}

/// How long the pan-tilt head's drive may take to report the asked axes, s (wall time; the
/// twin's drive reports them at once).
pub const PAN_TILT_SETTLE_S: f64 = 5.0;

/// The pause between two readings of the pan-tilt head's group inputs while it moves, s.
const PAN_TILT_POLL_S: f64 = 0.02;

/// A laser head carried by the arm, as the job knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolScan {
    /// The head's origin in the flange frame, mm.
    pub origin_in_flange: Point3<f64>,
    /// The central beam's direction in the flange frame (unit).
    pub direction_in_flange: Unit<Vector3<f64>>,
    /// Head to part along the central beam at each patch, mm.
    pub standoff_mm: f64,
    /// The most patches a run may take.
    pub max_patches: usize,
    /// The surface model over the patches.
    pub surface: ScanSurface,
}

/// The surface model over a scan's patches (`[scan] surface`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ScanSurface {
    /// Each patch's spline, blended by a partition of unity ([`PatchBlend`]): linear in the
    /// patches (the default).
    #[default]
    Blend,
    /// One fit over every patch's spots, as the job's `[surface]` says: cubic in the spots.
    Spline,
}

impl ScanSurface {
    /// "blend" or "spline".
    pub fn name(self) -> &'static str {
        match self {
            ScanSurface::Blend => "blend",
            ScanSurface::Spline => "spline",
        }
    }
}

/// The default head-to-part distance of a tool-mounted laser, mm.
pub const DEFAULT_STANDOFF_MM: f64 = 300.0;

/// The default largest number of patches.
pub const DEFAULT_MAX_PATCHES: usize = 64;

/// A point of the outline counts as characterized where it lies within this share of some
/// patch's disk radius from its centre ([`PatchBlend::depth_at`]): there the patch's spots
/// surround it by three quarters of the grid's half width, and its weight in the blend is
/// still a tenth of its centre's.
pub const COVERED_DEPTH: f64 = 0.75;

/// The first patch is aimed again at the lifted start while the start lies farther than this
/// share of the patch's radius from its centre (the first aim comes from camera 0's click at
/// the calibration box's floor, whose height may be off by the part's relief).
pub const START_DEPTH: f64 = 0.5;

/// How many times the first patch is aimed.
pub const FIRST_AIMS: usize = 3;

/// How many rounds of patches fill what the job's strategy maps outside the patches after the
/// coarse (naive) pass covered its own trace.
pub const REFILL_ROUNDS: usize = 3;

/// One patch of a scanned outline.
#[derive(Debug, Clone)]
pub struct ScanPatch {
    /// Where the grid's centre was aimed, base frame, mm.
    pub target_in_base: Point3<f64>,
    /// The surface normal the aim assumed there (the central beam ran against it), base frame.
    pub normal_in_base: Unit<Vector3<f64>>,
    /// The joints the patch was captured at.
    pub joints_rad: JointsRad,
    /// The patch's laser frames and their detections.
    pub frames: SpotFrames,
    /// The spots located in the patch (eq 3).
    pub spots: Vec<LocatedSpot>,
}

/// The patches of a scanned outline, as far as the scan went.
#[derive(Debug, Clone, Default)]
pub struct OutlineScan {
    pub patches: Vec<ScanPatch>,
    /// Whether the scan covered the whole outline (a failed one keeps its patches here).
    pub complete: bool,
}

impl OutlineScan {
    /// Every patch's spots, in the patches' order.
    pub fn spots(&self) -> Vec<LocatedSpot> {
        self.patches
            .iter()
            .flat_map(|p| p.spots.iter().cloned())
            .collect()
    }

    /// The located points of each patch, base frame.
    pub fn patch_points(&self) -> Vec<Vec<Point3<f64>>> {
        self.patches
            .iter()
            .map(|p| p.spots.iter().map(|s| s.point_in_base).collect())
            .collect()
    }

    /// Per camera, the blobs detected over every patch.
    pub fn region_blobs(&self) -> Vec<usize> {
        let cameras = self.patches.first().map_or(0, |p| p.frames.in_region.len());
        (0..cameras)
            .map(|camera| {
                self.patches
                    .iter()
                    .map(|p| p.frames.in_region.get(camera).map_or(0, Vec::len))
                    .sum()
            })
            .collect()
    }
}

/// What the scan needs besides the cell.
pub struct ScanContext<'a> {
    pub settings: &'a ManeuverSettings,
    /// The head: [`ScanSpec::Tool`] or [`ScanSpec::PanTilt`].
    pub head: &'a ScanSpec,
    pub views: &'a [CameraView],
    pub home_rad: &'a JointsRad,
    pub truth: &'a dyn StageTruth,
}

impl<'a> ScanContext<'a> {
    /// The context of a scan with `head` after the views, the arm's home `home_rad`.
    pub fn new(
        settings: &'a ManeuverSettings,
        head: &'a ScanSpec,
        views: &'a [CameraView],
        home_rad: &'a JointsRad,
        truth: &'a dyn StageTruth,
    ) -> Self {
        ScanContext {
            settings,
            head,
            views,
            home_rad,
            truth,
        }
    }
}

/// Carry the laser along the outline: the first patch where camera 0's click points, then,
/// until the outline is characterized, the outline traced (naive, on the blend of the patches
/// so far, [`PatchBlend`]) to where the patches end and the next patch centred ahead of that
/// point so that it overlaps the last by one grid spacing inside their covered disks
/// ([`COVERED_DEPTH`]); then the job's strategy mapped on the blend, and patches added where
/// its path leaves them. The laser is switched on and off per patch (spots of two patches
/// never share a frame), and the arm goes back home at the end, whatever happened; `scan`
/// keeps every patch taken.
pub fn scan_outline<B: Cell>(
    session: &mut CellSession<B, Active>,
    context: &ScanContext<'_>,
    scan: &mut OutlineScan,
    observer: &mut dyn ManeuverObserver,
) -> Result<(), ManeuverError> {
    scan.patches.clear();
    scan.complete = false;
    let mut joints = *context.home_rad;
    let result = scan_patches(session, context, scan, &mut joints, observer);
    let back = if joints == *context.home_rad {
        Ok(())
    } else {
        move_to(
            session,
            context.settings,
            &joints,
            context.home_rad,
            "scan: back home",
        )
    };
    result?;
    back?;
    scan.complete = true;
    Ok(())
}

/// The settings a patch is captured and located with: the job's, without its camera-space
/// regions (they frame one patch's grid; the laser on and off per patch separates patches).
fn patch_settings(settings: &ManeuverSettings) -> ManeuverSettings {
    let mut out = settings.clone();
    out.regions = vec![None; settings.regions.len()];
    out
}

fn scan_patches<B: Cell>(
    session: &mut CellSession<B, Active>,
    context: &ScanContext<'_>,
    scan: &mut OutlineScan,
    joints: &mut JointsRad,
    observer: &mut dyn ManeuverObserver,
) -> Result<(), ManeuverError> {
    let settings = context.settings;
    let capture = patch_settings(settings);
    let first = first_aim(context)?;
    // The scan's frame: level, at the first aim (the patches' splines are fitted in it and
    // need not be refitted as patches come).
    let frame = Isometry3::translation(first.x, first.y, first.z);
    let up = Vector3::z_axis();
    let max_patches = context.head.max_patches().unwrap_or(0);
    // How far along the outline the patches reach so far (for the message of a scan that runs
    // out of patches).
    let covered = std::cell::Cell::new(0.0);
    let mut take = |session: &mut CellSession<B, Active>,
                    scan: &mut OutlineScan,
                    target: Point3<f64>,
                    normal: Unit<Vector3<f64>>,
                    observer: &mut dyn ManeuverObserver| {
        if scan.patches.len() >= max_patches {
            return Err(ManeuverError::ScanIncomplete {
                patches: scan.patches.len(),
                covered_mm: covered.get(),
                outline_mm: settings.cad.total_length_mm(),
            });
        }
        let index = scan.patches.len();
        let patch = take_patch(session, context, &capture, target, normal, joints, observer)
            .map_err(|source| ManeuverError::ScanPatch {
                patch: index + 1,
                target_in_base: target.coords.into(),
                source: Box::new(source),
            })?;
        observer.scan_patch(index, &patch);
        scan.patches.push(patch);
        Ok(())
    };
    take(session, scan, first, up, observer)?;
    // The first patch re-aimed at the lifted start while the start lies off its centre.
    for _ in 1..FIRST_AIMS {
        let surface = blend_of(scan, frame)?;
        let start = lift(context, &surface)?;
        let local = frame.inverse_transform_point(&start.start_in_base);
        if patches_of(&surface)?.depth_at(local.x, local.y) <= START_DEPTH {
            break;
        }
        take(
            session,
            scan,
            start.start_in_base,
            start.normal_in_base,
            observer,
        )?;
    }
    let outline_mm = settings.cad.total_length_mm();
    // The coarse pass: the naive trace to where the patches end, the next patch ahead.
    let mut covered_mm = 0.0;
    loop {
        let surface = blend_of(scan, frame)?;
        let blend = patches_of(&surface)?;
        let start = lift(context, &surface)?;
        let spacing_mm = grid_spacing_mm(scan);
        let radius_mm = median(blend.patches().iter().map(|p| p.radius_mm).collect());
        let reach_mm = (covered_mm + 4.0 * radius_mm).min(outline_mm);
        let mapped = trace_naive(&surface, &start, settings, reach_mm)?;
        let trace = along(&mapped);
        let Some(exit_mm) = first_uncovered(blend, &trace) else {
            if reach_mm >= outline_mm {
                break;
            }
            covered_mm = reach_mm;
            covered.set(reach_mm);
            continue;
        };
        covered_mm = exit_mm;
        covered.set(exit_mm);
        let ahead_mm = (exit_mm + COVERED_DEPTH * radius_mm - spacing_mm).max(exit_mm);
        let (target, normal) = point_at(&trace, ahead_mm.min(outline_mm));
        take(session, scan, target, normal, observer)?;
    }
    // The job's strategy on the blend: patches where its path leaves them, and where one of
    // its traces does on the way (the `paper` strategy's forward trace overshoots a corner by
    // its closure error before the vertices are blended), as the map step will run it.
    for _ in 0..REFILL_ROUNDS {
        let surface = blend_of(scan, frame)?;
        let start = lift(context, &surface)?;
        // The fit step's surface (the patches' blend in the frame of their global quadratic,
        // not the scan's level one: their disks differ at the rims) and its start.
        let kind = context.head.surface().unwrap_or(ScanSurface::Blend);
        let fitted = super::fit::fit_patches(&scan.patch_points(), &settings.fit, kind)
            .map_err(ManeuverError::Surface)?
            .surface;
        let fitted_start = lift(context, &fitted)?;
        let (target, normal) = match mapping::map(&fitted, &fitted_start, settings) {
            Err(error) => match outside_support(&error) {
                Some((x_mm, y_mm)) => surface_at(&fitted, x_mm, y_mm),
                None => return Err(error),
            },
            Ok(_) => {
                let mapped = mapping::map(&Unbounded(&surface), &start, settings)?;
                let trace = along(&mapped);
                let Some(exit_mm) = first_uncovered(patches_of(&surface)?, &trace) else {
                    return Ok(());
                };
                covered.set(exit_mm);
                point_at(&trace, exit_mm)
            }
        };
        take(session, scan, target, normal, observer)?;
    }
    Ok(())
}

/// Where a mapping left the surface model's support (the blend's local frame, mm), if that is
/// why it failed.
fn outside_support(error: &ManeuverError) -> Option<(f64, f64)> {
    let ManeuverError::Plan { source, .. } = error else {
        return None;
    };
    let geodesic = match source {
        PlanError::Start { source, .. } | PlanError::Segment { source, .. } => source,
        _ => return None,
    };
    match geodesic {
        GeodesicError::Surface(SurfaceError::OutsideSupport { x_mm, y_mm, .. }) => {
            Some((*x_mm, *y_mm))
        }
        _ => None,
    }
}

/// The blend carried past its patches at local (x, y): the point and its normal, base frame.
fn surface_at(surface: &FittedSurface, x_mm: f64, y_mm: f64) -> (Point3<f64>, Unit<Vector3<f64>>) {
    let unbounded = Unbounded(surface);
    let at = unbounded
        .point_in_base(x_mm, y_mm)
        .and_then(|point| Ok((point, unbounded.normal_in_base(x_mm, y_mm)?)));
    at.unwrap_or_else(|_| {
        let local = Point3::new(x_mm, y_mm, 0.0);
        (
            surface.base_from_local() * local,
            surface.base_from_local().rotation * Vector3::z_axis(),
        )
    })
}

/// The first patch's aim: the point of the calibration box's floor that camera 0 sees at the
/// clicked start pixel (the click's line of sight met at the height where the box says the
/// part is).
fn first_aim(context: &ScanContext<'_>) -> Result<Point3<f64>, ManeuverError> {
    let settings = context.settings;
    let region = &settings.calibration;
    let floor_z = region.centre_in_base.z - 0.5 * region.size_mm.z;
    let view = context
        .views
        .first()
        .ok_or_else(|| ManeuverError::Internal("camera 0's view".into()))?;
    let pixel = settings.start_pixel;
    let mut at = Point3::new(region.centre_in_base.x, region.centre_in_base.y, floor_z);
    // Gauss-Newton in (x, y) on the floor: the view's projection is nearly affine.
    for _ in 0..20 {
        let seen = view.project(&at);
        let residual = seen - pixel;
        if residual.norm() < 1e-3 {
            break;
        }
        let step = 0.5;
        let dx = (view.project(&(at + Vector3::x() * step)) - seen) / step;
        let dy = (view.project(&(at + Vector3::y() * step)) - seen) / step;
        let jacobian = nalgebra::Matrix2::new(dx.x, dy.x, dx.y, dy.y);
        let Some(inverse) = jacobian.try_inverse() else {
            break;
        };
        let delta = inverse * residual;
        at.x -= delta.x;
        at.y -= delta.y;
    }
    if !(at.x.is_finite() && at.y.is_finite()) {
        return Err(ManeuverError::Internal(
            "the first patch's aim: camera 0's click meets no point of the calibration box's floor"
                .into(),
        ));
    }
    Ok(at)
}

/// Move to the pose that puts the head `standoff` above `target` along `normal`, beam
/// against it; laser on, capture, off; detect; locate (eq 3).
fn take_patch<B: Cell>(
    session: &mut CellSession<B, Active>,
    context: &ScanContext<'_>,
    capture: &ManeuverSettings,
    target: Point3<f64>,
    normal: Unit<Vector3<f64>>,
    joints: &mut JointsRad,
    observer: &mut dyn ManeuverObserver,
) -> Result<ScanPatch, ManeuverError> {
    let settings = context.settings;
    match context.head {
        ScanSpec::Tool(tool) => {
            let base_from_tcp = scan_pose(tool, &settings.tool, &target, &normal);
            let to = solve_tool_pose(
                &settings.arm,
                &settings.tool,
                &settings.limits,
                &base_from_tcp,
                joints,
                || "the scan pose".to_string(),
            )?;
            move_to(session, settings, joints, &to, "scan: move to the patch")?;
            *joints = to;
        }
        ScanSpec::PanTilt(pan_tilt) => aim_head(session, &pan_tilt.head, &target)?,
        ScanSpec::Fixed => return Err(ManeuverError::Internal("the scan's laser head".into())),
    }
    let to = *joints;
    let frames = characterize::capture_spots(session, capture, observer)?;
    let mut spots = characterize::locate_spots(&frames, context.views, capture)?;
    for spot in &mut spots {
        if let Some(hit) = context.truth.laser_hit(&spot.point_in_base) {
            spot.point_in_base = hit;
        }
    }
    Ok(ScanPatch {
        target_in_base: target,
        normal_in_base: normal,
        joints_rad: to,
        frames,
        spots,
    })
}

/// Turn the pan-tilt head's central beam onto `target` (base frame): both axes' counts on
/// their group outputs, then their group inputs read until the head's drive reports them
/// ([`PAN_TILT_SETTLE_S`] at most).
fn aim_head<B: Cell>(
    session: &mut CellSession<B, Active>,
    head: &PanTiltHead,
    target: &Point3<f64>,
) -> Result<(), ManeuverError> {
    let (pan, tilt) = head.counts(head.aim_at(target)?)?;
    let cell = |step: &'static str| move |source| ManeuverError::Cell { step, source };
    session
        .write_group_output(head.pan_port, pan)
        .map_err(cell("scan: set the pan-tilt head's pan"))?;
    session
        .write_group_output(head.tilt_port, tilt)
        .map_err(cell("scan: set the pan-tilt head's tilt"))?;
    let started = std::time::Instant::now();
    loop {
        let reported = (
            session
                .read_group_input(head.pan_port)
                .map_err(cell("scan: read the pan-tilt head's pan"))?,
            session
                .read_group_input(head.tilt_port)
                .map_err(cell("scan: read the pan-tilt head's tilt"))?,
        );
        if reported == (pan, tilt) {
            return Ok(());
        }
        let waited_s = started.elapsed().as_secs_f64();
        if waited_s > PAN_TILT_SETTLE_S {
            return Err(ManeuverError::PanTiltSettle {
                pan_port: head.pan_port,
                tilt_port: head.tilt_port,
                asked_pan: pan,
                asked_tilt: tilt,
                reported_pan: reported.0,
                reported_tilt: reported.1,
                waited_s,
            });
        }
        std::thread::sleep(std::time::Duration::from_secs_f64(PAN_TILT_POLL_S));
    }
}

/// The tool pose (`base_from_tcp`) whose laser head, as the job mounts it, sits `standoff`
/// above `target` along `normal` with its central beam against `normal`: the torch down as in
/// the calibration poses, turned by the least rotation that brings the beam onto -normal.
pub fn scan_pose(
    scan: &ToolScan,
    tool: &Tool,
    target: &Point3<f64>,
    normal: &Unit<Vector3<f64>>,
) -> Isometry3<f64> {
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let beam = down * scan.direction_in_flange.into_inner();
    let turn =
        UnitQuaternion::rotation_between(&beam, &(-normal.into_inner())).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
        });
    let rotation = turn * down;
    let head = target + normal.into_inner() * scan.standoff_mm;
    let flange = head - rotation * scan.origin_in_flange.coords;
    let base_from_flange = Isometry3::from_parts(Translation3::from(flange.coords), rotation);
    base_from_flange * tool.flange_from_tcp
}

/// The patches' blend in the scan's frame.
fn blend_of(scan: &OutlineScan, frame: Isometry3<f64>) -> Result<FittedSurface, ManeuverError> {
    PatchBlend::fit_in_frame(&scan.patch_points(), frame, &SplineFitOptions::default())
        .map(FittedSurface::Blend)
        .map_err(ManeuverError::Surface)
}

/// The blend [`blend_of`] made.
fn patches_of(surface: &FittedSurface) -> Result<&PatchBlend, ManeuverError> {
    match surface {
        FittedSurface::Blend(blend) => Ok(blend),
        _ => Err(ManeuverError::Internal(
            "the scan's blend of patches".into(),
        )),
    }
}

/// The clicked start and direction lifted onto the blend (carried past its patches).
fn lift(
    context: &ScanContext<'_>,
    surface: &FittedSurface,
) -> Result<StartSelection, ManeuverError> {
    Ok(start::select_start_with_truth(
        &context.views[0],
        &context.settings.start_pixel,
        &context.settings.direction_pixel,
        &Unbounded(surface),
        context.truth,
    )?)
}

/// The median of `values` (0 for none).
fn median(mut values: Vec<f64>) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// The grid's spacing on the part: the median distance from a spot to its nearest neighbour
/// of the same patch, across the base x-y plane, mm.
fn grid_spacing_mm(scan: &OutlineScan) -> f64 {
    let nearest: Vec<f64> = scan
        .patches
        .iter()
        .filter(|patch| patch.spots.len() >= 2)
        .flat_map(|patch| {
            let points: Vec<Point3<f64>> = patch.spots.iter().map(|s| s.point_in_base).collect();
            characterize::nearest_across_mm(&points).0
        })
        .collect();
    median(nearest)
}

/// The outline's dense points with their arc length from the start, mm.
fn along(mapped: &MappedPath) -> Vec<(f64, &PathPoint)> {
    let mut s = 0.0;
    let mut previous: Option<Point3<f64>> = None;
    mapped
        .points
        .iter()
        .map(|point| {
            s += previous.map_or(0.0, |p| (point.in_base - p).norm());
            previous = Some(point.in_base);
            (s, point)
        })
        .collect()
}

/// The arc length to the first point of `trace` outside every patch's covered disk, mm.
fn first_uncovered(blend: &PatchBlend, trace: &[(f64, &PathPoint)]) -> Option<f64> {
    let local_from_base = blend.base_from_local().inverse();
    trace
        .iter()
        .find(|(_, point)| {
            let local = local_from_base * point.in_base;
            blend.depth_at(local.x, local.y) > COVERED_DEPTH
        })
        .map(|(s, _)| *s)
}

/// The surface point and normal of `trace` at arc length `s_mm` (its last beyond its end).
fn point_at(trace: &[(f64, &PathPoint)], s_mm: f64) -> (Point3<f64>, Unit<Vector3<f64>>) {
    let at = trace
        .iter()
        .find(|(s, _)| *s >= s_mm)
        .or(trace.last())
        .map(|(_, p)| (p.in_base, p.normal_in_base));
    at.unwrap_or((Point3::origin(), Vector3::z_axis()))
}

/// The outline's first `length_mm`: whole segments, then the one it ends in cut short (an
/// arc keeps its radius, its sweep shortened with its length).
pub fn truncated(path: &CadPath, length_mm: f64) -> CadPath {
    let mut segments = Vec::new();
    let mut left = length_mm;
    for segment in &path.segments {
        if left <= 0.0 {
            break;
        }
        let mut cut = *segment;
        cut.length_mm = segment.length_mm.min(left);
        left -= cut.length_mm;
        segments.push(cut);
    }
    CadPath { segments }
}

/// The naive trace of the outline's first `length_mm` on the blend carried past its patches.
fn trace_naive(
    surface: &FittedSurface,
    start: &StartSelection,
    settings: &ManeuverSettings,
    length_mm: f64,
) -> Result<MappedPath, ManeuverError> {
    let mut coarse = settings.clone();
    coarse.strategy = Strategy::Naive;
    coarse.cad = truncated(&settings.cad, length_mm);
    mapping::map(&Unbounded(surface), start, &coarse)
}

/// One patch's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct PatchFigures {
    /// Where its grid was aimed, base frame, mm.
    pub target_in_base: Point3<f64>,
    /// Its located spots.
    pub spots: usize,
    /// RMS height of its spots off the surface model over every patch, mm.
    pub rms_mm: f64,
}

/// Two overlapping patches' fits against each other.
#[derive(Debug, Clone, PartialEq)]
pub struct OverlapFigures {
    /// The two patches, from 0.
    pub patches: (usize, usize),
    /// The spots of either patch inside both patches' hulls, where the two fits are compared.
    pub points: usize,
    /// RMS and largest height difference of the two patches' own fits there, mm.
    pub rms_mm: f64,
    pub max_mm: f64,
}

/// What a scan measured: per patch, and per overlap.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanFigures {
    pub patches: Vec<PatchFigures>,
    pub overlaps: Vec<OverlapFigures>,
    /// The grid's spacing on the part, mm.
    pub spacing_mm: f64,
}

impl ScanFigures {
    /// The largest height difference over every overlap, mm (0 with one patch).
    pub fn overlap_max_mm(&self) -> f64 {
        self.overlaps.iter().map(|o| o.max_mm).fold(0.0, f64::max)
    }
}

/// The scan's figures against the surface `fit` fitted over every patch.
pub fn figures(scan: &OutlineScan, fit: &super::fit::SurfaceFit) -> ScanFigures {
    let local_from_base = fit.surface.base_from_local().inverse();
    let patches = scan
        .patches
        .iter()
        .map(|patch| {
            let heights: Vec<f64> = patch
                .spots
                .iter()
                .filter_map(|spot| {
                    let local = local_from_base * spot.point_in_base;
                    fit.surface
                        .jet(local.x, local.y)
                        .ok()
                        .map(|jet| local.z - jet.z_mm)
                })
                .collect();
            PatchFigures {
                target_in_base: patch.target_in_base,
                spots: patch.spots.len(),
                rms_mm: (heights.iter().map(|h| h * h).sum::<f64>() / heights.len().max(1) as f64)
                    .sqrt(),
            }
        })
        .collect();
    let overlaps = match &fit.surface {
        FittedSurface::Blend(blend) => overlaps(blend),
        _ => Vec::new(),
    };
    ScanFigures {
        patches,
        overlaps,
        spacing_mm: grid_spacing_mm(scan),
    }
}

/// Every pair of patches whose hulls share spots: their own splines' heights compared at the
/// spots of either that lie inside both hulls.
fn overlaps(blend: &PatchBlend) -> Vec<OverlapFigures> {
    let patches = blend.patches();
    let mut out = Vec::new();
    for i in 0..patches.len() {
        for j in i + 1..patches.len() {
            let (a, b) = (&patches[i].spline, &patches[j].spline);
            let (fa, fb) = (a.global().footprint(), b.global().footprint());
            let inside = |p: &Point3<f64>| {
                let at = p.xy();
                fa.distance_outside_mm(&at) <= 0.0 && fb.distance_outside_mm(&at) <= 0.0
            };
            let differences: Vec<f64> = a
                .global()
                .points_in_local()
                .iter()
                .chain(b.global().points_in_local())
                .filter(|p| inside(p))
                .map(|p| a.jet_anywhere(p.x, p.y).z_mm - b.jet_anywhere(p.x, p.y).z_mm)
                .collect();
            if differences.is_empty() {
                continue;
            }
            out.push(OverlapFigures {
                patches: (i, j),
                points: differences.len(),
                rms_mm: (differences.iter().map(|d| d * d).sum::<f64>() / differences.len() as f64)
                    .sqrt(),
                max_mm: differences.iter().map(|d| d.abs()).fold(0.0, f64::max),
            });
        }
    }
    out
}
