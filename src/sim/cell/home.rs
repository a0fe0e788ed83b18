//! The twin's arm as a scene sets it up: the tool, the true geometry (the job's nominal arm with
//! the scene's seeded errors), and the default home pose above and behind the part.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::cell::JointsRad;
use crate::robot::{ArmGeometry, Tool};
use crate::scene::Scene;
use crate::sim::world::{BodyKind, World};

/// Height of the torch tip above the workpiece's highest point in the default home pose, mm.
pub const HOME_HEIGHT_ABOVE_PART_MM: f64 = 20.0;

/// How far the default home pose keeps the torch tip back from the workpiece centre, towards
/// the robot, mm: behind the part as the cameras see it, out of the laser's cone.
pub const HOME_SETBACK_MM: f64 = 210.0;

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
