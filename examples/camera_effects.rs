//! What each camera effect costs: every scene given (default: sphere_square30,
//! sphere_square60, plate_saddle) with no effects (ideal pinholes), lens distortion only,
//! photometry only and all of them, for `paper` and `balanced`; where the lens distorts, also
//! with the views' radial term switched off (`[calibration] estimate_distortion = false`),
//! which is what the method did before. One Markdown table on stdout.
//!
//! `cargo run --example camera_effects [SCENE.toml ...]`

use geoloop::cad::CadPath;
use geoloop::maneuver::NoObserver;
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::scene::realism::Effects;
use geoloop::sweep::run_trial;

/// A figure with three decimals, or n/a.
fn figure(value: Option<f64>) -> String {
    value.map_or("n/a".to_string(), |v| format!("{v:.3}"))
}

fn main() -> anyhow::Result<()> {
    let mut scenes: Vec<String> = std::env::args().skip(1).collect();
    if scenes.is_empty() {
        scenes = [
            "scenes/sphere_square30.toml",
            "scenes/sphere_square60.toml",
            "scenes/plate_saddle.toml",
        ]
        .map(String::from)
        .to_vec();
    }
    println!(
        "| scene | effects | radial term | strategy | closure gap mm | trace error mm | start error mm | max orientation error deg | max height error mm | k1 estimated |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for file in &scenes {
        let loaded = Scene::load(file)?;
        for name in ["none", "distortion", "photometry", "all"] {
            let effects = Effects::parse(name).expect("a known name");
            let estimates: &[bool] = if effects.distortion {
                &[true, false]
            } else {
                &[true]
            };
            for &estimate in estimates {
                for strategy in [Strategy::Paper, Strategy::Balanced] {
                    let mut scene = loaded.clone();
                    effects.restrict(&mut scene);
                    if let Some(calibration) = scene.job.calibration.as_mut() {
                        calibration.estimate_distortion = estimate;
                    }
                    let cad = CadPath::load(&scene.job.path_file)?;
                    let stem = std::path::Path::new(file)
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    let term = if estimate { "estimated" } else { "off" };
                    match run_trial(&scene, cad, strategy, &mut NoObserver, None) {
                        Ok(trial) => {
                            let m = trial.metrics();
                            let k1: Vec<String> =
                                m.lens_k1.iter().map(|k| format!("{k:.3}")).collect();
                            println!(
                                "| {stem} | {name} | {term} | {strategy} | {:.4} | {} | {} | {:.3} | {:.3} | {} |",
                                m.closure_gap_mm,
                                figure(m.trace_error_mm),
                                figure(m.start_error_mm),
                                m.max_orientation_error_deg,
                                m.max_height_error_mm,
                                k1.join(", "),
                            );
                        }
                        Err(error) => println!(
                            "| {stem} | {name} | {term} | {strategy} | failed: {} | | | | | |",
                            error.to_string().replace('|', "/")
                        ),
                    }
                }
            }
        }
    }
    Ok(())
}
