//! Which step amplifies the one-gray-level difference between Mesa's GL and
//! Vulkan frames into a different trace error? The same scene and seeds, run once per backend
//! on the deterministic twin; every stage's output compared. A printing diagnosis (ignored:
//! needs both Mesa backends; run with `cargo test --test suite backend_sensitivity -- --ignored
//! --nocapture`), plus the acceptance check that the trace errors agree within 0.02 mm.

use geoloop::cad::CadPath;
use geoloop::maneuver::NoObserver;
use geoloop::plan::Strategy;
use geoloop::robot::ArmGeometry;
use geoloop::scene::Scene;
use geoloop::sim::SimCellConfig;
use geoloop::sweep::{Trial, run_trial_with};
use nalgebra::Point3;

fn trial(scene: &Scene, backends: wgpu::Backends, strategy: Strategy) -> Trial {
    let cad = CadPath::load(&scene.job.path_file).unwrap();
    let config = SimCellConfig {
        backends: Some(backends),
        ..SimCellConfig::default()
    };
    run_trial_with(scene, cad, strategy, config, &mut NoObserver, None).unwrap()
}

/// Largest distance between two point lists of the same length, mm.
fn max_apart(a: &[Point3<f64>], b: &[Point3<f64>]) -> f64 {
    assert_eq!(a.len(), b.len(), "different counts");
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

/// Largest distance from a point of either polyline to the other one, mm.
fn polyline_apart(a: &[Point3<f64>], b: &[Point3<f64>]) -> f64 {
    let to_line = |p: &Point3<f64>, line: &[Point3<f64>]| {
        line.windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let t = ((p - w[0]).dot(&d) / d.norm_squared().max(1e-300)).clamp(0.0, 1.0);
                (p - (w[0] + d * t)).norm()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let one_way =
        |a: &[Point3<f64>], b: &[Point3<f64>]| a.iter().map(|p| to_line(p, b)).fold(0.0, f64::max);
    one_way(a, b).max(one_way(b, a))
}

fn compare(file: &str, strategy: Strategy) -> f64 {
    let scene = Scene::load(file).unwrap();
    let gl = trial(&scene, wgpu::Backends::GL, strategy);
    let vk = trial(&scene, wgpu::Backends::VULKAN, strategy);
    println!("{file} ({strategy}): {} vs {}", gl.adapter, vk.adapter);
    let start_in_base = gl.report.start.start_in_base;
    for (camera, (a, b)) in gl
        .report
        .calibration
        .views
        .iter()
        .zip(&vk.report.calibration.views)
        .enumerate()
    {
        println!(
            "  views, camera {camera}: start point projects {:.4} px apart; rms {:.4} / {:.4} px",
            (a.project(&start_in_base) - b.project(&start_in_base)).norm(),
            a.estimate().rms_residual_px,
            b.estimate().rms_residual_px
        );
    }
    let spots = |t: &Trial| -> Vec<Point3<f64>> {
        t.report.spots.iter().map(|s| s.point_in_base).collect()
    };
    if gl.report.spots.len() == vk.report.spots.len() {
        println!(
            "  spots: {} located, at most {:.4} mm apart",
            gl.report.spots.len(),
            max_apart(&spots(&gl), &spots(&vk))
        );
    } else {
        println!(
            "  spots: {} vs {} located",
            gl.report.spots.len(),
            vk.report.spots.len()
        );
    }
    println!(
        "  fit rms {:.4} / {:.4} mm; start {:.4} mm apart, heading {:.4} deg apart",
        gl.report.fit.rms_mm,
        vk.report.fit.rms_mm,
        (gl.report.start.start_in_base - vk.report.start.start_in_base).norm(),
        gl.report
            .start
            .direction_in_base
            .angle(&vk.report.start.direction_in_base)
            .to_degrees()
    );
    let mapped = |t: &Trial| -> Vec<Point3<f64>> {
        t.report
            .mapped
            .tool_poses()
            .iter()
            .map(|p| Point3::from(p.base_from_tcp.translation.vector))
            .collect()
    };
    println!(
        "  mapped path: at most {:.4} mm apart",
        max_apart(&mapped(&gl), &mapped(&vk))
    );
    let nominal = ArmGeometry::arcmate_100ib();
    let commanded = |t: &Trial| -> Vec<Point3<f64>> {
        t.report
            .motion
            .path_indices()
            .iter()
            .map(|&k| {
                let joints = t.report.motion.trajectory.waypoints[k].joints_rad;
                Point3::from(
                    nominal
                        .base_from_tcp(&joints, &t.settings.tool)
                        .translation
                        .vector,
                )
            })
            .collect()
    };
    let (a, b) = (commanded(&gl), commanded(&vk));
    if a.len() == b.len() {
        println!(
            "  commanded path after the correction: at most {:.4} mm apart",
            max_apart(&a, &b)
        );
    }
    println!(
        "  executed path (the true arm's samples): at most {:.4} mm apart; heading fitted {:.4} / {:.4} deg from the first 3 mm's",
        polyline_apart(
            &gl.evaluation.executed_feet_in_base,
            &vk.evaluation.executed_feet_in_base
        ),
        gl.evaluation.trace_heading_fit_deg.unwrap(),
        vk.evaluation.trace_heading_fit_deg.unwrap()
    );
    let (ta, tb) = (
        gl.evaluation.trace_error_mm.unwrap(),
        vk.evaluation.trace_error_mm.unwrap(),
    );
    println!(
        "  trace error {ta:.4} / {tb:.4} mm; closure gap {:.4} / {:.4} mm",
        gl.evaluation.closure_gap_mm, vk.evaluation.closure_gap_mm
    );
    (ta - tb).abs()
}

#[test]
#[ignore = "needs both Mesa backends (GL and Vulkan); prints the diagnosis"]
fn gl_and_vulkan_frames_give_the_same_trace_error_within_0_02_mm() {
    let mut worst: f64 = 0.0;
    for file in ["scenes/sphere_square30.toml", "scenes/sphere_square60.toml"] {
        worst = worst.max(compare(file, Strategy::Paper));
    }
    println!("largest trace-error difference between the backends: {worst:.4} mm");
    assert!(worst < 0.02, "{worst} mm");
}
