//! The whole maneuver of the default scene (scenes/sphere_square30.toml, paper strategy) on the
//! twin, as `geoloop run` does it: twin start-up (meshes, renderer, RMI server), view
//! calibration, characterization, fit, start, mapping, motion and the evaluation against the
//! twin's ground truth (benches/plan.rs times the mapping alone; `geoloop run` prints each
//! step's share). Run: `cargo bench --bench maneuver -- --warm-up-time 1 --measurement-time 30`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::cad::CadPath;
use geoloop::cell::CellSession;
use geoloop::maneuver::{ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::truth::evaluate::evaluate_on_twin;
use geoloop::sim::{SimCell, SimCellConfig};

fn bench_maneuver(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = Scene::load(root.join("scenes/sphere_square30.toml")).unwrap();
    let cad = CadPath::load(&scene.job.path_file).unwrap();
    let settings = ManeuverSettings::from_scene_with_cad(&scene, cad, Strategy::Paper).unwrap();
    let mut group = c.benchmark_group("maneuver");
    group.sample_size(10);
    group.bench_function("sphere_square30_paper_whole_run", |b| {
        b.iter(|| {
            let cell = SimCell::new(scene.clone(), SimCellConfig::default()).unwrap();
            let mut session = CellSession::connect(cell)
                .unwrap()
                .activate()
                .map_err(|(_, error)| error)
                .unwrap();
            let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
            let truth = session.backend().truth();
            let executed = truth.executed_path(&report.motion);
            black_box(evaluate_on_twin(&scene, &settings, &report, &executed).unwrap())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_maneuver);
criterion_main!(benches);
