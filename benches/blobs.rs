//! Blob detection benchmark: 49 laser spots (a jittered 7x7 grid, Gaussian sigma 1.5 px) in
//! each of two 1280x960 frames on a shaded background with gray-level noise sigma 2; also the
//! identification of 4 tool markers among 6 blobs. Detection is measured with the laser spots'
//! Gaussian centre fit (the default) and with the moments only.
//!
//! Run: `cargo bench --bench blobs -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::vision::{
    Blob, BlobDetector, CentroidMethod, DetectorSettings, IdentificationSettings, Marker,
    MarkerLayout, PixelBox, identify_markers,
};
use image::GrayImage;
use nalgebra::{Point2, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A shaded 1280x960 frame with 49 Gaussian spots and noise.
fn frame(seed: u64) -> GrayImage {
    let (w, h) = (1280usize, 960usize);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut level: Vec<f64> = (0..w * h)
        .map(|i| {
            let (x, y) = (
                (i % w) as f64 / w as f64 - 0.5,
                (i / w) as f64 / h as f64 - 0.5,
            );
            (30.0 + 45.0 * (x + 0.5) + 40.0 * y * y) * (1.0 - 0.6 * (x * x + y * y)) + 10.0
        })
        .collect();
    for r in 0..7 {
        for c in 0..7 {
            let u0 = (c as f64 + rng.random_range(0.3..0.7)) * w as f64 / 7.0;
            let v0 = (r as f64 + rng.random_range(0.3..0.7)) * h as f64 / 7.0;
            let amplitude = rng.random_range(100.0..160.0);
            for v in (v0 as usize - 8)..(v0 as usize + 8) {
                for u in (u0 as usize - 8)..(u0 as usize + 8) {
                    let r2 = (u as f64 - u0).powi(2) + (v as f64 - v0).powi(2);
                    level[v * w + u] += amplitude * (-r2 / (2.0 * 1.5 * 1.5)).exp();
                }
            }
        }
    }
    let noise = Normal::new(0.0, 2.0).unwrap();
    let raw = level
        .iter()
        .map(|g| (g + noise.sample(&mut rng)).round().clamp(0.0, 255.0) as u8)
        .collect();
    GrayImage::from_raw(w as u32, h as u32, raw).unwrap()
}

fn bench_detection(c: &mut Criterion) {
    let frames = [frame(1), frame(2)];
    let detector = BlobDetector::new(DetectorSettings::default()).unwrap();
    for f in &frames {
        assert_eq!(detector.detect(f).unwrap().blobs.len(), 49);
    }
    c.bench_function("detect 49 spots in two 1280x960 frames", |b| {
        b.iter(|| {
            for f in &frames {
                black_box(detector.detect(black_box(f)).unwrap());
            }
        })
    });
    // The same with the moments' centroids only (the laser spots' Gaussian fit left out):
    // what the fit costs.
    let moments = BlobDetector::new(DetectorSettings {
        centroid_method: CentroidMethod::Moments,
        ..DetectorSettings::default()
    })
    .unwrap();
    c.bench_function(
        "detect 49 spots in two 1280x960 frames, moments only",
        |b| {
            b.iter(|| {
                for f in &frames {
                    black_box(moments.detect(black_box(f)).unwrap());
                }
            })
        },
    );
}

fn bench_identification(c: &mut Criterion) {
    let marker = |id, x, y, z, radius_mm| Marker {
        id,
        position_in_flange: Point3::new(x, y, z),
        radius_mm,
    };
    let layout = MarkerLayout::new(vec![
        marker(0, 0.0, 0.0, 0.0, 4.0),
        marker(1, 60.0, 0.0, 0.0, 5.0),
        marker(2, 0.0, 45.0, 0.0, 6.0),
        marker(3, 10.0, 15.0, 50.0, 7.5),
    ])
    .unwrap();
    // A view looking down -z at 2 px/mm, plus two spurious blobs.
    let blob = |u: f64, v: f64, radius_px: f64| Blob {
        centroid_px: Point2::new(u, v),
        area_px: (std::f64::consts::PI * radius_px * radius_px) as u32,
        peak: 200,
        peak_above_background_gray: 150.0,
        signal_gray: 1e4,
        elongation: 1.0,
        fitted: false,
        bounding_box: PixelBox {
            u_min: 0,
            v_min: 0,
            u_max: 0,
            v_max: 0,
        },
    };
    let blobs = vec![
        blob(700.0, 450.0, 9.5),
        blob(500.0, 400.0, 9.5),
        blob(620.0, 400.0, 11.5),
        blob(500.0, 490.0, 13.5),
        blob(520.0, 430.0, 16.5),
        blob(650.0, 520.0, 6.0),
    ];
    let settings = IdentificationSettings::default();
    let found = identify_markers(&layout, &blobs, &settings).unwrap();
    assert_eq!(found.unused_blob_indices, vec![0, 5]);
    c.bench_function("identify 4 markers among 6 blobs", |b| {
        b.iter(|| black_box(identify_markers(&layout, black_box(&blobs), &settings).unwrap()))
    });
}

criterion_group!(benches, bench_detection, bench_identification);
criterion_main!(benches);
