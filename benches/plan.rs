//! Planner benchmarks: the `paper` strategy on the R = 120 mm sphere with the 30 mm square
//! (target median < 1 ms), the other strategies for comparison, and the naive tracing cost per
//! millimetre of path (a 100 mm geodesic traced with the default integrator).

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use geoloop::cad::CadPath;
use geoloop::geodesic::{Integrator, state_from_direction, trace};
use geoloop::plan::{PlanSettings, Strategy, map_path};
use geoloop::surface::SphereCap;
use nalgebra::Vector3;

fn square30() -> CadPath {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/paths/square30.toml");
    CadPath::load(&file).expect("scenes/paths/square30.toml")
}

fn strategies(c: &mut Criterion) {
    let sphere = SphereCap::new(120.0).expect("sphere");
    let cad = square30();
    let settings = PlanSettings::default();
    let mut group = c.benchmark_group("sphere_square30");
    for strategy in Strategy::ALL {
        group.bench_function(strategy.name(), |b| {
            b.iter(|| {
                map_path(
                    &sphere,
                    [0.0, 0.0],
                    &Vector3::x(),
                    black_box(&cad),
                    strategy,
                    &settings,
                )
                .expect("map")
            })
        });
    }
    group.finish();
}

fn tracing_per_mm(c: &mut Criterion) {
    let sphere = SphereCap::new(120.0).expect("sphere");
    let start =
        state_from_direction(&sphere, 0.0, 0.0, &Vector3::new(1.0, 0.3, 0.0)).expect("start");
    let length_mm = 100.0;
    let mut group = c.benchmark_group("trace_100mm");
    // Throughput in "elements" = millimetres: criterion reports the time per mm.
    group.throughput(Throughput::Elements(length_mm as u64));
    for (name, integrator, spacing) in [
        ("dormand_prince", Integrator::default(), None),
        (
            "dormand_prince_1mm_points",
            Integrator::default(),
            Some(1.0),
        ),
        ("rk4_0.5mm", Integrator::Rk4 { step_mm: 0.5 }, None),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                trace(&sphere, black_box(start), length_mm, &integrator, spacing).expect("trace")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, strategies, tracing_per_mm);
criterion_main!(benches);
