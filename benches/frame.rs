//! Where one camera frame of the twin goes, stage by stage: sphere_square30's camera 0
//! (640 x 480, its realistic lens and sensor) with the arm at its home pose, laser off (the
//! marker frames of calibration and the correction visits, 74 of a run's 78 frames) and on.
//!
//! - `frame/*`: the whole frame as a capture makes it, the full RGBA path (render, readback
//!   of four channels, remap of four, sensor) beside the gray path captures take (the gray
//!   channel alone read back and remapped, the fixed meshes' layer kept per camera);
//! - `gpu/*`: the GPU passes and the readback of the ideal pinhole the lens remap reads (the
//!   frame grown by the lens's margin): everything, the fixed meshes alone, the arm alone,
//!   everything with the laser's spots (the depth prepass and the spot pass);
//! - `lens/*`: the remap through the distortion and vignetting, one and four channels;
//! - `sensor/*`: exposure, blooming, shot and read noise, saturation; the noise draws alone;
//! - `detect/*`: marker blobs in the exposed frame, laser spot blobs in a laser-on frame;
//! - `startup/*`: the twin's start-up (world, meshes uploaded, arm, controller), the renderer
//!   taken warm from the pool.
//!
//! Run: `cargo bench --bench frame -- --warm-up-time 1 --measurement-time 3`; `docs/performance.md`
//! has the figures.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::cell::CellSession;
use geoloop::scene::Scene;
use geoloop::sim::render::{GrayFrame, LensRemap, Sensor};
use geoloop::sim::world::World;
use geoloop::sim::{FrameInputs, SimCell, SimCellConfig};
use geoloop::vision::{BlobDetector, DetectorSettings};

fn bench_frame(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = Scene::load(root.join("scenes/sphere_square30.toml")).unwrap();
    let spec = scene.cameras[0].clone();
    let mut cell = match SimCell::new(scene.clone(), SimCellConfig::default()) {
        Ok(cell) => cell,
        Err(err) => {
            eprintln!("frame benchmark skipped: {err}");
            return;
        }
    };
    eprintln!("adapter: {}", cell.adapter());
    let sensor = spec.sensor_with_noise();
    let FrameInputs {
        camera,
        fixed,
        moving,
        spots,
    } = cell.frame_inputs(0).unwrap();
    assert!(spots.is_empty(), "the laser is off before activation");
    let remap = LensRemap::new(&camera).unwrap();
    let ideal = remap.render_camera(&camera);
    let mut all = fixed.clone();
    all.extend(moving.iter().cloned());

    let mut group = c.benchmark_group("frame");
    group.bench_function("rgba_path_640x480_laser_off", |b| {
        b.iter(|| {
            let mut renderer = cell.renderer_mut();
            let frame = renderer.render(&camera, &all, &spots).unwrap();
            black_box(sensor.expose(&frame, 7).unwrap())
        })
    });
    group.bench_function("gray_path_640x480_laser_off", |b| {
        b.iter(|| {
            let mut renderer = cell.renderer_mut();
            let frame = renderer
                .render_gray_over_fixed(&camera, &fixed, &moving, &spots)
                .unwrap();
            black_box(sensor.expose_gray(&frame, 7).unwrap())
        })
    });
    group.finish();

    let mut group = c.benchmark_group("gpu");
    let size = format!("{}x{}", ideal.width_px, ideal.height_px);
    for (name, draws) in [
        ("all", &all),
        ("fixed_meshes", &fixed),
        ("arm_and_tool", &moving),
    ] {
        group.bench_function(format!("{name}_rgba_{size}"), |b| {
            b.iter(|| {
                let mut renderer = cell.renderer_mut();
                black_box(renderer.render(&ideal, draws, &spots).unwrap())
            })
        });
        group.bench_function(format!("{name}_gray_{size}"), |b| {
            b.iter(|| {
                let mut renderer = cell.renderer_mut();
                black_box(renderer.render_gray(&ideal, draws, &spots).unwrap())
            })
        });
    }
    // The laser's 49 spots (cast without the arm): the pixel-centre depth prepass and the
    // spot pass come in.
    let laser_spots_in_world = World::from_scene(&scene)
        .unwrap()
        .laser_spots(scene.laser.spot_peak);
    group.bench_function(format!("all_gray_with_spots_{size}"), |b| {
        b.iter(|| {
            let mut renderer = cell.renderer_mut();
            black_box(
                renderer
                    .render_gray(&ideal, &all, &laser_spots_in_world)
                    .unwrap(),
            )
        })
    });
    group.bench_function(format!("all_gray_over_fixed_layer_{size}"), |b| {
        b.iter(|| {
            let mut renderer = cell.renderer_mut();
            black_box(
                renderer
                    .render_gray_over_fixed(&ideal, &fixed, &moving, &spots)
                    .unwrap(),
            )
        })
    });
    group.finish();

    let ideal_rgba = cell.renderer_mut().render(&ideal, &all, &spots).unwrap();
    let ideal_gray = GrayFrame::from(&ideal_rgba);
    let mut group = c.benchmark_group("lens");
    group.bench_function("remap_1_channel_640x480", |b| {
        b.iter(|| black_box(remap.apply(ideal_gray.linear(), 1)))
    });
    group.bench_function("remap_4_channels_640x480", |b| {
        b.iter(|| black_box(remap.apply(ideal_rgba.linear_rgba(), 4)))
    });
    group.bench_function("build_remap_640x480", |b| {
        b.iter(|| black_box(LensRemap::new(&camera).unwrap()))
    });
    group.finish();

    let frame = GrayFrame::from_linear(
        camera.width_px,
        camera.height_px,
        remap.apply(ideal_gray.linear(), 1),
    )
    .unwrap();
    let mut group = c.benchmark_group("sensor");
    group.bench_function("expose_realistic_640x480", |b| {
        b.iter(|| black_box(sensor.expose_gray(&frame, 7).unwrap()))
    });
    let noise_only = Sensor {
        bloom_fraction: 0.0,
        ..sensor
    };
    group.bench_function("expose_without_blooming_640x480", |b| {
        b.iter(|| black_box(noise_only.expose_gray(&frame, 7).unwrap()))
    });
    group.finish();

    let exposed = sensor.expose_gray(&frame, 7).unwrap();
    let markers = BlobDetector::new(DetectorSettings::for_markers()).unwrap();
    let mut session = CellSession::connect(cell).unwrap();
    let mut group = c.benchmark_group("frame");
    group.bench_function("capture_640x480_laser_off", |b| {
        b.iter(|| black_box(session.capture(0).unwrap()))
    });
    let mut active = session.activate().map_err(|(_, error)| error).unwrap();
    active.set_laser(true).unwrap();
    group.bench_function("capture_640x480_laser_on", |b| {
        b.iter(|| black_box(active.capture(0).unwrap()))
    });
    group.finish();

    let laser_frame = active.capture(0).unwrap();
    let laser_spots = BlobDetector::new(DetectorSettings::for_laser_spots()).unwrap();
    let mut group = c.benchmark_group("detect");
    group.bench_function("markers_640x480", |b| {
        b.iter(|| black_box(markers.detect(&exposed).unwrap()))
    });
    group.bench_function("laser_spots_640x480", |b| {
        b.iter(|| black_box(laser_spots.detect(&laser_frame).unwrap()))
    });
    group.finish();
}

/// The twin's start-up: world, meshes uploaded, arm, controller; the renderer from the pool of
/// warm ones after the first.
fn bench_startup(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = Scene::load(root.join("scenes/sphere_square30.toml")).unwrap();
    let mut group = c.benchmark_group("startup");
    group.sample_size(20);
    group.bench_function("sim_cell_new_warm_renderer", |b| {
        b.iter(|| black_box(SimCell::new(scene.clone(), SimCellConfig::default()).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench_frame, bench_startup);
criterion_main!(benches);
