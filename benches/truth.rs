//! Polyhedral geodesic tracing cost on a mesh of about 200k triangles: a sphere of
//! radius 120 mm cut with 1.34 mm edges (fine cap 150 degrees: a fine cap of 180 degrees gives
//! a degenerate triangle at the far pole); 100 mm geodesics from seeded starts and headings.
//! Criterion reports the time per 100 mm trace and, as elements/s, millimetres per second.
//! Then the planner's strategies on that mesh through the mesh walker (the twin's ideal path):
//! the 30 mm square from near the pole, to compare with `benches/plan.rs` on the exact sphere.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use geoloop::cad::CadPath;
use geoloop::plan::{PlanSettings, Strategy, map_path_on};
use geoloop::sim::truth::mesh_geodesic::MeshSurface;
use geoloop::sim::truth::mesh_walker::MeshWalker;
use geoloop::sim::world::tessellate::{SphereTessellation, sphere_mesh};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn sphere_200k() -> MeshSurface {
    let mesh = sphere_mesh(
        120.0,
        &SphereTessellation {
            fine_edge_mm: 1.34,
            fine_cap_deg: 150.0,
            coarse_edge_mm: 1.34,
        },
    );
    MeshSurface::new(&mesh, "sphere").expect("sphere mesh")
}

fn tracing(c: &mut Criterion) {
    let surface = sphere_200k();
    println!("sphere mesh: {} triangles", surface.triangle_count());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let starts: Vec<_> = (0..64)
        .map(|_| {
            let n = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize();
            let d = n.cross(&Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ));
            (surface.project(&Point3::from(n * 120.0)), d)
        })
        .collect();
    let mut k = 0;
    let mut group = c.benchmark_group("truth");
    // One element = one millimetre of geodesic.
    group.throughput(Throughput::Elements(100));
    group.bench_function("trace_100mm_on_200k_triangles", |b| {
        b.iter(|| {
            let (start, d) = &starts[k % starts.len()];
            k += 1;
            black_box(surface.trace(start, d, 100.0).expect("trace"))
        })
    });
    group.finish();
}

fn strategies_on_the_mesh(c: &mut Criterion) {
    let surface = sphere_200k();
    let walker = MeshWalker::new(&surface, Isometry3::identity());
    let file =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/paths/square30.toml");
    let cad = CadPath::load(&file).expect("scenes/paths/square30.toml");
    let settings = PlanSettings::default();
    let mut group = c.benchmark_group("mesh_sphere_square30");
    for strategy in Strategy::ALL {
        group.bench_function(strategy.name(), |b| {
            b.iter(|| {
                map_path_on(
                    &walker,
                    // Near the pole, off the tessellation's edges: from the pole itself the
                    // first side runs along an edge into a vertex, where neighbouring
                    // geodesics jump apart (mesh_walker's module doc).
                    &Point3::new(0.3, 0.2, 120.0),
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

criterion_group!(benches, tracing, strategies_on_the_mesh);
criterion_main!(benches);
