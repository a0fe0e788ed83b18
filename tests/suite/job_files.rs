//! Job files: a job loads alone and holds everything the planner reads; a scene names its job
//! or holds it inline, with the same settings either way; what does not fit is refused with the
//! file, the key and what is accepted.

use std::path::Path;

use geoloop::maneuver::ManeuverSettings;
use geoloop::plan::Strategy;
use geoloop::scene::{Job, Scene};

const JOB: &str = include_str!("../../scenes/jobs/sphere_square30.toml");
const JOB_FILE: &str = "scenes/jobs/sphere_square30.toml";

fn job_with(from: &str, to: &str) -> Result<Job, String> {
    assert!(JOB.contains(from), "test setup: {from:?} not in the job");
    Job::parse(&JOB.replacen(from, to, 1), Path::new(JOB_FILE)).map_err(|e| e.to_string())
}

#[test]
fn the_shipped_job_loads_alone_and_gives_the_scenes_settings() {
    let job = Job::load(JOB_FILE).unwrap();
    assert_eq!(job.arm.name, "arcmate_100ib");
    assert_eq!(job.cameras.len(), 2);
    assert_eq!(
        (job.cameras[0].width_px, job.cameras[0].height_px),
        (640, 480)
    );
    // 30 degrees across 640 px: f = 320 / tan(15 deg).
    let focal = 320.0 / 15_f64.to_radians().tan();
    assert!((job.cameras[1].focal_px - focal).abs() < 1e-9);
    assert_eq!((job.laser_dout, job.process_dout), (1, 2));
    assert!(job.path_file.ends_with("paths/square30.toml"));
    assert!(job.path_file.is_file(), "{:?}", job.path_file);
    assert_eq!(job.regions.len(), 2);

    // The scene that names the job plans with the same settings as the job alone.
    let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    assert_eq!(scene.job, job);
    let from_job = ManeuverSettings::from_job(&job, Strategy::Paper).unwrap();
    let from_scene = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    assert_eq!(from_job.start_pixel, from_scene.start_pixel);
    assert_eq!(from_job.intrinsics, from_scene.intrinsics);
    assert_eq!(from_job.calibration, from_scene.calibration);
    assert_eq!(from_job.arm, from_scene.arm);
}

#[test]
fn an_inline_scene_and_its_job_file_agree() {
    // sphere_square60 holds its job inline: its lenses come from the twin's cameras (same
    // 30 degree lenses), its laser output from [laser] dout.
    let scene = Scene::load("scenes/sphere_square60.toml").unwrap();
    let job = &scene.job;
    assert_eq!(job.file, Path::new("scenes/sphere_square60.toml"));
    assert_eq!(job.cameras.len(), scene.cameras.len());
    for (lens, camera) in job.cameras.iter().zip(&scene.cameras) {
        assert_eq!(lens.focal_px, camera.focal_px);
        assert_eq!(lens.width_px, camera.width_px);
    }
    assert_eq!(job.laser_dout, scene.laser.dout);
    assert_eq!(job.process_dout, scene.laser.dout + 1);
}

#[test]
fn job_refusals_name_the_key_and_what_is_accepted() {
    let error = job_with("arm = \"arcmate_100ib\"", "arm = \"kr16\"").unwrap_err();
    assert!(error.contains("arm = \"kr16\""), "{error}");
    assert!(error.contains("lrmate200id7l"), "{error}");

    let error = job_with("laser_dout = 1", "laser_dout = 0").unwrap_err();
    assert!(error.contains("outputs.laser_dout = 0"), "{error}");

    let error = job_with("process_dout = 2", "process_dout = 1").unwrap_err();
    assert!(error.contains("other than laser_dout"), "{error}");

    let error = job_with("fov_deg = 30.0", "focal_px = 900.0\nfov_deg = 30.0").unwrap_err();
    assert!(error.contains("not both"), "{error}");

    let error = job_with("[outputs]", "[outputs]\nspeed = 3").unwrap_err();
    assert!(error.contains("unknown field `speed`"), "{error}");

    let error = job_with("pixel = [296.61, 249.02]", "pixel = [700.0, 249.02]").unwrap_err();
    assert!(error.contains("start.pixel"), "{error}");
    assert!(error.contains("u in [0, 640)"), "{error}");

    let error = job_with("arm = \"arcmate_100ib\"", "arm = \"urdf/missing_arm.urdf\"").unwrap_err();
    assert!(error.contains("missing_arm.urdf"), "{error}");
}

#[test]
fn a_built_in_arm_or_a_urdf_file_is_the_jobs_arm() {
    let job = job_with("arm = \"arcmate_100ib\"", "arm = \"lrmate200id7l\"").unwrap();
    assert_eq!(job.arm.name, "lrmate200id7l");
    // The URDF path is relative to the job file: scenes/jobs/../../robots/m10ia.urdf.
    let job = job_with(
        "arm = \"arcmate_100ib\"",
        "arm = \"../../robots/m10ia.urdf\"",
    )
    .unwrap();
    assert_eq!(job.arm, {
        let mut builtin = geoloop::robot::RobotModel::builtin("m10ia").unwrap();
        builtin.name = job.arm.name.clone();
        builtin
    });
}

#[test]
fn a_path_faster_than_the_cap_is_refused_before_the_cell_is_touched() {
    let job = job_with(
        "[outputs]",
        "[speeds]\nmax_tcp_speed_mm_s = 5.0\n\n[outputs]",
    )
    .unwrap();
    let error = ManeuverSettings::from_job(&job, Strategy::Paper)
        .unwrap_err()
        .to_string();
    assert!(error.contains("max_tcp_speed_mm_s = 5 mm/s"), "{error}");
    assert!(error.contains("nothing was sent"), "{error}");
    let job = job_with(
        "[outputs]",
        "[speeds]\napproach_speed_mm_s = 300.0\n\n[outputs]",
    )
    .unwrap();
    let error = ManeuverSettings::from_job(&job, Strategy::Paper)
        .unwrap_err()
        .to_string();
    assert!(error.contains("the approach runs at 300 mm/s"), "{error}");
}

#[test]
fn a_scene_that_names_a_job_keeps_the_jobs_keys_out_and_must_match_it() {
    let scene_text = std::fs::read_to_string("scenes/sphere_square30.toml").unwrap();
    let file = Path::new("scenes/x.toml");
    let error = Scene::parse(
        &format!("{scene_text}\n[start]\npixel = [1.0, 1.0]\ndirection_pixel = [5.0, 1.0]\n"),
        file,
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("start = given"), "{error}");
    assert!(error.contains("the job's keys belong there"), "{error}");

    let error = Scene::parse(&scene_text.replacen("\ndout = 1", "\ndout = 4", 1), file)
        .unwrap_err()
        .to_string();
    assert!(error.contains("laser.dout = 4"), "{error}");
    assert!(error.contains("DOUT 1"), "{error}");

    let error = Scene::parse(
        &scene_text.replacen("width_px = 640", "width_px = 800", 1),
        file,
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("camera[0].width_px = 800x480"), "{error}");

    let error = Scene::parse(
        &scene_text.replacen("jobs/sphere_square30.toml", "jobs/none.toml", 1),
        file,
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("jobs/none.toml"), "{error}");
}

#[test]
fn the_surface_table_picks_the_fit_and_refuses_what_it_does_not_know() {
    use geoloop::maneuver::FitChoice;
    use geoloop::scene::JobFile;
    use geoloop::scene::job::job_file_of;
    let settings = |job: &Job| {
        ManeuverSettings::from_job(job, Strategy::Paper)
            .unwrap()
            .fit
    };
    // No [surface] table: the spline.
    let plain = Job::load(JOB_FILE).unwrap();
    assert_eq!(plain.surface, FitChoice::Spline);
    assert_eq!(settings(&plain), FitChoice::Spline);

    let with = |table: &str| job_with("[outputs]", &format!("{table}\n[outputs]"));
    let cases = [
        ("[surface]\nmodel = \"quadratic\"", FitChoice::Quadratic),
        (
            "[surface]\nmodel = \"moving\"",
            FitChoice::Moving { bandwidth_mm: 15.0 },
        ),
        (
            "[surface]\nmodel = \"moving\"\nbandwidth_mm = 9.5",
            FitChoice::Moving { bandwidth_mm: 9.5 },
        ),
        (
            "[surface]\nmodel = \"auto\"",
            FitChoice::Auto { bandwidth_mm: 25.0 },
        ),
        ("[surface]\nmodel = \"spline\"", FitChoice::Spline),
    ];
    for (table, fit) in cases {
        let job = with(table).unwrap();
        assert_eq!(settings(&job), fit, "{table}");
        // Saved and read back, the job keeps its model.
        let saved: JobFile = job_file_of(&job, Path::new(JOB_FILE));
        let text = toml::to_string(&saved).unwrap();
        let again = Job::parse(&text, Path::new(JOB_FILE)).unwrap();
        assert_eq!(again.surface, job.surface, "{text}");
    }

    let error = with("[surface]\nmodel = \"nurbs\"").unwrap_err();
    assert!(error.contains("surface.model = \"nurbs\""), "{error}");
    assert!(
        error.contains("spline, quadratic, moving or auto"),
        "{error}"
    );
    let error = with("[surface]\nmodel = \"moving\"\nbandwidth_mm = 0.0").unwrap_err();
    assert!(error.contains("surface.bandwidth_mm = 0"), "{error}");
    assert!(error.contains("between 1 and 500"), "{error}");
    let error = with("[surface]\nmodel = \"spline\"\nbandwidth_mm = 10.0").unwrap_err();
    assert!(error.contains("only a moving or auto model"), "{error}");
    let error = with("[surface]\nbandwidth_mm = 10.0").unwrap_err();
    assert!(error.contains("missing field `model`"), "{error}");

    // A scene that names a job keeps [surface] out; an inline job takes it.
    let scene_text = std::fs::read_to_string("scenes/sphere_square30.toml").unwrap();
    let error = Scene::parse(
        &format!("{scene_text}\n[surface]\nmodel = \"quadratic\"\n"),
        Path::new("scenes/x.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("surface = given"), "{error}");
    let inline = std::fs::read_to_string("scenes/sphere_square60.toml").unwrap();
    let scene = Scene::parse(
        &format!("{inline}\n[surface]\nmodel = \"quadratic\"\n"),
        Path::new("scenes/sphere_square60.toml"),
    )
    .unwrap();
    assert_eq!(scene.job.surface, FitChoice::Quadratic);
}

#[test]
fn the_capture_table_sets_the_laser_frames_averaged_and_refuses_what_is_not_a_count() {
    use geoloop::scene::JobFile;
    use geoloop::scene::job::job_file_of;
    let frames = |job: &Job| {
        ManeuverSettings::from_job(job, Strategy::Paper)
            .unwrap()
            .laser_frames
    };
    // No [capture] table: four frames, on and off each.
    let plain = Job::load(JOB_FILE).unwrap();
    assert_eq!(frames(&plain), 4);
    let with = |table: &str| job_with("[outputs]", &format!("{table}\n[outputs]"));
    for count in [1, 9, 64] {
        let job = with(&format!("[capture]\nlaser_frames = {count}")).unwrap();
        assert_eq!(frames(&job), count);
        // Saved and read back, the job keeps its count.
        let saved: JobFile = job_file_of(&job, Path::new(JOB_FILE));
        let text = toml::to_string(&saved).unwrap();
        let again = Job::parse(&text, Path::new(JOB_FILE)).unwrap();
        assert_eq!(again.laser_frames, count, "{text}");
    }
    for bad in ["0", "65"] {
        let error = with(&format!("[capture]\nlaser_frames = {bad}")).unwrap_err();
        assert!(
            error.contains(&format!("capture.laser_frames = {bad}")),
            "{error}"
        );
        assert!(error.contains("from 1 to 64"), "{error}");
    }
    let error = with("[capture]\nlaser_frames = 2.5").unwrap_err();
    assert!(error.contains("laser_frames"), "{error}");
    let error = with("[capture]\nframes = 2").unwrap_err();
    assert!(error.contains("unknown field `frames`"), "{error}");
}
