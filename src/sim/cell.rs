//! `SimCell`: the digital twin behind the [`Cell`] trait (DESIGN sections 6 and 7), built from
//! one [`Scene`]. To the planner it is a real cell: frames, joint readings, a digital output
//! for the laser, and joint trajectories executed by a Fanuc controller over RMI.
//!
//! Inside:
//! - the [`World`]: workpiece, table, laser head, cameras, and the arm's links and torch as
//!   occluders posed from the arm's true state at every capture;
//! - one wgpu [`Renderer`]: the workpiece and table, the torch, its markers and the arm links
//!   uploaded once, the moving ones re-posed per frame;
//! - the arm the scene's job names ([`crate::scene::Job::arm`]: the ArcMate 100iB by default,
//!   any built-in arm or URDF): its true geometry, the nominal one with the scene's seeded
//!   errors ([`true_geometry`]), as the rapier [`SimArm`] (through [`ArmModel::for_arm`], with
//!   the arm's joint limits, rated speeds and size-scaled inertias) and as the twin
//!   controller's Cartesian readout; the controller's IK model and joint limits are the job's
//!   nominal ones;
//! - the twin's RMI controller ([`LockstepController`]: the controller core without sockets
//!   or threads, its simulated time advanced only while the client waits for a reply, so runs
//!   are deterministic whatever the machine's load) driving the rapier arm, and the same
//!   [`crate::rmi::RmiClient`] a real cell uses ([`RmiLink`]) for all motion, joint readings
//!   and outputs, exchanging the same RMI packet lines. `geoloop serve` offers the same
//!   controller over TCP in real time ([`crate::sim::controller::RmiServer`]).
//!
//! `capture(camera)`: the arm's true pose now -> torch, markers and link occluders posed in
//! the world -> if the laser's digital output is on at the controller, the 49 beams cast
//! against everything (the arm and torch occlude) -> render -> 8-bit gray -> sensor noise,
//! seeded by the camera's seed and the frame's index for that camera.
//!
//! Process flags: each waypoint's flag switches the process output (torch, laser cutter;
//! [`SimCellConfig::process_dout`]) through FRC_WriteDOUT, as the laser is switched: the
//! trajectory runs in phases, the arm at rest (FINE) at each switch.
//!
//! Ground truth, for the evaluator and tests only (never in the [`Cell`] trait):
//! [`SimCell::truth`] (world, true geometry, `world_from_base`, the true tool samples of the
//! last execution with the process output's state, camera poses), the controller's DOUT and
//! motion logs, fault injection, and a few direct readings.

use std::path::Path;
use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::cell::rmi_link::{RmiLink, check_joint_limits};
use crate::cell::{
    Cell, CellDescription, CellError, ExecutionReport, Frame, JointTrajectory, JointsRad,
};
use crate::rmi::{ClientConfig, Term};
use crate::robot::{ArmGeometry, Tool};
use crate::scene::{Scene, SceneError};
use crate::sim::arm::{
    ArmError, ArmModel, SharedSimArm, SimArm, SimArmConfig, TcpSample, size_scale,
};
use crate::sim::controller::{
    AdmittedInstruction, ControllerConfig, InjectedFault, LockstepController, OutputWrite,
};
use crate::sim::render::{
    Draw, GrayFrame, LaserSpot, MeshId, PinholeCamera, RenderError, RenderSettings, Renderer,
    standard_normals,
};
use crate::sim::world::occluder::{LinkSegment, cylinder_mesh};
use crate::sim::world::{BodyKind, World, WorldError, render_mesh, tool_meshes};

/// Height of the torch tip above the workpiece's highest point in the default home pose, mm.
pub const HOME_HEIGHT_ABOVE_PART_MM: f64 = 20.0;

/// How far the default home pose keeps the torch tip back from the workpiece centre, towards
/// the robot, mm: behind the part as the cameras see it, out of the laser's cone.
pub const HOME_SETBACK_MM: f64 = 210.0;

/// Why the twin could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SimCellError {
    /// The scene file is unreadable or invalid: fix what the message names.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A mesh of the world is broken (a workpiece mesh file): fix the file.
    #[error(transparent)]
    World(#[from] WorldError),
    /// No graphics adapter, or the renderer refused something: see the message (set
    /// `WGPU_BACKEND=gl` or install Mesa's llvmpipe / lavapipe).
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The rapier arm refused its configuration (e.g. a home pose outside the joint limits).
    #[error(transparent)]
    Arm(#[from] ArmError),
    /// The process output is the laser's: choose another `process_dout`.
    #[error(
        "process_dout = {dout} is the laser's digital output: the process needs its own (any other DOUT number from 1)"
    )]
    ProcessOutput { dout: u32 },
}

/// Settings of the twin beyond the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SimCellConfig {
    /// The arm's power-on joints, rad; `None`: the scene's `robot.home_joints_deg`, or else
    /// [`default_home_joints`].
    pub home_joints_rad: Option<JointsRad>,
    /// The renderer's lamp and clipping (the scene's workshop light is added to its ambient).
    pub render: RenderSettings,
    /// Blending between streamed waypoints (the last is FINE).
    pub blend: Term,
    /// Timeouts of the RMI client.
    pub client: ClientConfig,
    /// The digital output the waypoints' process flags switch (the torch); `None`: the one
    /// after the laser's (`laser.dout + 1`).
    pub process_dout: Option<u32>,
    /// The graphics backends the cameras may render on; `None`: those `WGPU_BACKEND` names,
    /// or any.
    pub backends: Option<wgpu::Backends>,
}

impl Default for SimCellConfig {
    fn default() -> Self {
        Self {
            home_joints_rad: None,
            render: RenderSettings::default(),
            blend: crate::cell::rmi_link::DEFAULT_BLEND,
            client: ClientConfig::default(),
            process_dout: None,
            backends: None,
        }
    }
}

/// Which frame a mesh of the arm is rigid in.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ArmFrame {
    /// The robot base (the column from the base plate to J1).
    Base,
    /// The frame of joint i (0-based): the link that joint moves.
    Link(usize),
    /// The faceplate (torch and markers).
    Flange,
}

/// One cylinder of the arm's picture and occluder, in the frame it is rigid in.
#[derive(Debug, Clone, Copy)]
struct LinkCylinder {
    frame: ArmFrame,
    start_mm: Point3<f64>,
    end_mm: Point3<f64>,
    radius_mm: f64,
}

/// The arm as cylinders: a column from the base plate ([`ArmModel::base_above_plate_mm`]
/// below `base`) to J1, then from each joint's origin to the next one's (rigid in the first
/// joint's frame). Radii of the ArcMate 100iB's links (90 mm column to 40 mm wrist) times
/// `size_scale` ([`crate::sim::arm::size_scale`]: the arm's reach over the ArcMate's, 0.66
/// for the LR Mate 200iD/7L: a 60 mm column to a 27 mm wrist).
fn arm_cylinders(model: &ArmModel, size_scale: f64) -> Vec<LinkCylinder> {
    const ARC_MATE_RADII_MM: [f64; 6] = [90.0, 70.0, 60.0, 55.0, 45.0, 40.0];
    let radii_mm = ARC_MATE_RADII_MM.map(|r| r * size_scale);
    let mut cylinders = vec![LinkCylinder {
        frame: ArmFrame::Base,
        start_mm: Point3::new(0.0, 0.0, -model.base_above_plate_mm),
        end_mm: Point3::from(model.joint_origins_mm[0]),
        radius_mm: radii_mm[0],
    }];
    for i in 0..5 {
        let end = model.joint_origins_mm[i + 1];
        if end.norm() > 1.0 {
            cylinders.push(LinkCylinder {
                frame: ArmFrame::Link(i),
                start_mm: Point3::origin(),
                end_mm: Point3::from(end),
                radius_mm: radii_mm[i + 1],
            });
        }
    }
    cylinders
}

/// The arm's true pose at one instant, in `base`.
#[derive(Debug, Clone, Copy)]
struct ArmPose {
    base_from_links: [Isometry3<f64>; 6],
    base_from_flange: Isometry3<f64>,
}

impl ArmPose {
    fn base_from(&self, frame: ArmFrame) -> Isometry3<f64> {
        match frame {
            ArmFrame::Base => Isometry3::identity(),
            ArmFrame::Link(i) => self.base_from_links[i],
            ArmFrame::Flange => self.base_from_flange,
        }
    }
}

/// What one camera of the twin draws at one moment.
#[derive(Debug, Clone)]
pub struct FrameInputs {
    /// The camera, its lens included.
    pub camera: PinholeCamera,
    /// The meshes that never move: the workpiece and the table.
    pub fixed: Vec<Draw>,
    /// The arm's links and the tool with its markers, at the arm's true pose.
    pub moving: Vec<Draw>,
    /// The laser's spots (none with the laser off).
    pub spots: Vec<LaserSpot>,
}

/// One frame's sensor noise ([`standard_normals`]) drawn on a thread of its own.
struct NoiseAhead {
    seed: u64,
    pixels: usize,
    drawing: std::thread::JoinHandle<Vec<f64>>,
}

impl NoiseAhead {
    fn start(seed: u64, pixels: usize) -> Self {
        Self {
            seed,
            pixels,
            drawing: std::thread::spawn(move || {
                yield_to_foreground();
                standard_normals(seed, pixels)
            }),
        }
    }

    /// The draws, when they are those of `seed` for `pixels` (a frame of another size, or a
    /// thread that failed, gives `None`: they are drawn again).
    fn take(self, seed: u64, pixels: usize) -> Option<Vec<f64>> {
        (self.seed == seed && self.pixels == pixels)
            .then(|| self.drawing.join().ok())
            .flatten()
    }
}

/// Renderers of twins that are gone, kept warm (device, pipelines, lens remaps) for the next
/// twin in this process: a sweep's worker builds one twin per run. A twin holds its renderer
/// and puts it here when dropped; one held by nobody else is free.
static WARM_RENDERERS: Mutex<Vec<(Option<wgpu::Backends>, SharedRenderer)>> =
    Mutex::new(Vec::new());

/// A renderer as twins share it over their lives.
type SharedRenderer = Arc<Mutex<Renderer>>;

/// A free warm renderer with these backends and settings, its meshes cleared; `None`: make
/// one.
fn warm_renderer(
    backends: Option<wgpu::Backends>,
    settings: &RenderSettings,
) -> Option<SharedRenderer> {
    let mut pool = WARM_RENDERERS.lock().ok()?;
    let at = pool.iter().position(|(b, r)| {
        *b == backends
            && Arc::strong_count(r) == 1
            && r.lock().is_ok_and(|r| r.settings() == settings)
    })?;
    let (_, renderer) = pool.swap_remove(at);
    renderer.lock().ok()?.clear_meshes();
    Some(renderer)
}

impl Drop for SimCell {
    /// The renderer goes back to the pool, for the next twin (at most one per core is kept).
    fn drop(&mut self) {
        let Ok(mut pool) = WARM_RENDERERS.lock() else {
            return;
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if pool.len() < cores {
            pool.push((self.backends, Arc::clone(&self.renderer)));
        }
    }
}

/// Lowers the calling thread's priority (Linux threads have their own nice value): the noise
/// drawn ahead is background work, and it should not take a core from a controller's or a
/// renderer's thread that runs in time (it still runs on any idle core; the capture that needs
/// it waits for it). Elsewhere a no-op.
fn yield_to_foreground() {
    #[cfg(target_os = "linux")]
    // SAFETY: setpriority with PRIO_PROCESS and who = 0 changes the calling thread's nice value
    // only; it reads and writes no memory of ours.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, 10);
    }
}

/// A frame the renderer refused: worth a retry.
fn render_failed(error: RenderError) -> CellError {
    CellError::Retry {
        operation: "capture".into(),
        detail: error.to_string(),
    }
}

/// The renderer's meshes, uploaded once.
#[derive(Debug)]
struct Uploaded {
    /// Workpiece and table, in world coordinates.
    fixed: Vec<MeshId>,
    /// The arm's cylinders, each in its own frame (same order as [`arm_cylinders`]).
    links: Vec<(ArmFrame, MeshId)>,
    /// Torch and markers, in the flange frame.
    flange: Vec<MeshId>,
}

/// The tool of the scene as the robot module describes it: the tool point frame (z along the
/// tool axis, the flange's orientation) and the markers, in the flange frame.
pub fn tool_from_scene(scene: &Scene) -> Tool {
    scene.job.tool.tool()
}

/// The twin's true arm geometry for a scene: the nominal arm of its job with the scene's
/// seeded errors ([`ArmGeometry::perturbed`]).
pub fn true_geometry(scene: &Scene) -> ArmGeometry {
    scene.job.arm.geometry.perturbed(
        scene.robot.error_seed,
        scene.robot.link_error_mm,
        scene.robot.zero_offset_rad.to_degrees(),
    )
}

/// The default home pose: the torch pointing straight down, its tip
/// [`HOME_HEIGHT_ABOVE_PART_MM`] above the workpiece's highest point and [`HOME_SETBACK_MM`]
/// back from the part's centre towards the robot: the arm stays behind the part as the
/// cameras (on the far side) see it, the torch and markers in view, out of the laser's cone.
/// Solved with the job's nominal arm and its joint limits (the closed-form IK needs the nominal
/// structure), so the true arm lands within about a millimetre of it. Falls back to J5 at -90
/// degrees, all other joints at zero, when that pose is out of reach.
pub fn default_home_joints(scene: &Scene, world: &World) -> JointsRad {
    let fallback = [0.0, 0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0];
    let world_from_base = scene.robot.world_from_base;
    let Some(top_in_world) = world
        .bodies
        .iter()
        .find(|b| b.kind == BodyKind::Workpiece)
        .and_then(|b| b.mesh_in_world.bounding_box())
        .map(|(_, max)| max.z)
    else {
        return fallback;
    };
    let centre_in_world = Point3::from(scene.workpiece.world_from_workpiece.translation.vector);
    let centre_in_base = world_from_base.inverse_transform_point(&centre_in_world);
    let towards_robot = Vector3::new(-centre_in_base.x, -centre_in_base.y, 0.0)
        .try_normalize(1e-9)
        .unwrap_or(-Vector3::x());
    let mut tip_in_base = centre_in_base + towards_robot * HOME_SETBACK_MM;
    tip_in_base.z = world_from_base
        .inverse_transform_point(&Point3::new(
            0.0,
            0.0,
            top_in_world + HOME_HEIGHT_ABOVE_PART_MM,
        ))
        .z;
    // Tool axis (tcp z) down, tcp x pointing away from the robot.
    let z_axis = -Vector3::z();
    let x_axis = -towards_robot;
    let y_axis = z_axis.cross(&x_axis);
    let rotation =
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[
            x_axis, y_axis, z_axis,
        ]));
    let base_from_tcp = Isometry3::from_parts(Translation3::from(tip_in_base.coords), rotation);
    let arm = &scene.job.arm;
    arm.geometry
        .inverse_tcp_nearest(
            &base_from_tcp,
            &tool_from_scene(scene),
            &arm.limits,
            &fallback,
        )
        .unwrap_or(fallback)
}

/// The ground truth of the twin, for the evaluator, tests and recordings only.
#[derive(Debug, Clone, Copy)]
pub struct SimTruth<'a> {
    /// The world: the workpiece's true surface ([`World::workpiece_surface_point`]), bodies,
    /// laser, cameras.
    pub world: &'a World,
    /// The arm's true geometry (seeded errors included).
    pub true_geometry: &'a ArmGeometry,
    /// Where the robot's base frame sits in the world.
    pub world_from_base: Isometry3<f64>,
    /// The tool (tool point and markers in the flange frame).
    pub tool: &'a Tool,
    /// The arm's raw samples of the last execution (500 Hz, from the rapier multibody): time,
    /// joint readings, commanded joints, tool point and flange pose in `base`.
    pub tcp_samples: &'a [TcpSample],
    /// The same samples as true tool poses, with the process output's state and the trajectory
    /// segment each lies on.
    pub tool_samples: &'a [TrueToolSample],
    /// The cameras' true poses and lenses.
    pub cameras: &'a [PinholeCamera],
}

/// One sample of the true motion, as the rapier multibody moved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueToolSample {
    /// Simulated time, s (the controller's clock).
    pub time_s: f64,
    /// Joint readings (true encoders), rad.
    pub joints_rad: JointsRad,
    /// Commanded joints at that time, rad.
    pub commanded_rad: JointsRad,
    /// The tool's true pose (tool point and axis), from the multibody's link poses.
    pub base_from_tcp: Isometry3<f64>,
    /// Whether the process output was on at the controller.
    pub process_on: bool,
    /// The trajectory waypoint the arm was moving to: the first whose instruction had not
    /// completed by then (the waypoints' count after the last completed).
    pub segment: usize,
}

impl TrueToolSample {
    /// The true tool point, `base`, mm.
    pub fn tcp_in_base_mm(&self) -> Point3<f64> {
        Point3::from(self.base_from_tcp.translation.vector)
    }

    /// Samples of the arm, tagged with the process output's state from the controller's DOUT
    /// log (`writes`, oldest first) and with their trajectory segment from the completion
    /// times of the trajectory's waypoints (`completed_s`, in waypoint order; a sample at a
    /// completion time still belongs to the move that ended there).
    pub fn from_arm(
        samples: &[TcpSample],
        flange_from_tcp: &Isometry3<f64>,
        process_dout: u32,
        writes: &[OutputWrite],
        completed_s: &[f64],
    ) -> Vec<TrueToolSample> {
        let switches: Vec<&OutputWrite> =
            writes.iter().filter(|w| w.port == process_dout).collect();
        let mut next = 0;
        let mut on = false;
        samples
            .iter()
            .map(|sample| {
                // A write at time t acts from the first sample at or after it (both clocks
                // advance by the same ticks; a hair of tolerance for their sums).
                while next < switches.len() && switches[next].time_s <= sample.time_s + 1e-9 {
                    on = switches[next].on;
                    next += 1;
                }
                TrueToolSample {
                    time_s: sample.time_s,
                    joints_rad: sample.joints_rad,
                    commanded_rad: sample.commanded_rad,
                    base_from_tcp: sample.base_from_flange * flange_from_tcp,
                    process_on: on,
                    segment: completed_s
                        .iter()
                        .take_while(|&&t| t < sample.time_s - 1e-9)
                        .count(),
                }
            })
            .collect()
    }
}

impl SimTruth<'_> {
    /// The tool path the simulated arm executed along the path of `motion` in the last
    /// execution, from its true samples (see
    /// [`crate::sim::truth::evaluate::executed_path_from_samples`]).
    pub fn executed_path(
        &self,
        motion: &crate::maneuver::PlannedMotion,
    ) -> crate::sim::truth::evaluate::ExecutedPath {
        crate::sim::truth::evaluate::executed_path_from_samples(self.tool_samples, motion)
    }
}

/// The digital twin as a [`Cell`].
pub struct SimCell {
    scene: Scene,
    config: SimCellConfig,
    world: World,
    renderer: SharedRenderer,
    /// The adapter the renderer runs on.
    adapter: String,
    /// The backends the renderer was asked for (for the pool it returns to).
    backends: Option<wgpu::Backends>,
    uploaded: Uploaded,
    cylinders: Vec<LinkCylinder>,
    geometry: ArmGeometry,
    tool: Tool,
    arm: SharedSimArm,
    controller: LockstepController,
    link: RmiLink,
    frames_captured: Vec<u64>,
    /// Per camera: the next capture's noise, being drawn.
    noise_ahead: Vec<Option<NoiseAhead>>,
    /// Per camera, the exposure relative to the scene's ([`Cell::set_exposure_scale`]).
    exposure_scales: Vec<f64>,
    /// Per camera, the preview frames captured ([`Cell::capture_preview`]).
    previews_captured: Vec<u64>,
    last_samples: Vec<TcpSample>,
    last_tool_samples: Vec<TrueToolSample>,
    process_dout: u32,
}

impl std::fmt::Debug for SimCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimCell")
            .field("scene", &self.scene.file)
            .field("adapter", &self.adapter)
            .field("sim_time_s", &self.controller.sim_time_s())
            .finish_non_exhaustive()
    }
}

impl SimCell {
    /// The twin of a scene file, with default settings.
    pub fn load(scene_file: impl AsRef<Path>) -> Result<SimCell, SimCellError> {
        SimCell::new(Scene::load(scene_file)?, SimCellConfig::default())
    }

    /// The twin of a scene: world, renderer (meshes uploaded), true arm at its home pose, and
    /// its RMI controller listening on 127.0.0.1. The cell is not connected yet.
    pub fn new(scene: Scene, config: SimCellConfig) -> Result<SimCell, SimCellError> {
        let world = World::from_scene(&scene)?;
        let geometry = true_geometry(&scene);
        let tool = tool_from_scene(&scene);
        let home = config
            .home_joints_rad
            .or(scene.robot.home_joints_rad)
            .unwrap_or_else(|| default_home_joints(&scene, &world));
        let model = ArmModel::for_arm(&scene.job.arm, &geometry);
        let cylinders = arm_cylinders(&model, size_scale(&scene.job.arm.geometry));
        let arm = SimArm::new(SimArmConfig {
            model,
            world_from_base: scene.robot.world_from_base,
            initial_joints_rad: home,
            tcp_in_flange_mm: Point3::from(scene.job.tool.tcp_in_flange),
            // The physics step, the servo gains and the recording: the same for every arm
            // (the motors' gains set accelerations, whatever the links weigh).
            ..SimArmConfig::arc_mate_100ib()
        })?;
        let arm = SharedSimArm::new(arm);

        // The workshop's light, in units of the lamp's direct light, adds to the ambient.
        let mut settings = config.render.clone();
        settings.ambient =
            (settings.ambient + scene.lighting.workshop_ambient * settings.diffuse).min(1.0);
        let shared = match warm_renderer(config.backends, &settings) {
            Some(renderer) => renderer,
            None => Arc::new(Mutex::new(match config.backends {
                Some(backends) => Renderer::with_backends(backends, settings)?,
                None => Renderer::new(settings)?,
            })),
        };
        let mut renderer = shared.lock().unwrap_or_else(|p| p.into_inner());
        let mut fixed = Vec::new();
        for (kind, mesh) in world.render_meshes() {
            let mesh = if kind == BodyKind::Workpiece {
                mesh.with_specular(
                    scene.workpiece.specular as f32,
                    scene.workpiece.shininess as f32,
                )
            } else {
                mesh
            };
            fixed.push(renderer.upload_mesh(&mesh)?);
        }
        let mut links = Vec::new();
        for c in &cylinders {
            let mesh = cylinder_mesh(&c.start_mm, &c.end_mm, c.radius_mm, 24);
            links.push((
                c.frame,
                renderer.upload_mesh(&render_mesh(&mesh, BodyKind::Arm, 0.45))?,
            ));
        }
        let (torch, markers) = tool_meshes(&scene.job.tool, &Isometry3::identity());
        let mut flange = vec![renderer.upload_mesh(&render_mesh(&torch, BodyKind::Tool, 0.3))?];
        if !markers.triangles.is_empty() {
            flange.push(
                renderer.upload_mesh(
                    &render_mesh(&markers, BodyKind::Marker, 1.0)
                        .with_emissive(scene.lighting.marker_peak as f32),
                )?,
            );
        }
        let adapter = renderer.adapter().to_string();
        drop(renderer);

        let controller = LockstepController::new(
            ControllerConfig {
                model: scene.job.arm.geometry.clone(),
                reading_model: geometry.clone(),
                limits: scene.job.arm.limits.clone(),
                tool: tool.clone(),
                initial_joints: home,
                ..ControllerConfig::default()
            },
            Box::new(arm.clone()),
        );
        let process_dout = config.process_dout.unwrap_or(scene.laser.dout + 1);
        if process_dout == scene.laser.dout {
            return Err(SimCellError::ProcessOutput { dout: process_dout });
        }
        let mut link = RmiLink::with_connector(Box::new(controller.clone()), config.client);
        link.blend = config.blend;
        link.process_dout = Some(process_dout);
        let frames_captured = vec![0; scene.cameras.len()];
        Ok(SimCell {
            world,
            renderer: shared,
            adapter,
            backends: config.backends,
            uploaded: Uploaded {
                fixed,
                links,
                flange,
            },
            cylinders,
            geometry,
            tool,
            arm,
            controller,
            link,
            previews_captured: frames_captured.clone(),
            noise_ahead: (0..scene.cameras.len()).map(|_| None).collect(),
            exposure_scales: vec![1.0; scene.cameras.len()],
            frames_captured,
            last_samples: Vec::new(),
            last_tool_samples: Vec::new(),
            process_dout,
            config,
            scene,
        })
    }

    /// The scene the twin was built from.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The twin's settings.
    pub fn config(&self) -> &SimCellConfig {
        &self.config
    }

    /// The adapter the cameras render on.
    pub fn adapter(&self) -> String {
        self.adapter.clone()
    }

    /// The twin's controller (tests: open a session of its own while the cell is
    /// disconnected, read its clock).
    pub fn controller(&self) -> &LockstepController {
        &self.controller
    }

    /// The controller's simulated time, s: the robot time the cell has spent so far.
    pub fn sim_time_s(&self) -> f64 {
        self.controller.sim_time_s()
    }

    /// Ground truth (evaluator and tests only).
    pub fn truth(&self) -> SimTruth<'_> {
        SimTruth {
            world: &self.world,
            true_geometry: &self.geometry,
            world_from_base: self.scene.robot.world_from_base,
            tool: &self.tool,
            tcp_samples: &self.last_samples,
            tool_samples: &self.last_tool_samples,
            cameras: &self.world.cameras,
        }
    }

    /// Ground truth: the arm's joint readings now, straight from the multibody, rad.
    pub fn true_joints(&self) -> JointsRad {
        self.arm.lock().joints_rad()
    }

    /// Ground truth: `base_from_flange` now, from the multibody.
    pub fn true_base_from_flange(&self) -> Isometry3<f64> {
        self.arm.lock().base_from_flange()
    }

    /// Ground truth: the tool point now, in `base`, from the multibody, mm.
    pub fn true_tcp_in_base(&self) -> Point3<f64> {
        self.arm.lock().tcp_in_base_mm()
    }

    /// Ground truth: whether the laser's digital output is on at the controller.
    pub fn laser_on(&self) -> bool {
        !self.controller.is_down() && self.controller.dout(self.scene.laser.dout)
    }

    /// The laser spots a capture now would draw (empty with the laser off): the beams' hits
    /// with the arm at its true pose now.
    /// The arm's occluders are posed only with the laser on (they shadow nothing else).
    pub fn laser_spots_now(&mut self) -> Result<Vec<LaserSpot>, CellError> {
        if !self.laser_on() {
            return Ok(Vec::new());
        }
        let pose = self.arm_pose();
        self.pose_occluders(&pose)?;
        Ok(self.world.laser_spots(self.scene.laser.spot_peak))
    }

    /// The digital output the process flags switch.
    pub fn process_dout(&self) -> u32 {
        self.process_dout
    }

    /// Ground truth: whether the process output is on at the controller.
    pub fn process_on(&self) -> bool {
        !self.controller.is_down() && self.controller.dout(self.process_dout)
    }

    /// The controller's DOUT log: every output written since the twin was built, with
    /// simulated times (kept after the controller is dropped).
    pub fn output_writes(&self) -> Vec<OutputWrite> {
        self.controller.output_writes()
    }

    /// The controller's motion log: every instruction it admitted (an arm moves on nothing
    /// else), with simulated times (kept after the controller is dropped).
    pub fn admitted_instructions(&self) -> Vec<AdmittedInstruction> {
        self.controller.admitted_instructions()
    }

    /// Arms a one-shot fault on the twin's controller (tests): the named packet is refused
    /// with an ErrorID, or the connection dropped, after `skip` served normally.
    pub fn inject_fault(&self, fault: InjectedFault) {
        self.controller.inject_fault(fault);
    }

    /// Simulates a controller fault (tests): the twin's controller shuts down and closes the
    /// session (the arm brakes to rest); the cell's next RMI call fails with
    /// [`CellError::Lost`]. Frames and the controller's logs stay readable.
    pub fn drop_controller(&mut self) {
        self.controller.shut_down();
    }

    fn arm_pose(&self) -> ArmPose {
        let arm = self.arm.lock();
        ArmPose {
            base_from_links: arm.base_from_links(),
            base_from_flange: arm.base_from_flange(),
        }
    }

    /// Puts the arm's links, the torch and the markers into the world at `pose`.
    fn pose_occluders(&mut self, pose: &ArmPose) -> Result<(), CellError> {
        let world_from_base = self.scene.robot.world_from_base;
        let segments: Vec<LinkSegment> = self
            .cylinders
            .iter()
            .map(|c| {
                let world_from_frame = world_from_base * pose.base_from(c.frame);
                LinkSegment {
                    start_in_world: world_from_frame * c.start_mm,
                    end_in_world: world_from_frame * c.end_mm,
                    radius_mm: c.radius_mm,
                }
            })
            .collect();
        let world_from_flange = world_from_base * pose.base_from_flange;
        self.world
            .set_arm(&segments, Some(&world_from_flange))
            .map_err(|e| CellError::Lost {
                operation: "capture".into(),
                detail: format!("the arm's occluder meshes broke: {e}"),
            })
    }

    /// Renders camera `camera` now through its lens, before the sensor (linear light; tests,
    /// recordings).
    pub fn render_clean(&mut self, camera: usize) -> Result<crate::sim::render::Frame, CellError> {
        let (pinhole, draws, spots) = self.scene_now(camera)?;
        self.renderer_mut()
            .render(&pinhole, &draws, &spots)
            .map_err(render_failed)
    }

    /// [`Self::render_clean`]'s gray channel alone: what the sensor reads.
    /// The part and the table are drawn once per camera ([`Renderer::render_gray_over_fixed`]).
    fn render_clean_gray(&mut self, camera: usize) -> Result<GrayFrame, CellError> {
        let inputs = self.frame_inputs(camera)?;
        self.renderer_mut()
            .render_gray_over_fixed(&inputs.camera, &inputs.fixed, &inputs.moving, &inputs.spots)
            .map_err(render_failed)
    }

    /// What camera `camera` would draw now: its pinhole, the meshes at the arm's true pose and
    /// the laser's spots.
    fn scene_now(
        &mut self,
        camera: usize,
    ) -> Result<(PinholeCamera, Vec<Draw>, Vec<LaserSpot>), CellError> {
        let FrameInputs {
            camera,
            mut fixed,
            moving,
            spots,
        } = self.frame_inputs(camera)?;
        fixed.extend(moving);
        Ok((camera, fixed, spots))
    }

    /// What camera `camera` would draw now, split into what never moves (the part, the table)
    /// and what does (the arm and the tool at their true pose), and the laser's spots
    /// (benchmarks of the renderer's stages, [`Self::renderer_mut`]).
    pub fn frame_inputs(&mut self, camera: usize) -> Result<FrameInputs, CellError> {
        let Some(pinhole) = self.world.cameras.get(camera).cloned() else {
            return Err(CellError::InvalidRequest {
                operation: "capture".into(),
                detail: format!(
                    "camera {camera} does not exist: the twin has cameras 0..{}",
                    self.world.cameras.len()
                ),
            });
        };
        let pose = self.arm_pose();
        let spots = self.laser_spots_now()?;
        let world_from_base = self.scene.robot.world_from_base;
        let fixed = self
            .uploaded
            .fixed
            .iter()
            .map(|&id| Draw::at_rest(id))
            .collect();
        let mut moving = Vec::new();
        for &(frame, id) in &self.uploaded.links {
            moving.push(Draw {
                mesh: id,
                world_from_mesh: world_from_base * pose.base_from(frame),
            });
        }
        for &id in &self.uploaded.flange {
            moving.push(Draw {
                mesh: id,
                world_from_mesh: world_from_base * pose.base_from(ArmFrame::Flange),
            });
        }
        Ok(FrameInputs {
            camera: pinhole,
            fixed,
            moving,
            spots,
        })
    }

    /// The cameras' renderer, its meshes uploaded (benchmarks of its stages).
    pub fn renderer_mut(&mut self) -> std::sync::MutexGuard<'_, Renderer> {
        // A frame that panicked leaves nothing half done that the next one reads.
        self.renderer.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The noise seed of frame `index` of a camera with seed `camera_seed`.
    fn noise_seed(camera_seed: u64, index: u64) -> u64 {
        let mut seed = [0u8; 32];
        seed[..8].copy_from_slice(&camera_seed.to_le_bytes());
        seed[8..16].copy_from_slice(&index.to_le_bytes());
        ChaCha8Rng::from_seed(seed).next_u64()
    }

    /// Ground truth for a tracker outside the cell (`geoloop serve`, where motion runs through
    /// the controller's own session rather than [`Cell::execute`]): the arm's raw samples
    /// recorded since the last call (or the last execution), handed over.
    pub fn take_arm_samples(&mut self) -> Vec<TcpSample> {
        self.arm.lock().take_samples()
    }

    /// Camera `camera`'s view rendered and exposed with the sensor noise of frame `index`.
    /// The noise of a capture is drawn ahead, while the arm moves to the next pose: frame
    /// `index + 1`'s draws are started on a thread of their own as frame `index` is returned
    /// (they depend on the seed alone, so the frame is the same either way).
    fn exposed(&mut self, camera: usize, index: u64, ahead: bool) -> Result<Frame, CellError> {
        let frame = self.render_clean_gray(camera)?;
        let spec = &self.scene.cameras[camera];
        let mut sensor = spec.sensor_with_noise();
        sensor.exposure *= self.exposure_scales[camera];
        let pixels = frame.linear().len();
        let seed = Self::noise_seed(spec.seed, index);
        let draws = if sensor.draws_noise() {
            let drawn = self.noise_ahead[camera]
                .take()
                .and_then(|ahead| ahead.take(seed, pixels));
            if ahead {
                self.noise_ahead[camera] = Some(NoiseAhead::start(
                    Self::noise_seed(spec.seed, index + 1),
                    pixels,
                ));
            }
            drawn.unwrap_or_else(|| standard_normals(seed, pixels))
        } else {
            Vec::new()
        };
        sensor
            .expose_gray_drawn(&frame, &draws)
            .map_err(|e| CellError::InvalidRequest {
                operation: "capture".into(),
                detail: e.to_string(),
            })
    }

    /// The index the next frame of camera `camera` will have (it seeds that frame's sensor
    /// noise); `None` for a camera the twin does not have.
    pub fn next_frame_index(&self, camera: usize) -> Option<u64> {
        self.frames_captured.get(camera).copied()
    }
}

impl Cell for SimCell {
    fn connect(&mut self) -> Result<(), CellError> {
        if self.controller.is_down() {
            return Err(CellError::Lost {
                operation: "connect".into(),
                detail: "the twin's controller is down (dropped): build a new SimCell".into(),
            });
        }
        self.link.connect()
    }

    fn activate(&mut self) -> Result<(), CellError> {
        self.link.activate()
    }

    fn deactivate(&mut self) -> Result<(), CellError> {
        self.link.deactivate()
    }

    fn disconnect(&mut self) -> Result<(), CellError> {
        self.link.disconnect()
    }

    fn describe(&self) -> CellDescription {
        CellDescription {
            name: format!("twin: {}", self.scene.file.display()),
            camera_sizes_px: self
                .world
                .cameras
                .iter()
                .map(|c| (c.width_px, c.height_px))
                .collect(),
            laser_dout: self.scene.laser.dout,
        }
    }

    fn capture(&mut self, camera: usize) -> Result<Frame, CellError> {
        let index = self.frames_captured[camera];
        self.frames_captured[camera] += 1;
        self.exposed(camera, index, true)
    }

    fn set_exposure_scale(&mut self, camera: usize, scale: f64) -> Result<bool, CellError> {
        let Some(slot) = self.exposure_scales.get_mut(camera) else {
            return Err(CellError::InvalidRequest {
                operation: "set exposure".into(),
                detail: format!("camera {camera} does not exist"),
            });
        };
        *slot = scale;
        Ok(true)
    }

    fn capture_preview(&mut self, camera: usize) -> Result<Frame, CellError> {
        let index = self.previews_captured[camera];
        self.previews_captured[camera] += 1;
        // The top bit keeps the preview stream apart from the maneuver's frame indices.
        self.exposed(camera, index | 1 << 63, false)
    }

    fn read_joints(&mut self) -> Result<JointsRad, CellError> {
        self.link.read_joints()
    }

    fn write_output(&mut self, dout: u32, on: bool) -> Result<(), CellError> {
        self.link.write_output(dout, on)
    }

    fn execute(&mut self, trajectory: &JointTrajectory) -> Result<ExecutionReport, CellError> {
        check_joint_limits(trajectory, &self.scene.job.arm.limits)?;
        // Start a fresh recording of the true tool path.
        drop(self.arm.lock().take_samples());
        let admitted_before = self.admitted_instructions().len();
        let report = self.link.execute(trajectory);
        let samples = self.arm.lock().take_samples();
        // The trajectory's waypoints are its motion instructions, admitted in order.
        let completed_s: Vec<f64> = self
            .admitted_instructions()
            .iter()
            .skip(admitted_before)
            .filter(|i| i.name == "FRC_JointMotionJRep")
            .map_while(|i| i.completed_s)
            .collect();
        self.last_tool_samples = TrueToolSample::from_arm(
            &samples,
            &self.tool.flange_from_tcp,
            self.process_dout,
            &self.output_writes(),
            &completed_s,
        );
        self.last_samples = samples;
        report
    }

    fn stop(&mut self) -> Result<(), CellError> {
        self.link.stop()
    }

    fn robot_time_s(&self) -> Option<f64> {
        Some(self.controller.sim_time_s())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_home_puts_the_torch_tip_where_asked() {
        // The IK answer, checked by the robot module's forward kinematics of the same geometry:
        // the tip beside the sphere, the tool axis straight down.
        let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
        let world = World::from_scene(&scene).unwrap();
        let geometry = true_geometry(&scene);
        let home = default_home_joints(&scene, &world);
        let base_from_tcp = geometry.base_from_tcp(&home, &tool_from_scene(&scene));
        let tip_in_world =
            scene.robot.world_from_base * Point3::from(base_from_tcp.translation.vector);
        let axis_in_world = scene.robot.world_from_base * (base_from_tcp * Vector3::z());
        println!(
            "home {:?} deg, tip at {tip_in_world}",
            home.map(f64::to_degrees)
        );
        // Sphere of radius 120 centred at (850, 0, 520): top at 640.
        let expected = Point3::new(
            850.0 - HOME_SETBACK_MM,
            0.0,
            640.0 + HOME_HEIGHT_ABOVE_PART_MM,
        );
        // The true arm's seeded errors (0.5 mm links, 0.05 degree zeros) move it a little.
        assert!((tip_in_world - expected).norm() < 3.0, "{tip_in_world}");
        assert!((axis_in_world + Vector3::z()).norm() < 0.005);
    }
}
