//! The twin's answers for the error budget's ideal stages ([`crate::maneuver::ideal`]): the
//! true marker pixels, laser hits, surface and start, from the scene the twin was built from.
//! Only `geoloop run --ideal` and `geoloop budget` hand it to the maneuver; every other run
//! passes [`crate::maneuver::NoTruth`].
//!
//! Camera-space manipulation works in the frame the nominal kinematics and the cameras agree
//! on, not in the true base frame: with the arm's errors, the nominal forward kinematics puts
//! the tool about a millimetre from where it truly is, the same way for the views, the spots
//! and the path, so that the offset cancels. A true point handed to the planner as it is would
//! break that agreement (on sphere_square30 the ideal spots alone gave a 0.9 mm start error).
//! So the truths are handed over in the planner's frame: the rigid motion that best carries
//! the true markers onto their nominal positions over the calibration poses (Kabsch), the one
//! average map the views absorb; what it leaves, the errors that change with the arm's pose,
//! stays the arm's (the `arm` stage, which makes this map the identity).

use nalgebra::{Isometry3, Point2, Point3, Unit, Vector3};

use crate::cad::CadPath;
use crate::cell::JointsRad;
use crate::geodesic::ChartWalker;
use crate::maneuver::ideal::TrueStart;
use crate::maneuver::{IdealStage, IdealStages, ManeuverSettings, StageTruth, calibration_poses};
use crate::plan::{MappedPath, PlanError, PlanSettings, Strategy, map_path_on_in_base};
use crate::robot::{ArmGeometry, best_rigid_motion};
use crate::scene::{LaserMount, Scene};
use crate::sim::cell::true_geometry;
use crate::sim::render::PinholeCamera;
use crate::sim::world::{BodyKind, World};
use crate::surface::SurfaceModel;
use crate::vision::StartSelection;

use super::evaluate::{EvaluationError, true_mesh_in_base};
use super::exact_surface::exact_surface_in_base;
use super::mesh_geodesic::MeshSurface;
use super::mesh_walker::MeshWalker;
use super::smooth_mesh::SmoothMesh;

/// A located spot stands for the true laser hit nearest it within this distance, mm (the
/// grid's hits lie several mm apart; a spot located farther off keeps its location).
const SPOT_MATCH_MM: f64 = 3.0;

/// How far back along a line of sight the ray onto the true surface starts, mm.
const RAY_BACK_MM: f64 = 300.0;

/// The scene with the twin-side ideal stages applied: `arm` (the true arm has the nominal
/// geometry), each of the arm's motion errors (`repeatability`, `backlash`, `compliance`,
/// `drift`, `lag`), `mounts` (no camera is bumped or drifts after the calibration), `noise`
/// (no read noise, no shot noise) and `speckle` (equal Gaussian spots without speckle).
pub fn ideal_scene(scene: &Scene, stages: IdealStages) -> Scene {
    let mut out = scene.clone();
    if stages.contains(IdealStage::Arm) {
        out.robot.link_error_mm = 0.0;
        out.robot.zero_offset_rad = 0.0;
    }
    let motion = &mut out.robot.motion;
    if stages.contains(IdealStage::Repeatability) {
        motion.repeatability_mm = 0.0;
    }
    if stages.contains(IdealStage::Backlash) {
        motion.backlash_rad = [0.0; 6];
    }
    if stages.contains(IdealStage::Compliance) {
        motion.joint_stiffness_nm_per_rad = None;
    }
    if stages.contains(IdealStage::Drift) {
        motion.thermal_drift_mm_per_min = 0.0;
    }
    if stages.contains(IdealStage::Lag) {
        motion.servo_bandwidth_hz = None;
    }
    if stages.contains(IdealStage::Mounts) {
        for camera in &mut out.cameras {
            camera.bump = None;
            camera.drift = None;
        }
    }
    if stages.contains(IdealStage::Speckle) {
        out.laser.spot_intensity_spread = 0.0;
        out.laser.spot_halo_fraction = 0.0;
        out.laser.speckle_contrast = 0.0;
    }
    if stages.contains(IdealStage::Noise) {
        for camera in &mut out.cameras {
            camera.noise_sigma = 0.0;
            camera.sensor.full_well_e = 0.0;
        }
    }
    out
}

/// What the ideal-spots stage knows of the laser's true hits.
enum LaserTruth {
    /// A fixed head: its grid's true hits on the workpiece (no arm in the way), base frame.
    Grid { hits_in_base: Vec<Point3<f64>> },
    /// A head the arm carries: no single grid (the spots move with every patch); a located
    /// spot stands for the workpiece's true surface point nearest it.
    Surface,
}

/// The twin's truth for the ideal stages of one run.
pub struct TwinTruth {
    stages: IdealStages,
    /// The planner's frame from the true base frame (see the module's notes).
    planner_from_true: std::cell::Cell<Isometry3<f64>>,
    /// The calibration poses' (true, nominal) faceplates, for the planner's frame.
    poses: Vec<(Isometry3<f64>, Isometry3<f64>)>,
    markers_in_flange: Vec<Point3<f64>>,
    world: World,
    world_from_base: Isometry3<f64>,
    arm: ArmGeometry,
    cameras: Vec<PinholeCamera>,
    laser: LaserTruth,
    exact: Option<Box<dyn SurfaceModel>>,
    mesh: Option<(MeshSurface, Isometry3<f64>)>,
    start_pixels: (Point2<f64>, Point2<f64>),
}

impl std::fmt::Debug for TwinTruth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TwinTruth")
            .field("stages", &self.stages)
            .finish_non_exhaustive()
    }
}

impl TwinTruth {
    /// The truth of the twin of `scene` (the scene the twin runs, [`ideal_scene`] applied)
    /// for `stages`, handed to a planner with `settings`.
    pub fn new(
        scene: &Scene,
        settings: &ManeuverSettings,
        stages: IdealStages,
    ) -> Result<TwinTruth, EvaluationError> {
        let arm = true_geometry(scene);
        let world = World::from_scene(scene)?;
        let world_from_base = scene.robot.world_from_base;
        let base_from_world = world_from_base.inverse();
        let laser = match scene.laser.mount {
            LaserMount::Fixed => LaserTruth::Grid {
                hits_in_base: world
                    .laser_beams()
                    .iter()
                    .filter_map(|beam| beam.hit)
                    .filter(|hit| hit.body == BodyKind::Workpiece)
                    .map(|hit| base_from_world * hit.point_in_world)
                    .collect(),
            },
            LaserMount::Tool { .. } | LaserMount::PanTilt { .. } => LaserTruth::Surface,
        };
        let exact = exact_surface_in_base(scene)?;
        let mesh = true_mesh_in_base(scene, &world)?;
        let poses = calibration_faceplates(settings, &arm);
        let markers: Vec<Point3<f64>> = settings
            .marker_layout
            .markers()
            .iter()
            .map(|m| m.position_in_flange)
            .collect();
        Ok(TwinTruth {
            stages,
            planner_from_true: std::cell::Cell::new(planner_from_true(&poses, &markers, None)),
            poses,
            markers_in_flange: markers,
            cameras: scene.cameras.iter().map(PinholeCamera::from).collect(),
            world,
            world_from_base,
            arm,
            laser,
            exact,
            mesh,
            start_pixels: (scene.job.start.pixel, scene.job.start.direction_pixel),
        })
    }

    /// Where the ray from `origin_in_world` along `direction_in_world` first meets the
    /// workpiece, with the true outward normal there, base frame.
    fn workpiece_hit(
        &self,
        origin_in_world: &Point3<f64>,
        direction_in_world: &Unit<Vector3<f64>>,
    ) -> Option<(Point3<f64>, Unit<Vector3<f64>>)> {
        let hit = self
            .world
            .cast_ray(origin_in_world, direction_in_world, 1e5)?;
        if hit.body != BodyKind::Workpiece {
            return None;
        }
        let surface = self.world.workpiece_surface_point(&hit.point_in_world);
        let base_from_world = self.world_from_base.inverse();
        Some((
            base_from_world * surface.foot,
            base_from_world * surface.normal,
        ))
    }

    /// The true hit of camera 0's ray through `pixel`.
    fn pixel_hit(&self, pixel: &Point2<f64>) -> Option<(Point3<f64>, Unit<Vector3<f64>>)> {
        let (origin, direction) = self.cameras.first()?.ray_through(pixel);
        self.workpiece_hit(&origin, &direction)
    }
}

impl StageTruth for TwinTruth {
    fn stages(&self) -> IdealStages {
        self.stages
    }

    fn planner_corrected(&self, correction: Option<&crate::robot::FlangeCorrection>) {
        self.planner_from_true.set(planner_from_true(
            &self.poses,
            &self.markers_in_flange,
            correction,
        ));
    }

    fn marker_pixel(
        &self,
        camera: usize,
        joints_rad: &JointsRad,
        marker_in_flange: &Point3<f64>,
    ) -> Option<Point2<f64>> {
        if !self.stages.contains(IdealStage::Views) {
            return None;
        }
        let in_world =
            self.world_from_base * self.arm.base_from_flange(joints_rad) * marker_in_flange;
        self.cameras.get(camera)?.project(&in_world)
    }

    /// The true laser hit a located spot stands for, in the planner's frame; `None` when the
    /// truth is farther than `SPOT_MATCH_MM` from the located spot (it keeps its location).
    /// A fixed head: the nearest true hit of its grid. A tool-mounted head: the true workpiece
    /// surface point nearest the located spot (the foot of the perpendicular), since the grid
    /// moves with the arm and has no single set of hits. That foot removes the spot's height
    /// error (off the surface) but not its error across the surface: the located spot slid
    /// along the part stays slid, so the tool mount's ideal spots are less ideal than a fixed
    /// head's.
    fn laser_hit(&self, located_in_base: &Point3<f64>) -> Option<Point3<f64>> {
        if !self.stages.contains(IdealStage::Spots) {
            return None;
        }
        let truths: Vec<Point3<f64>> = match &self.laser {
            LaserTruth::Grid { hits_in_base } => hits_in_base
                .iter()
                .map(|hit| self.planner_from_true.get() * hit)
                .collect(),
            LaserTruth::Surface => {
                let located_in_world = self.world_from_base
                    * (self.planner_from_true.get().inverse() * located_in_base);
                let foot_in_world = self.world.workpiece_surface_point(&located_in_world).foot;
                let foot_in_base = self.world_from_base.inverse() * foot_in_world;
                vec![self.planner_from_true.get() * foot_in_base]
            }
        };
        truths
            .into_iter()
            .map(|hit| (hit, (hit - located_in_base).norm()))
            .filter(|(_, d)| *d < SPOT_MATCH_MM)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(hit, _)| hit)
    }

    fn surface_hit(
        &self,
        point_in_base: &Point3<f64>,
        line_in_base: &Unit<Vector3<f64>>,
    ) -> Option<(Point3<f64>, Unit<Vector3<f64>>)> {
        if !self.stages.contains(IdealStage::Surface) {
            return None;
        }
        let true_from_planner = self.planner_from_true.get().inverse();
        let (point, line) = (
            true_from_planner * point_in_base,
            true_from_planner * *line_in_base,
        );
        let origin = self.world_from_base * (point - line.into_inner() * RAY_BACK_MM);
        let (hit, normal) = self.workpiece_hit(&origin, &(self.world_from_base * line))?;
        Some((
            self.planner_from_true.get() * hit,
            self.planner_from_true.get() * normal,
        ))
    }

    fn start(&self) -> Option<TrueStart> {
        if !self.stages.contains(IdealStage::Start) {
            return None;
        }
        let (start, normal) = self.pixel_hit(&self.start_pixels.0)?;
        let (ahead, _) = self.pixel_hit(&self.start_pixels.1)?;
        let to = &self.planner_from_true.get();
        Some(TrueStart {
            start_in_base: to * start,
            normal_in_base: to * normal,
            ahead_in_base: to * ahead,
        })
    }

    fn map(
        &self,
        start: &StartSelection,
        cad: &CadPath,
        strategy: Strategy,
        plan: &PlanSettings,
    ) -> Option<Result<MappedPath, PlanError>> {
        if !self.stages.contains(IdealStage::Surface) {
            return None;
        }
        let true_from_planner = self.planner_from_true.get().inverse();
        let from = &(true_from_planner * start.start_in_base);
        let towards = &(true_from_planner * start.direction_in_base.into_inner());
        let mapped = match (&self.exact, &self.mesh) {
            (Some(model), _) => map_path_on_in_base(
                &ChartWalker::new(model.as_ref(), plan.integrator),
                from,
                towards,
                cad,
                strategy,
                plan,
            ),
            // A mesh: the smooth surface through its vertices (the evaluation's ideal path's),
            // the mesh itself where no face faces the start's normal.
            (None, Some((mesh, base_from_mesh))) => {
                let base_from_world = self.world_from_base.inverse();
                let foot = self
                    .world
                    .workpiece_surface_point(&(self.world_from_base * from));
                match SmoothMesh::new(
                    mesh,
                    base_from_mesh,
                    &(base_from_world * foot.foot),
                    &(base_from_world * foot.normal),
                ) {
                    Ok(smooth) => map_path_on_in_base(
                        &ChartWalker::new(&smooth, plan.integrator),
                        from,
                        towards,
                        cad,
                        strategy,
                        plan,
                    ),
                    Err(_) => map_path_on_in_base(
                        &MeshWalker::new(mesh, *base_from_mesh),
                        from,
                        towards,
                        cad,
                        strategy,
                        plan,
                    ),
                }
            }
            (None, None) => return None,
        };
        Some(mapped.map(|path| path.transformed(&self.planner_from_true.get())))
    }
}

/// The calibration poses' faceplates, true and nominal, solved with the planner's nominal arm
/// (a pose out of reach is left out).
fn calibration_faceplates(
    settings: &ManeuverSettings,
    true_arm: &ArmGeometry,
) -> Vec<(Isometry3<f64>, Isometry3<f64>)> {
    let mut poses = Vec::new();
    let mut previous = [0.0, 0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0];
    for pose in calibration_poses(&settings.calibration) {
        let Ok(joints) =
            settings
                .arm
                .inverse_tcp_nearest(&pose, &settings.tool, &settings.limits, &previous)
        else {
            continue;
        };
        previous = joints;
        poses.push((
            true_arm.base_from_flange(&joints),
            settings.arm.base_from_flange(&joints),
        ));
    }
    poses
}

/// The rigid motion that best carries the true markers onto their positions in the planner's
/// frame over the calibration poses (least squares, Kabsch); the identity with no pose. The
/// planner's frame is the nominal kinematics', corrected by the strain the calibration found
/// where it found one (`maneuver::calibrate::strain`).
fn planner_from_true(
    poses: &[(Isometry3<f64>, Isometry3<f64>)],
    markers_in_flange: &[Point3<f64>],
    correction: Option<&crate::robot::FlangeCorrection>,
) -> Isometry3<f64> {
    let mut pairs: Vec<(Point3<f64>, Point3<f64>)> = Vec::new();
    for (truly, nominal) in poses {
        let planner = correction.map_or(*nominal, |c| c.corrected(nominal));
        for m in markers_in_flange {
            pairs.push((truly * m, planner * m));
        }
    }
    best_rigid_motion(&pairs).unwrap_or_else(Isometry3::identity)
}
