//! Issue 34, item 3: the figure a user measures on the part. An executed circle that is the
//! intended one turned by a known angle about its start and shifted by a known offset on a
//! flat plate gives that angle as the heading error, the offset of the circles' centres as the
//! placement error (max) and the point-to-circle formula's RMS, and no trace error (the trace
//! error fits the heading away; placement does not).

use geoloop::cad::CadPath;
use geoloop::plan::Strategy;
use geoloop::scene::{Scene, WorkpieceShape};
use geoloop::sim::render::PinholeCamera;
use geoloop::sim::truth::tracker::evaluate_trace;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// A circle of radius 25 mm, one 360-degree arc, its centre left of the reference direction.
const CIRCLE: &str = "[defaults]\nheight_mm = 3.0\nspeed_mm_s = 10.0\nprocess = true\n\n\
[[segment]]\nturn_deg = 0.0\narc = { radius_mm = 25.0, sweep_deg = 360.0, side = \"left\" }\n";

/// Where the ray meets the horizontal plane z = `z_mm` (world frame).
fn on_plane(ray: (Point3<f64>, nalgebra::Unit<Vector3<f64>>), z_mm: f64) -> Point3<f64> {
    let (origin, direction) = ray;
    origin + direction.into_inner() * ((z_mm - origin.z) / direction.z)
}

#[test]
fn a_turned_and_shifted_circle_gives_its_angle_and_offset() {
    let mut scene = Scene::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/plate_circle50.toml"
    ))
    .unwrap();
    // The plate nearly flat: a bend of 1e7 mm sags 3e-5 mm over the circle.
    scene.workpiece.shape = WorkpieceShape::CylinderPlate {
        width_mm: 200.0,
        length_mm: 200.0,
        thickness_mm: 3.0,
        bend_radius_mm: 1e7,
    };
    let top_z_mm = scene.workpiece.world_from_workpiece.translation.vector.z;
    let cad = CadPath::from_toml_str(CIRCLE, "circle.toml").unwrap();
    let radius_mm = 25.0;

    // The intended circle, analytically: from the start pixel's true ray on the plane, tangent
    // to the chord towards the direction pixel's, its centre on the left (about +z).
    let camera = PinholeCamera::from(&scene.cameras[0]);
    let base_from_world = scene.robot.world_from_base.inverse();
    let start = base_from_world * on_plane(camera.ray_through(&scene.job.start.pixel), top_z_mm);
    let ahead = base_from_world
        * on_plane(
            camera.ray_through(&scene.job.start.direction_pixel),
            top_z_mm,
        );
    let up = Vector3::z();
    let along = (ahead - start).normalize();
    let centre = start + up.cross(&along) * radius_mm;

    // The executed circle: turned by `turn_deg` about the start, then shifted.
    let turn_deg: f64 = 0.4;
    let shift = Vector3::new(0.3, -0.2, 0.0);
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn_deg.to_radians());
    let samples = 3000;
    let trace: Vec<Isometry3<f64>> = (0..=samples)
        .map(|i| {
            let phi = std::f64::consts::TAU * i as f64 / samples as f64;
            let on_circle = centre + (start - centre) * phi.cos() + along * radius_mm * phi.sin();
            let executed = start + turn * (on_circle - start) + shift + up * 3.0;
            Isometry3::from_parts(
                Translation3::from(executed.coords),
                UnitQuaternion::identity(),
            )
        })
        .collect();
    let evaluation = evaluate_trace(&scene, &cad, Strategy::Paper, &trace).unwrap();

    // Placement: the executed circle's centre lies |d| from the intended one's; a point at
    // angle phi from d lies |sqrt(R^2 + d^2 + 2 R d cos phi) - R| from the intended circle.
    let executed_centre = start + turn * (centre - start) + shift;
    let d = (executed_centre - centre).norm();
    let rms = ((0..samples)
        .map(|i| {
            let phi = std::f64::consts::TAU * i as f64 / samples as f64;
            let r = (radius_mm * radius_mm + d * d + 2.0 * radius_mm * d * phi.cos()).sqrt();
            (r - radius_mm).powi(2)
        })
        .sum::<f64>()
        / samples as f64)
        .sqrt();
    let intended_start = evaluation.intended.as_ref().unwrap().points[0].in_base;
    println!(
        "heading {:?} deg (turned {turn_deg}), placement {:?} mm (|d| {d:.5}), rms {:?} mm \
         ({rms:.5}), trace {:?} mm, intended start {:.4} mm from the analytic one",
        evaluation.heading_error_deg,
        evaluation.placement_error_mm,
        evaluation.placement_rms_mm,
        evaluation.trace_error_mm,
        (intended_start - start).norm()
    );
    // The mapped paths are polylines of chords at most 0.5 mm long: on a 25 mm circle a
    // chord lies h^2 / (8 R) = 0.0013 mm inside it, the tolerance below.
    assert!((intended_start - start).norm() < 1e-3);
    let heading_deg = evaluation.heading_error_deg.unwrap();
    assert!((heading_deg - turn_deg).abs() < 2e-3, "{heading_deg}");
    let placement_mm = evaluation.placement_error_mm.unwrap();
    assert!((placement_mm - d).abs() < 2e-3, "{placement_mm} vs {d}");
    let rms_mm = evaluation.placement_rms_mm.unwrap();
    assert!((rms_mm - rms).abs() < 2e-3, "{rms_mm} vs {rms}");
    assert!(evaluation.trace_error_mm.unwrap() < 5e-3);
}
