//! The twin's ground truth as the cell hands it out (to the evaluator, tests and recordings,
//! never through the [`Cell`](crate::cell::Cell) trait): [`SimTruth`] and the true tool
//! samples of an execution, tagged with the process output and their trajectory segment.

use nalgebra::{Isometry3, Point3};

use crate::cell::JointsRad;
use crate::robot::{ArmGeometry, Tool};
use crate::sim::arm::TcpSample;
use crate::sim::controller::OutputWrite;
use crate::sim::render::PinholeCamera;
use crate::sim::world::World;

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
