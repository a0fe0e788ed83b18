//! `geoloop new-scene` for outlines far larger than one laser patch: a 420 mm man-hole on a
//! tank shell, a 120 mm hole on a pipe, a 240 x 140 mm rounded rectangle on the large freeform
//! panel, with the laser head on the arm (`--laser-mount tool`) and four cameras (`ring4`).
//!
//! - Every camera sees the whole outline with a margin: the outline's points are computed
//!   here from the analytic shape (the circle laid in the tangent plane at the work point,
//!   dropped onto the cylinder z = sqrt(R^2 - x^2) - R; the rectangle onto the panel's Bezier
//!   height field), projected by each camera, and must lie 8% of the frame inside its edges on
//!   a side of the part facing the camera; each region holds them.
//! - The calibration box covers the outline's extent with 20 mm to spare on every side, its
//!   floor above the part; a larger box gets more poses.
//! - The tool mount: the scene's head on the arm, the job's `[scan]` with the same mounting and
//!   the standoff, one patch 80 to 100 mm wide there.
//! - An outline the arm cannot reach is refused naming its stretch (by arc length: on the side
//!   away from the robot, found here from the circle's own parametrisation); one it reaches
//!   only nearer is placed nearer, within the table.
//! - A fixed head on a path too large for one patch is refused with the tool mount suggested;
//!   on a path it covers only coarsely the command notes it.
//! - The shipped scenes `vessel_manhole`, `pipe_flange` and `panel_large` load, and their
//!   cameras see their outlines so.

use std::path::{Path, PathBuf};
use std::process::Command;

use geoloop::author::{AuthorError, AuthorOptions, CameraLayout, HeadMount, PartSource, compose};
use geoloop::scene::schema::CylinderPlateFile;
use geoloop::scene::{LaserMount, Scene};
use geoloop::sim::render::PinholeCamera;
use geoloop::sim::truth::parts::PanelLarge;
use nalgebra::{Point2, Point3, Vector2, Vector3};

const EXE: &str = env!("CARGO_BIN_EXE_geoloop");

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// A circle of `radius_mm` as a path file in `folder`: one arc of 360 degrees.
fn circle_file(folder: &Path, radius_mm: f64) -> PathBuf {
    let file = folder.join(format!("circle{}.toml", 2.0 * radius_mm));
    std::fs::write(
        &file,
        format!(
            "[defaults]\nheight_mm = 3.0\nspeed_mm_s = 10.0\nprocess = true\n\n[[segment]]\narc = {{ radius_mm = {radius_mm:?}, sweep_deg = 360.0, side = \"left\" }}\nturn_deg = 0.0\n"
        ),
    )
    .unwrap();
    file
}

fn cylinder(width_mm: f64, length_mm: f64, thickness_mm: f64, bend_radius_mm: f64) -> PartSource {
    PartSource::CylinderPlate(CylinderPlateFile {
        width_mm,
        length_mm,
        thickness_mm,
        bend_radius_mm,
    })
}

/// A point of an outline on the part and its outward normal, world frame.
struct OnPart {
    point: Point3<f64>,
    normal: Vector3<f64>,
}

/// A circle of `radius_mm` centred on the top centre `top` of a plate bent to a cylinder of
/// `bend_radius_mm` about an axis along y (its top centre the highest line), laid in the
/// horizontal tangent plane there and dropped onto the cylinder: z = top.z + sqrt(R^2 - dx^2)
/// - R, normal (dx, 0, sqrt(R^2 - dx^2)) / R.
fn circle_on_cylinder(top: &Point3<f64>, radius_mm: f64, bend_radius_mm: f64) -> Vec<OnPart> {
    (0..720)
        .map(|k| {
            let t = std::f64::consts::TAU * f64::from(k) / 720.0;
            let (dx, dy) = (radius_mm * t.cos(), radius_mm * t.sin());
            let root = (bend_radius_mm * bend_radius_mm - dx * dx).sqrt();
            OnPart {
                point: Point3::new(top.x + dx, top.y + dy, top.z + root - bend_radius_mm),
                normal: Vector3::new(dx, 0.0, root) / bend_radius_mm,
            }
        })
        .collect()
}

/// The rounded rectangle `width` x `height` with corner radius `r`, centred on (x0, y0) of
/// the panel `panel` whose frame lies at `origin` (not turned), on its Bezier top; the normal
/// from central differences of the height field.
fn rounded_rect_on_panel(
    origin: &Point3<f64>,
    centre_in_panel: Point2<f64>,
    (width, height, r): (f64, f64, f64),
    panel: &PanelLarge,
) -> Vec<OnPart> {
    let (hx, hy) = (width / 2.0 - r, height / 2.0 - r);
    let mut xy = Vec::new();
    for k in 0..400 {
        let t = std::f64::consts::TAU * f64::from(k) / 400.0;
        // Each quarter of the turn: a corner arc about its centre, then the straight side
        // after it, both as the same angle sweeps.
        let (c, s) = (t.cos(), t.sin());
        let corner = Point2::new(hx * c.signum(), hy * s.signum());
        xy.push(corner + Vector2::new(r * c, r * s));
    }
    for k in 0..=40 {
        let f = f64::from(k) / 40.0;
        xy.push(Point2::new(-hx + 2.0 * hx * f, -height / 2.0));
        xy.push(Point2::new(-hx + 2.0 * hx * f, height / 2.0));
        xy.push(Point2::new(-width / 2.0, -hy + 2.0 * hy * f));
        xy.push(Point2::new(width / 2.0, -hy + 2.0 * hy * f));
    }
    xy.iter()
        .map(|p| {
            let (x, y) = (centre_in_panel.x + p.x, centre_in_panel.y + p.y);
            let h = |x: f64, y: f64| panel.height_mm(x, y);
            let (gx, gy) = (
                (h(x + 0.5, y) - h(x - 0.5, y)) / 1.0,
                (h(x, y + 0.5) - h(x, y - 0.5)) / 1.0,
            );
            OnPart {
                point: origin + Vector3::new(x, y, h(x, y)),
                normal: Vector3::new(-gx, -gy, 1.0).normalize(),
            }
        })
        .collect()
}

/// Every camera of `scene` pictures every point of `outline` at least `margin` of its frame
/// inside the edges, on a side facing it, and inside that camera's region; the smallest
/// margin found, as a share of the frame.
fn assert_cameras_see(scene: &Scene, outline: &[OnPart], margin: f64, name: &str) -> f64 {
    let mut least = f64::MAX;
    for (i, spec) in scene.cameras.iter().enumerate() {
        let camera = PinholeCamera::from(spec);
        let (w, h) = (f64::from(spec.width_px), f64::from(spec.height_px));
        let region = scene.job.regions.iter().find(|r| r.camera == i);
        for p in outline {
            let pixel = camera
                .project(&p.point)
                .unwrap_or_else(|| panic!("{name}: camera {i} has {} behind it", p.point));
            let share = (pixel.x / w)
                .min(1.0 - pixel.x / w)
                .min(pixel.y / h)
                .min(1.0 - pixel.y / h);
            least = least.min(share);
            assert!(
                share >= margin,
                "{name}: camera {i} pictures {} at {pixel} ({:.1}% from the edge)",
                p.point,
                share * 100.0
            );
            let to_camera = camera.centre_in_world() - p.point;
            assert!(
                p.normal.dot(&to_camera) > 0.2 * to_camera.norm(),
                "{name}: camera {i} sees {} at a grazing angle or from behind",
                p.point
            );
            if let Some(region) = region {
                let (low, high) = region.polygon_px.iter().fold(
                    (
                        Point2::new(f64::MAX, f64::MAX),
                        Point2::new(f64::MIN, f64::MIN),
                    ),
                    |(low, high), q| (low.inf(q), high.sup(q)),
                );
                assert!(
                    pixel.x >= low.x && pixel.x <= high.x && pixel.y >= low.y && pixel.y <= high.y,
                    "{name}: camera {i}'s region {low} .. {high} misses the outline at {pixel}"
                );
            }
        }
    }
    least
}

/// The calibration box (base frame) holds every outline point's x and y with `spare_mm` to
/// spare, and its floor lies above the part's highest outline point.
fn assert_box_covers(scene: &Scene, outline: &[OnPart], spare_mm: f64, name: &str) {
    let cal = scene.job.calibration.as_ref().unwrap();
    let base_from_world = scene.robot.world_from_base.inverse();
    let mut top_z_mm = f64::MIN;
    for p in outline {
        let in_base = base_from_world * p.point;
        let d = in_base - cal.centre_in_base;
        assert!(
            d.x.abs() <= cal.size_mm.x / 2.0 - spare_mm
                && d.y.abs() <= cal.size_mm.y / 2.0 - spare_mm,
            "{name}: the box {} +- {} misses {in_base} by the margin",
            cal.centre_in_base,
            cal.size_mm / 2.0
        );
        top_z_mm = top_z_mm.max(in_base.z);
    }
    let floor_z_mm = cal.centre_in_base.z - cal.size_mm.z / 2.0;
    assert!(
        floor_z_mm > top_z_mm,
        "{name}: floor {floor_z_mm}, part {top_z_mm}"
    );
}

/// The options of the man-hole: the 420 mm circle on a 580 x 580 x 8 mm shell of radius
/// 700 mm, ring4, the head on the arm.
fn manhole_options(folder: &Path) -> AuthorOptions {
    let mut options = AuthorOptions::new(
        cylinder(580.0, 580.0, 8.0, 700.0),
        repo("scenes/paths/circle420.toml"),
        folder.join("scenes/manhole.toml"),
    );
    options.layout = CameraLayout::Ring4;
    options.laser_mount = HeadMount::Tool;
    options
}

#[test]
fn a_420_mm_circle_on_a_tank_shell_is_in_every_cameras_frame_and_its_calibration_box() {
    let dir = tempfile::tempdir().unwrap();
    let options = manhole_options(dir.path());
    let authored = geoloop::author::write_scene(&options).unwrap();
    println!("{}", authored.summary());
    let scene = Scene::load(&options.scene_file).unwrap();
    assert_eq!(scene.cameras.len(), 4);
    // The four cameras at azimuths 45, 135, 225, 315 deg and 55 deg up, looking at the work
    // point (the shell's top centre: the table's centre).
    let top = Point3::from(scene.workpiece.world_from_workpiece.translation.vector);
    assert!((top.x - 850.0).abs() < 1e-9 && top.y.abs() < 1e-9, "{top}");
    for (spec, azimuth_deg) in scene.cameras.iter().zip([45.0f64, 135.0, 225.0, 315.0]) {
        let eye = Point3::from(spec.world_from_camera.translation.vector) - top;
        let azimuth = eye.y.atan2(eye.x).to_degrees().rem_euclid(360.0);
        let elevation = eye.z.atan2(eye.x.hypot(eye.y)).to_degrees();
        assert!((azimuth - azimuth_deg).abs() < 0.01, "{azimuth}");
        assert!((elevation - 55.0).abs() < 0.01, "{elevation}");
        assert_eq!((spec.width_px, spec.height_px), (1280, 1024));
    }
    let outline = circle_on_cylinder(&top, 210.0, 700.0);
    let least = assert_cameras_see(&scene, &outline, 0.08, "manhole");
    println!(
        "the outline lies {:.1}% of the frame inside its edges",
        least * 100.0
    );
    // Not farther out than it must be: the calibration box and the markers above it, which
    // reach 25 mm past the outline and 190 mm above the part, set the distance; the outline
    // still spans about half of the frame (24% of it free on its tightest side).
    assert!(least < 0.3, "{least}");
    assert_box_covers(&scene, &outline, 20.0, "manhole");
    let cal = scene.job.calibration.unwrap();
    assert!((30..=40).contains(&cal.poses), "{}", cal.poses);
    // The head on the arm beside the torch, the job's [scan] with the same mounting.
    match scene.laser.mount {
        LaserMount::Tool { flange_from_head } => {
            let origin = flange_from_head.translation.vector;
            assert!(
                (origin - Vector3::new(90.0, 0.0, 60.0)).norm() < 1e-9,
                "{origin}"
            );
            assert!((flange_from_head.rotation * Vector3::z() - Vector3::z()).norm() < 1e-9);
        }
        other => panic!("not a tool-mounted head: {other:?}"),
    }
    let geoloop::maneuver::scan::ScanSpec::Tool(scan) = scene.job.scan else {
        panic!("no tool scan in the job");
    };
    assert!((scan.origin_in_flange - Point3::new(90.0, 0.0, 60.0)).norm() < 1e-9);
    assert_eq!(scan.standoff_mm, 350.0);
    let patch_mm = 2.0 * scan.standoff_mm * (3.0 * scene.laser.pitch_rad).tan();
    assert!((80.0..=100.0).contains(&patch_mm), "{patch_mm}");
}

#[test]
fn an_outline_beyond_the_arms_reach_is_refused_naming_its_stretch() {
    // A 500 mm circle on a 580 mm shell of radius 400 mm: on its side away from the robot the
    // shell falls 38.7 degrees from level and the head, 350 mm off along the normal, lies
    // beyond the wrist's reach. The circle starts at its point nearest -y and runs
    // counter-clockwise seen from above: arc length s at the angle s / 250 - 90 degrees, on the
    // far side (x beyond the centre) for s in 0 .. 785 mm.
    let dir = tempfile::tempdir().unwrap();
    let mut options = AuthorOptions::new(
        cylinder(580.0, 580.0, 8.0, 400.0),
        circle_file(dir.path(), 250.0),
        dir.path().join("far.toml"),
    );
    options.layout = CameraLayout::Ring4;
    options.laser_mount = HeadMount::Tool;
    let error = match compose(&options) {
        Ok(authored) => panic!("composed: {}", authored.summary()),
        Err(error) => error,
    };
    println!("refused: {error}");
    let AuthorError::OutlineUnreachable { stretches, .. } = &error else {
        panic!("{error:?}");
    };
    let text = error.to_string();
    assert!(
        text.contains("the outline from")
            && text.contains("of its 1571 mm lies beyond the arm's reach")
            && text.contains("out of reach for arcmate_100ib"),
        "{text}"
    );
    assert!(
        text.contains("nearer the robot"),
        "{text}: where else it was tried"
    );
    for stretch in stretches.split(" and ") {
        let ends: Vec<f64> = stretch.split(" to ").map(|v| v.parse().unwrap()).collect();
        assert!(
            ends[0] < ends[1] && ends[0] > 0.0 && ends[1] < 785.4,
            "{stretch}"
        );
    }
}

#[test]
fn an_outline_the_arm_reaches_only_nearer_is_moved_towards_the_robot_on_the_table() {
    // A 460 mm circle on a 520 x 500 mm shell of radius 350 mm: from the table's centre the
    // scan's far poses are out of reach; 50 mm nearer the robot they are not.
    let dir = tempfile::tempdir().unwrap();
    let mut options = AuthorOptions::new(
        cylinder(500.0, 520.0, 8.0, 350.0),
        circle_file(dir.path(), 230.0),
        dir.path().join("near.toml"),
    );
    options.layout = CameraLayout::Ring4;
    options.laser_mount = HeadMount::Tool;
    let authored = compose(&options).unwrap();
    println!("{}", authored.summary());
    let shift_mm = authored.notes.reach_shift_mm;
    assert!(
        shift_mm < 0.0 && (shift_mm / 10.0).fract().abs() < 1e-9,
        "{shift_mm}"
    );
    let x = authored.scene.workpiece.world_from_workpiece.translation.x;
    assert!((x - (850.0 + shift_mm)).abs() < 1e-9, "{x}");
    // The shell's chord, 2 R sin(L / 2R), stays on the 600 mm table (x 550 .. 1150).
    let half_chord_mm = 350.0 * (520.0f64 / 700.0).sin();
    assert!(x - half_chord_mm >= 550.0 - 1e-6, "{x}");
    let text = geoloop::author::scene_text(&authored);
    assert!(text.contains("towards the robot (along x) for the arm to reach the whole outline"));
}

#[test]
fn a_fixed_head_on_a_large_path_is_refused_or_noted_with_the_tool_mount_suggested() {
    let dir = tempfile::tempdir().unwrap();
    let options = AuthorOptions::new(
        cylinder(580.0, 580.0, 8.0, 700.0),
        repo("scenes/paths/circle420.toml"),
        dir.path().join("fixed.toml"),
    );
    let error = compose(&options).unwrap_err();
    assert!(
        matches!(error, AuthorError::TooLargeForFixedHead { .. }),
        "{error:?}"
    );
    assert!(error.to_string().contains("--laser-mount tool"), "{error}");
    // The 120 mm circle fits one patch only at a pitch of 4.2 degrees (spots 29 mm apart):
    // composed as before, with a note.
    let output = Command::new(EXE)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["new-scene", "--cylinder-plate", "300,400,6,300", "--path"])
        .arg(repo("scenes/paths/circle120.toml"))
        .arg("--out")
        .arg(dir.path().join("noted.toml"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        stdout.contains("note:") && stdout.contains("--laser-mount tool"),
        "{stdout}"
    );
    let scene = Scene::load(dir.path().join("noted.toml")).unwrap();
    assert!(matches!(scene.laser.mount, LaserMount::Fixed));
    // The command that wrote it heads both files.
    let text = std::fs::read_to_string(dir.path().join("noted.toml")).unwrap();
    assert!(
        text.starts_with("# Written by: geoloop new-scene --cylinder-plate 300,400,6,300"),
        "{text}"
    );
}

#[test]
fn the_shipped_large_scenes_load_and_every_camera_sees_their_whole_outline() {
    let shell = Scene::load(repo("scenes/vessel_manhole.toml")).unwrap();
    let top = Point3::from(shell.workpiece.world_from_workpiece.translation.vector);
    let outline = circle_on_cylinder(&top, 210.0, 700.0);
    assert_cameras_see(&shell, &outline, 0.08, "vessel_manhole");
    assert_box_covers(&shell, &outline, 20.0, "vessel_manhole");

    let pipe = Scene::load(repo("scenes/pipe_flange.toml")).unwrap();
    let crown = Point3::from(pipe.workpiece.world_from_workpiece.translation.vector);
    let outline = circle_on_cylinder(&crown, 60.0, 160.0);
    assert_cameras_see(&pipe, &outline, 0.08, "pipe_flange");
    assert_box_covers(&pipe, &outline, 20.0, "pipe_flange");

    let panel = Scene::load(repo("scenes/panel_large.toml")).unwrap();
    let origin = Point3::from(panel.workpiece.world_from_workpiece.translation.vector);
    // The work point: the panel's highest point, where the scene's comment says.
    let text = std::fs::read_to_string(repo("scenes/panel_large.toml")).unwrap();
    let at = text
        .lines()
        .find(|l| l.starts_with("# The part, turned"))
        .and_then(|l| l.split("work point (").nth(1))
        .and_then(|rest| rest.split(')').next())
        .unwrap()
        .split(", ")
        .map(|v| v.parse::<f64>().unwrap())
        .collect::<Vec<_>>();
    let outline = rounded_rect_on_panel(
        &origin,
        Point2::new(at[0], at[1]),
        (240.0, 140.0, 30.0),
        &PanelLarge::default(),
    );
    assert_cameras_see(&panel, &outline, 0.08, "panel_large");
    assert_box_covers(&panel, &outline, 20.0, "panel_large");
    for scene in [&shell, &pipe, &panel] {
        assert!(matches!(scene.laser.mount, LaserMount::Tool { .. }));
        assert_eq!(scene.cameras.len(), 4);
    }
}
