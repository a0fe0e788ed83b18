//! Tests of the recording module: tessellation against analytic geometry, and (with the
//! `record` feature) a recording of every kind of entity read back with rerun's decoder.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::*;
use crate::surface::{AnalyticQuadratic, SphereCap};

fn placement() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(600.0, -120.0, 35.0),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
    )
}

fn triangles(mesh: &SurfaceMesh) -> impl Iterator<Item = [Vector3<f64>; 3]> + '_ {
    mesh.indices.chunks_exact(3).map(|t| {
        [t[0], t[1], t[2]].map(|index| {
            let p = mesh.positions_mm[index as usize];
            Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
        })
    })
}

#[test]
fn plane_tessellation_lies_on_the_plane_and_has_its_area() {
    // z = 4 + 0.3 x - 0.2 y in the local frame: normal (-0.3, 0.2, 1), area factor
    // sqrt(1 + 0.3^2 + 0.2^2) over the rectangle's 40 x 30 mm.
    let plane = AnalyticQuadratic::new([4.0, 0.3, -0.2, 0.0, 0.0, 0.0])
        .unwrap()
        .placed(placement());
    let mesh = tessellate_surface(&plane, (-20.0, 20.0), (-10.0, 20.0), 9, 7).unwrap();
    assert_eq!(mesh.positions_mm.len(), 9 * 7);
    assert_eq!(mesh.triangle_count(), 2 * 8 * 6);

    let normal_in_base = placement().rotation * Vector3::new(-0.3, 0.2, 1.0).normalize();
    let origin_in_base = placement() * Point3::new(0.0, 0.0, 4.0);
    for p in &mesh.positions_mm {
        let p = Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        assert!((p - origin_in_base.coords).dot(&normal_in_base).abs() < 1e-3);
    }
    for n in &mesh.normals {
        let n = Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
        assert!((n - normal_in_base).norm() < 1e-6);
    }
    let mut area_mm2 = 0.0;
    for [a, b, c] in triangles(&mesh) {
        let cross = (b - a).cross(&(c - a));
        // Counter-clockwise seen from the +z side: the face normal agrees with the surface's.
        assert!(cross.dot(&normal_in_base) > 0.0);
        area_mm2 += 0.5 * cross.norm();
    }
    let expected_mm2 = 40.0 * 30.0 * (1.0_f64 + 0.09 + 0.04).sqrt();
    assert!(
        (area_mm2 - expected_mm2).abs() < 1e-3 * expected_mm2,
        "{area_mm2} vs {expected_mm2}"
    );
}

#[test]
fn sphere_tessellation_lies_on_the_sphere_and_stops_at_its_support() {
    let radius_mm = 50.0;
    let cap = SphereCap::new(radius_mm).unwrap().placed(placement());
    // The cap's centre sits R below its apex, on the local -z axis.
    let centre_in_base = placement() * Point3::new(0.0, 0.0, -radius_mm);
    let mesh = tessellate_surface(&cap, (-60.0, 60.0), (-60.0, 60.0), 25, 25).unwrap();
    assert!(mesh.triangle_count() > 0 && mesh.triangle_count() < 2 * 24 * 24);
    let support_mm = radius_mm * 75f64.to_radians().sin();
    for (p, n) in mesh.positions_mm.iter().zip(&mesh.normals) {
        let p = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        let n = Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
        let radial = p - centre_in_base;
        assert!((radial.norm() - radius_mm).abs() < 1e-3);
        assert!((n - radial / radius_mm).norm() < 1e-5);
        let in_local = placement().inverse_transform_point(&p);
        assert!(in_local.x.hypot(in_local.y) <= support_mm + 1e-3);
    }
}

#[test]
fn tessellation_rejects_bad_grids_with_clear_messages() {
    let cap = SphereCap::new(50.0).unwrap();
    let error = tessellate_surface(&cap, (-10.0, 10.0), (-10.0, 10.0), 1, 5).unwrap_err();
    assert_eq!(
        error.to_string(),
        "cannot tessellate surface: samples_x = 1; accepted: 2 to 1024 samples per side"
    );
    let error = tessellate_surface(&cap, (10.0, -10.0), (-10.0, 10.0), 5, 5).unwrap_err();
    assert_eq!(
        error.to_string(),
        "cannot tessellate surface: x range (10, -10) mm is not a finite interval with low < high"
    );
    let error = tessellate_surface(&cap, (100.0, 120.0), (100.0, 120.0), 5, 5).unwrap_err();
    let message = error.to_string();
    assert!(
        message.contains("no triangle of the 5 x 5 grid"),
        "{message}"
    );
    assert!(
        message.contains("outside the surface model's support"),
        "{message}"
    );
}

#[test]
fn entity_helpers_follow_the_documented_layout() {
    assert_eq!(truth_camera_entity("cam0"), "truth/cameras/cam0");
    assert_eq!(frame_entity("cam1"), "cameras/cam1/frame");
    assert_eq!(blobs_entity("cam1"), "cameras/cam1/blobs");
    assert_eq!(joint_entity(0), "arm/joints/J1");
    assert_eq!(joint_entity(5), "arm/joints/J6");
    assert_eq!(metric_entity("closure_gap_mm"), "metrics/closure_gap_mm");
    assert_eq!(scalar_entity("view_rms_px"), "scalars/view_rms_px");
}

#[test]
fn a_recorder_can_be_shared_with_an_observer_on_another_thread() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Recorder>();
}

#[test]
fn not_built_error_says_how_to_fix_it() {
    assert_eq!(
        RecordError::NotBuilt.to_string(),
        "geoloop was built without the `record` feature: rebuild with default features (or `--features record`) to write or read .rrd recordings"
    );
}

#[cfg(not(feature = "record"))]
#[test]
fn without_the_feature_create_and_read_say_not_built() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.rrd");
    assert_eq!(
        Recorder::create(&path, "geoloop").unwrap_err(),
        RecordError::NotBuilt
    );
    assert!(!path.exists());
    assert_eq!(read_recording(&path).unwrap_err(), RecordError::NotBuilt);
}

#[test]
fn the_surface_footprint_is_the_spots_local_rectangle_grown_by_the_margin() {
    // Spots given in the local frame, placed in base by an independent transform.
    let in_local = [
        Point3::new(-3.0, 2.0, 1.0),
        Point3::new(5.0, -4.0, 0.0),
        Point3::new(1.0, 7.0, 2.0),
    ];
    let in_base: Vec<Point3<f64>> = in_local.iter().map(|p| placement() * p).collect();
    let (x_range_mm, y_range_mm) = maneuver::footprint_in_local(&placement(), &in_base).unwrap();
    let margin_mm = SURFACE_MARGIN_MM;
    for (got, expected) in [
        (x_range_mm.0, -3.0 - margin_mm),
        (x_range_mm.1, 5.0 + margin_mm),
        (y_range_mm.0, -4.0 - margin_mm),
        (y_range_mm.1, 7.0 + margin_mm),
    ] {
        assert!((got - expected).abs() < 1e-9, "{got} vs {expected}");
    }
}

#[test]
fn a_surface_footprint_without_spots_is_refused() {
    let error = maneuver::footprint_in_local(&placement(), &[]).unwrap_err();
    assert_eq!(
        error.to_string(),
        "cannot tessellate surface: no located spots to bound the fitted surface's mesh"
    );
}

#[test]
fn merged_meshes_keep_every_triangle_on_its_own_vertices() {
    use crate::sim::world::Mesh;
    let triangle = |z: f64| Mesh {
        vertices: vec![
            Point3::new(0.0, 0.0, z),
            Point3::new(1.0, 0.0, z),
            Point3::new(0.0, 1.0, z),
        ],
        normals: vec![Vector3::z(); 3],
        triangles: vec![[0, 1, 2]],
    };
    let (low, high) = (triangle(0.0), triangle(5.0));
    let (positions_mm, normals, indices) = maneuver::merge_meshes(&[&low, &high]);
    assert_eq!(positions_mm.len(), 6);
    assert_eq!(normals.len(), 6);
    assert_eq!(indices, [0, 1, 2, 3, 4, 5]);
    assert!(
        indices[3..]
            .iter()
            .all(|&i| positions_mm[i as usize][2] == 5.0)
    );
}

#[test]
fn camera_entities_are_named_by_index() {
    assert_eq!(camera_name(1), "cam1");
    assert_eq!(in_region_entity("cam1"), "cameras/cam1/in_region");
}

#[cfg(feature = "record")]
mod with_rerun {
    use image::GrayImage;
    use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion};

    use super::super::*;
    use super::placement;
    use crate::surface::SphereCap;

    /// A unit square of two triangles.
    const SQUARE_MM: [[f32; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    const SQUARE_INDICES: [u32; 6] = [0, 1, 2, 0, 2, 3];

    fn circle(radius_mm: f64, count: usize) -> Vec<Point3<f64>> {
        (0..=count)
            .map(|i| {
                let angle = i as f64 / count as f64 * std::f64::consts::TAU;
                Point3::new(radius_mm * angle.cos(), radius_mm * angle.sin(), 10.0)
            })
            .collect()
    }

    #[test]
    fn a_recording_of_every_kind_reads_back_with_every_entity() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.rrd");
        let recorder = Recorder::create(&path, "geoloop-test").unwrap();
        assert_eq!(recorder.path(), path.as_path());

        log_the_cell(&recorder);
        log_a_detection(&recorder);
        log_the_surface_and_paths(&recorder);
        log_the_execution(&recorder);
        log_the_metrics(&recorder);
        recorder.finish().unwrap();

        let summary = read_recording(&path).unwrap();
        assert_eq!(summary.application_id.as_deref(), Some("geoloop-test"));
        assert_every_kind_is_read_back(&summary);
        assert_each_entity_has_its_rows_and_timelines(&summary);
    }

    /// Step 0: the world's meshes, the base and a camera.
    fn log_the_cell(recorder: &Recorder) {
        recorder.set_step(0);
        let up = [[0.0, 0.0, 1.0]; 4];
        recorder
            .log_mesh(
                WORLD_WORKPIECE,
                &SQUARE_MM,
                Some(&up),
                &SQUARE_INDICES,
                [200, 200, 200, 255],
            )
            .unwrap();
        recorder
            .log_mesh(
                WORLD_TABLE,
                &SQUARE_MM,
                None,
                &SQUARE_INDICES,
                [90, 90, 90, 255],
            )
            .unwrap();
        recorder
            .log_base_in_world(&Isometry3::translation(0.0, 0.0, 450.0))
            .unwrap();
        let world_from_camera = Isometry3::from_parts(
            Translation3::new(800.0, -600.0, 1400.0),
            UnitQuaternion::from_euler_angles(2.5, 0.0, 0.4),
        );
        recorder
            .log_camera("cam0", &world_from_camera, 640, 480, 800.0)
            .unwrap();
    }

    /// Step 1: a frame, its blobs, the located spots and a scalar.
    fn log_a_detection(recorder: &Recorder) {
        recorder.set_step(1);
        let frame = GrayImage::from_fn(64, 48, |u, v| image::Luma([((u + v) % 256) as u8]));
        recorder.log_frame(&frame_entity("cam0"), &frame).unwrap();
        let blobs = [Point2::new(10.5, 12.0), Point2::new(30.0, 40.25)];
        recorder
            .log_points2d(&blobs_entity("cam0"), &blobs, 2.0)
            .unwrap();
        recorder
            .log_points3d(BASE_SPOTS, &circle(20.0, 7), 1.0, [255, 0, 0, 255])
            .unwrap();
        recorder
            .log_scalar(&scalar_entity("view_rms_px"), 0.31)
            .unwrap();
    }

    /// Step 2: a fitted surface and the four mapped paths.
    fn log_the_surface_and_paths(recorder: &Recorder) {
        recorder.set_step(2);
        let cap = SphereCap::new(150.0).unwrap().placed(placement());
        let triangles = recorder
            .log_surface(
                BASE_SURFACE,
                &cap,
                (-40.0, 40.0),
                (-40.0, 40.0),
                9,
                [64, 160, 255, 128],
            )
            .unwrap();
        assert_eq!(triangles, 2 * 8 * 8);
        for entity in [PATH_FORWARD, PATH_REVERSE, PATH_INTERPOLATED, PATH_FINAL] {
            recorder.log_path(entity, &circle(15.0, 40)).unwrap();
        }
    }

    /// Step 3: joints, tool poses and a scalar at three times, then the executed path.
    fn log_the_execution(recorder: &Recorder) {
        recorder.set_step(3);
        for (i, t_s) in [0.0, 0.5, 1.0].into_iter().enumerate() {
            let angle = 0.1 * i as f64;
            recorder
                .log_joints(t_s, &[angle, -angle, 0.2, 0.0, -1.0, angle])
                .unwrap();
            let base_from_tcp = Isometry3::translation(700.0 + 10.0 * angle, 0.0, 100.0);
            recorder.log_tool_pose(t_s, &base_from_tcp).unwrap();
            recorder
                .log_scalar_at(&scalar_entity("speed_mm_s"), t_s, 20.0)
                .unwrap();
        }
        recorder.log_path(BASE_EXECUTED, &circle(15.1, 40)).unwrap();
    }

    /// Step 4: the metrics table and one metric.
    fn log_the_metrics(recorder: &Recorder) {
        recorder.set_step(4);
        recorder
            .log_metrics_markdown("| metric | value |\n|---|---|\n| closure gap | 0.02 mm |")
            .unwrap();
        recorder.log_metric("closure_gap_mm", 0.02).unwrap();
    }

    /// Every entity logged above holds its archetype.
    fn assert_every_kind_is_read_back(summary: &RecordingSummary) {
        let expected: [(&str, &str); 23] = [
            (WORLD_WORKPIECE, "Mesh3D"),
            (WORLD_TABLE, "Mesh3D"),
            (BASE, "Transform3D"),
            ("truth/cameras/cam0", "Transform3D"),
            ("truth/cameras/cam0", "Pinhole"),
            ("cameras/cam0/frame", "Image"),
            ("cameras/cam0/blobs", "Points2D"),
            (BASE_SPOTS, "Points3D"),
            (BASE_SURFACE, "Mesh3D"),
            ("base/paths/forward", "LineStrips3D"),
            ("base/paths/reverse", "LineStrips3D"),
            ("base/paths/interpolated", "LineStrips3D"),
            ("base/paths/final", "LineStrips3D"),
            (BASE_EXECUTED, "LineStrips3D"),
            ("arm/joints/J1", "Scalars"),
            ("arm/joints/J6", "Scalars"),
            (BASE_TOOL, "Transform3D"),
            (BASE_TOOL, "TransformAxes3D"),
            ("scalars/view_rms_px", "Scalars"),
            ("scalars/speed_mm_s", "Scalars"),
            (METRICS, "TextDocument"),
            ("metrics/closure_gap_mm", "Scalars"),
            ("", "ViewCoordinates"),
        ];
        for (entity, archetype) in expected {
            let found = summary.entities.get(entity).unwrap_or_else(|| {
                panic!(
                    "entity `{entity}` missing from {:?}",
                    summary.entities.keys()
                )
            });
            assert!(
                found.archetypes.contains(archetype),
                "`{entity}` holds {:?}, not {archetype}",
                found.archetypes
            );
        }
    }

    /// The joints' rows and timelines, and data logged without a time kept off the time line.
    fn assert_each_entity_has_its_rows_and_timelines(summary: &RecordingSummary) {
        for joint in 0..6 {
            let entity = &summary.entities[&joint_entity(joint)];
            assert_eq!(entity.rows, 3, "{}", joint_entity(joint));
            assert!(entity.timelines.contains(TIMELINE_TIME));
            assert!(entity.timelines.contains(TIMELINE_STEP));
        }
        // Data logged without a time must not pick up the time of an earlier call.
        let spots = &summary.entities[BASE_SPOTS];
        assert_eq!(
            spots
                .timelines
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            ["step"]
        );
        let executed = &summary.entities[BASE_EXECUTED];
        assert!(!executed.timelines.contains(TIMELINE_TIME));
        assert_eq!(summary.entities[BASE_TOOL].rows, 6);
    }

    #[test]
    fn a_recorder_dropped_without_finish_still_leaves_a_readable_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("aborted.rrd");
        {
            let recorder = Recorder::create(&path, "geoloop").unwrap();
            recorder
                .log_points3d(BASE_SPOTS, &circle(5.0, 3), 1.0, [0, 0, 255, 255])
                .unwrap();
        }
        let summary = read_recording(&path).unwrap();
        assert_eq!(summary.entities[BASE_SPOTS].rows, 1);
    }

    #[test]
    fn an_unwritable_path_is_a_create_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no_such_folder").join("run.rrd");
        let error = Recorder::create(&path, "geoloop").unwrap_err();
        let message = error.to_string();
        assert!(matches!(error, RecordError::Create { .. }), "{error:?}");
        assert!(
            message.starts_with(&format!(
                "cannot create recording file {}: ",
                path.display()
            )),
            "{message}"
        );
        assert!(
            message.ends_with("pass a path in an existing, writable folder"),
            "{message}"
        );
    }

    #[test]
    fn a_file_that_is_not_rrd_is_a_read_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("not.rrd");
        std::fs::write(&path, b"this is not a recording").unwrap();
        let message = read_recording(&path).unwrap_err().to_string();
        assert!(
            message.starts_with(&format!(
                "cannot read recording {}: not an .rrd stream",
                path.display()
            )),
            "{message}"
        );
        let missing = dir.path().join("missing.rrd");
        assert!(matches!(
            read_recording(&missing),
            Err(RecordError::Read { .. })
        ));
    }

    #[test]
    fn bad_input_is_refused_with_messages_that_name_it() {
        let dir = tempfile::tempdir().unwrap();
        let recorder = Recorder::create(dir.path().join("bad.rrd"), "geoloop").unwrap();
        let color = [1, 2, 3, 255];
        let cases: Vec<(Result<(), RecordError>, &str)> = vec![
            (
                recorder.log_mesh("world/x", &SQUARE_MM, None, &[0, 1, 4], color),
                "invalid mesh for `world/x`: indices[2] = 4 points past the 4 vertices",
            ),
            (
                recorder.log_mesh("world/x", &SQUARE_MM, None, &[0, 1], color),
                "invalid mesh for `world/x`: 2 triangle indices; accepted: a non-zero multiple of 3",
            ),
            (
                recorder.log_mesh(
                    "world/x",
                    &SQUARE_MM,
                    Some(&[[0.0, 0.0, 1.0]]),
                    &SQUARE_INDICES,
                    color,
                ),
                "invalid mesh for `world/x`: 1 normals for 4 vertices; give one normal per vertex or none",
            ),
            (
                recorder.log_mesh("world/x", &[], None, &SQUARE_INDICES, color),
                "invalid mesh for `world/x`: no vertex positions given",
            ),
            (
                recorder.log_points3d(BASE_SPOTS, &[Point3::new(0.0, f64::NAN, 0.0)], 1.0, color),
                "invalid value for `base/spots`: points_mm[0] = NaN; accepted: finite coordinates (within f32 range)",
            ),
            (
                recorder.log_points2d("cameras/cam0/blobs", &[Point2::new(1.0, 2.0)], 0.0),
                "invalid value for `cameras/cam0/blobs`: radius_px = 0; accepted: a finite radius > 0",
            ),
            (
                recorder.log_joints(-1.0, &[0.0; 6]),
                "invalid value for `arm/joints`: t_s = -1; accepted: a finite time >= 0 s",
            ),
            (
                recorder.log_joints(0.0, &[0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0]),
                "invalid value for `arm/joints/J3`: angle_rad = inf; accepted: a finite angle",
            ),
            (
                recorder.log_camera("cam0", &Isometry3::identity(), 640, 480, -5.0),
                "invalid value for `truth/cameras/cam0`: focal_px = -5; accepted: a finite focal length > 0 px",
            ),
            (
                recorder.log_path("base//paths", &[]),
                "invalid entity path `base//paths`: it has an empty part (leading, trailing or doubled `/`); use `/`-separated names such as `base/spots`",
            ),
            (
                recorder.log_scalar("metrics/gap mm", 1.0),
                "invalid entity path `metrics/gap mm`: only ASCII letters, digits, `_`, `-`, `.` and `/` are accepted; use `/`-separated names such as `base/spots`",
            ),
            (
                recorder.log_frame("cameras/cam0/frame", &GrayImage::new(0, 0)),
                "invalid value for `cameras/cam0/frame`: frame size (width_px * height_px) = 0; accepted: an image of at least 1 x 1 px",
            ),
        ];
        for (result, message) in cases {
            assert_eq!(result.unwrap_err().to_string(), message);
        }
        recorder.finish().unwrap();
    }

    #[test]
    fn the_observer_keeps_its_first_error_for_finish() {
        use crate::maneuver::{LocatedSpot, ManeuverObserver};
        let dir = tempfile::tempdir().unwrap();
        let recorder = Recorder::create(dir.path().join("bad.rrd"), "geoloop").unwrap();
        let mut observer = RecordingObserver::new(&recorder);
        let bad = |x_mm: f64| LocatedSpot {
            point_in_base: Point3::new(x_mm, 0.0, 0.0),
            residual_px: 0.1,
            pixels: vec![None, None],
        };
        observer.located_spots(&[bad(f64::NAN)]);
        observer.located_spots(&[bad(f64::INFINITY)]);
        assert_eq!(
            observer.finish().unwrap_err().to_string(),
            "invalid value for `base/spots`: points_mm[0] = NaN; accepted: finite coordinates (within f32 range)"
        );
        recorder.finish().unwrap();
    }
}
