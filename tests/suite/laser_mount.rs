//! A laser head carried by the arm (`[laser] mount = "tool"`): its frame in the flange, the
//! validation of the mount's keys, the scene's mount agreeing with its job's `[scan]`, the
//! twin casting the beams from where the true arm holds the head, the ideal-spots truth and a
//! sweep's laser perturbation for it.
//!
//! Figures come from outside the code under test: the head frame and every beam's direction
//! built by hand from the scene file's figures and the beam model's formula (the laser
//! module's doc), and each beam's hit as the analytic intersection of that line with the flat
//! plate's top plane.

use std::path::Path;

use geoloop::cell::Cell;
use geoloop::maneuver::{IdealStage, IdealStages, ManeuverSettings, StageTruth};
use geoloop::plan::Strategy;
use geoloop::scene::{LaserMount, Scene, SceneError, flange_from_head};
use geoloop::sim::cell::default_home_joints;
use geoloop::sim::truth::oracle::{TwinTruth, ideal_scene};
use geoloop::sim::world::{BodyKind, World};
use geoloop::sim::{SimCell, SimCellConfig};
use geoloop::sweep::{Perturbation, PerturbationRanges, VarySet};
use nalgebra::{Isometry3, Point3, Vector3};

const PLATE: &str = include_str!("../../scenes/plate_cylinder.toml");
const SPHERE: &str = include_str!("../../scenes/sphere_square30.toml");
const FILE: &str = "scenes/x.toml";

/// The fixed head's keys in `scenes/plate_cylinder.toml`.
const FIXED_KEYS: &str = "position_mm = [850.0, 0.0, 819.35]\nlook_at_mm = [850.0, 0.0, 419.35]\n";
/// The tool-mounted head of these tests: 90 mm beside the torch, 60 mm down it, its central
/// beam tilted towards the flange's +y.
const TOOL_KEYS: &str = "mount = \"tool\"\nposition_in_flange_mm = [90.0, 0.0, 60.0]\ndirection_in_flange = [0.0, 0.2, 1.0]\n";
const HEAD_IN_FLANGE_MM: [f64; 3] = [90.0, 0.0, 60.0];
const BEAM_IN_FLANGE: [f64; 3] = [0.0, 0.2, 1.0];
/// The job's `[scan]` for a tool-mounted head (nominal figures, a little off the truth).
const TOOL_SCAN: &str = "\n[scan]\nmount = \"tool\"\nlaser_in_flange_mm = [91.0, 0.0, 60.0]\n";

/// `scenes/plate_cylinder.toml` with its fixed head replaced by the tool-mounted one and a
/// tool `[scan]` in its (inline) job.
fn tool_scene_text() -> String {
    assert!(
        PLATE.contains(FIXED_KEYS),
        "test setup: the plate scene's laser"
    );
    format!("{}{TOOL_SCAN}", PLATE.replacen(FIXED_KEYS, TOOL_KEYS, 1))
}

fn parse(text: &str) -> Result<Scene, SceneError> {
    Scene::parse(text, Path::new(FILE))
}

/// The message of the error `text` must give.
fn refused(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// Asserts that `message` names each of `words`.
fn names(message: &str, words: &[&str]) {
    for word in words {
        assert!(message.contains(word), "{word:?} not in: {message}");
    }
}

#[test]
fn the_head_frame_follows_the_flange_axes() {
    // Tilted beam: +z the direction normalised, +x the flange's +x (already perpendicular).
    let f_h = flange_from_head(
        &Point3::from(HEAD_IN_FLANGE_MM),
        &Vector3::from(BEAM_IN_FLANGE),
    )
    .unwrap();
    let z = Vector3::new(0.0, 0.2, 1.0) / 1.04_f64.sqrt();
    let axes = [Vector3::x(), Vector3::new(0.0, z.z, -z.y), z];
    for (k, axis) in axes.iter().enumerate() {
        let got = f_h.rotation * Vector3::ith(k, 1.0);
        assert!((got - axis).norm() < 1e-12, "axis {k}: {got:?}");
    }
    assert_eq!(f_h.translation.vector, Vector3::from(HEAD_IN_FLANGE_MM));
    // A beam along the flange's x: +x falls back to the flange's +y, +y is then +z.
    let along_x = flange_from_head(&Point3::origin(), &Vector3::new(3.0, 0.0, 0.0)).unwrap();
    let expected = [Vector3::y(), Vector3::z(), Vector3::x()];
    for (k, axis) in expected.iter().enumerate() {
        let got = along_x.rotation * Vector3::ith(k, 1.0);
        assert!((got - axis).norm() < 1e-12, "axis {k}: {got:?}");
    }
    // The x component is removed, not the beam bent: +x stays perpendicular to the beam.
    let slanted = flange_from_head(&Point3::origin(), &Vector3::new(1.0, 0.0, 1.0)).unwrap();
    let x = slanted.rotation * Vector3::x();
    assert!((x - Vector3::new(1.0, 0.0, -1.0) / 2f64.sqrt()).norm() < 1e-12);
    assert!(flange_from_head(&Point3::origin(), &Vector3::zeros()).is_none());
    assert!(flange_from_head(&Point3::origin(), &Vector3::new(f64::NAN, 0.0, 1.0)).is_none());
}

#[test]
fn a_tool_mounted_head_validates() {
    let scene = parse(&tool_scene_text()).unwrap();
    let LaserMount::Tool {
        flange_from_head: f_h,
    } = scene.laser.mount
    else {
        panic!("mount {:?}", scene.laser.mount)
    };
    assert_eq!(f_h.translation.vector, Vector3::from(HEAD_IN_FLANGE_MM));
    let beam = f_h.rotation * Vector3::z();
    assert!((beam - Vector3::from(BEAM_IN_FLANGE).normalize()).norm() < 1e-12);
    // No direction: along the torch, the flange's +z, and the head's axes are the flange's.
    let text = tool_scene_text().replacen("direction_in_flange = [0.0, 0.2, 1.0]\n", "", 1);
    let LaserMount::Tool {
        flange_from_head: f_h,
    } = parse(&text).unwrap().laser.mount
    else {
        panic!("not a tool mount")
    };
    assert!(f_h.rotation.angle() < 1e-12);
    // The default and the explicit fixed mount are the same head.
    let fixed = parse(PLATE).unwrap();
    assert_eq!(fixed.laser.mount, LaserMount::Fixed);
    let explicit = PLATE.replacen(FIXED_KEYS, &format!("mount = \"fixed\"\n{FIXED_KEYS}"), 1);
    assert_eq!(parse(&explicit).unwrap().laser, fixed.laser);
}

#[test]
fn each_bad_mount_key_is_refused_by_name() {
    let tool = tool_scene_text();
    let tool_with = |extra: &str| tool.replacen(TOOL_KEYS, &format!("{TOOL_KEYS}{extra}"), 1);
    let fixed_with = |extra: &str| PLATE.replacen(FIXED_KEYS, &format!("{FIXED_KEYS}{extra}"), 1);
    let cases: Vec<(String, &[&str])> = vec![
        (
            tool.replacen("mount = \"tool\"", "mount = \"gantry\"", 1),
            &["laser.mount", "\"gantry\"", "\"fixed\"", "\"tool\""],
        ),
        (
            fixed_with("position_in_flange_mm = [90.0, 0.0, 60.0]\n"),
            &[
                "laser.position_in_flange_mm",
                "[90, 0, 60]",
                "mount = \"tool\"",
            ],
        ),
        (
            fixed_with("direction_in_flange = [0.0, 0.0, 1.0]\n"),
            &["laser.direction_in_flange", "mount = \"tool\""],
        ),
        (
            PLATE.replacen("position_mm = [850.0, 0.0, 819.35]\n", "", 1),
            &["laser.position_mm", "missing", "fixed head"],
        ),
        (
            tool_with("position_mm = [850.0, 0.0, 819.35]\n"),
            &[
                "laser.position_mm",
                "[850, 0, 819.35]",
                "position_in_flange_mm",
            ],
        ),
        (
            tool_with("look_at_mm = [850.0, 0.0, 419.35]\n"),
            &["laser.look_at_mm", "tool-mounted"],
        ),
        (
            tool_with("rpy_deg = [0.0, 180.0, 0.0]\n"),
            &["laser.rpy_deg", "tool-mounted"],
        ),
        (
            tool_with("up = [0.0, 0.0, 1.0]\n"),
            &["laser.up", "tool-mounted"],
        ),
        (
            tool.replacen("position_in_flange_mm = [90.0, 0.0, 60.0]\n", "", 1),
            &["laser.position_in_flange_mm", "missing", "flange frame"],
        ),
        (
            tool.replacen("[90.0, 0.0, 60.0]", "[0.0, 1500.0, 1500.0]", 1),
            &["laser.position_in_flange_mm", "[0, 1500, 1500]", "2000 mm"],
        ),
        (
            tool.replacen("[90.0, 0.0, 60.0]", "[nan, 0.0, 60.0]", 1),
            &["laser.position_in_flange_mm", "NaN", "finite"],
        ),
        (
            tool.replacen("[0.0, 0.2, 1.0]", "[0.0, 0.0, 0.0]", 1),
            &["laser.direction_in_flange", "[0, 0, 0]", "non-zero"],
        ),
        (
            tool.replacen("[0.0, 0.2, 1.0]", "[0.0, inf, 1.0]", 1),
            &["laser.direction_in_flange", "inf", "finite"],
        ),
    ];
    for (text, words) in &cases {
        let message = refused(text);
        names(&message, &[FILE]);
        names(&message, words);
    }
}

#[test]
fn the_scene_and_its_job_must_agree_on_the_mount() {
    // A tool-mounted head, the job's [scan] absent (fixed).
    let no_scan = tool_scene_text().replacen(TOOL_SCAN, "", 1);
    names(
        &refused(&no_scan),
        &[
            "laser.mount",
            "mounted on the tool",
            "says fixed",
            "a [scan] table with mount = \"tool\" and laser_in_flange_mm",
            "in the scene file",
        ],
    );
    // A fixed head, the job's [scan] a tool one.
    names(
        &refused(&format!("{PLATE}{TOOL_SCAN}")),
        &[
            "laser.mount",
            "fixed in the cell",
            "says tool",
            "[laser] mount = \"tool\"",
            "drop the [scan] table from the scene file",
        ],
    );
    // A named job (fixed: sphere_square30's has no [scan]) and a tool-mounted head.
    let sphere_fixed = "position_mm = [850.0, 0.0, 1040.0]\nlook_at_mm = [850.0, 0.0, 640.0]\n";
    assert!(
        SPHERE.contains(sphere_fixed),
        "test setup: the sphere scene's laser"
    );
    let named = SPHERE.replacen(sphere_fixed, TOOL_KEYS, 1);
    names(
        &refused(&named),
        &[
            "laser.mount",
            "mounted on the tool",
            "in the job jobs/sphere_square30.toml",
        ],
    );
    // The in-flange poses are not compared: the job's 91 mm against the scene's 90 mm passed
    // above ([`a_tool_mounted_head_validates`]).
}

/// A 600 x 600 x 3 mm flat plate as an OBJ file (top face at z = 0 of its frame, outward
/// normals), written into `dir`.
fn write_flat_plate(dir: &Path) -> std::path::PathBuf {
    let (h, t) = (300.0, 3.0);
    let mut obj = String::new();
    for z in [-t, 0.0] {
        for (x, y) in [(-h, -h), (h, -h), (h, h), (-h, h)] {
            obj.push_str(&format!("v {x} {y} {z}\n"));
        }
    }
    for f in [
        [5, 6, 7],
        [5, 7, 8],
        [1, 3, 2],
        [1, 4, 3],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 4, 8],
        [3, 8, 7],
        [4, 1, 5],
        [4, 5, 8],
    ] {
        obj.push_str(&format!("f {} {} {}\n", f[0], f[1], f[2]));
    }
    let file = dir.join("flat_plate.obj");
    std::fs::write(&file, obj).unwrap();
    file
}

/// The world height of the flat plate's top: the workpiece's position in the scene.
const TOP_Z_MM: f64 = 419.35;

/// The tool-mounted scene with the bent plate replaced by the flat one of `plate_file`.
fn flat_tool_scene(plate_file: &Path) -> Scene {
    let bent = "cylinder_plate = { width_mm = 150.0, length_mm = 200.0, thickness_mm = 3.0, bend_radius_mm = 300.0 }";
    let text = tool_scene_text();
    assert!(
        text.contains(bent),
        "test setup: the plate scene's workpiece"
    );
    let flat = format!("mesh = {{ file = {:?} }}", plate_file.display().to_string());
    parse(&text.replacen(bent, &flat, 1)).unwrap()
}

/// Every beam's expected hit on the plate's top plane, row-major, for the flange at
/// `world_from_flange`: the head frame and the beams built by hand (see the module doc).
fn expected_hits(scene: &Scene, world_from_flange: &Isometry3<f64>) -> Vec<Point3<f64>> {
    let z = Vector3::from(BEAM_IN_FLANGE).normalize();
    let (x, y) = (Vector3::x(), Vector3::new(0.0, z.z, -z.y));
    let origin = world_from_flange * Point3::from(HEAD_IN_FLANGE_MM);
    let (grid, pitch) = (scene.laser.grid as i32, scene.laser.pitch_rad);
    let centre = (grid - 1) / 2;
    let mut hits = Vec::new();
    for row in 0..grid {
        for col in 0..grid {
            let kx = (f64::from(col - centre) * pitch).sin();
            let ky = (f64::from(row - centre) * pitch).sin();
            let kz = (1.0 - kx * kx - ky * ky).sqrt();
            let d = world_from_flange.rotation * (x * kx + y * ky + z * kz);
            let t = (TOP_Z_MM - origin.z) / d.z;
            hits.push(origin + d * t);
        }
    }
    hits
}

/// The twin at `home`, laser on: (the true world_from_flange, each beam's hit row-major,
/// the spots a capture would draw).
fn twin_hits(
    scene: &Scene,
    home: [f64; 6],
) -> (Isometry3<f64>, Vec<Point3<f64>>, Vec<Point3<f64>>) {
    let config = SimCellConfig {
        home_joints_rad: Some(home),
        ..SimCellConfig::default()
    };
    let mut cell = SimCell::new(scene.clone(), config).unwrap();
    cell.connect().unwrap();
    cell.activate().unwrap();
    cell.write_output(scene.laser.dout, true).unwrap();
    let world_from_flange = scene.robot.world_from_base * cell.true_base_from_flange();
    let spots = cell
        .laser_spots_now()
        .unwrap()
        .iter()
        .map(|s| s.centre_in_world_mm)
        .collect();
    // The world the spots came from, posed by that capture.
    let beams = cell.truth().world.laser_beams();
    let hits = beams
        .iter()
        .map(|b| {
            let hit = b
                .hit
                .unwrap_or_else(|| panic!("beam {},{} missed", b.row, b.col));
            assert_eq!(hit.body, BodyKind::Workpiece, "beam {},{}", b.row, b.col);
            hit.point_in_world
        })
        .collect();
    (world_from_flange, hits, spots)
}

#[test]
fn the_twin_casts_a_tool_mounted_grid_from_the_true_flange() {
    let dir = tempfile::tempdir().unwrap();
    let scene = flat_tool_scene(&write_flat_plate(dir.path()));
    let home = default_home_joints(&scene, &World::from_scene(&scene).unwrap());
    // A second pose: the arm turned about J1 and the wrist about J6.
    let mut turned = home;
    turned[0] += 0.04;
    turned[5] += 0.3;
    let mut centres = Vec::new();
    for joints in [home, turned] {
        let (world_from_flange, hits, spots) = twin_hits(&scene, joints);
        let expected = expected_hits(&scene, &world_from_flange);
        assert_eq!(hits.len(), 49);
        for (k, (hit, want)) in hits.iter().zip(&expected).enumerate() {
            assert!(
                (hit - want).norm() < 1e-6,
                "beam {k}: {hit:?}, expected {want:?}"
            );
        }
        // The central beam: the line (world_from_flange * origin, direction) meets the top.
        let origin = world_from_flange * Point3::from(HEAD_IN_FLANGE_MM);
        let d = world_from_flange * Vector3::from(BEAM_IN_FLANGE);
        let central = origin + d * ((TOP_Z_MM - origin.z) / d.z);
        assert!(
            (hits[24] - central).norm() < 1e-6,
            "{:?} {central:?}",
            hits[24]
        );
        // The capture draws the same spots.
        assert_eq!(spots.len(), 49);
        assert!((spots[24] - central).norm() < 1e-6);
        centres.push(central);
    }
    // The grid moved with the arm (J6's 0.3 rad swings the head, 90 mm off the axis, ~27 mm).
    let moved_mm = (centres[1] - centres[0]).norm();
    assert!(moved_mm > 20.0, "the grid moved {moved_mm} mm");
}

#[test]
fn ideal_spots_of_a_tool_mounted_head_lie_on_the_true_surface() {
    let dir = tempfile::tempdir().unwrap();
    // The arm ideal: the planner's frame is the true base frame.
    let scene = ideal_scene(
        &flat_tool_scene(&write_flat_plate(dir.path())),
        IdealStages::default().with(IdealStage::Arm),
    );
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let truth = TwinTruth::new(
        &scene,
        &settings,
        IdealStages::default().with(IdealStage::Spots),
    )
    .unwrap();
    let base_from_world = scene.robot.world_from_base.inverse();
    // Anywhere on the plate, off its top by 0.7 mm: the foot straight below.
    for (x, y) in [(850.0, 0.0), (700.0, 120.0), (990.0, -210.0)] {
        let located = base_from_world * Point3::new(x, y, TOP_Z_MM + 0.7);
        let want = base_from_world * Point3::new(x, y, TOP_Z_MM);
        let got = truth.laser_hit(&located).unwrap();
        assert!((got - want).norm() < 1e-6, "{got:?} {want:?}");
    }
    // Too far off the part to be a spot on it.
    let far = base_from_world * Point3::new(850.0, 0.0, TOP_Z_MM + 5.0);
    assert_eq!(truth.laser_hit(&far), None);
}

#[test]
fn a_laser_perturbation_moves_a_tool_mounted_head_in_the_flange() {
    let scene = parse(&tool_scene_text()).unwrap();
    let LaserMount::Tool {
        flange_from_head: before,
    } = scene.laser.mount
    else {
        panic!("not a tool mount")
    };
    let draw = Perturbation::draw(
        3,
        &VarySet::parse("laser").unwrap(),
        scene.cameras.len(),
        &PerturbationRanges::default(),
    );
    let nudge = draw.laser.unwrap();
    let moved = draw.apply(&scene).unwrap();
    let LaserMount::Tool {
        flange_from_head: after,
    } = moved.laser.mount
    else {
        panic!("the mount changed")
    };
    // Shifted by the nudge in flange axes, turned about the head's origin by its rotation.
    let shift = after.translation.vector - before.translation.vector;
    assert!((shift - nudge.shift_mm).norm() < 1e-9, "{shift:?}");
    let turn = after.rotation * before.rotation.inverse();
    assert!((turn.scaled_axis() - nudge.rotation_rad).norm() < 1e-9);
    assert!(nudge.shift_mm.norm() > 0.0);
}
