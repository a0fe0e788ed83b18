//! Polyhedral geodesic tracing cost on a mesh of about 200k triangles (issue 7): a sphere of
//! radius 120 mm cut with 1.34 mm edges (fine cap 150 degrees: a fine cap of 180 degrees gives a degenerate triangle at the far pole); 100 mm geodesics from seeded starts and
//! headings. Criterion reports the time per 100 mm trace and, as elements/s, millimetres per second.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use geoloop::sim::truth::mesh_geodesic::MeshSurface;
use geoloop::sim::world::tessellate::{SphereTessellation, sphere_mesh};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn tracing(c: &mut Criterion) {
    let mesh = sphere_mesh(
        120.0,
        &SphereTessellation {
            fine_edge_mm: 1.34,
            fine_cap_deg: 150.0,
            coarse_edge_mm: 1.34,
        },
    );
    let surface = MeshSurface::new(&mesh, "sphere").expect("sphere mesh");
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

criterion_group!(benches, tracing);
criterion_main!(benches);
