//! One camera frame of the synthetic sphere scene (tests/render_support: clay sphere, table,
//! 4 markers, the 7x7 laser grid) on the adapter `Renderer::new` picks (a CPU one on a machine
//! without GPU), including readback to the CPU and conversion to 8-bit gray, at 640x480 and
//! 1280x960, laser on, with the scene's render mesh of the sphere (48 x 96 quads, 9 216
//! triangles, chord error 0.26 mm); and, for comparison with earlier figures, at 640x480 with
//! the fine sphere the tests used before (96 x 192 quads, 36 864 triangles, 0.064 mm).
//! Run: `cargo bench --bench render -- --warm-up-time 1 --measurement-time 3`.

#[path = "../tests/render_support/mod.rs"]
mod render_support;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::sim::render::{RenderSettings, Renderer};
use render_support::SyntheticScene;
use std::hint::black_box;

fn bench_frames(c: &mut Criterion) {
    let mut renderer = match Renderer::new(RenderSettings::default()) {
        Ok(renderer) => renderer,
        Err(err) => {
            eprintln!("render benchmark skipped: {err}");
            return;
        }
    };
    eprintln!("adapter: {}", renderer.adapter());
    let mut group = c.benchmark_group("render");
    for (width_px, height_px, rings) in [(640, 480, 48), (1280, 960, 48), (640, 480, 96)] {
        let scene = SyntheticScene::new(width_px, height_px);
        let draws = scene.upload_with_sphere(&mut renderer, rings, 2 * rings);
        let spots = scene.all_spots();
        let camera = scene.cameras[0].clone();
        let name = format!(
            "sphere_{rings}x{}_scene_{width_px}x{height_px}_gray",
            2 * rings
        );
        group.bench_function(name, |b| {
            b.iter(|| {
                let frame = renderer.render(&camera, &draws, &spots).unwrap();
                black_box(frame.gray())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_frames);
criterion_main!(benches);
