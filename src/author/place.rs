//! The geometry of [`super::compose`], one step per function: the part probed at its frame's
//! origin, put on the table, the path laid on it and clicked in camera 0, the regions and the
//! calibration box. Beside it, `place/shipped.rs`: the tables every shipped scene shares and
//! the table placed for the arm; `place/files.rs`: the files a scene and its job name, as read
//! and as written; `place/head.rs`: the laser head, fixed or on the arm; `place/outline.rs`:
//! the whole outline laid on the part, and a tool-mounted head's regions around it;
//! `place/view.rs`: cameras fitted to a large outline; `place/reach.rs`: the reach check, and
//! where else on the table the part is tried.

use nalgebra::{Isometry3, Point2, Point3, UnitQuaternion, Vector2, Vector3};

use super::operator;
use super::{
    AuthorError, AuthorOptions, CALIBRATION_ABOVE_PART_MM, CALIBRATION_MARGIN_MM,
    CALIBRATION_POSES, CALIBRATION_SIZE_MM, CameraPlacement, DIRECTION_AHEAD_MM,
    LASER_ABOVE_WORK_POINT_MM, MAX_CALIBRATION_POSES, MAX_WORK_POINT_TILT_DEG, MIN_PITCH_DEG,
    OUTLINE_SPACING_MM, PartSource,
};
use crate::cad::CadPath;
use crate::maneuver::settings::MIN_SPOTS;
use crate::scene::Scene;
use crate::scene::schema::{CalibrationFile, RegionFile, StartFile, TableFile};
use crate::sim::render::PinholeCamera;
use crate::sim::world::{BodyKind, RayHit, Visibility, World};

mod files;
mod head;
mod outline;
mod reach;
mod shipped;
mod view;

pub(super) use files::Files;
pub use files::relative_path;
pub(super) use head::Head;
pub(super) use outline::{OutlinePoint, check_cameras_see_outline, lay_outline, outline_regions};
pub(super) use reach::{Reach, reach_shifts, tried_elsewhere};
use shipped::{FIRST_CAMERA_SEED, camera_file};
pub(super) use shipped::{
    SHIPPED_CAMERA, cameras, draft, laser_file, shipped_tool, table_file, validated,
};
pub(super) use view::{calibration_points, fit_cameras};

/// The grid must span this factor times the path's largest distance from its centre...
const COVERAGE_FACTOR: f64 = 1.15;
/// ... plus this margin, mm.
const COVERAGE_MARGIN_MM: f64 = 5.0;
/// Beams per side of the laser head (the paper's 7x7).
pub(super) const LASER_GRID: u32 = 7;
/// The tool height above the surface at the work point for the reach check, mm (the shipped
/// paths' height).
pub(super) const REACH_HEIGHT_MM: f64 = 3.0;

/// `v` rounded to `decimals` decimal places (and never -0), as the file writes it.
pub(super) fn round_to(v: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (v * scale).round() / scale + 0.0
}

fn round3(v: Vector3<f64>, decimals: i32) -> [f64; 3] {
    [v.x, v.y, v.z].map(|c| round_to(c, decimals))
}

/// How far apart the points that lay out a path with arcs are, mm.
const ARC_LAYOUT_SPACING_MM: f64 = 2.0;

/// The path laid out in the plane around its centre (the centroid of its corners at the
/// origin), the reference direction at `heading_rad` from +x.
pub(super) struct PathLayout {
    /// The corners (n for a closed path, n + 1 for an open one; with arcs, points at most
    /// 2 mm apart along the path), the start first, mm.
    pub corners_mm: Vec<Vector2<f64>>,
    /// The direction point, mm.
    pub direction_mm: Vector2<f64>,
    /// The corners' largest distance from the centre, mm.
    pub radius_mm: f64,
    /// Points along the whole path, at most [`OUTLINE_SPACING_MM`] apart (both ends of every
    /// segment), about the same centre.
    pub outline: Vec<OutlineSample>,
}

/// A point of the planar path about its centre, with its heading.
pub(super) struct OutlineSample {
    /// Arc length from the start, mm.
    pub arc_mm: f64,
    /// The segment it lies on, from 0.
    pub segment: usize,
    pub position_mm: Vector2<f64>,
    /// The direction of travel, radians counter-clockwise from +x.
    pub heading_rad: f64,
}

impl PathLayout {
    pub fn new(cad: &CadPath, heading_rad: f64) -> Self {
        // A path with arcs is laid out by points along it (an arc bulges past its ends).
        let mut vertices = if cad.has_arcs() {
            cad.planar_points(heading_rad, ARC_LAYOUT_SPACING_MM)
                .iter()
                .map(|p| p.position_mm)
                .collect()
        } else {
            cad.planar_vertices(heading_rad)
        };
        if cad.is_closed() && vertices.len() > 1 {
            vertices.pop();
        }
        let centre = vertices.iter().sum::<Vector2<f64>>() / vertices.len().max(1) as f64;
        let corners_mm: Vec<Vector2<f64>> = vertices.iter().map(|v| v - centre).collect();
        let reference = Vector2::new(heading_rad.cos(), heading_rad.sin());
        let direction_mm = corners_mm[0] + reference * DIRECTION_AHEAD_MM;
        let radius_mm = corners_mm.iter().map(|c| c.norm()).fold(0.0, f64::max);
        let segment_start_mm: Vec<f64> = cad
            .segments
            .iter()
            .scan(0.0, |s_mm, segment| {
                let start = *s_mm;
                *s_mm += segment.length_mm;
                Some(start)
            })
            .collect();
        let outline = cad
            .planar_points(heading_rad, OUTLINE_SPACING_MM)
            .iter()
            .map(|p| OutlineSample {
                arc_mm: segment_start_mm[p.segment] + p.s_mm,
                segment: p.segment,
                position_mm: p.position_mm - centre,
                heading_rad: p.heading_rad,
            })
            .collect();
        Self {
            corners_mm,
            direction_mm,
            radius_mm,
            outline,
        }
    }

    /// The laser pitch that covers the path with margin, degrees (rounded up to 0.01).
    pub fn pitch_deg(&self) -> f64 {
        let half_span_mm = (COVERAGE_FACTOR * self.radius_mm + COVERAGE_MARGIN_MM)
            .max(self.direction_mm.norm() + COVERAGE_MARGIN_MM);
        // Half a pitch to spare on every side: a camera that sees the part's edge at a
        // grazing angle loses the outermost row there (a torus flank 30 degrees from level seen
        // from the side: 7 of 49 spots), and the path must stay inside the fit's support.
        let covering_beams = f64::from((LASER_GRID - 1) / 2) - SPARE_PITCHES;
        let pitch_deg = (half_span_mm / LASER_ABOVE_WORK_POINT_MM)
            .atan()
            .to_degrees()
            / covering_beams;
        ((pitch_deg * 100.0).ceil() / 100.0).max(MIN_PITCH_DEG)
    }
}

/// Pitches of the grid's half span left beyond the path's covering span.
pub(super) const SPARE_PITCHES: f64 = 0.5;

/// Half the span of the grid at the work point for `pitch_deg` (3 pitches), mm.
pub(super) fn grid_half_span_mm(pitch_deg: f64) -> f64 {
    let edge_beams = f64::from((LASER_GRID - 1) / 2);
    LASER_ABOVE_WORK_POINT_MM * (edge_beams * pitch_deg.to_radians()).tan()
}

/// The workpiece of a world, seen from straight above.
pub(super) struct FromAbove<'a> {
    world: &'a World,
    above_z_mm: f64,
}

impl<'a> FromAbove<'a> {
    pub fn new(world: &'a World) -> Self {
        let top_z_mm = world
            .bodies
            .iter()
            .filter(|b| b.kind == BodyKind::Workpiece)
            .flat_map(|b| b.mesh_in_world.vertices.iter().map(|v| v.z))
            .fold(f64::MIN, f64::max);
        Self {
            world,
            above_z_mm: top_z_mm + 100.0,
        }
    }

    /// Where a vertical line through (x, y) first meets the workpiece, if it meets it before
    /// anything else.
    pub fn hit(&self, x_mm: f64, y_mm: f64) -> Option<RayHit> {
        self.world
            .cast_ray(
                &Point3::new(x_mm, y_mm, self.above_z_mm),
                &-Vector3::z_axis(),
                self.above_z_mm + 10_000.0,
            )
            .filter(|hit| hit.body == BodyKind::Workpiece)
    }

    /// The point and the unit outward normal (true surface) of the part under (x, y).
    pub fn surface(&self, x_mm: f64, y_mm: f64) -> Option<(Point3<f64>, Vector3<f64>)> {
        let hit = self.hit(x_mm, y_mm)?;
        let normal = self
            .world
            .workpiece_surface_point(&hit.point_in_world)
            .normal
            .into_inner();
        Some((hit.point_in_world, normal))
    }
}

/// The angle of a unit normal from vertical, degrees.
pub(super) fn tilt_deg(normal: &Vector3<f64>) -> f64 {
    normal.z.clamp(-1.0, 1.0).acos().to_degrees()
}

/// The part at its frame's origin, turned by its yaw: what placing it needs.
pub(super) struct Probe {
    /// The lowest point's z (negative below the origin), mm.
    pub lowest_z_mm: f64,
    pub footprint_min_mm: Vector2<f64>,
    pub footprint_max_mm: Vector2<f64>,
    /// The work point on the turned part.
    pub work_point: Point3<f64>,
    /// The work point as the user gave it (or the default), part frame, mm.
    pub work_point_in_part_mm: [f64; 2],
}

/// Build the part alone at its frame's origin, turned by its yaw, and find its lowest point,
/// its footprint and the work point; refuse a work point off the part or too steep.
pub(super) fn probe(options: &AuthorOptions, files: &Files) -> Result<Probe, AuthorError> {
    let yaw =
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), options.part_yaw_deg.to_radians());
    let workpiece = options
        .part
        .workpiece(&files.mesh_absolute, [0.0; 3], options.part_yaw_deg);
    let far = camera_file([1000.0, 0.0, 1000.0], [0.0; 3], FIRST_CAMERA_SEED);
    let laser = laser_file(&Point3::origin(), LASER_ABOVE_WORK_POINT_MM, MIN_PITCH_DEG);
    let file = draft(
        &files.arm_absolute,
        &files.path_absolute,
        workpiece,
        None,
        0.0,
        vec![far],
        laser,
    );
    let scene = validated(&file, &files.scene_file).map_err(AuthorError::BadPart)?;
    let world = World::from_scene(&scene)?;
    let in_part = &world.workpiece.mesh_in_workpiece;
    let turned: Vec<Point3<f64>> = in_part.vertices.iter().map(|v| yaw * v).collect();
    let lowest_z_mm = match options.part {
        PartSource::Sphere { radius_mm } => -radius_mm,
        _ => turned.iter().map(|v| v.z).fold(f64::MAX, f64::min),
    };
    let (footprint_min_mm, footprint_max_mm) = xy_bounds(&turned);
    let part = FromAbove::new(&world);
    let work_point_in_part_mm = match (options.work_point_in_part_mm, &options.part) {
        (Some(at), _) => at,
        (None, PartSource::Mesh { .. }) => {
            let top = highest_point_xy(&part, footprint_min_mm, footprint_max_mm)
                .map_or(Point3::origin(), |xy| Point3::new(xy.x, xy.y, 0.0));
            let in_part = yaw.inverse() * top;
            [in_part.x, in_part.y]
        }
        (None, _) => [0.0, 0.0],
    };
    let [x_mm, y_mm] = work_point_in_part_mm;
    let at = yaw * Point3::new(x_mm, y_mm, 0.0);
    let (work_point, normal) = part.surface(at.x, at.y).ok_or_else(|| {
        let (low, high) = xy_bounds(&in_part.vertices);
        AuthorError::NotOnPart {
            x_mm,
            y_mm,
            min_x_mm: low.x,
            max_x_mm: high.x,
            min_y_mm: low.y,
            max_y_mm: high.y,
        }
    })?;
    let tilt = tilt_deg(&normal);
    if tilt > MAX_WORK_POINT_TILT_DEG {
        return Err(AuthorError::Steep {
            x_mm,
            y_mm,
            tilt_deg: tilt,
            max_deg: MAX_WORK_POINT_TILT_DEG,
        });
    }
    Ok(Probe {
        lowest_z_mm,
        footprint_min_mm,
        footprint_max_mm,
        work_point,
        work_point_in_part_mm,
    })
}

fn xy_bounds(points: &[Point3<f64>]) -> (Vector2<f64>, Vector2<f64>) {
    points.iter().fold(
        (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN)),
        |(low, high), p| (low.inf(&p.xy().coords), high.sup(&p.xy().coords)),
    )
}

/// Grid lines per side when the top of a mesh part is looked for.
const TOP_SEARCH_STEPS: u32 = 200;
/// How far below the highest point a point still counts as the top, mm.
const TOP_BAND_MM: f64 = 0.5;

/// The highest point of the part seen from above, (x, y) in the world of `part`: vertical rays
/// on a grid over the footprint; of the hits within [`TOP_BAND_MM`] of the highest (a plateau,
/// a crest), the one nearest their centroid, so that a flat top gives its middle.
fn highest_point_xy(
    part: &FromAbove,
    low: Vector2<f64>,
    high: Vector2<f64>,
) -> Option<Point2<f64>> {
    let steps = f64::from(TOP_SEARCH_STEPS);
    let hits: Vec<Point3<f64>> = (0..=TOP_SEARCH_STEPS)
        .flat_map(|i| {
            (0..=TOP_SEARCH_STEPS).map(move |j| (f64::from(i) / steps, f64::from(j) / steps))
        })
        .filter_map(|(s, t)| {
            let xy = low + (high - low).component_mul(&Vector2::new(s, t));
            part.hit(xy.x, xy.y).map(|hit| hit.point_in_world)
        })
        .collect();
    let top_z_mm = hits.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let band: Vec<Point2<f64>> = hits
        .iter()
        .filter(|p| p.z >= top_z_mm - TOP_BAND_MM)
        .map(|p| p.xy())
        .collect();
    let centroid = band.iter().map(|p| p.coords).sum::<Vector2<f64>>() / band.len().max(1) as f64;
    band.into_iter().min_by(|a, b| {
        (a.coords - centroid)
            .norm()
            .total_cmp(&(b.coords - centroid).norm())
    })
}

/// Where the part goes: its frame's position (mm, rounded as written) and how far it was
/// moved off the table's centre to stay on the table.
pub(super) struct OnTable {
    pub position_mm: [f64; 3],
    pub table_shift_mm: Vector2<f64>,
    /// The work point on the placed part (from the probe), world frame.
    pub work_point: Point3<f64>,
    /// The placed part's footprint, world x and y, mm.
    pub footprint_low_mm: Vector2<f64>,
    pub footprint_high_mm: Vector2<f64>,
    /// How far it was moved along world x from there for the arm to reach the outline, mm.
    pub reach_shift_mm: f64,
}

impl OnTable {
    /// The part moved `dx_mm` along world x (the position rounded as written).
    pub fn moved(&self, dx_mm: f64) -> OnTable {
        let [x, y, z] = self.position_mm;
        let position_mm = [round_to(x + dx_mm, 2), y, z];
        let moved_mm = position_mm[0] - x;
        let along = Vector2::new(moved_mm, 0.0);
        OnTable {
            position_mm,
            table_shift_mm: self.table_shift_mm,
            work_point: self.work_point + Vector3::x() * moved_mm,
            footprint_low_mm: self.footprint_low_mm + along,
            footprint_high_mm: self.footprint_high_mm + along,
            reach_shift_mm: self.reach_shift_mm + moved_mm,
        }
    }
}

/// The part resting on `table`, its work point above the table's centre or as near as keeps
/// its footprint on the table; a part larger than the table is refused.
pub(super) fn on_table(probe: &Probe, table: &TableFile) -> Result<OnTable, AuthorError> {
    let centre = Vector2::new(table.top_center_mm[0], table.top_center_mm[1]);
    let to_centre = centre - probe.work_point.xy().coords;
    let (low, high) = (
        probe.footprint_min_mm + to_centre,
        probe.footprint_max_mm + to_centre,
    );
    let size = high - low;
    let table_top_z_mm = table.top_center_mm[2];
    let table = Vector2::new(table.size_mm[0], table.size_mm[1]);
    if size.x > table.x || size.y > table.y {
        return Err(AuthorError::TooBig {
            footprint_x_mm: size.x,
            footprint_y_mm: size.y,
            table_x_mm: table.x,
            table_y_mm: table.y,
        });
    }
    let (table_low, table_high) = (centre - table / 2.0, centre + table / 2.0);
    let mut table_shift_mm = Vector2::zeros();
    for k in 0..2 {
        if low[k] < table_low[k] {
            table_shift_mm[k] = table_low[k] - low[k];
        } else if high[k] > table_high[k] {
            table_shift_mm[k] = table_high[k] - high[k];
        }
    }
    let shift = to_centre + table_shift_mm;
    let position_mm = round3(
        Vector3::new(shift.x, shift.y, table_top_z_mm - probe.lowest_z_mm),
        2,
    );
    Ok(OnTable {
        position_mm,
        table_shift_mm,
        work_point: probe.work_point + Vector3::from(position_mm),
        footprint_low_mm: probe.footprint_min_mm + Vector2::new(position_mm[0], position_mm[1]),
        footprint_high_mm: probe.footprint_max_mm + Vector2::new(position_mm[0], position_mm[1]),
        reach_shift_mm: 0.0,
    })
}

pub(super) fn cannot_see(
    camera: usize,
    placement: &CameraPlacement,
    what: &'static str,
    visibility: Visibility,
) -> AuthorError {
    let why = match visibility {
        Visibility::Visible => "it sees it".to_string(),
        Visibility::OutOfFrame => "it lies outside the picture".to_string(),
        Visibility::BackFacing => "the surface there faces away from the camera".to_string(),
        Visibility::Occluded(body) => format!("the {body:?} hides it"),
    };
    AuthorError::CameraCannotSee {
        camera,
        azimuth_deg: placement.azimuth_deg,
        elevation_deg: placement.elevation_deg,
        what,
        why,
    }
}

/// Refuse a layout where a camera does not see the work point.
pub(super) fn check_cameras_see(
    world: &World,
    scene: &Scene,
    placements: &[CameraPlacement],
    work_point: &Point3<f64>,
    normal: &Vector3<f64>,
) -> Result<(), AuthorError> {
    for (i, (spec, placement)) in scene.cameras.iter().zip(placements).enumerate() {
        let seen = world.visibility(&PinholeCamera::from(spec), work_point, normal);
        if seen != Visibility::Visible {
            return Err(cannot_see(i, placement, "work point", seen));
        }
    }
    Ok(())
}

/// The path's start and direction points on the part, and the operator's clicks on them.
pub(super) struct Clicks {
    pub start: StartFile,
    pub start_in_world: Point3<f64>,
    pub direction_in_world: Point3<f64>,
}

/// Lay the path on the part around the work point (in the tangent plane there, dropped along
/// -z), refuse it when a corner falls off the part, and click its start and direction points
/// in camera 0.
pub(super) fn clicks(
    part: &FromAbove,
    world: &World,
    scene: &Scene,
    placement_0: &CameraPlacement,
    path: &PathLayout,
    work_point: &Point3<f64>,
    normal: &Vector3<f64>,
) -> Result<Clicks, AuthorError> {
    let tangent = UnitQuaternion::rotation_between(&Vector3::z(), normal)
        .unwrap_or_else(UnitQuaternion::identity);
    let onto_part = |corner: usize, offset: &Vector2<f64>| {
        let p = work_point + tangent * Vector3::new(offset.x, offset.y, 0.0);
        part.hit(p.x, p.y).ok_or(AuthorError::PathOffPart {
            corner,
            x_mm: p.x,
            y_mm: p.y,
        })
    };
    for (corner, offset) in path.corners_mm.iter().enumerate() {
        onto_part(corner, offset)?;
    }
    let start = onto_part(0, &path.corners_mm[0])?;
    let direction = onto_part(0, &path.direction_mm)?;
    let camera = PinholeCamera::from(&scene.cameras[0]);
    let click = |hit: &RayHit, what: &'static str| {
        let seen = world.visibility(&camera, &hit.point_in_world, &hit.normal_in_world);
        match camera.project_in_frame(&hit.point_in_world) {
            Some(pixel) if seen == Visibility::Visible => {
                Ok([round_to(pixel.x, 2), round_to(pixel.y, 2)])
            }
            _ => Err(cannot_see(0, placement_0, what, seen)),
        }
    };
    Ok(Clicks {
        start: StartFile {
            pixel: click(&start, "start point")?,
            direction_pixel: click(&direction, "direction point")?,
        },
        start_in_world: start.point_in_world,
        direction_in_world: direction.point_in_world,
    })
}

/// The regions the operator draws, whole pixels around the spots each camera sees.
pub(super) struct Regions {
    pub files: Vec<RegionFile>,
    pub spots_on_part: usize,
    pub spots_seen: Vec<usize>,
}

/// Draw every camera's region; refuse a part that takes too few of the laser's spots, or a
/// camera that sees none.
pub(super) fn regions(
    world: &World,
    scene: &Scene,
    placements: &[CameraPlacement],
) -> Result<Regions, AuthorError> {
    let spots = operator::workpiece_spots(world);
    if spots.len() < MIN_SPOTS {
        return Err(AuthorError::TooFewSpots {
            on_part: spots.len(),
            beams: (LASER_GRID * LASER_GRID) as usize,
            needed: MIN_SPOTS,
        });
    }
    let mut out = Regions {
        files: Vec::new(),
        spots_on_part: spots.len(),
        spots_seen: Vec::new(),
    };
    for (camera, (spec, placement)) in scene.cameras.iter().zip(placements).enumerate() {
        let polygon = operator::region_around_seen_spots(world, spec, &spots)
            .ok_or_else(|| cannot_see(camera, placement, "laser spots", Visibility::OutOfFrame))?;
        let rounded = |p: &Point2<f64>, outwards: fn(f64) -> f64| [outwards(p.x), outwards(p.y)];
        let ([u0, v0], [u1, v1]) = (
            rounded(&polygon[0], f64::floor),
            rounded(&polygon[2], f64::ceil),
        );
        out.files.push(RegionFile {
            camera,
            polygon_px: vec![[u0, v0], [u1, v0], [u1, v1], [u0, v1]],
        });
        out.spots_seen
            .push(operator::seen_spot_pixels(world, spec, &spots).len());
    }
    Ok(out)
}

/// The calibration box centred above the work point, in the robot base frame, and the world z
/// of the highest point of the part under it. Without `outline` (a small one) the shipped
/// scenes' box: [`CALIBRATION_SIZE_MM`], [`CALIBRATION_POSES`] poses, its centre
/// [`CALIBRATION_ABOVE_PART_MM`] above the highest point under it. With a large `outline`: as
/// wide as the outline's extent about the work point plus [`CALIBRATION_MARGIN_MM`] on every
/// side (whole 10 mm), a fifth of that deep (at least the shipped depth), its floor as far above
/// the part as the shipped box's, and its poses in proportion to its width (12 per 120 mm, at
/// most [`MAX_CALIBRATION_POSES`]).
pub(super) fn calibration_box(
    part: &FromAbove,
    work_point: &Point3<f64>,
    world_from_base: &Isometry3<f64>,
    outline: Option<&[OutlinePoint]>,
) -> (CalibrationFile, f64) {
    let base_from_world = world_from_base.inverse();
    let (size_mm, poses) = match outline {
        None => (CALIBRATION_SIZE_MM, CALIBRATION_POSES),
        Some(outline) => {
            let centre = base_from_world * work_point;
            let reach = outline
                .iter()
                .fold(Vector2::zeros(), |far: Vector2<f64>, p| {
                    let d = (base_from_world * p.point_in_world - centre).xy().abs();
                    far.sup(&d)
                });
            let width = |half_mm: f64, shipped_mm: f64| {
                // Whole 10 mm, up (a width a hair over them from rounding stays on them).
                (((half_mm + CALIBRATION_MARGIN_MM) * 2.0 / 10.0 - 1e-6).ceil() * 10.0)
                    .max(shipped_mm)
            };
            let (x, y) = (
                width(reach.x, CALIBRATION_SIZE_MM[0]),
                width(reach.y, CALIBRATION_SIZE_MM[1]),
            );
            let depth = ((x.max(y) / 5.0 / 10.0).ceil() * 10.0).max(CALIBRATION_SIZE_MM[2]);
            let shipped_width = CALIBRATION_SIZE_MM[0].min(CALIBRATION_SIZE_MM[1]);
            let poses = ((CALIBRATION_POSES as f64 * (x * y).sqrt() / shipped_width).round()
                as usize)
                .clamp(CALIBRATION_POSES, MAX_CALIBRATION_POSES);
            ([x, y, depth], poses)
        }
    };
    let half = Vector2::new(size_mm[0], size_mm[1]) / 2.0;
    let samples = ((size_mm[0].max(size_mm[1]) / 15.0).ceil() as u32).max(8);
    let mut floor_z_mm = work_point.z;
    for i in 0..=samples {
        for j in 0..=samples {
            let (s, t) = (
                f64::from(i) / f64::from(samples),
                f64::from(j) / f64::from(samples),
            );
            let x = work_point.x + half.x * (2.0 * s - 1.0);
            let y = work_point.y + half.y * (2.0 * t - 1.0);
            if let Some(hit) = part.hit(x, y) {
                floor_z_mm = floor_z_mm.max(hit.point_in_world.z);
            }
        }
    }
    // The box's floor lies as far above the part as the shipped box's (its centre
    // CALIBRATION_ABOVE_PART_MM above, half its depth below that).
    let floor_above_part_mm = CALIBRATION_ABOVE_PART_MM - CALIBRATION_SIZE_MM[2] / 2.0;
    let centre_in_world = Point3::new(
        work_point.x,
        work_point.y,
        floor_z_mm + (floor_above_part_mm + size_mm[2] / 2.0),
    );
    let centre_in_base = base_from_world * centre_in_world;
    (
        CalibrationFile {
            centre_in_base_mm: round3(centre_in_base.coords, 0),
            size_mm,
            poses,
            estimate_distortion: None,
        },
        floor_z_mm,
    )
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn the_pitch_covers_the_square_with_margin() {
        let cad = CadPath::load(Path::new("scenes/paths/square30.toml")).unwrap();
        let layout = PathLayout::new(&cad, 0.0);
        assert!((layout.corners_mm[0] - Vector2::new(-15.0, -15.0)).norm() < 1e-9);
        let radius = 15.0 * 2f64.sqrt();
        assert!((layout.radius_mm - radius).abs() < 1e-9);
        // 2.5 of the grid's 3 edge pitches cover 1.15 times the radius plus 5 mm.
        let covering = LASER_ABOVE_WORK_POINT_MM * (2.5 * layout.pitch_deg().to_radians()).tan();
        assert!(covering >= 1.15 * radius + 5.0, "{covering}");
        assert!(covering < 1.15 * radius + 5.5, "{covering}");
        assert!(grid_half_span_mm(layout.pitch_deg()) > covering);
    }
}
