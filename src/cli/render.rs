//! `geoloop render SCENE --out DIR [--effects NAME] [--spots]`: the twin's camera frames of a
//! scene, with the arm at its home pose, as PNG: `cam{i}_laser_off.png` and
//! `cam{i}_laser_on.png` for each camera i (from 0), gray with the scene's lens and sensor,
//! exactly what the planner would get. The laser is switched through its digital output over
//! RMI, as on a real cell. `--spots` also detects the laser spots as the maneuver does (laser
//! on minus laser off, the job's spot detector) and prints how far each detected spot lies
//! from where the twin's truth shows it (its hit through the camera's lens).

use std::path::PathBuf;

use anyhow::Context;
use nalgebra::Point2;

use crate::author::operator;
use crate::cell::CellSession;
use crate::maneuver::ManeuverSettings;
use crate::maneuver::characterize::laser_difference;
use crate::plan::Strategy;
use crate::scene::Scene;
use crate::scene::realism::Effects;
use crate::sim::{SimCell, SimCellConfig};
use crate::vision::BlobDetector;

/// Arguments of `geoloop render`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// Scene file (TOML), e.g. scenes/sphere_square30.toml.
    pub scene: PathBuf,
    /// Folder the PNG files are written to (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Which camera and light effects to keep: all (default), none, distortion, photometry.
    #[arg(long, value_name = "NAME")]
    pub effects: Option<String>,
    /// Detect the spots as the maneuver does and print their error against the truth.
    #[arg(long)]
    pub spots: bool,
}

/// A detected spot further than this from every true spot is a false detection, px.
const MATCH_RADIUS_PX: f64 = 3.0;

/// Render every camera with the laser off and on and write the PNGs.
pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output folder {}", args.out.display()))?;
    let effects_name = args.effects.as_deref().unwrap_or("all");
    let effects = Effects::parse(effects_name).ok_or_else(|| {
        anyhow::anyhow!(
            "--effects {effects_name:?}: unknown; accepted: {}",
            Effects::NAMES
        )
    })?;
    let mut scene = Scene::load(&args.scene)?;
    effects.restrict(&mut scene);
    let settings = if args.spots {
        Some(ManeuverSettings::from_scene(&scene, Strategy::Paper)?)
    } else {
        None
    };
    let cell = SimCell::new(scene, SimCellConfig::default())
        .with_context(|| format!("cannot build the twin of {}", args.scene.display()))?;
    eprintln!("rendering on {}", cell.adapter());
    let mut session = CellSession::connect(cell)?
        .activate()
        .map_err(|(_, error)| error)?;
    let cameras = session.describe().camera_sizes_px.len();
    let mut frames = [Vec::new(), Vec::new()];
    for (laser_on, suffix) in [(false, "laser_off"), (true, "laser_on")] {
        session.set_laser(laser_on)?;
        for camera in 0..cameras {
            let frame = session.capture(camera)?;
            let file = args.out.join(format!("cam{camera}_{suffix}.png"));
            frame
                .save(&file)
                .with_context(|| format!("cannot write {}", file.display()))?;
            println!("{}", file.display());
            frames[usize::from(laser_on)].push(frame);
        }
    }
    if let Some(settings) = settings {
        // The truth with the laser on, as the frames were taken.
        let truth = session.backend().truth();
        let spots = operator::workpiece_spots(truth.world);
        let detector = BlobDetector::new(settings.spot_detector.clone())?;
        let [dark, lit] = &frames;
        for (camera, (spec, (off, on))) in session
            .backend()
            .scene()
            .cameras
            .iter()
            .zip(dark.iter().zip(lit))
            .enumerate()
        {
            let seen = operator::seen_spot_pixels(truth.world, spec, &spots);
            let detection = detector.detect_clipped(&laser_difference(on, off), Some(on))?;
            let errors = spot_errors(
                &detection
                    .blobs
                    .iter()
                    .map(|b| b.centroid_px)
                    .collect::<Vec<_>>(),
                &seen,
            );
            println!(
                "camera {camera}: {} true spots in view, {} detected, {} within {MATCH_RADIUS_PX} px of one: error median {:.3} px, max {:.3} px",
                seen.len(),
                detection.blobs.len(),
                errors.len(),
                median(&errors),
                errors.iter().copied().fold(0.0, f64::max),
            );
        }
    }
    session.set_laser(false)?;
    session.deactivate()?.disconnect()?;
    Ok(())
}

/// For each detected spot, the distance to the nearest true one, when within
/// `MATCH_RADIUS_PX`.
pub fn spot_errors(detected: &[Point2<f64>], truth: &[Point2<f64>]) -> Vec<f64> {
    detected
        .iter()
        .filter_map(|d| {
            truth
                .iter()
                .map(|t| (t - d).norm())
                .fold(None, |best: Option<f64>, e| {
                    Some(best.map_or(e, |b| b.min(e)))
                })
                .filter(|e| *e <= MATCH_RADIUS_PX)
        })
        .collect()
}

/// The median (upper of the middle two), NaN for none.
fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detections_far_from_every_true_spot_do_not_count() {
        let truth = [Point2::new(10.0, 10.0), Point2::new(50.0, 20.0)];
        let detected = [
            Point2::new(10.3, 10.4),
            Point2::new(49.0, 20.0),
            Point2::new(90.0, 90.0),
        ];
        let errors = spot_errors(&detected, &truth);
        assert_eq!(errors.len(), 2);
        assert!((errors[0] - 0.5).abs() < 1e-12 && (errors[1] - 1.0).abs() < 1e-12);
        assert!(spot_errors(&detected, &[]).is_empty());
    }
}
