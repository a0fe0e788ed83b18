//! The layout grid: the R120 sphere with the 30 mm square seen by camera pairs at
//! azimuths every 30 degrees from -150 to +150, 60 to 120 degrees apart, at elevations 40, 55
//! and 70 degrees, 1 m from the sphere's top; each pair run with `paper` and `balanced`.
//! Prints one line per pair and run. Run: `cargo run --release --example layout_grid
//! [-- --regions] [-- --only ELEVATION]`; `-- --diagnose ELEVATION AZ1 AZ2` runs one pair and
//! prints what each step saw (frames into /tmp/exp/; `DIAG_BLOBS=1`: every spot blob,
//! `DIAG_SPOTS=1`: every located spot).

use geoloop::cad::CadPath;
use geoloop::cell::Frame;
use geoloop::maneuver::{LocatedSpot, ManeuverObserver, NoObserver};
use geoloop::vision::{Blob, Detection};

/// With `--diagnose`: what each camera detected, kept and located.
struct Diagnose;
impl ManeuverObserver for Diagnose {
    fn calibration_frame(
        &mut self,
        pose: usize,
        camera: usize,
        _joints_rad: &geoloop::cell::JointsRad,
        frame: &Frame,
        detection: &Detection,
    ) {
        let _ = frame.save(format!("/tmp/exp/diag_cal{pose:02}_{camera}.png"));
        eprintln!(
            "pose {pose} camera {camera}: {} marker blobs",
            detection.blobs.len()
        );
    }
    fn spot_frame(&mut self, camera: usize, frame: &Frame, detection: &Detection, kept: &[Blob]) {
        let _ = frame.save(format!("/tmp/exp/diag_spots{camera}.png"));
        eprintln!(
            "camera {camera}: {} blobs, {} kept, rejected {:?}",
            detection.blobs.len(),
            kept.len(),
            detection.rejection_counts
        );
        if std::env::var("DIAG_BLOBS").is_ok() {
            for b in kept {
                eprintln!(
                    "  kept ({:.1}, {:.1}) area {} elong {:.2} peak {}",
                    b.centroid_px.x, b.centroid_px.y, b.area_px, b.elongation, b.peak
                );
            }
            for r in &detection.rejected {
                if (200.0..450.0).contains(&r.mean_px.x) && (150.0..350.0).contains(&r.mean_px.y) {
                    eprintln!(
                        "  rejected ({:.1}, {:.1}) area {} {:?}",
                        r.mean_px.x, r.mean_px.y, r.area_px, r.reason
                    );
                }
            }
        }
    }
    fn views(&mut self, calibration: &geoloop::maneuver::Calibration) {
        for (c, v) in calibration.views.iter().enumerate() {
            eprintln!(
                "view {c}: rms {:.3} px, samples {}",
                v.estimate().rms_residual_px,
                calibration.samples[c].len()
            );
        }
    }
    fn located_spots(&mut self, spots: &[LocatedSpot]) {
        let per_camera: Vec<usize> = (0..2)
            .map(|c| spots.iter().filter(|s| s.pixels[c].is_some()).count())
            .collect();
        eprintln!("located {} spots, per camera {per_camera:?}", spots.len());
        if std::env::var("DIAG_SPOTS").is_ok() {
            for s in spots {
                eprintln!(
                    "  spot {:.1} {:.1} {:.1} res {:.3}",
                    s.point_in_base.x, s.point_in_base.y, s.point_in_base.z, s.residual_px
                );
            }
        }
    }
}
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sweep::layout::{layout_grid, scene_with_cameras};
use geoloop::sweep::run_trial;
use nalgebra::Point3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let keep_regions = args.iter().any(|a| a == "--regions");
    let only: Option<f64> = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok());
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut scene = Scene::load(root.join("scenes/sphere_square30.toml"))?;
    if !keep_regions {
        scene.job.regions.clear();
    }
    let cad = CadPath::load(&scene.job.path_file)?;
    let diagnose: Option<(f64, f64, f64)> =
        args.iter().position(|a| a == "--diagnose").and_then(|i| {
            Some((
                args.get(i + 1)?.parse().ok()?,
                args.get(i + 2)?.parse().ok()?,
                args.get(i + 3)?.parse().ok()?,
            ))
        });
    let work_point = Point3::new(850.0, 0.0, 640.0);
    for pair in layout_grid() {
        if only.is_some_and(|e| (e - pair.elevation_deg).abs() > 1e-9) {
            continue;
        }
        if let Some((el, a, b)) = diagnose
            && (el != pair.elevation_deg
                || a != pair.first_azimuth_deg
                || b != pair.second_azimuth_deg)
        {
            continue;
        }
        let moved = scene_with_cameras(&scene, &work_point, &pair.placements(1000.0))?;
        for strategy in [Strategy::Paper, Strategy::Balanced] {
            let outcome = if diagnose.is_some() {
                run_trial(&moved, cad.clone(), strategy, &mut Diagnose, None)
            } else {
                run_trial(&moved, cad.clone(), strategy, &mut NoObserver, None)
            };
            let result = match outcome {
                Ok(trial) => format!(
                    "ok gap {:.4} trace {:.3} height {:.3} orient {:.2}",
                    trial.evaluation.closure_gap_mm,
                    trial.evaluation.trace_error_mm.unwrap_or(f64::NAN),
                    trial.evaluation.max_height_error_mm,
                    trial.evaluation.max_orientation_error_deg
                ),
                Err(error) => format!("FAIL {error}"),
            };
            println!(
                "el {:>2} az {:>4} {:>4} {:<8} {result}",
                pair.elevation_deg,
                pair.first_azimuth_deg,
                pair.second_azimuth_deg,
                format!("{strategy:?}").to_lowercase()
            );
        }
    }
    Ok(())
}
