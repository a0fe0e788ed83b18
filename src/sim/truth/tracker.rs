//! The twin as an external laser tracker would judge a run: from the arm's true motion and the
//! torch alone, nothing the planner reported (`geoloop serve --report`, DESIGN section 9).
//!
//! - The trace: the tool's true poses while the torch (the process output) was on, from the
//!   instant it was switched on to the instant it was switched off, both included (the arm is
//!   at rest, FINE, at each switch): [`TorchTracker`], fed with the rapier arm's samples and
//!   the controller's DOUT log as the session runs.
//! - The sides: the CAD path has n sides with known lengths and turns; its n - 1 inner corners
//!   are found on the trace where its direction changes most (chords of [`CORNER_BASE_MM`]
//!   either side), each searched within [`CORNER_WINDOW`] of the shortest side around where
//!   the side lengths put it along the trace (scaled to the trace's length). A corner the CAD
//!   path does not turn at (under [`STRAIGHT_CORNER_DEG`]) is placed by length alone
//!   ([`split_sides`]).
//! - The figures: [`super::evaluate::evaluate`] on that executed path, with the inputs the
//!   twin's truth gives (exact surface or true mesh, the start pixel's true ray):
//!   [`evaluate_trace`].

use nalgebra::{Isometry3, Point2, Point3};
use serde_json::{Value, json};

use crate::cad::{CadError, CadPath};
use crate::plan::{PlanSettings, Strategy};
use crate::scene::{Scene, WorkpieceShape};
use crate::sim::arm::TcpSample;
use crate::sim::controller::OutputWrite;
use crate::sim::render::PinholeCamera;
use crate::sim::world::World;

use super::evaluate::{
    Evaluation, EvaluationError, EvaluationInputs, ExactSurface, ExecutedPath, evaluate,
};
use super::exact_surface::exact_surface_in_base;
use super::mesh_geodesic::MeshSurface;
use super::mesh_walker::MeshWalker;

/// Chord length either side of a trace sample over which its direction change is measured, mm.
pub const CORNER_BASE_MM: f64 = 2.0;

/// Half-width of the search window around a corner's expected place, as a fraction of the
/// shortest side (adjacent windows stay a fifth of it apart).
pub const CORNER_WINDOW: f64 = 0.4;

/// A CAD corner turning less than this is placed by the side lengths alone, degrees.
pub const STRAIGHT_CORNER_DEG: f64 = 3.0;

/// Slack when comparing the arm's and the controller's clocks, s.
const CLOCK_SLACK_S: f64 = 1e-9;

/// Why a trace could not be judged.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    /// The torch was never on while the session ran: the client traced nothing (or traced
    /// with another output; the twin's process output is `laser dout + 1` unless configured).
    #[error("no torch-on samples: the process output DOUT[{dout}] was never on during the session")]
    NoTrace { dout: u32 },
    /// The scene's CAD path file cannot be read: fix the file.
    #[error(transparent)]
    Cad(#[from] CadError),
    /// The evaluation failed (too few samples on a side, no exact surface, ...).
    #[error(transparent)]
    Evaluation(#[from] EvaluationError),
}

/// Collects the trace: the true tool poses while the torch is on.
#[derive(Debug, Clone)]
pub struct TorchTracker {
    process_dout: u32,
    flange_from_tcp: Isometry3<f64>,
    trace: Vec<Isometry3<f64>>,
    /// The latest sample seen with the torch off: the trace's first, should the torch be
    /// switched on at its instant (the arm at rest there).
    before_on: Option<TcpSample>,
}

impl TorchTracker {
    /// A tracker of the torch on `process_dout`, the tool point at `flange_from_tcp`.
    pub fn new(process_dout: u32, flange_from_tcp: Isometry3<f64>) -> Self {
        Self {
            process_dout,
            flange_from_tcp,
            trace: Vec::new(),
            before_on: None,
        }
    }

    /// The digital output it watches.
    pub fn process_dout(&self) -> u32 {
        self.process_dout
    }

    /// Takes in the arm's samples since the last call (oldest first), with the controller's
    /// DOUT log up to now.
    pub fn absorb(&mut self, samples: &[TcpSample], writes: &[OutputWrite]) {
        let intervals = torch_intervals(writes, self.process_dout);
        let on_at = |time_s: f64| {
            intervals.iter().any(|&(on_s, off_s)| {
                on_s - CLOCK_SLACK_S <= time_s && time_s <= off_s + CLOCK_SLACK_S
            })
        };
        if let Some(sample) = self.before_on.take() {
            if on_at(sample.time_s) {
                self.trace
                    .push(sample.base_from_flange * self.flange_from_tcp);
            } else {
                self.before_on = Some(sample);
            }
        }
        for sample in samples {
            if on_at(sample.time_s) {
                self.trace
                    .push(sample.base_from_flange * self.flange_from_tcp);
            } else {
                self.before_on = Some(*sample);
            }
        }
    }

    /// The true tool poses of the trace so far, `base`, oldest first.
    pub fn trace(&self) -> &[Isometry3<f64>] {
        &self.trace
    }

    /// Forgets the trace (a new session).
    pub fn clear(&mut self) {
        self.trace.clear();
        self.before_on = None;
    }
}

/// The intervals [on, off] (s) during which output `dout` was on, from the DOUT log (oldest
/// first); `off` is infinite while it is still on.
pub fn torch_intervals(writes: &[OutputWrite], dout: u32) -> Vec<(f64, f64)> {
    let mut intervals = Vec::new();
    let mut on_since: Option<f64> = None;
    for write in writes.iter().filter(|w| w.port == dout) {
        match (write.on, on_since) {
            (true, None) => on_since = Some(write.time_s),
            (false, Some(on_s)) => {
                intervals.push((on_s, write.time_s));
                on_since = None;
            }
            _ => {}
        }
    }
    if let Some(on_s) = on_since {
        intervals.push((on_s, f64::INFINITY));
    }
    intervals
}

/// The side (0-based) of each trace point: the points up to the first inner corner (included)
/// are side 0, then up to the second side 1, and so on (see the module doc).
pub fn split_sides(points: &[Point3<f64>], cad: &CadPath) -> Vec<usize> {
    let count = points.len();
    let n = cad.len();
    if n <= 1 || count < 3 {
        return vec![0; count];
    }
    let mut along_mm = vec![0.0; count];
    for j in 1..count {
        along_mm[j] = along_mm[j - 1] + (points[j] - points[j - 1]).norm();
    }
    let scale = along_mm[count - 1] / cad.total_length_mm().max(f64::MIN_POSITIVE);
    let shortest_mm = cad
        .segments
        .iter()
        .map(|s| s.length_mm)
        .fold(f64::INFINITY, f64::min)
        * scale;
    let half_window_mm = CORNER_WINDOW * shortest_mm;
    let turns = cad.corner_turns_rad();
    let mut corners: Vec<usize> = Vec::with_capacity(n - 1);
    let mut expected_mm = 0.0;
    for i in 1..n {
        expected_mm += cad.segments[i - 1].length_mm * scale;
        let low = along_mm.partition_point(|&s| s < expected_mm - half_window_mm);
        let high = along_mm.partition_point(|&s| s <= expected_mm + half_window_mm);
        let previous = corners.last().map_or(0, |&c| c + 1);
        let (low, high) = (
            low.max(previous).min(count - 1),
            high.min(count).max(low + 1),
        );
        let nearest = (low..high)
            .min_by(|&a, &b| {
                (along_mm[a] - expected_mm)
                    .abs()
                    .total_cmp(&(along_mm[b] - expected_mm).abs())
            })
            .unwrap_or(low);
        let straight = turns
            .get(i - 1)
            .is_none_or(|t| t.abs() < STRAIGHT_CORNER_DEG.to_radians());
        let corner = if straight {
            nearest
        } else {
            (low..high)
                .max_by(|&a, &b| {
                    direction_change_rad(points, &along_mm, a)
                        .total_cmp(&direction_change_rad(points, &along_mm, b))
                })
                .unwrap_or(nearest)
        };
        corners.push(corner);
    }
    (0..count)
        .map(|j| corners.iter().filter(|&&c| c < j).count())
        .collect()
}

/// The angle between the chords of [`CORNER_BASE_MM`] arriving at and leaving point `j`, rad.
fn direction_change_rad(points: &[Point3<f64>], along_mm: &[f64], j: usize) -> f64 {
    let before = along_mm
        .partition_point(|&s| s <= along_mm[j] - CORNER_BASE_MM)
        .saturating_sub(1);
    let after = along_mm
        .partition_point(|&s| s < along_mm[j] + CORNER_BASE_MM)
        .min(points.len() - 1);
    let (incoming, outgoing) = (points[j] - points[before], points[after] - points[j]);
    if incoming.norm() < 1e-9 || outgoing.norm() < 1e-9 {
        return 0.0;
    }
    incoming.angle(&outgoing)
}

/// Judges a trace (true tool poses, `base`) against the CAD path `cad` mapped with `strategy`
/// on the scene's true surface (see the module doc).
pub fn evaluate_trace(
    scene: &Scene,
    cad: &CadPath,
    strategy: Strategy,
    trace: &[Isometry3<f64>],
) -> Result<Evaluation, EvaluationError> {
    let points: Vec<Point3<f64>> = trace
        .iter()
        .map(|pose| Point3::from(pose.translation.vector))
        .collect();
    let executed = ExecutedPath {
        base_from_tcp: trace.to_vec(),
        side: split_sides(&points, cad),
    };
    let world = World::from_scene(scene)?;
    let exact = exact_surface_in_base(scene)?;
    let true_mesh = match scene.workpiece.shape {
        WorkpieceShape::Mesh { ref file } => Some(MeshSurface::new(
            &world.workpiece.mesh_in_workpiece,
            &file.display().to_string(),
        )?),
        _ => None,
    };
    let base_from_workpiece =
        scene.robot.world_from_base.inverse() * scene.workpiece.world_from_workpiece;
    let mesh_walker = true_mesh
        .as_ref()
        .map(|mesh| MeshWalker::new(mesh, base_from_workpiece));
    let ray_through = |pixel: Point2<f64>| {
        scene
            .cameras
            .first()
            .map(|spec| PinholeCamera::from(spec).ray_through(&pixel))
    };
    let start_ray_in_world = ray_through(scene.job.start.pixel);
    let direction_ray_in_world = ray_through(scene.job.start.direction_pixel);
    let plan = PlanSettings::default();
    evaluate(
        &EvaluationInputs {
            world: &world,
            world_from_base: scene.robot.world_from_base,
            exact: match (exact.as_deref(), &mesh_walker) {
                (Some(model), _) => Some(ExactSurface::Model(model)),
                (None, Some(walker)) => Some(ExactSurface::Mesh(walker)),
                (None, None) => None,
            },
            cad,
            strategy,
            plan: &plan,
            start_ray_in_world,
            direction_ray_in_world,
        },
        &executed,
    )
}

/// The tracker's judgement of a trace: the scene's CAD path loaded, the trace evaluated.
pub fn judge(
    scene: &Scene,
    strategy: Strategy,
    tracker: &TorchTracker,
) -> Result<Evaluation, TrackerError> {
    if tracker.trace().is_empty() {
        return Err(TrackerError::NoTrace {
            dout: tracker.process_dout(),
        });
    }
    let cad = scene.job.load_path()?;
    Ok(evaluate_trace(scene, &cad, strategy, tracker.trace())?)
}

/// The report as JSON: the keys of `geoloop run --json`'s metrics, `status` ("ok" or
/// "failed"), `detail` (why it failed), `strategy`, `scene` and `trace_samples`.
pub fn report_json(
    scene: &Scene,
    strategy: Strategy,
    trace_samples: usize,
    judged: &Result<Evaluation, TrackerError>,
) -> Value {
    let mut report = json!({
        "scene": scene.file.display().to_string(),
        "strategy": strategy.name(),
        "trace_samples": trace_samples,
    });
    let fields = match judged {
        Ok(e) => json!({
            "status": "ok",
            "closure_gap_mm": e.closure_gap_mm,
            "trace_error_mm": e.trace_error_mm,
            "trace_heading_fit_deg": e.trace_heading_fit_deg,
            "start_error_mm": e.start_error_mm,
            "placement_error_mm": e.placement_error_mm,
            "placement_rms_mm": e.placement_rms_mm,
            "heading_error_deg": e.heading_error_deg,
            "side_errors_mm": e.side_errors_mm,
            "turn_errors_deg": e.turn_errors_deg,
            "max_orientation_error_deg": e.max_orientation_error_deg,
            "max_height_error_mm": e.max_height_error_mm,
        }),
        Err(error) => json!({ "status": "failed", "detail": error.to_string() }),
    };
    if let (Value::Object(report), Value::Object(fields)) = (&mut report, fields) {
        report.extend(fields);
    }
    report
}

pub use crate::files::write_json_atomically;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cad::Segment;

    fn square(side_mm: f64) -> CadPath {
        let segment = |turn_deg: f64| Segment {
            length_mm: side_mm,
            turn_rad: turn_deg.to_radians(),
            height_mm: 0.0,
            speed_mm_s: 10.0,
            process: true,
            arc: None,
        };
        CadPath {
            segments: vec![segment(0.0), segment(90.0), segment(90.0), segment(90.0)],
        }
    }

    /// A square of side 30 mm in the plane at 0.02 mm spacing, each point moved up to 2 um at
    /// random (servo jitter): the three inner corners are found within a few samples of the
    /// true ones, the sides in order.
    #[test]
    fn the_corners_of_a_jittered_square_are_found_where_it_turns() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let corners = [
            (0.0, 0.0),
            (30.0, 0.0),
            (30.0, 30.0),
            (0.0, 30.0),
            (0.0, 0.0),
        ];
        let mut points = Vec::new();
        let mut true_corners = Vec::new();
        for side in 0..4 {
            let (a, b) = (corners[side], corners[side + 1]);
            for k in 0..1500 {
                let t = f64::from(k) / 1500.0;
                let mut p = Point3::new(a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t, 0.0);
                p.x += rng.random_range(-0.002..0.002);
                p.y += rng.random_range(-0.002..0.002);
                points.push(p);
            }
            true_corners.push(points.len());
        }
        points.push(Point3::new(0.0, 0.0, 0.0));
        let sides = split_sides(&points, &square(30.0));
        for (side, &corner) in true_corners.iter().take(3).enumerate() {
            let found = sides.iter().rposition(|&s| s == side).unwrap();
            assert!(
                found.abs_diff(corner) <= 3,
                "corner {side}: {found} vs {corner}"
            );
        }
        assert_eq!(sides[0], 0);
        assert_eq!(*sides.last().unwrap(), 3);
        assert!(sides.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1));
    }

    #[test]
    fn the_trace_runs_from_the_switch_on_to_the_switch_off_both_included() {
        let sample = |time_s: f64| TcpSample {
            time_s,
            joints_rad: [0.0; 6],
            commanded_rad: [0.0; 6],
            tcp_in_base_mm: Point3::origin(),
            base_from_flange: Isometry3::translation(time_s * 1000.0, 0.0, 0.0),
        };
        let write = |time_s: f64, on: bool| OutputWrite {
            time_s,
            port: 2,
            on,
        };
        let mut tracker = TorchTracker::new(2, Isometry3::identity());
        // Samples every 2 ms; the torch is switched on at 0.004 (after the sample there, the
        // arm at rest) and off at 0.010.
        tracker.absorb(&[sample(0.002), sample(0.004)], &[]);
        let writes = [write(0.004, true)];
        tracker.absorb(&[sample(0.006), sample(0.008)], &writes);
        let writes = [write(0.004, true), write(0.010, false)];
        tracker.absorb(&[sample(0.010), sample(0.012)], &writes);
        tracker.absorb(
            &[sample(0.014)],
            &[write(0.004, true), write(0.010, false), write(0.020, true)],
        );
        let xs: Vec<f64> = tracker
            .trace()
            .iter()
            .map(|p| p.translation.vector.x.round())
            .collect();
        assert_eq!(xs, vec![4.0, 6.0, 8.0, 10.0]);
        assert_eq!(
            torch_intervals(&[write(1.0, true), write(2.0, true), write(3.0, false)], 2),
            vec![(1.0, 3.0)]
        );
        assert!(torch_intervals(&[write(1.0, true)], 3).is_empty());
    }

    #[test]
    fn the_report_is_replaced_whole() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("r.json");
        write_json_atomically(&file, &json!({"a": 1})).unwrap();
        write_json_atomically(&file, &json!({"status": "ok"})).unwrap();
        let text = std::fs::read_to_string(&file).unwrap();
        assert_eq!(
            serde_json::from_str::<Value>(&text).unwrap(),
            json!({"status": "ok"})
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
