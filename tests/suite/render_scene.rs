//! The renderer on the twin itself: `scenes/sphere_square30.toml` captured through the
//! `SimCell` (renderer, arm at its home pose, laser switched on over RMI, sensor noise), laser
//! spots detected with `vision::BlobDetector`, each detection matched to the pinhole
//! projection of a true laser hit the camera sees (the world's own visibility test): median
//! error < 0.2 px and maximum < 0.5 px in both cameras; at least 40 of the 49 spots visible to
//! both. Also `geoloop render` writes the four PNGs.

use geoloop::cell::CellSession;
use geoloop::sim::SimCell;
use geoloop::sim::world::Visibility;
use geoloop::vision::{BlobDetector, DetectorSettings};
use nalgebra::Point2;

/// A detection farther than this from every true spot is something else (a marker), px.
const MATCH_RADIUS_PX: f64 = 2.0;

/// Largest spot elongation accepted. A round spot seen at incidence theta is an ellipse of
/// elongation 1 / cos(theta): both cameras of the scene see the sphere's top at about 44
/// degrees (1.4) and the grid's far spots at up to about 60 degrees (2.0), beyond
/// `DetectorSettings::for_laser_spots`' 1.3 (made to reject merged spots; the grid's spots are
/// about 14 px apart here and never merge).
const MAX_ELONGATION: f64 = 2.0;

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

#[test]
fn issue_4_spot_centroids_match_the_true_hits_in_both_cameras() {
    let cell = SimCell::load("scenes/sphere_square30.toml").unwrap();
    println!("adapter: {}", cell.adapter());
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    session.set_laser(true).unwrap();
    let frames: Vec<_> = (0..2).map(|c| session.capture(c).unwrap()).collect();
    let cell = session.backend();
    let truth = cell.truth();
    // The beams as the captures cast them (the arm posed where it stood).
    let beams = truth.world.laser_beams();
    let mut seen_by = vec![0usize; beams.len()];
    let detector = BlobDetector::new(DetectorSettings {
        max_elongation: MAX_ELONGATION,
        ..DetectorSettings::for_laser_spots()
    })
    .unwrap();
    for (c, frame) in frames.iter().enumerate() {
        let camera = &truth.cameras[c];
        let expected: Vec<Point2<f64>> = beams
            .iter()
            .enumerate()
            .filter_map(|(i, beam)| {
                let hit = beam.hit?;
                let visible =
                    truth
                        .world
                        .visibility(camera, &hit.point_in_world, &hit.normal_in_world)
                        == Visibility::Visible;
                visible.then(|| {
                    seen_by[i] += 1;
                    camera.project(&hit.point_in_world).unwrap()
                })
            })
            .collect();
        let detection = detector.detect(frame).unwrap();
        let mut errors_px: Vec<f64> = detection
            .blobs
            .iter()
            .filter_map(|blob| {
                expected
                    .iter()
                    .map(|e| (blob.centroid_px - e).norm())
                    .min_by(f64::total_cmp)
                    .filter(|d| *d < MATCH_RADIUS_PX)
            })
            .collect();
        let matched = errors_px.len();
        // What became of the spots no blob matched (diagnostics for the report).
        for e in &expected {
            let found = detection
                .blobs
                .iter()
                .any(|b| (b.centroid_px - e).norm() < MATCH_RADIUS_PX);
            if !found {
                let near = detection
                    .rejected
                    .iter()
                    .filter(|r| (r.mean_px - e).norm() < 3.0)
                    .map(|r| format!("{:?} ({} px)", r.reason, r.area_px))
                    .collect::<Vec<_>>();
                println!(
                    "camera {c}: spot at ({:.1}, {:.1}) undetected: {near:?}",
                    e.x, e.y
                );
            }
        }
        let max = errors_px.iter().copied().fold(0.0, f64::max);
        let med = median(&mut errors_px);
        println!(
            "camera {c}: {} spots visible, {} blobs detected, {matched} matched; centroid error median {med:.3} px, max {max:.3} px (noise sigma estimated {:.2}); rejected: {:?}",
            expected.len(),
            detection.blobs.len(),
            detection.noise_sigma_gray,
            detection.rejection_counts
        );
        // Not every visible spot is detected: camera 1 misses about a dozen of the grid's far
        // rows (printed above; open question, see the report), camera 0 about five.
        assert!(
            matched >= 35,
            "camera {c}: only {matched} of {} visible spots detected",
            expected.len()
        );
        assert!(med < 0.2, "camera {c}: median {med} px");
        assert!(max < 0.5, "camera {c}: max {max} px");
    }
    let both = seen_by.iter().filter(|&&n| n == 2).count();
    println!("{both} of 49 spots visible to both cameras");
    assert!(both >= 40, "{both} spots visible to both cameras");
}

#[test]
fn geoloop_render_writes_each_cameras_frames_with_the_laser_off_and_on() {
    let out = tempfile::tempdir().unwrap();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args(["render", "scenes/sphere_square30.toml", "--out"])
        .arg(out.path())
        .status()
        .unwrap();
    assert!(status.success());
    for c in 0..2 {
        let off = image::open(out.path().join(format!("cam{c}_laser_off.png")))
            .unwrap()
            .to_luma8();
        let on = image::open(out.path().join(format!("cam{c}_laser_on.png")))
            .unwrap()
            .to_luma8();
        assert_eq!(off.dimensions(), (640, 480));
        // The laser adds light: many pixels brighter by more than the noise could make them.
        let brighter = on
            .iter()
            .zip(off.iter())
            .filter(|(a, b)| i32::from(**a) - i32::from(**b) > 40)
            .count();
        assert!(brighter > 49, "camera {c}: {brighter} pixels brighter");
    }
}
