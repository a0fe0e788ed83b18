//! Planner benchmarks: the `paper` strategy on the R = 120 mm sphere with the 30 mm square
//! (target median < 1 ms), the other strategies for comparison, the naive tracing cost per
//! millimetre of path (a 100 mm geodesic traced with the default integrator), and the surface
//! fits of 49 spots on that sphere (each model's fit, and the `paper` square mapped on it), and
//! the Ø 50 mm circle against the 30 mm square on the spline fit.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use geoloop::cad::CadPath;
use geoloop::geodesic::{Integrator, state_from_direction, trace};
use geoloop::maneuver::FitChoice;
use geoloop::maneuver::fit::fit_surface;
use geoloop::plan::{PlanSettings, Strategy, map_path};
use geoloop::surface::SphereCap;
use nalgebra::{Point3, Vector3};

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

/// 49 spots on the R = 120 mm sphere, the 14 mm grid of `sphere_square60`, with a fixed
/// pseudo-random height scatter of up to 0.03 mm.
fn sphere_spots() -> Vec<Point3<f64>> {
    let radius_mm = 120.0f64;
    let mut spots = Vec::new();
    for i in -3..=3 {
        for j in -3..=3 {
            let (x, y) = (f64::from(i) * 14.0, f64::from(j) * 14.0);
            let scatter_mm = 0.03 * (f64::from(7 * i + j) * 12.9898).sin();
            let z = (radius_mm * radius_mm - x * x - y * y).sqrt() - radius_mm;
            spots.push(Point3::new(x, y, z + scatter_mm));
        }
    }
    spots
}

fn surface_fits(c: &mut Criterion) {
    let spots = sphere_spots();
    let cad = square30();
    let settings = PlanSettings::default();
    let choices = [
        ("spline", FitChoice::Spline),
        ("quadratic", FitChoice::Quadratic),
        ("moving_15mm", FitChoice::Moving { bandwidth_mm: 15.0 }),
        ("auto", FitChoice::Auto { bandwidth_mm: 25.0 }),
    ];
    let mut group = c.benchmark_group("fit_49_spots");
    for (name, choice) in choices {
        group.bench_function(name, |b| {
            b.iter(|| fit_surface(black_box(&spots), &choice).expect("fit"))
        });
    }
    group.finish();
    let mut group = c.benchmark_group("paper_square30_on_the_fit");
    for (name, choice) in choices.iter().take(3) {
        let fit = fit_surface(&spots, choice).expect("fit");
        group.bench_function(*name, |b| {
            b.iter(|| {
                map_path(
                    &fit.surface,
                    [0.0, 0.0],
                    &Vector3::x(),
                    black_box(&cad),
                    Strategy::Paper,
                    &settings,
                )
                .expect("map")
            })
        });
    }
    group.finish();
}

/// The Ø 50 mm circle (scenes/paths/circle50.dxf, one arc) against the 30 mm square, both
/// mapped with `paper` on the spline fit of the 49 spots: the circle, centred on the grid, runs
/// from (25, 0) mm. Target: the circle within 2x of the square.
fn circle_against_square(c: &mut Criterion) {
    let spots = sphere_spots();
    let fit = fit_surface(&spots, &FitChoice::Spline).expect("fit");
    let square = square30();
    let circle =
        CadPath::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/paths/circle50.dxf"))
            .expect("scenes/paths/circle50.dxf");
    let settings = PlanSettings::default();
    let mut group = c.benchmark_group("paper_on_the_spline_fit");
    for (name, cad, start) in [
        ("square30", &square, [0.0, 0.0]),
        ("circle50", &circle, [25.0, 0.0]),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                map_path(
                    &fit.surface,
                    start,
                    &Vector3::x(),
                    black_box(cad),
                    Strategy::Paper,
                    &settings,
                )
                .expect("map")
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    strategies,
    tracing_per_mm,
    surface_fits,
    circle_against_square
);
criterion_main!(benches);
