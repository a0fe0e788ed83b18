//! Saves the synthetic scene (tests/render_support) as PNG under the target directory, laser
//! off and on, gray with sensor noise and RGB, lamp shadows on, for a person to look at:
//! `target/tmp/render_synthetic_{gray_laser_off,gray_laser_on,rgb_laser_on}.png`.

use crate::render_support;

use geoloop::sim::render::{LaserSpot, RenderSettings, Renderer, with_sensor_noise};
use render_support::SyntheticScene;

#[test]
fn save_pngs_of_the_synthetic_scene() {
    let scene = SyntheticScene::new(640, 480);
    let settings = RenderSettings {
        shadows: true,
        ..RenderSettings::default()
    };
    let mut renderer = Renderer::new(settings).unwrap();
    let draws = scene.upload(&mut renderer);
    // Bright, saturating spots as the paper's cameras saw them ("white spots").
    let spots: Vec<LaserSpot> = scene
        .all_spots()
        .into_iter()
        .map(|spot| LaserSpot {
            intensity: 1.5,
            ..spot
        })
        .collect();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    for (index, camera) in scene.cameras.iter().enumerate() {
        let off = renderer.render(camera, &draws, &[]).unwrap();
        let on = renderer.render(camera, &draws, &spots).unwrap();
        let noisy_off = with_sensor_noise(&off.gray(), 2.0, 11).unwrap();
        let noisy_on = with_sensor_noise(&on.gray(), 2.0, 12).unwrap();
        noisy_off
            .save(dir.join(format!("render_synthetic_cam{index}_gray_laser_off.png")))
            .unwrap();
        noisy_on
            .save(dir.join(format!("render_synthetic_cam{index}_gray_laser_on.png")))
            .unwrap();
        on.rgb()
            .save(dir.join(format!("render_synthetic_cam{index}_rgb_laser_on.png")))
            .unwrap();
        // The laser-on frame is brighter than the laser-off one, nowhere darker.
        let gain: i64 = on
            .gray()
            .iter()
            .zip(off.gray().iter())
            .map(|(&a, &b)| i64::from(a) - i64::from(b))
            .sum();
        assert!(gain > 0);
        assert!(on.gray().iter().zip(off.gray().iter()).all(|(a, b)| a >= b));
    }
    println!("saved under {}", dir.display());
}
