//! One camera frame of the synthetic sphere scene (tests/render_support: clay sphere, table,
//! 4 markers, the 7x7 laser grid) on the adapter `Renderer::new` picks (a CPU one on a machine
//! without GPU), including readback to the CPU and conversion to 8-bit gray, at 640x480 and
//! 1280x960, laser on, with the scene's render mesh of the sphere (48 x 96 quads, 9 216
//! triangles, chord error 0.26 mm); and, for comparison with earlier figures, at 640x480 with
//! the fine sphere the tests used before (96 x 192 quads, 36 864 triangles, 0.064 mm); and the
//! twin's own sphere_square30 frame (camera 0, 640x480, its 16k-triangle render mesh, no arm).
//! Run: `cargo bench --bench render -- --warm-up-time 1 --measurement-time 3`.

#[path = "../tests/suite/render_support/mod.rs"]
mod render_support;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::scene::Scene;
use geoloop::sim::render::{Draw, RenderSettings, Renderer};
use geoloop::sim::world::World;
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
    // The twin's own sphere_square30 camera 0 frame: workpiece (its 16k-triangle render mesh)
    // and table, the 49 laser spots from rays cast on the fine mesh; no arm.
    let scene_file = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/sphere_square30.toml");
    let world = World::from_scene(&Scene::load(std::path::Path::new(scene_file)).unwrap()).unwrap();
    let draws: Vec<Draw> = world
        .render_meshes()
        .iter()
        .map(|(_, mesh)| Draw::at_rest(renderer.upload_mesh(mesh).unwrap()))
        .collect();
    let spots = world.laser_spots(1.0);
    let camera = world.cameras[0].clone();
    group.bench_function("twin_sphere_square30_cam0_640x480_gray", |b| {
        b.iter(|| {
            let frame = renderer.render(&camera, &draws, &spots).unwrap();
            black_box(frame.gray())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_frames);
criterion_main!(benches);
