//! Diagnosis of the laser spots' location (ignored, prints only: `cargo test --test
//! suite spot_diagnosis -- --ignored --nocapture`): each located spot against the true laser
//! hit it stands for, in the image (detected centroid minus the true projection of the hit)
//! and in space (located point minus the hit, in the planner's frame), split into the
//! surface's normal and its tangent plane; then the views' own part: their prediction of the
//! hit's pixels, and eq 3 on the true pixels. Each scene runs as shipped, with the arm ideal,
//! and with the arm and the noise ideal. What it showed: the pixels are within
//! 0.05 px, the spots' error is the views' frame, and most of it goes with the arm.

use geoloop::cell::CellSession;
use geoloop::maneuver::CameraView;
use geoloop::maneuver::{
    IdealStage, IdealStages, ManeuverSettings, NoObserver, StageTruth, run_maneuver,
};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::truth::oracle::{TwinTruth, ideal_scene};
use geoloop::sim::{SimCell, SimCellConfig};
use geoloop::surface::SurfaceModel;
use geoloop::sweep::{Perturbation, PerturbationRanges, VarySet};
use geoloop::vision::flattening::{FlattenedView, locate_flattened};
use nalgebra::{Vector2, Vector3};

fn diagnose(file: &str, scene: &Scene, ideal: IdealStages) {
    let scene = ideal_scene(scene, ideal);
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    let oracle = TwinTruth::new(
        &scene,
        &settings,
        IdealStages::default().with(IdealStage::Spots),
    )
    .unwrap();
    let truth = session.backend().truth();
    let base_from_world = truth.world_from_base.inverse();
    let beams = truth.world.laser_beams();
    eprintln!(
        "== {file} ideal {:?}: {} spots",
        ideal.names(),
        report.spots.len()
    );
    let cams = truth.cameras.len();
    let mut pix_sum = vec![Vector2::zeros(); cams];
    let mut pix_sq = vec![0.0; cams];
    let mut n_pix = vec![0usize; cams];
    let mut model_sum = vec![Vector2::zeros(); cams];
    let mut model_n = 0.0;
    let (mut sum_n, mut sq_n, mut sq_t, mut sum_t) = (0.0, 0.0, 0.0, Vector3::zeros());
    for spot in &report.spots {
        let Some(hit_planner) = oracle.laser_hit(&spot.point_in_base) else {
            eprintln!("no hit near {:?}", spot.point_in_base);
            continue;
        };
        // the true hit whose projection in the first camera that saw the spot is nearest
        let (cam, seen) = spot
            .pixels
            .iter()
            .enumerate()
            .find_map(|(c, p)| p.map(|p| (c, p)))
            .unwrap();
        let beam = beams
            .iter()
            .filter_map(|b| b.hit.as_ref().map(|h| (b, h)))
            .min_by(|a, b| {
                let da = (truth.cameras[cam].project(&a.1.point_in_world).unwrap() - seen).norm();
                let db = (truth.cameras[cam].project(&b.1.point_in_world).unwrap() - seen).norm();
                da.total_cmp(&db)
            })
            .unwrap();
        let hit_world = beam.1.point_in_world;
        let surface = truth.world.workpiece_surface_point(&hit_world);
        let normal_base = base_from_world * surface.normal;
        let slope_deg = surface.normal.z.acos().to_degrees();
        let err = spot.point_in_base - hit_planner;
        let en = err.dot(&normal_base);
        let et = err - normal_base.into_inner() * en;
        sum_n += en;
        sq_n += en * en;
        sq_t += et.norm_squared();
        sum_t += et;
        let mut line = format!(
            "r{} c{} slope {:5.1} err n {:+.3} t [{:+.3} {:+.3} {:+.3}] mm; px",
            beam.0.row, beam.0.col, slope_deg, en, et.x, et.y, et.z
        );
        for (c, pixel) in spot.pixels.iter().enumerate() {
            if let (Some(p), Some(t)) = (pixel, truth.cameras[c].project(&hit_world)) {
                let d = p - t;
                pix_sum[c] += d;
                pix_sq[c] += d.norm_squared();
                n_pix[c] += 1;
                line += &format!(" c{c} [{:+.3} {:+.3}]", d.x, d.y);
            }
        }
        // the views' own error at the hit: their prediction of the true hit's pixels, and
        // eq 3 (flattened) on the true pixels
        let views: Vec<FlattenedView> = report
            .calibration
            .views
            .iter()
            .map(|v| match v {
                CameraView::Flattened(f) => *f,
                CameraView::Orthographic(_) => panic!("flattened views expected"),
            })
            .collect();
        let true_pixels: Vec<_> = truth
            .cameras
            .iter()
            .map(|c| c.project(&hit_world).unwrap())
            .collect();
        line += "; model px";
        for (c, view) in views.iter().enumerate() {
            let d = view.project(&hit_planner) - true_pixels[c];
            model_sum[c] += d;
            line += &format!(" c{c} [{:+.3} {:+.3}]", d.x, d.y);
        }
        let from_true = locate_flattened(&views, &true_pixels, &settings.flattening).unwrap();
        let e = from_true.point_in_base - hit_planner;
        let e_n = e.dot(&normal_base);
        model_n += e_n;
        line += &format!(
            "; from true px n {:+.3} |t| {:.3}",
            e_n,
            (e - normal_base.into_inner() * e_n).norm()
        );
        eprintln!("{line}");
    }
    // The executed tool in the views' frame: each path waypoint's true tool point, seen at its
    // true pixels and located with the views, against the fitted surface; and its true height.
    let views: Vec<FlattenedView> = report
        .calibration
        .views
        .iter()
        .filter_map(|v| match v {
            CameraView::Flattened(f) => Some(*f),
            CameraView::Orthographic(_) => None,
        })
        .collect();
    let (mut h_view, mut h_true, mut count) = (0.0, 0.0, 0.0);
    for index in report.motion.path_indices() {
        let joints = report.motion.trajectory.waypoints[index].joints_rad;
        let tcp_base =
            truth.true_geometry.base_from_tcp(&joints, truth.tool) * nalgebra::Point3::origin();
        let tcp_world = truth.world_from_base * tcp_base;
        let pixels: Vec<_> = truth
            .cameras
            .iter()
            .map(|c| c.project(&tcp_world).unwrap())
            .collect();
        let located = locate_flattened(&views, &pixels, &settings.flattening)
            .unwrap()
            .point_in_base;
        // Height along the fit's normal: the foot found by stepping along the tangent plane.
        let surface = &report.fit.surface;
        let local = surface.local_from_base_point(&located);
        let (mut x, mut y, mut h) = (local.x, local.y, f64::NAN);
        for _ in 0..8 {
            let (Ok(p), Ok(n)) = (surface.point_in_local(x, y), surface.normal_in_local(x, y))
            else {
                break;
            };
            let d = local - p;
            h = d.dot(&n);
            let t = d - n.into_inner() * h;
            x += t.x;
            y += t.y;
        }
        if h.is_nan() {
            continue;
        }
        h_view += h;
        h_true += truth.world.workpiece_surface_point(&tcp_world).height_mm;
        count += 1.0;
    }
    // The lever with perfect pixels: at every 10th path waypoint, the markers' and the tool
    // point's offsets (located from their true pixels with the views, minus nominal FK).
    let markers: Vec<nalgebra::Point3<f64>> = settings.marker_layout.positions_in_flange();
    let tcp_in_flange = nalgebra::Point3::from(settings.tool.flange_from_tcp.translation.vector);
    let locate_true = |joints: &geoloop::cell::JointsRad, p: &nalgebra::Point3<f64>| {
        let world = truth.world_from_base * (truth.true_geometry.base_from_flange(joints) * p);
        let pixels: Vec<_> = truth
            .cameras
            .iter()
            .map(|c| c.project(&world).unwrap())
            .collect();
        locate_flattened(&views, &pixels, &settings.flattening)
            .unwrap()
            .point_in_base
            - settings.arm.base_from_flange(joints) * p
    };
    // Over a set of poses: each marker's mean offset from the markers' mean, and the tool
    // point's.
    let pattern = |poses: &[geoloop::cell::JointsRad], label: &str| {
        let mut biases = vec![Vector3::zeros(); markers.len()];
        let mut lever = Vector3::zeros();
        for joints in poses {
            let d: Vec<Vector3<f64>> = markers.iter().map(|m| locate_true(joints, m)).collect();
            let c = d.iter().sum::<Vector3<f64>>() / d.len() as f64;
            for (b, dk) in biases.iter_mut().zip(&d) {
                *b += dk - c;
            }
            lever += locate_true(joints, &tcp_in_flange) - c;
        }
        let n = poses.len() as f64;
        eprintln!(
            "perfect pixels{label}: marker biases {:.4?}; tool point minus the markers' mean {:.4?}",
            biases
                .iter()
                .map(|b| (b / n).as_slice().to_vec())
                .collect::<Vec<_>>(),
            (lever / n).as_slice()
        );
    };
    // The calibration poses, solved as the calibration solves them.
    let mut prev = report.home_rad;
    let calibration: Vec<_> = geoloop::maneuver::calibration_poses(&settings.calibration)
        .iter()
        .filter_map(|pose| {
            let joints = settings
                .arm
                .inverse_tcp_nearest(pose, &settings.tool, &settings.limits, &prev)
                .ok()?;
            prev = joints;
            Some(joints)
        })
        .collect();
    pattern(&calibration, " at the calibration poses");
    let path: Vec<_> = report
        .motion
        .path_indices()
        .into_iter()
        .step_by(10)
        .map(|index| report.motion.trajectory.waypoints[index].joints_rad)
        .collect();
    pattern(&path, "");
    eprintln!(
        "tool over the path: height above the fit in the views' frame {:+.4} mm, above the true surface {:+.4} mm (mean of {count})",
        h_view / count,
        h_true / count
    );
    let n = report.spots.len() as f64;
    eprintln!(
        "normal: mean {:+.4} rms {:.4} mm; tangent: mean {:?} rms {:.4} mm",
        sum_n / n,
        (sq_n / n).sqrt(),
        (sum_t / n).as_slice(),
        (sq_t / n).sqrt()
    );
    eprintln!("from the true pixels: normal mean {:+.4} mm", model_n / n);
    for c in 0..cams {
        eprintln!(
            "camera {c}: model pixel error mean [{:+.4} {:+.4}]",
            model_sum[c].x / n,
            model_sum[c].y / n
        );
        let k = n_pix[c] as f64;
        eprintln!(
            "camera {c}: pixel error mean [{:+.4} {:+.4}] rms {:.4} px over {}",
            pix_sum[c].x / k,
            pix_sum[c].y / k,
            (pix_sq[c] / k).sqrt(),
            n_pix[c]
        );
    }
}

#[test]
#[ignore = "prints the diagnosis"]
fn located_spots_against_the_true_hits() {
    // GEOLOOP_DIAGNOSIS_SEED: the pipe elbow with a sweep line's draws of the arm and noise.
    let scenes: Vec<(String, Scene)> = match std::env::var("GEOLOOP_DIAGNOSIS_SEED") {
        Ok(seed) => {
            let scene = Scene::load("scenes/pipe_elbow.toml").unwrap();
            let drawn = Perturbation::draw(
                seed.parse().unwrap(),
                &VarySet::parse("arm,noise").unwrap(),
                scene.cameras.len(),
                &PerturbationRanges::default(),
            )
            .apply(&scene)
            .unwrap();
            let mut drawn = drawn;
            // GEOLOOP_DIAGNOSIS_NOISE: other noise draws of the same size.
            if let Ok(shift) = std::env::var("GEOLOOP_DIAGNOSIS_NOISE") {
                for camera in &mut drawn.cameras {
                    camera.seed = camera.seed.wrapping_add(shift.parse().unwrap());
                }
            }
            vec![(format!("pipe_elbow seed {seed}"), drawn)]
        }
        Err(_) => ["pipe_elbow", "sphere_square30", "ridged_panel"]
            .iter()
            .map(|name| {
                let file = format!("scenes/{name}.toml");
                (file.clone(), Scene::load(file).unwrap())
            })
            .collect(),
    };
    for (name, scene) in &scenes {
        diagnose(name, scene, IdealStages::default());
        if std::env::var_os("GEOLOOP_DIAGNOSIS_NOISE").is_some() {
            continue;
        }
        diagnose(name, scene, IdealStages::default().with(IdealStage::Arm));
        diagnose(
            name,
            scene,
            IdealStages::default()
                .with(IdealStage::Arm)
                .with(IdealStage::Noise),
        );
        diagnose(name, scene, IdealStages::default().with(IdealStage::Noise));
    }
}
