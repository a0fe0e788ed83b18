//! Diagnosis of camera-space manipulation (ignored; run with `cargo test --test suite csm_diagnosis -- --nocapture
//! --include-ignored`): true-minus-nominal TCP and marker errors at the calibration poses and at
//! the executed path's poses, what a best affine map fitted to the calibration markers leaves
//! (what one set of orthographic views can absorb at best), what one fitted to the path's own
//! markers leaves, and what a local, per-pose marker offset leaves (maneuver::refine). Prints
//! only; the maneuver_twin tests assert the outcome.

use geoloop::cell::CellSession;
use geoloop::maneuver::{
    ManeuverSettings, NoObserver, WaypointRole, calibration_poses, run_maneuver,
};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::{SimCell, SimCellConfig};
use nalgebra::{DMatrix, Point3, Vector3};

fn fit_affine(from: &[Point3<f64>], to: &[Point3<f64>]) -> DMatrix<f64> {
    let n = from.len();
    let mut a = DMatrix::zeros(n, 4);
    let mut b = DMatrix::zeros(n, 3);
    for i in 0..n {
        for k in 0..3 {
            a[(i, k)] = from[i][k];
            b[(i, k)] = to[i][k];
        }
        a[(i, 3)] = 1.0;
    }
    a.svd(true, true).solve(&b, 1e-12).unwrap()
}
fn apply(m: &DMatrix<f64>, p: &Point3<f64>) -> Vector3<f64> {
    let mut out = Vector3::zeros();
    for k in 0..3 {
        out[k] = m[(0, k)] * p.x + m[(1, k)] * p.y + m[(2, k)] * p.z + m[(3, k)];
    }
    out
}

fn diagnose(file: &str, doubled: bool) {
    let mut scene = Scene::load(file).unwrap();
    if doubled {
        scene.robot.link_error_mm *= 2.0;
        scene.robot.zero_offset_rad *= 2.0;
    }
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    let truth = session.backend().truth();
    let truth_arm = truth.true_geometry.clone();
    let nominal = &settings.arm;
    let tool = &settings.tool;
    let markers: Vec<Point3<f64>> = settings.marker_layout.positions_in_flange();
    // calibration joints
    let mut prev = report.home_rad;
    let mut cal_joints = Vec::new();
    for pose in calibration_poses(&settings.calibration) {
        let j = nominal
            .inverse_tcp_nearest(&pose, tool, &settings.limits, &prev)
            .unwrap();
        cal_joints.push(j);
        prev = j;
    }
    let path_joints: Vec<_> = report
        .motion
        .roles
        .iter()
        .zip(&report.motion.trajectory.waypoints)
        .filter(|(r, _)| matches!(r, WaypointRole::Path { .. }))
        .map(|(_, w)| w.joints_rad)
        .collect();
    let err = |j: &geoloop::cell::JointsRad, p: &Point3<f64>| -> (Point3<f64>, Point3<f64>) {
        (
            nominal.base_from_flange(j) * p,
            truth_arm.base_from_flange(j) * p,
        )
    };
    let tcp = tool.flange_from_tcp.translation.vector.into();
    let (mut nf, mut tf) = (vec![], vec![]);
    for j in &cal_joints {
        for m in &markers {
            let (n, t) = err(j, m);
            nf.push(n);
            tf.push(t);
        }
    }
    let map = fit_affine(&nf, &tf);
    let stats = |name: &str, joints: &[geoloop::cell::JointsRad], p: &Point3<f64>| {
        let res: Vec<Vector3<f64>> = joints
            .iter()
            .map(|j| {
                let (n, t) = err(j, p);
                t.coords - apply(&map, &n)
            })
            .collect();
        let raw: Vec<Vector3<f64>> = joints
            .iter()
            .map(|j| {
                let (n, t) = err(j, p);
                t - n
            })
            .collect();
        let mean = res.iter().sum::<Vector3<f64>>() / res.len() as f64;
        let spread = res.iter().map(|r| (r - mean).norm()).fold(0.0, f64::max);
        let rawmean = raw.iter().sum::<Vector3<f64>>() / raw.len() as f64;
        let rawspread = raw.iter().map(|r| (r - rawmean).norm()).fold(0.0, f64::max);
        eprintln!(
            "{name}: raw mean {:?} spread {:.3}; after cal-affine mean {:?} |{:.3}| spread {:.3}",
            rawmean
                .as_slice()
                .iter()
                .map(|v| (v * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>(),
            rawspread,
            mean.as_slice()
                .iter()
                .map(|v| (v * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>(),
            mean.norm(),
            spread
        );
    };
    eprintln!("== {file} doubled {doubled}");
    stats("cal TCP", &cal_joints, &tcp);
    stats("path TCP", &path_joints, &tcp);
    for (i, m) in markers.iter().enumerate() {
        stats(&format!("cal marker {i}"), &cal_joints, m);
        stats(&format!("path marker {i}"), &path_joints, m);
    }
    // affine fitted to path markers: TCP residual
    let (mut np, mut tp) = (vec![], vec![]);
    for j in &path_joints {
        for m in &markers {
            let (n, t) = err(j, m);
            np.push(n);
            tp.push(t);
        }
    }
    let pmap = fit_affine(&np, &tp);
    let res: Vec<Vector3<f64>> = path_joints
        .iter()
        .map(|j| {
            let (n, t) = err(j, &tcp);
            t.coords - apply(&pmap, &n)
        })
        .collect();
    let mean = res.iter().sum::<Vector3<f64>>() / res.len() as f64;
    let spread = res.iter().map(|r| (r - mean).norm()).fold(0.0, f64::max);
    eprintln!(
        "path-marker affine: path TCP residual mean {:.3} spread {:.3}",
        mean.norm(),
        spread
    );
    // Local correction (camera-space manipulation's per-target skewing, translation part): at
    // each path pose, the TCP residual after the cal-affine minus the mean marker residual of
    // the path poses within `width` rad of joint-space distance (Gaussian weights).
    for width in [0.02, 0.05, 0.1, 0.3] {
        let corrected: Vec<Vector3<f64>> = path_joints
            .iter()
            .map(|jk| {
                let (mut sum, mut wsum) = (Vector3::zeros(), 0.0);
                for j in &path_joints {
                    let d2: f64 = (0..6).map(|i| (j[i] - jk[i]).powi(2)).sum();
                    let w = (-d2 / (2.0 * width * width)).exp();
                    for m in &markers {
                        let (n, t) = err(j, m);
                        sum += w * (t.coords - apply(&map, &n));
                        wsum += w;
                    }
                }
                let (n, t) = err(jk, &tcp);
                t.coords - apply(&map, &n) - sum / wsum
            })
            .collect();
        let mean = corrected.iter().sum::<Vector3<f64>>() / corrected.len() as f64;
        let spread = corrected
            .iter()
            .map(|r| (r - mean).norm())
            .fold(0.0, f64::max);
        let worst = corrected.iter().map(|r| r.norm()).fold(0.0, f64::max);
        eprintln!(
            "local marker-offset correction width {width} rad: TCP residual mean {:.3} spread {:.3} worst {:.3}",
            mean.norm(),
            spread,
            worst
        );
    }
    eprintln!("markers in flange {:?}", markers);
    let tilt = path_joints
        .iter()
        .map(|j| {
            (nominal.base_from_tcp(j, tool).rotation * Vector3::z())
                .angle(&-Vector3::z())
                .to_degrees()
        })
        .fold(0.0, f64::max);
    eprintln!("path max tilt {tilt:.1} deg, tcp in flange {:?}", tcp);
}

#[test]
#[ignore]
fn diagnosis() {
    diagnose("scenes/sphere_square30.toml", true);
    diagnose("scenes/sphere_square60.toml", false);
    diagnose("scenes/pipe_elbow.toml", false);
}
