//! The accuracy targets, held on the twin with its default noise and arm errors: trace
//! error under 0.2 mm for `paper` and `balanced`, the largest height error under 0.3 mm, the
//! ridged panel's orientation error under 1.5 degrees and the pipe elbow's under 1 degree. The
//! figures are the twin's ground truth (`sim::truth::evaluate`: the executed tool path of the
//! simulated arm against the exact surface or the true mesh), which the planner never reads.
//!
//! The scenes as shipped run on every `cargo test`; the statistical check (the 95th
//! percentile over 12 seeds of the arm's errors and the cameras' noise, every shipped scene,
//! both strategies: 216 runs, about 2 minutes on 2 cores) runs with `-- --ignored`.

use std::path::Path;

use geoloop::cad::CadPath;
use geoloop::maneuver::NoObserver;
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sweep::{Perturbation, PerturbationRanges, RunMetrics, VarySet, run_trial};

/// A scene's targets: trace error, height error and orientation error.
#[derive(Clone, Copy)]
struct Targets {
    scene: &'static str,
    trace_mm: f64,
    height_mm: f64,
    orientation_deg: f64,
}

const fn targets(scene: &'static str, orientation_deg: f64) -> Targets {
    Targets {
        scene,
        trace_mm: 0.2,
        height_mm: 0.3,
        orientation_deg,
    }
}

/// Every shipped scene's targets (orientation: the figures for the ridged panel and
/// the pipe elbow; elsewhere no target, so the loosest).
const SHIPPED: [Targets; 9] = [
    targets("sphere_square30", 90.0),
    targets("sphere_square60", 90.0),
    targets("plate_cylinder", 90.0),
    targets("plate_dome", 90.0),
    targets("plate_saddle", 90.0),
    targets("wavy_plate", 90.0),
    targets("ridged_panel", 1.5),
    targets("pipe_elbow", 1.0),
    targets("lrmate_dome", 90.0),
];

/// One run of `scene` with `strategy`, perturbed by the draws of `seed` (arm and noise) when
/// given.
fn run(scene: &str, strategy: Strategy, seed: Option<u64>) -> RunMetrics {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = Scene::load(root.join(format!("scenes/{scene}.toml"))).unwrap();
    let cad = CadPath::load(&scene.job.path_file).unwrap();
    let twin = match seed {
        Some(seed) => Perturbation::draw(
            seed,
            &VarySet::parse("arm,noise").unwrap(),
            scene.cameras.len(),
            &PerturbationRanges::default(),
        )
        .apply(&scene)
        .unwrap(),
        None => scene,
    };
    run_trial(&twin, cad, strategy, &mut NoObserver, None)
        .unwrap()
        .metrics()
}

fn check(t: &Targets, strategy: Strategy, m: &RunMetrics) -> Vec<String> {
    let mut misses = Vec::new();
    let trace = m.trace_error_mm.unwrap_or(f64::INFINITY);
    if trace >= t.trace_mm {
        misses.push(format!("{} {strategy}: trace {trace:.3} mm", t.scene));
    }
    if m.max_height_error_mm >= t.height_mm {
        misses.push(format!(
            "{} {strategy}: height {:.3} mm",
            t.scene, m.max_height_error_mm
        ));
    }
    if m.max_orientation_error_deg >= t.orientation_deg {
        misses.push(format!(
            "{} {strategy}: orientation {:.3} deg",
            t.scene, m.max_orientation_error_deg
        ));
    }
    misses
}

#[test]
fn the_targets_hold_on_the_hardest_shipped_scenes() {
    let mut misses = Vec::new();
    for (scene, strategies) in [
        (
            "sphere_square60",
            &[Strategy::Paper, Strategy::Balanced][..],
        ),
        ("ridged_panel", &[Strategy::Paper][..]),
        ("pipe_elbow", &[Strategy::Paper, Strategy::Balanced][..]),
    ] {
        let t = SHIPPED.iter().find(|t| t.scene == scene).unwrap();
        for &strategy in strategies {
            let m = run(scene, strategy, None);
            println!(
                "{scene} {strategy}: trace {:?} mm, height {:.3} mm, orientation {:.3} deg",
                m.trace_error_mm, m.max_height_error_mm, m.max_orientation_error_deg
            );
            misses.extend(check(t, strategy, &m));
        }
    }
    assert!(misses.is_empty(), "targets missed: {misses:#?}");
}

/// The 95th percentile (nearest rank) of `values`.
fn p95(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let rank = (0.95 * values.len() as f64).ceil() as usize;
    values[rank.clamp(1, values.len()) - 1]
}

#[test]
#[ignore = "216 runs, about 2 minutes on 2 cores: cargo test --test suite accuracy_targets -- --ignored"]
fn the_targets_hold_at_the_95th_percentile_over_12_seeds_on_every_shipped_scene() {
    let strategies = [Strategy::Paper, Strategy::Balanced];
    let jobs: Vec<(usize, Strategy, u64)> = (0..SHIPPED.len())
        .flat_map(|t| {
            strategies
                .iter()
                .flat_map(move |&s| (1..=12).map(move |seed| (t, s, seed)))
        })
        .collect();
    // The runs on every core (each its own twin and renderer), gathered in the jobs' order.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&(t, strategy, seed)) = jobs.get(k) else {
                        break;
                    };
                    let m = run(SHIPPED[t].scene, strategy, Some(seed));
                    done.lock().unwrap().push((k, m));
                }
            });
        }
    });
    let mut done = done.into_inner().unwrap();
    done.sort_by_key(|(k, _)| *k);
    let mut misses = Vec::new();
    for (t, targets) in SHIPPED.iter().enumerate() {
        for strategy in strategies {
            let runs: Vec<&RunMetrics> = done
                .iter()
                .filter(|(k, _)| jobs[*k].0 == t && jobs[*k].1 == strategy)
                .map(|(_, m)| m)
                .collect();
            let mut trace: Vec<f64> = runs
                .iter()
                .map(|m| m.trace_error_mm.unwrap_or(f64::INFINITY))
                .collect();
            let mut height: Vec<f64> = runs.iter().map(|m| m.max_height_error_mm).collect();
            let mut orientation: Vec<f64> =
                runs.iter().map(|m| m.max_orientation_error_deg).collect();
            let p95 = RunMetrics {
                trace_error_mm: Some(p95(&mut trace)),
                max_height_error_mm: p95(&mut height),
                max_orientation_error_deg: p95(&mut orientation),
                ..runs[0].clone()
            };
            println!(
                "{} {strategy}: p95 over {} seeds: trace {:?} mm, height {:.3} mm, orientation {:.3} deg",
                targets.scene,
                runs.len(),
                p95.trace_error_mm,
                p95.max_height_error_mm,
                p95.max_orientation_error_deg
            );
            misses.extend(check(targets, strategy, &p95));
        }
    }
    assert!(misses.is_empty(), "p95 targets missed: {misses:#?}");
}
