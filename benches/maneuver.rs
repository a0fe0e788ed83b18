//! The whole maneuver of the default scene (scenes/sphere_square30.toml, paper strategy) on the
//! twin, as `geoloop run` does it: twin start-up (meshes, renderer, RMI server), view
//! calibration, characterization, fit, start, mapping, motion and the evaluation against the
//! twin's ground truth (benches/plan.rs times the mapping alone; `geoloop run` prints each
//! step's share); and the same for the 420 mm man-hole of scenes/vessel_manhole.toml (a laser
//! carried by the arm, patches along the 1.32 m outline), whose robot time per step (the
//! twin's simulated clock, the same every run) is printed once before it is timed.
//! Run: `cargo bench --bench maneuver -- --warm-up-time 1 --measurement-time 30`
//! (`-- vessel` for the man-hole alone: ten runs of about a minute each).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::cad::CadPath;
use geoloop::cell::CellSession;
use geoloop::maneuver::{ManeuverReport, ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::truth::evaluate::{Evaluation, evaluate_on_twin};
use geoloop::sim::{SimCell, SimCellConfig};

/// One whole run of `scene` with `settings`: the maneuver and its evaluation.
fn whole_run(scene: &Scene, settings: &ManeuverSettings) -> (ManeuverReport, Evaluation) {
    let cell = SimCell::new(scene.clone(), SimCellConfig::default()).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, error)| error)
        .unwrap();
    let report = run_maneuver(&mut session, settings, &mut NoObserver).unwrap();
    let truth = session.backend().truth();
    let executed = truth.executed_path(&report.motion);
    let evaluation = evaluate_on_twin(scene, settings, &report, &executed).unwrap();
    (report, evaluation)
}

fn bench_maneuver(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut group = c.benchmark_group("maneuver");
    group.sample_size(10);
    for (name, file) in [
        (
            "sphere_square30_paper_whole_run",
            "scenes/sphere_square30.toml",
        ),
        (
            "vessel_manhole_paper_whole_run",
            "scenes/vessel_manhole.toml",
        ),
    ] {
        let scene = Scene::load(root.join(file)).unwrap();
        let cad = CadPath::load(&scene.job.path_file).unwrap();
        let settings = ManeuverSettings::from_scene_with_cad(&scene, cad, Strategy::Paper).unwrap();
        if name.starts_with("vessel") {
            let (report, _) = whole_run(&scene, &settings);
            let steps: Vec<String> = report
                .cycle_s
                .iter()
                .map(|(step, s)| format!("{} {s:.2} s", step.name()))
                .collect();
            eprintln!(
                "{name}: robot time {:.2} s: {}",
                report.cycle_total_s(),
                steps.join(", ")
            );
        }
        group.bench_function(name, |b| b.iter(|| black_box(whole_run(&scene, &settings))));
    }
    group.finish();
}

criterion_group!(benches, bench_maneuver);
criterion_main!(benches);
