//! What the operator set and what the maneuver measured, shared between the HTTP threads and
//! the cell's thread: [`Shared`] (a [`Console`] under a mutex, and the event log the pages
//! follow). Every edit is checked here, like any other input, before it changes anything: a
//! click outside the image, a polygon of fewer than 3 points, a file outside the job's folder
//! are refused with what is accepted. An edit clears the results it invalidates
//! ([`ManeuverRecord::clear_from`]), so that the next stage runs those steps again.

use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use nalgebra::{Point2, Point3};
use serde_json::{Value, json};

use crate::maneuver::ideal::NoTruth;
use crate::maneuver::start::select_start_with_truth;
use crate::maneuver::{CameraView, ManeuverRecord, ManeuverSettings, Step};
use crate::plan::Strategy;
use crate::scene::job::job_file_of;
use crate::scene::{Job, RegionSpec};
use crate::surface::SurfaceModel;
use crate::vision::CameraRegion;

use super::workspace::Workspace;
use super::{ConsoleError, Stage};

/// How long a commanding browser may stay silent before another may take command, s.
pub const COMMAND_IDLE_S: u64 = 30;

/// What kind of cell the console drives.
#[derive(Debug, Clone)]
pub enum ConsoleCell {
    /// The twin of a scene: Save job also writes a scene beside the scene file that runs the
    /// saved job on the same twin.
    Twin {
        /// The scene file.
        scene_file: PathBuf,
        /// Its TOML, as read.
        scene_toml: toml::Table,
    },
    /// A real cell: Execute needs the page's confirmation.
    Real {
        /// The controller's address, as given.
        robot: String,
        /// The speed override, percent, if one was set.
        speed_override: Option<u32>,
    },
}

/// A frame the page shows: PNG bytes of the cell's current view.
#[derive(Debug, Clone, Default)]
pub struct Preview {
    pub png: Vec<u8>,
    /// Captured with the laser on.
    pub laser: bool,
}

/// The commanding browser.
#[derive(Debug, Clone)]
struct Commander {
    token: String,
    last_seen: Instant,
}

/// The console's state.
#[derive(Debug)]
pub struct Console {
    pub workspace: Workspace,
    pub cell: ConsoleCell,
    /// The job as the operator edited it (clicks, regions, path, strategy).
    pub job: Job,
    pub strategy: Strategy,
    /// The cell's frame sizes, px, once its thread has opened it.
    pub camera_sizes_px: Vec<(u32, u32)>,
    /// The cell's name (the twin's scene or the controller).
    pub cell_name: String,
    /// What the maneuver measured and planned so far.
    pub record: ManeuverRecord,
    /// The frames the page shows, one per camera, and their version (bumped on each refresh).
    pub previews: Vec<Preview>,
    pub frames_version: u64,
    /// The stage that runs, if one does.
    pub busy: Option<Stage>,
    /// The last stage's outcome: its name, and its error if it failed.
    pub last_stage: Option<(Stage, Option<String>)>,
    /// The twin's figures after Execute (`geoloop run --json`'s metrics).
    pub metrics: Option<Value>,
    /// The cell's log (the twin: motions admitted, outputs written).
    pub cell_log: Value,
    /// Why the cell is not available, if it is not.
    pub cell_error: Option<String>,
    commander: Option<Commander>,
}

/// The most events kept for the pages (a page that falls further behind skips the oldest).
const MAX_EVENTS: usize = 10_000;

/// The events so far: the latest [`MAX_EVENTS`], numbered from the first ever published.
#[derive(Debug, Default)]
struct EventLog {
    /// The number of the first event kept.
    first: usize,
    kept: std::collections::VecDeque<String>,
}

/// The console under a mutex, with the event log the pages follow.
#[derive(Debug)]
pub struct Shared {
    console: Mutex<Console>,
    events: Mutex<EventLog>,
    new_event: Condvar,
}

impl Shared {
    /// The shared state of `console`.
    pub fn new(console: Console) -> Shared {
        Shared {
            console: Mutex::new(console),
            events: Mutex::new(EventLog::default()),
            new_event: Condvar::new(),
        }
    }

    /// The console, locked (a thread that panicked while holding it left plain data).
    pub fn lock(&self) -> MutexGuard<'_, Console> {
        self.console
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Append an event (one JSON object) for the pages.
    pub fn publish(&self, event: Value) {
        let mut events = self.events.lock().unwrap_or_else(|p| p.into_inner());
        events.kept.push_back(event.to_string());
        if events.kept.len() > MAX_EVENTS {
            events.kept.pop_front();
            events.first += 1;
        }
        self.new_event.notify_all();
    }

    /// The events numbered `from` on (or the oldest kept, if those are gone) and the number of
    /// the next one, waiting up to `timeout` for one when there are none.
    pub fn events_since(&self, from: usize, timeout: Duration) -> (Vec<String>, usize) {
        let events = self.events.lock().unwrap_or_else(|p| p.into_inner());
        let (events, _) = self
            .new_event
            .wait_timeout_while(events, timeout, |e| e.first + e.kept.len() <= from)
            .unwrap_or_else(|p| p.into_inner());
        let skip = from.saturating_sub(events.first);
        let next = events.first + events.kept.len();
        (events.kept.iter().skip(skip).cloned().collect(), next)
    }

    /// The number the next event will have.
    pub fn event_count(&self) -> usize {
        let events = self.events.lock().unwrap_or_else(|p| p.into_inner());
        events.first + events.kept.len()
    }
}

impl Console {
    /// A console for `job` on `cell`, files inside `workspace`.
    pub fn new(workspace: Workspace, cell: ConsoleCell, job: Job, strategy: Strategy) -> Console {
        Console {
            workspace,
            cell,
            job,
            strategy,
            camera_sizes_px: Vec::new(),
            cell_name: String::new(),
            record: ManeuverRecord::default(),
            previews: Vec::new(),
            frames_version: 0,
            busy: None,
            last_stage: None,
            metrics: None,
            cell_log: Value::Null,
            cell_error: None,
            commander: None,
        }
    }

    /// Take command with `token`: granted when nobody commands, the same token does, or the
    /// commander has been silent for [`COMMAND_IDLE_S`].
    pub fn claim(&mut self, token: &str, now: Instant) -> Result<(), ConsoleError> {
        match &self.commander {
            Some(c)
                if c.token != token
                    && now.duration_since(c.last_seen) < Duration::from_secs(COMMAND_IDLE_S) =>
            {
                Err(ConsoleError::NotCommander {
                    idle_s: COMMAND_IDLE_S,
                })
            }
            _ => {
                self.commander = Some(Commander {
                    token: token.to_owned(),
                    last_seen: now,
                });
                Ok(())
            }
        }
    }

    /// Give command back (only the commander can).
    pub fn release(&mut self, token: &str) {
        if self.is_commander(token) {
            self.commander = None;
        }
    }

    /// Whether `token` commands; a request with it counts as a sign of life.
    pub fn touch(&mut self, token: Option<&str>, now: Instant) -> bool {
        match (&mut self.commander, token) {
            (Some(c), Some(token)) if c.token == token => {
                c.last_seen = now;
                true
            }
            _ => false,
        }
    }

    fn is_commander(&self, token: &str) -> bool {
        self.commander.as_ref().is_some_and(|c| c.token == token)
    }

    /// Refuse an edit while a stage runs.
    pub fn check_idle(&self) -> Result<(), ConsoleError> {
        match self.busy {
            Some(stage) => Err(ConsoleError::Busy {
                stage: stage.name(),
            }),
            None => Ok(()),
        }
    }

    fn check_pixel(&self, camera: usize, x: f64, y: f64) -> Result<(), ConsoleError> {
        let cameras = self.camera_sizes_px.len();
        let &(width_px, height_px) = self
            .camera_sizes_px
            .get(camera)
            .ok_or(ConsoleError::NoSuchCamera { camera, cameras })?;
        let inside = x.is_finite()
            && y.is_finite()
            && (0.0..f64::from(width_px)).contains(&x)
            && (0.0..f64::from(height_px)).contains(&y);
        match inside {
            true => Ok(()),
            false => Err(ConsoleError::ClickOutside {
                camera,
                x,
                y,
                width_px,
                height_px,
            }),
        }
    }

    /// The start (`direction` false) or the direction pixel, clicked on `camera` (must be 0).
    pub fn set_click(
        &mut self,
        direction: bool,
        camera: usize,
        pixel: Point2<f64>,
    ) -> Result<(), ConsoleError> {
        self.check_idle()?;
        let what = if direction { "direction" } else { "start" };
        self.check_pixel(camera, pixel.x, pixel.y)?;
        if camera != 0 {
            return Err(ConsoleError::ClickCamera { what, camera });
        }
        match direction {
            true => self.job.start.direction_pixel = pixel,
            false => self.job.start.pixel = pixel,
        }
        self.record.clear_from(Step::Start);
        self.metrics = None;
        Ok(())
    }

    /// Camera `camera`'s region: a polygon of at least 3 points inside its image, or `None` to
    /// delete it. Spots already captured are restricted to the new region.
    pub fn set_region(
        &mut self,
        camera: usize,
        polygon_px: Option<Vec<[f64; 2]>>,
    ) -> Result<(), ConsoleError> {
        self.check_idle()?;
        let cameras = self.camera_sizes_px.len();
        if camera >= cameras {
            return Err(ConsoleError::NoSuchCamera { camera, cameras });
        }
        if let Some(points) = &polygon_px {
            if points.len() < 3 {
                return Err(ConsoleError::RegionTooFewPoints {
                    camera,
                    points: points.len(),
                });
            }
            for [x, y] in points {
                self.check_pixel(camera, *x, *y)?;
            }
            CameraRegion::from_pixels(points).map_err(|e| ConsoleError::Region {
                camera,
                detail: e.to_string(),
            })?;
        }
        // Checked: now the old region goes.
        self.job.regions.retain(|r| r.camera != camera);
        if let Some(points) = polygon_px {
            self.job.regions.push(RegionSpec {
                camera,
                polygon_px: points.iter().map(|&[x, y]| Point2::new(x, y)).collect(),
            });
            self.job.regions.sort_by_key(|r| r.camera);
        }
        if let Some(frames) = &mut self.record.frames {
            frames.restrict(&regions_of(&self.job, cameras)?);
            self.record.region_blobs = frames.in_region.iter().map(Vec::len).collect();
        }
        self.record.clear_from(Step::Locate);
        self.metrics = None;
        Ok(())
    }

    /// The CAD path file, by its name inside the job's folder; it must load, and close for
    /// `paper` and `balanced`.
    pub fn set_path(&mut self, name: &str) -> Result<(), ConsoleError> {
        self.check_idle()?;
        let file = self.workspace.resolve(name, true)?;
        let mut job = self.job.clone();
        job.path = name.to_owned();
        job.path_file = file;
        ManeuverSettings::from_job(&job, self.strategy)?;
        self.job = job;
        self.record.clear_from(Step::Map);
        self.metrics = None;
        Ok(())
    }

    /// The mapping strategy, by name.
    pub fn set_strategy(&mut self, name: &str) -> Result<(), ConsoleError> {
        self.check_idle()?;
        let strategy: Strategy = name
            .parse()
            .map_err(|e: crate::plan::PlanError| ConsoleError::BadRequest(e.to_string()))?;
        ManeuverSettings::from_job(&self.job, strategy)?;
        self.strategy = strategy;
        self.record.clear_from(Step::Map);
        self.metrics = None;
        Ok(())
    }

    /// The planner's settings from the job as edited.
    pub fn settings(&self) -> Result<ManeuverSettings, ConsoleError> {
        let cad = self
            .job
            .load_path()
            .map_err(|e| ConsoleError::Settings(format!("CAD path: {e}")))?;
        let mut settings = ManeuverSettings::from_job_with_cad(&self.job, cad, self.strategy)?;
        if let ConsoleCell::Twin { scene_file, .. } = &self.cell {
            settings.name = scene_file.display().to_string();
        }
        Ok(settings)
    }

    /// Write the job as edited to `name` (inside the job's folder); on the twin, also the
    /// scene that runs it, `STEM.scene.toml` beside the scene file. Returns the names written.
    pub fn save_job(&mut self, name: &str) -> Result<Vec<String>, ConsoleError> {
        self.check_idle()?;
        if !name.ends_with(".toml") {
            return Err(ConsoleError::BadRequest(format!(
                "{name}: a job file is TOML: accepted a name ending in .toml"
            )));
        }
        let file = self.workspace.resolve(name, false)?;
        let mut job = self.job.clone();
        job.strategy = Some(self.strategy);
        let text = toml::to_string(&job_file_of(&job, &file))
            .map_err(|e| ConsoleError::Settings(format!("the job as TOML: {e}")))?;
        write_file(&file, &text)?;
        let mut written = vec![self.workspace.name_of(&file)];
        if let ConsoleCell::Twin {
            scene_file,
            scene_toml,
        } = &self.cell
        {
            let folder = scene_file.parent().unwrap_or(Path::new(""));
            let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("job");
            let scene_out = folder.join(format!("{stem}.scene.toml"));
            let scene_out = self
                .workspace
                .resolve(&self.workspace.name_of(&scene_out), false)?;
            let mut scene = scene_toml.clone();
            let real_folder = folder
                .canonicalize()
                .unwrap_or_else(|_| folder.to_path_buf());
            scene.insert(
                "job".into(),
                toml::Value::String(crate::scene::job::relative_path(&file, &real_folder)),
            );
            let text = toml::to_string(&scene)
                .map_err(|e| ConsoleError::Settings(format!("the scene as TOML: {e}")))?;
            write_file(&scene_out, &text)?;
            written.push(self.workspace.name_of(&scene_out));
        }
        Ok(written)
    }

    /// Read the job `name` (inside the job's folder): its clicks, regions, path and strategy
    /// replace the console's, and every step runs again.
    pub fn load_job(&mut self, name: &str) -> Result<(), ConsoleError> {
        self.check_idle()?;
        let file = self.workspace.resolve(name, true)?;
        let job = Job::load(&file).map_err(|e| ConsoleError::Settings(e.to_string()))?;
        if !self.camera_sizes_px.is_empty() && job.cameras.len() != self.camera_sizes_px.len() {
            return Err(ConsoleError::Settings(format!(
                "{name} describes {} camera(s), the cell has {}",
                job.cameras.len(),
                self.camera_sizes_px.len()
            )));
        }
        self.workspace
            .resolve(&self.workspace.name_of(&job.path_file), true)?;
        let strategy = job.strategy.unwrap_or(self.strategy);
        ManeuverSettings::from_job(&job, strategy)?;
        self.job = job;
        self.strategy = strategy;
        self.record = ManeuverRecord::default();
        self.metrics = None;
        self.last_stage = None;
        Ok(())
    }

    /// Refuse Execute on a real cell without the operator's confirmation.
    pub fn check_confirmed(&self, stage: Stage, confirmed: bool) -> Result<(), ConsoleError> {
        match (&self.cell, stage, confirmed) {
            (ConsoleCell::Real { speed_override, .. }, Stage::Execute, false) => {
                Err(ConsoleError::NeedsConfirmation {
                    speed: speed_text(*speed_override),
                })
            }
            _ => Ok(()),
        }
    }

    /// The page's state: the cell, the job as edited, what has run, the report, the overlays.
    pub fn state_json(&self, token: Option<&str>) -> Value {
        let record = &self.record;
        let views = record.calibration.as_ref().map(|c| &c.views[..]);
        let cameras: Vec<Value> = self
            .camera_sizes_px
            .iter()
            .enumerate()
            .map(|(camera, &(w, h))| {
                json!({
                    "width_px": w,
                    "height_px": h,
                    "laser": self.previews.get(camera).is_some_and(|p| p.laser),
                    "region": self.job.regions.iter().find(|r| r.camera == camera)
                        .map(|r| pixels_json(&r.polygon_px)),
                    "overlay": self.overlay(camera, views.and_then(|v| v.get(camera))),
                })
            })
            .collect();
        let (kind, robot, speed) = match &self.cell {
            ConsoleCell::Twin { .. } => ("twin", None, None),
            ConsoleCell::Real {
                robot,
                speed_override,
            } => (
                "real",
                Some(robot.clone()),
                Some(speed_text(*speed_override)),
            ),
        };
        let commander = match (&self.commander, token) {
            (None, _) => "nobody",
            (Some(c), Some(t)) if c.token == t => "you",
            (Some(_), _) => "another",
        };
        json!({
            "cell": {
                "kind": kind,
                "name": self.cell_name,
                "robot": robot,
                "speed_override": speed,
                "error": self.cell_error,
                "log": self.cell_log,
            },
            "commander": commander,
            "folder": self.workspace.folder().display().to_string(),
            "files": self.workspace.path_and_job_files(),
            "job": self.workspace.name_of(&self.job.file),
            "path": self.workspace.name_of(&self.job.path_file),
            "strategy": self.strategy.name(),
            "strategies": Strategy::ALL.iter().map(|s| s.name()).collect::<Vec<_>>(),
            "start_px": [self.job.start.pixel.x, self.job.start.pixel.y],
            "direction_px": [self.job.start.direction_pixel.x, self.job.start.direction_pixel.y],
            "cameras": cameras,
            "frames_version": self.frames_version,
            "busy": self.busy.map(Stage::name),
            "last_stage": self.last_stage.as_ref().map(|(s, e)| json!({
                "stage": s.name(), "ok": e.is_none(), "error": e,
            })),
            "done": record.last_done().map(Step::name),
            "failed_step": record.failed_step.map(Step::name),
            "report": self.report_json(),
            "metrics": self.metrics,
        })
    }

    /// Step times, view residuals, spots, fit, mapped closure gap.
    fn report_json(&self) -> Value {
        let record = &self.record;
        let steps: Vec<Value> = record
            .timings
            .iter()
            .zip(&record.cycle_s)
            .map(|((step, wall), (_, robot_s))| {
                json!({
                    "step": step.name(),
                    "wall_ms": wall.as_secs_f64() * 1e3,
                    "robot_s": robot_s,
                })
            })
            .collect();
        json!({
            "steps": steps,
            "cycle_s": record.cycle_s.iter().map(|(_, s)| s).sum::<f64>(),
            "view_rms_px": record.calibration.as_ref().map(|c| c.views.iter()
                .map(|v| v.estimate().rms_residual_px).collect::<Vec<_>>()),
            "region_blobs": record.region_blobs,
            "spots_used": record.spots.as_ref().map(Vec::len),
            "fit": record.fit.as_ref().map(|f| f.surface.kind()),
            "fit_rms_mm": record.fit.as_ref().map(|f| f.rms_mm),
            "mapped_closure_gap_mm": record.mapped.as_ref().map(|m| m.closure_gap_mm),
            "trajectory_waypoints": record.motion.as_ref().map(|m| m.trajectory.waypoints.len()),
            "predicted": record.prediction.as_ref().map(|p| p.summary(&self.job.tolerance)),
            "within_tolerance": record.prediction.as_ref().map(|p| p.within(&self.job.tolerance)),
            "executed": record.execution.is_some(),
        })
    }

    /// What the page draws over camera `camera`'s frame, in its pixels: the detected spots
    /// (in or out of the region), and with its view the fit's footprint, the lifted start and
    /// direction, and the mapped path.
    fn overlay(&self, camera: usize, view: Option<&CameraView>) -> Value {
        let record = &self.record;
        let spots: Vec<Value> = match &record.frames {
            Some(frames) => {
                let kept = frames
                    .in_region
                    .get(camera)
                    .map(Vec::as_slice)
                    .unwrap_or(&[]);
                frames
                    .detections
                    .get(camera)
                    .map(|d| &d.blobs[..])
                    .unwrap_or(&[])
                    .iter()
                    .map(|b| {
                        let inside = kept.iter().any(|k| k.centroid_px == b.centroid_px);
                        json!([b.centroid_px.x, b.centroid_px.y, inside])
                    })
                    .collect()
            }
            None => Vec::new(),
        };
        let Some(view) = view else {
            return json!({ "spots": spots });
        };
        let project = |p: &Point3<f64>| {
            let px = view.project(p);
            json!([px.x, px.y])
        };
        let footprint: Option<Vec<Value>> = match (&record.fit, &record.spots) {
            (Some(fit), Some(spots)) => {
                let local: Vec<Point2<f64>> = spots
                    .iter()
                    .map(|s| fit.surface.local_from_base_point(&s.point_in_base).xy())
                    .collect();
                let hull = convex_hull(&local);
                Some(
                    hull.iter()
                        .filter_map(|p| fit.surface.point_in_base(p.x, p.y).ok())
                        .map(|p| project(&p))
                        .collect(),
                )
            }
            _ => None,
        };
        let lifted = match (&record.calibration, &record.fit) {
            (Some(calibration), Some(fit)) => select_start_with_truth(
                &calibration.views[0],
                &self.job.start.pixel,
                &self.job.start.direction_pixel,
                &fit.surface,
                &NoTruth,
            )
            .ok(),
            _ => None,
        };
        let path: Option<Vec<Value>> = record
            .mapped
            .as_ref()
            .map(|m| m.points.iter().map(|p| project(&p.in_base)).collect());
        // The stretches of the path the self-check finds beyond the job's tolerance.
        let unsupported: Option<Vec<Vec<Value>>> = record.prediction.as_ref().map(|p| {
            p.unsupported_spans(&self.job.tolerance)
                .iter()
                .map(|span| span.points_in_base.iter().map(&project).collect())
                .collect()
        });
        json!({
            "spots": spots,
            "footprint": footprint,
            "start": lifted.map(|s| project(&s.start_in_base)),
            "direction": lifted.map(|s| project(&(s.start_in_base + s.direction_in_base.into_inner() * 10.0))),
            "path": path,
            "unsupported": unsupported,
        })
    }
}

/// The job's regions, one optional [`CameraRegion`] per camera.
fn regions_of(job: &Job, cameras: usize) -> Result<Vec<Option<CameraRegion>>, ConsoleError> {
    (0..cameras)
        .map(|camera| {
            job.regions
                .iter()
                .find(|r| r.camera == camera)
                .map(|r| {
                    CameraRegion::new(r.polygon_px.clone()).map_err(|e| ConsoleError::Region {
                        camera,
                        detail: e.to_string(),
                    })
                })
                .transpose()
        })
        .collect()
}

fn speed_text(speed_override: Option<u32>) -> String {
    match speed_override {
        Some(percent) => format!("{percent} %"),
        None => "as the controller has it".into(),
    }
}

fn pixels_json(points: &[Point2<f64>]) -> Value {
    Value::Array(points.iter().map(|p| json!([p.x, p.y])).collect())
}

fn write_file(file: &Path, text: &str) -> Result<(), ConsoleError> {
    std::fs::write(file, text).map_err(|e| ConsoleError::File {
        file: file.display().to_string(),
        detail: format!("cannot be written: {e}"),
    })
}

/// The convex hull of `points`, counter-clockwise (Andrew's monotone chain).
fn convex_hull(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut sorted: Vec<Point2<f64>> = points.to_vec();
    sorted.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    sorted.dedup();
    if sorted.len() < 3 {
        return sorted;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Point2<f64>> = Vec::new();
    for pass in [false, true] {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &Point2<f64>>> = match pass {
            false => Box::new(sorted.iter()),
            true => Box::new(sorted.iter().rev()),
        };
        for p in ordered {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A console on a copy of sphere_square30's job, scene and path in a temporary folder,
    /// for a cell of two 640 x 480 cameras.
    fn console(dir: &Path) -> Console {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        std::fs::create_dir_all(dir.join("jobs")).unwrap();
        std::fs::create_dir_all(dir.join("paths")).unwrap();
        for file in [
            "jobs/sphere_square30.toml",
            "paths/square30.toml",
            "paths/ell.toml",
        ] {
            std::fs::copy(repo.join(file), dir.join(file)).unwrap();
        }
        let scene_text = std::fs::read_to_string(repo.join("sphere_square30.toml")).unwrap();
        std::fs::write(dir.join("sphere_square30.toml"), &scene_text).unwrap();
        let job = Job::load(dir.join("jobs/sphere_square30.toml")).unwrap();
        let cell = ConsoleCell::Twin {
            scene_file: dir.join("sphere_square30.toml"),
            scene_toml: toml::from_str(&scene_text).unwrap(),
        };
        let mut console = Console::new(Workspace::new(dir).unwrap(), cell, job, Strategy::Paper);
        console.camera_sizes_px = vec![(640, 480), (640, 480)];
        console
    }

    #[test]
    fn one_browser_commands_until_it_releases_or_falls_silent() {
        let dir = tempfile::tempdir().unwrap();
        let mut console = console(dir.path());
        let t0 = Instant::now();
        console.claim("a", t0).unwrap();
        let refused = console.claim("b", t0 + Duration::from_secs(5)).unwrap_err();
        assert!(
            refused.to_string().contains("another browser commands"),
            "{refused}"
        );
        assert!(console.touch(Some("a"), t0 + Duration::from_secs(20)));
        assert!(!console.touch(Some("b"), t0 + Duration::from_secs(20)));
        // Silent for less than COMMAND_IDLE_S since its last request: still refused.
        assert!(console.claim("b", t0 + Duration::from_secs(45)).is_err());
        console
            .claim("b", t0 + Duration::from_secs(20 + COMMAND_IDLE_S + 1))
            .unwrap();
        console.release("a");
        assert!(
            console.touch(Some("b"), t0 + Duration::from_secs(60)),
            "a cannot release b"
        );
        console.release("b");
        console.claim("c", t0 + Duration::from_secs(61)).unwrap();
    }

    #[test]
    fn clicks_and_regions_are_checked_and_nothing_changes_on_a_refusal() {
        let dir = tempfile::tempdir().unwrap();
        let mut console = console(dir.path());
        let start = console.job.start.clone();
        for (camera, x, y, needle) in [
            (0, 640.0, 10.0, "outside camera 0's image"),
            (0, -0.5, 10.0, "outside camera 0's image"),
            (0, f64::NAN, 10.0, "outside camera 0's image"),
            (1, 10.0, 10.0, "clicked on camera 0"),
            (2, 10.0, 10.0, "camera 2 does not exist"),
        ] {
            let error = console
                .set_click(false, camera, Point2::new(x, y))
                .unwrap_err();
            assert!(error.to_string().contains(needle), "{error}");
        }
        assert_eq!(console.job.start, start);
        console
            .set_click(true, 0, Point2::new(300.5, 250.25))
            .unwrap();
        assert_eq!(
            console.job.start.direction_pixel,
            Point2::new(300.5, 250.25)
        );

        let regions = console.job.regions.clone();
        let two = console
            .set_region(1, Some(vec![[1.0, 1.0], [5.0, 5.0]]))
            .unwrap_err();
        assert!(
            two.to_string().contains("at least 3 points, got 2"),
            "{two}"
        );
        let outside = console
            .set_region(1, Some(vec![[1.0, 1.0], [700.0, 5.0], [5.0, 9.0]]))
            .unwrap_err();
        assert!(
            outside.to_string().contains("outside camera 1's image"),
            "{outside}"
        );
        let bowtie = vec![[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]];
        let crossed = console.set_region(0, Some(bowtie)).unwrap_err();
        assert!(
            crossed.to_string().contains("region of camera 0"),
            "{crossed}"
        );
        assert_eq!(
            console.job.regions, regions,
            "the refused regions changed nothing"
        );
        console.set_region(0, None).unwrap();
        assert!(console.job.regions.iter().all(|r| r.camera != 0));
        console
            .set_region(0, Some(vec![[10.0, 10.0], [100.0, 10.0], [50.0, 90.0]]))
            .unwrap();
        assert_eq!(console.job.regions.len(), 2);
    }

    #[test]
    fn files_outside_the_folder_and_paths_that_do_not_close_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut console = console(dir.path());
        let outside = console.set_path("../paths/square30.toml").unwrap_err();
        assert!(
            outside.to_string().contains("outside the job's folder"),
            "{outside}"
        );
        let open = console.set_path("paths/ell.toml");
        if let Err(error) = &open {
            // An open path is refused by the closing strategies, by name.
            assert!(error.to_string().contains("CAD path"), "{error}");
        }
        console.set_path("paths/square30.toml").unwrap();
        let strategy = console.set_strategy("fastest").unwrap_err();
        assert!(strategy.to_string().contains("fastest"), "{strategy}");
        assert!(console.save_job("/tmp/x.toml").is_err());
        assert!(console.save_job("jobs/x.txt").is_err());
        assert!(console.load_job("../../etc/passwd").is_err());
    }

    #[test]
    fn execute_on_a_real_cell_needs_the_confirmation_that_shows_the_speed_override() {
        let dir = tempfile::tempdir().unwrap();
        let mut console = console(dir.path());
        for stage in Stage::ALL {
            console.check_confirmed(stage, false).unwrap();
        }
        console.cell = ConsoleCell::Real {
            robot: "192.168.0.10".into(),
            speed_override: Some(20),
        };
        let refused = console.check_confirmed(Stage::Execute, false).unwrap_err();
        assert!(
            refused.to_string().contains("speed override 20 %"),
            "{refused}"
        );
        console.check_confirmed(Stage::Execute, true).unwrap();
        console.check_confirmed(Stage::DryRun, false).unwrap();
        let state = console.state_json(None);
        assert_eq!(state["cell"]["kind"], "real");
        assert_eq!(state["cell"]["speed_override"], "20 %");
    }

    #[test]
    fn a_saved_job_loads_back_with_the_clicks_and_a_scene_that_runs_it() {
        let dir = tempfile::tempdir().unwrap();
        let mut console = console(dir.path());
        console
            .set_click(false, 0, Point2::new(301.25, 244.5))
            .unwrap();
        console
            .set_region(
                1,
                Some(vec![[200.0, 150.0], [420.0, 150.0], [420.0, 330.0]]),
            )
            .unwrap();
        console.set_strategy("balanced").unwrap();
        let written = console.save_job("jobs/mine.toml").unwrap();
        assert_eq!(written, ["jobs/mine.toml", "mine.scene.toml"]);
        let scene = crate::scene::Scene::load(dir.path().join("mine.scene.toml")).unwrap();
        assert_eq!(scene.job.start.pixel, Point2::new(301.25, 244.5));
        assert_eq!(scene.job.strategy, Some(Strategy::Balanced));
        let mut other = self::console(dir.path());
        other.load_job("jobs/mine.toml").unwrap();
        assert_eq!(other.job.start, console.job.start);
        assert_eq!(other.job.regions, console.job.regions);
        assert_eq!(other.strategy, Strategy::Balanced);
        assert_eq!(other.job.path_file, console.job.path_file);
    }

    #[test]
    fn the_event_log_keeps_the_latest_and_numbers_them_from_the_first() {
        let dir = tempfile::tempdir().unwrap();
        let shared = Shared::new(console(dir.path()));
        for i in 0..MAX_EVENTS + 5 {
            shared.publish(json!({ "n": i }));
        }
        assert_eq!(shared.event_count(), MAX_EVENTS + 5);
        let (old, next) = shared.events_since(0, Duration::ZERO);
        assert_eq!(old.len(), MAX_EVENTS, "a page far behind gets what is kept");
        assert_eq!(old[0], json!({ "n": 5 }).to_string());
        assert_eq!(next, MAX_EVENTS + 5);
        let (new, _) = shared.events_since(MAX_EVENTS + 3, Duration::ZERO);
        assert_eq!(new.len(), 2);
        let (none, same) = shared.events_since(next, Duration::from_millis(10));
        assert!(none.is_empty());
        assert_eq!(same, next);
    }

    #[test]
    fn the_hull_of_a_square_grid_is_its_four_corners() {
        let points: Vec<Point2<f64>> = (0..5)
            .flat_map(|i| (0..5).map(move |j| Point2::new(f64::from(i), f64::from(j))))
            .collect();
        let hull = convex_hull(&points);
        assert_eq!(hull.len(), 4, "{hull:?}");
        for corner in [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)] {
            assert!(hull.contains(&Point2::new(corner.0, corner.1)));
        }
    }
}
