//! Whether the arm model reaches every pose the maneuver will ask for, with the part where it
//! was laid or moved along x on the table: the calibration poses (torch down), the tool on the
//! work point and on every point of the outline (along the normal, travelling along the
//! outline, the frame of [`crate::plan::MappedPath::tool_poses`]), and for a tool-mounted head
//! the scan pose over every point of the outline ([`scan_pose`]). All by the nominal inverse
//! kinematics inside the joint limits, nearest the maneuver's home.

use nalgebra::{
    Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector2, Vector3,
};

use super::{OnTable, OutlinePoint, REACH_HEIGHT_MM};
use crate::author::{AuthorError, REACH_SHIFT_STEP_MM};
use crate::cad::CadPath;
use crate::maneuver::scan::{ToolScan, scan_pose};
use crate::maneuver::{ManeuverSettings, calibration_poses};
use crate::plan::Strategy;
use crate::robot::{Joints, RobotModel, Tool};
use crate::scene::Scene;
use crate::scene::schema::TableFile;

/// The joints the reach is judged from (the maneuver's home: wrist down).
const HOME: Joints = [0.0, 0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0];

/// The tool frame at a point of the outline: z against the normal (into the surface), x along
/// the travel, y = z x x (as [`crate::plan::MappedPath::tool_poses`] builds it).
fn tool_rotation(normal: &Vector3<f64>, travel: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z_axis = -normal;
    let x_axis = (travel - z_axis * z_axis.dot(travel)).normalize();
    let y_axis = z_axis.cross(&x_axis);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(
        &[x_axis, y_axis, z_axis],
    )))
}

/// Every tool pose the maneuver will ask for, base frame (`base_from_tcp`), the part where it
/// was laid.
pub(in crate::author) struct Reach {
    tool: Tool,
    /// Base-frame direction of world +x (the part moves along it).
    x_in_base: Vector3<f64>,
    calibration: Vec<Isometry3<f64>>,
    work_point: Isometry3<f64>,
    /// The tool on each outline point, with its arc length.
    outline: Vec<(f64, Isometry3<f64>)>,
    /// The scan pose over each outline point (a tool-mounted head), with its arc length.
    scan: Vec<(f64, Isometry3<f64>)>,
    scan_standoff_mm: Option<f64>,
    length_mm: f64,
}

impl Reach {
    /// The poses of `scene` (its calibration box), its work point and normal (world frame), its
    /// outline laid on the part, and the head's nominal mounting when the arm carries it.
    pub fn new(
        scene: &Scene,
        cad: &CadPath,
        work_point: &nalgebra::Point3<f64>,
        normal: &Vector3<f64>,
        outline: &[OutlinePoint],
        tool_scan: Option<&ToolScan>,
    ) -> Result<Self, AuthorError> {
        let settings = ManeuverSettings::from_scene_with_cad(scene, cad.clone(), Strategy::Naive)
            .map_err(|e| AuthorError::Settings(Box::new(e)))?;
        let tool = scene.job.tool.tool();
        let base_from_world = scene.robot.world_from_base.inverse();
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let along_normal = UnitQuaternion::rotation_between(&Vector3::z(), normal)
            .unwrap_or_else(UnitQuaternion::identity);
        let work_point = base_from_world
            * Isometry3::from_parts(
                Translation3::from(work_point.coords + normal * REACH_HEIGHT_MM),
                along_normal * down,
            );
        let on_outline = |p: &OutlinePoint| {
            let height_mm = cad.segments.get(p.segment).map_or(0.0, |s| s.height_mm);
            let world_from_tcp = Isometry3::from_parts(
                Translation3::from(p.point_in_world.coords + p.normal_in_world * height_mm),
                tool_rotation(&p.normal_in_world, &p.travel_in_world),
            );
            (p.arc_mm, base_from_world * world_from_tcp)
        };
        let scan = tool_scan.map_or_else(Vec::new, |scan| {
            outline
                .iter()
                .map(|p| {
                    let target = base_from_world * p.point_in_world;
                    let normal = Unit::new_normalize(base_from_world * p.normal_in_world);
                    (p.arc_mm, scan_pose(scan, &tool, &target, &normal))
                })
                .collect()
        });
        Ok(Self {
            x_in_base: base_from_world * Vector3::x(),
            calibration: calibration_poses(&settings.calibration),
            work_point,
            outline: outline.iter().map(on_outline).collect(),
            scan,
            scan_standoff_mm: tool_scan.map(|s| s.standoff_mm),
            length_mm: cad.total_length_mm(),
            tool,
        })
    }

    /// Refuse the first pose `model` cannot reach with the part moved `shift_x_mm` along world
    /// x: a calibration pose, the work point, then the outline's stretches out of reach.
    pub fn check(&self, model: &RobotModel, shift_x_mm: f64) -> Result<(), AuthorError> {
        let shift = Translation3::from(self.x_in_base * shift_x_mm);
        let solve = |base_from_tcp: &Isometry3<f64>| {
            model.geometry.inverse_tcp_nearest(
                &(shift * base_from_tcp),
                &self.tool,
                &model.limits,
                &HOME,
            )
        };
        let refusal = |what: String, source| AuthorError::Unreachable {
            robot: model.name.clone(),
            what,
            source: Box::new(source),
        };
        for (k, base_from_tcp) in self.calibration.iter().enumerate() {
            let t = (shift * base_from_tcp).translation.vector;
            solve(base_from_tcp).map_err(|e| {
                refusal(
                    format!(
                        "calibration pose {k} (tool point at base ({:.0}, {:.0}, {:.0}) mm, torch down)",
                        t.x, t.y, t.z
                    ),
                    e,
                )
            })?;
        }
        solve(&self.work_point).map_err(|e| {
            refusal(
                "the tool on the work point, along its normal".to_string(),
                e,
            )
        })?;
        let outline_refusal = |poses: &[(f64, Isometry3<f64>)], pose: String| {
            let missed: Vec<(f64, bool)> = poses
                .iter()
                .map(|(arc_mm, base_from_tcp)| (*arc_mm, solve(base_from_tcp).is_err()))
                .collect();
            if missed.iter().all(|(_, miss)| !miss) {
                return Ok(());
            }
            Err(AuthorError::OutlineUnreachable {
                robot: model.name.clone(),
                stretches: stretches_in_words(&missed),
                length_mm: self.length_mm,
                pose,
                tried: String::new(),
            })
        };
        outline_refusal(
            &self.outline,
            "with the torch along the surface normal".to_string(),
        )?;
        if let Some(standoff_mm) = self.scan_standoff_mm {
            outline_refusal(
                &self.scan,
                format!(
                    "for the scan, with the laser head {standoff_mm} mm above it along the normal"
                ),
            )?;
        }
        Ok(())
    }
}

/// The runs of consecutive missed points (arc length, missed) as "a to b" joined by "and",
/// whole mm.
fn stretches_in_words(points: &[(f64, bool)]) -> String {
    let mut runs: Vec<(f64, f64)> = Vec::new();
    let mut in_run = false;
    for &(arc_mm, missed) in points {
        match (missed, in_run, runs.last_mut()) {
            (true, true, Some(run)) => run.1 = arc_mm,
            (true, _, _) => runs.push((arc_mm, arc_mm)),
            (false, _, _) => {}
        }
        in_run = missed;
    }
    runs.iter()
        .map(|(from, to)| format!("{from:.0} to {to:.0}"))
        .collect::<Vec<_>>()
        .join(" and ")
}

/// The shifts along world x the part is tried at when the arm cannot reach it where it was
/// laid: in [`REACH_SHIFT_STEP_MM`] steps, nearer the robot first at each distance, as far as
/// its footprint stays on `table`; and that room (towards the robot, away from it) in mm.
pub(in crate::author) fn reach_shifts(
    on_table: &OnTable,
    table: &TableFile,
) -> (Vec<f64>, Vector2<f64>) {
    let table_low_x = table.top_center_mm[0] - table.size_mm[0] / 2.0;
    let table_high_x = table.top_center_mm[0] + table.size_mm[0] / 2.0;
    let room = Vector2::new(
        (on_table.footprint_low_mm.x - table_low_x).max(0.0),
        (table_high_x - on_table.footprint_high_mm.x).max(0.0),
    );
    let mut shifts = Vec::new();
    let steps = (room.x.max(room.y) / REACH_SHIFT_STEP_MM).ceil() as usize;
    for k in 1..=steps {
        let step = k as f64 * REACH_SHIFT_STEP_MM;
        if step - REACH_SHIFT_STEP_MM < room.x {
            shifts.push(-step.min(room.x));
        }
        if step - REACH_SHIFT_STEP_MM < room.y {
            shifts.push(step.min(room.y));
        }
    }
    (shifts, room)
}

/// `refusal` with where else the part was tried added (the table's `room` along x).
pub(in crate::author) fn tried_elsewhere(refusal: AuthorError, room: Vector2<f64>) -> AuthorError {
    let tried = if room.x.max(room.y) <= 0.0 {
        "; the part fills the table along x, so it cannot be moved".to_string()
    } else {
        format!(
            "; nor anywhere along x on the table (the part tried up to {:.0} mm nearer the robot and {:.0} mm farther)",
            room.x, room.y
        )
    };
    match refusal {
        AuthorError::OutlineUnreachable {
            robot,
            stretches,
            length_mm,
            pose,
            ..
        } => AuthorError::OutlineUnreachable {
            robot,
            stretches,
            length_mm,
            pose,
            tried,
        },
        AuthorError::Unreachable {
            robot,
            what,
            source,
        } => AuthorError::Unreachable {
            robot,
            what: format!("{what}{tried}"),
            source,
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stretches_are_the_runs_of_missed_points() {
        let points = [
            (0.0, false),
            (2.0, true),
            (4.0, true),
            (6.0, false),
            (8.0, true),
            (10.0, false),
        ];
        assert_eq!(stretches_in_words(&points), "2 to 4 and 8 to 8");
    }

    #[test]
    fn the_part_is_tried_nearer_the_robot_first_and_never_off_the_table() {
        // A 500 mm footprint on the 600 mm table (x 550 .. 1150), 30 mm off its centre
        // towards +x: 80 mm of room towards the robot, 20 mm away from it.
        let on_table = OnTable {
            position_mm: [880.0, 0.0, 420.0],
            table_shift_mm: Vector2::zeros(),
            work_point: nalgebra::Point3::new(880.0, 0.0, 420.0),
            footprint_low_mm: Vector2::new(630.0, -250.0),
            footprint_high_mm: Vector2::new(1130.0, 250.0),
            reach_shift_mm: 0.0,
        };
        let table = TableFile {
            top_center_mm: [850.0, 0.0, 400.0],
            size_mm: [600.0, 600.0, 40.0],
            albedo: None,
        };
        let (shifts, room) = reach_shifts(&on_table, &table);
        assert_eq!(room, Vector2::new(80.0, 20.0));
        assert_eq!(
            shifts,
            [
                -10.0, 10.0, -20.0, 20.0, -30.0, -40.0, -50.0, -60.0, -70.0, -80.0
            ]
        );
    }
}
