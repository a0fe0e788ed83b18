//! Benchmarks of the camera-space pipeline after detection: matching 49 laser spots across two
//! cameras and locating them by eq 3 (`match_spots`), eq 3 alone, and view estimation from 30
//! samples. Synthetic, seeded data: a 7x7 grid on a sphere of radius 120 mm seen by two
//! orthographic cameras 64 degrees apart with 0.2 px noise; and the same matching for two
//! perspective cameras at 1 m through flattening. Blob detection is benched separately.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::vision::{
    FlatteningOptions, Intrinsics, MatchOptions, Triangulator, ViewEstimationOptions, ViewParams,
    ViewSample, estimate_view, estimate_view_flattened, match_spots, match_spots_flattened,
};
use nalgebra::{Point2, Point3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn camera(target: &Point3<f64>, azimuth_rad: f64) -> ViewParams {
    let direction = Vector3::new(-azimuth_rad.cos(), -azimuth_rad.sin(), -1.0);
    ViewParams::looking_at(target, &direction, 2.9, &Point2::new(640.0, 480.0))
        .expect("valid camera")
}

/// A pinhole camera 1 m from the target, 25 deg field of view on 1280 x 960 px.
fn pinhole(target: &Point3<f64>, azimuth_rad: f64) -> impl Fn(&Point3<f64>) -> Point2<f64> {
    let back = Vector3::new(azimuth_rad.cos(), azimuth_rad.sin(), 1.0).normalize();
    let z_axis = -back;
    let x_axis = Vector3::z().cross(&z_axis).normalize();
    let y_axis = z_axis.cross(&x_axis);
    let position = target + back * 1000.0;
    let focal_length_px = 640.0 / 12.5f64.to_radians().tan();
    move |point: &Point3<f64>| {
        let d = point - position;
        let (x, y, z) = (x_axis.dot(&d), y_axis.dot(&d), z_axis.dot(&d));
        Point2::new(
            640.0 + focal_length_px * x / z,
            480.0 + focal_length_px * y / z,
        )
    }
}

fn spots() -> Vec<Point3<f64>> {
    let centre = Point3::new(900.0, 0.0, -70.0);
    let mut spots = Vec::new();
    for a in -3..=3 {
        for b in -3..=3 {
            let (x, y) = (
                a as f64 * 9.0 + b as f64 * 2.0,
                b as f64 * 9.0 - a as f64 * 2.0,
            );
            spots.push(centre + Vector3::new(x, y, (120.0f64 * 120.0 - x * x - y * y).sqrt()));
        }
    }
    spots
}

fn bench_vision(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let noise = Normal::new(0.0, 0.2).expect("valid sigma");
    let target = Point3::new(900.0, 0.0, 50.0);
    let views = [camera(&target, 0.3), camera(&target, 1.4)];
    let spots = spots();
    let mut blobs: [Vec<Point2<f64>>; 2] = [Vec::new(), Vec::new()];
    for (camera, list) in blobs.iter_mut().enumerate() {
        for spot in &spots {
            list.push(
                views[camera].project(spot)
                    + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
            );
        }
        // Reverse one list so that blob order says nothing.
        if camera == 1 {
            list.reverse();
        }
    }
    let lists: [&[Point2<f64>]; 2] = [&blobs[0], &blobs[1]];
    let options = MatchOptions::default();
    let report = match_spots(&lists, &views, &options).expect("matching works");
    assert_eq!(report.spots.len(), 49);

    c.bench_function("match_and_locate_49_spots_2_cameras", |b| {
        b.iter(|| match_spots(black_box(&lists), black_box(&views), &options))
    });

    let triangulator = Triangulator::new(&views).expect("cameras see in depth");
    let pairs: Vec<[Point2<f64>; 2]> = (0..49).map(|k| [blobs[0][k], blobs[1][48 - k]]).collect();
    c.bench_function("locate_49_spots_eq3_2_cameras", |b| {
        b.iter(|| {
            pairs
                .iter()
                .map(|p| triangulator.solve(black_box(p)).1)
                .sum::<f64>()
        })
    });

    let samples: Vec<ViewSample> = (0..30)
        .map(|_| {
            let point = Point3::new(
                900.0 + rng.random_range(-150.0..150.0),
                rng.random_range(-150.0..150.0),
                100.0 + rng.random_range(-150.0..150.0),
            );
            ViewSample {
                point_in_base: point,
                pixel: views[0].project(&point)
                    + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
            }
        })
        .collect();
    let view_options = ViewEstimationOptions::default();
    c.bench_function("estimate_view_30_samples", |b| {
        b.iter(|| estimate_view(black_box(&samples), None, &view_options))
    });
}

fn bench_flattened(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let noise = Normal::new(0.0, 0.2).expect("valid sigma");
    let target = Point3::new(900.0, 0.0, 40.0);
    let cameras = [pinhole(&target, 0.3), pinhole(&target, 1.3)];
    let intrinsics = Intrinsics {
        principal_point_px: Point2::new(640.0, 480.0),
        focal_length_px: 640.0 / 12.5f64.to_radians().tan(),
        radial_k1: 0.0,
    };
    let options = FlatteningOptions::default();
    let views: Vec<_> = cameras
        .iter()
        .map(|camera| {
            let samples: Vec<ViewSample> = (0..40)
                .map(|_| {
                    let point = target
                        + Vector3::new(
                            rng.random_range(-75.0..75.0),
                            rng.random_range(-75.0..75.0),
                            rng.random_range(-75.0..75.0),
                        );
                    ViewSample {
                        point_in_base: point,
                        pixel: camera(&point)
                            + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
                    }
                })
                .collect();
            estimate_view_flattened(&samples, None, &intrinsics, &options).expect("fit works")
        })
        .collect();
    let spots = spots();
    let blobs: Vec<Vec<Point2<f64>>> = cameras
        .iter()
        .map(|camera| {
            spots
                .iter()
                .map(|s| camera(s) + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)))
                .collect()
        })
        .collect();
    let lists: [&[Point2<f64>]; 2] = [&blobs[0], &blobs[1]];
    let match_options = MatchOptions::default();
    let report =
        match_spots_flattened(&lists, &views, &match_options, &options).expect("matching works");
    assert_eq!(report.spots.len(), 49);
    c.bench_function(
        "match_and_locate_49_spots_2_perspective_cameras_flattened",
        |b| {
            b.iter(|| {
                match_spots_flattened(
                    black_box(&lists),
                    black_box(&views),
                    &match_options,
                    &options,
                )
            })
        },
    );
}

criterion_group!(benches, bench_vision, bench_flattened);
criterion_main!(benches);
