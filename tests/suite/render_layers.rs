//! The twin's fast frame paths change no pixel: the gray channel read back alone equals the A
//! channel of the full RGBA frame, and the frame drawn over a camera's kept layer of fixed
//! meshes equals the frame with every mesh drawn, bit for bit, with the laser on and off and
//! with the arm in several places (the layer drawn once, then reused). The sensor's noise drawn
//! beforehand equals the noise drawn inline. Checked on the default scene's two cameras, lens
//! and all, on whatever adapter wgpu picks (lavapipe on a CPU-only machine).

use geoloop::scene::Scene;
use geoloop::sim::render::{Draw, GrayFrame, standard_normals};
use geoloop::sim::world::World;
use geoloop::sim::{FrameInputs, SimCell};
use nalgebra::{Translation3, Vector3};

const SCENE: &str = "scenes/sphere_square30.toml";

/// The values' bits, so that -0.0 and 0.0 (or two NaNs) are told apart.
fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn the_fixed_layer_and_the_gray_readback_give_the_full_frames_bit_for_bit() {
    let scene = Scene::load(SCENE).unwrap();
    let spots = World::from_scene(&scene)
        .unwrap()
        .laser_spots(scene.laser.spot_peak);
    assert_eq!(spots.len(), 49, "the grid falls on the part");
    let mut cell = SimCell::load(SCENE).unwrap();
    for camera in 0..scene.cameras.len() {
        let FrameInputs {
            camera: pinhole,
            fixed,
            moving,
            ..
        } = cell.frame_inputs(camera).unwrap();
        let mut layered_frames = Vec::new();
        // The arm where it is, and moved about (the fixed layer is drawn at the first frame
        // and reused by the others).
        for shift_mm in [
            Vector3::zeros(),
            Vector3::new(30.0, -20.0, 10.0),
            Vector3::new(-45.0, 15.0, 25.0),
        ] {
            let moved: Vec<Draw> = moving
                .iter()
                .map(|draw| Draw {
                    mesh: draw.mesh,
                    world_from_mesh: Translation3::from(shift_mm) * draw.world_from_mesh,
                })
                .collect();
            let all: Vec<Draw> = fixed.iter().chain(&moved).cloned().collect();
            for laser in [&[][..], &spots[..]] {
                let mut renderer = cell.renderer_mut();
                let full = renderer.render(&pinhole, &all, laser).unwrap();
                let gray = renderer.render_gray(&pinhole, &all, laser).unwrap();
                let layered = renderer
                    .render_gray_over_fixed(&pinhole, &fixed, &moved, laser)
                    .unwrap();
                let of_full = GrayFrame::from(&full);
                assert_eq!(
                    bits(gray.linear()),
                    bits(of_full.linear()),
                    "camera {camera}: the gray readback differs from the full frame's A"
                );
                assert_eq!(
                    bits(layered.linear()),
                    bits(of_full.linear()),
                    "camera {camera}, arm moved by {shift_mm:?}, {} spots: the frame over the fixed layer differs",
                    laser.len()
                );
                layered_frames.push(layered);
            }
        }
        // Not a test of frames that cannot differ: the arm moved in view, the laser lit spots.
        for pair in layered_frames.windows(2) {
            assert_ne!(
                pair[0], pair[1],
                "camera {camera}: two frames that should differ"
            );
        }
    }
}

#[test]
fn noise_drawn_beforehand_is_the_noise_drawn_inline() {
    let scene = Scene::load(SCENE).unwrap();
    let spec = &scene.cameras[0];
    let sensor = spec.sensor_with_noise();
    assert!(sensor.draws_noise(), "the default scene's sensor is noisy");
    let mut cell = SimCell::load(SCENE).unwrap();
    let inputs = cell.frame_inputs(0).unwrap();
    let all: Vec<Draw> = inputs.fixed.iter().chain(&inputs.moving).cloned().collect();
    let frame = cell
        .renderer_mut()
        .render_gray(&inputs.camera, &all, &inputs.spots)
        .unwrap();
    let pixels = frame.linear().len();
    for seed in [1, 7, 1 << 40] {
        let inline = sensor.expose_gray(&frame, seed).unwrap();
        let drawn = sensor
            .expose_gray_drawn(&frame, &standard_normals(seed, pixels))
            .unwrap();
        assert_eq!(inline, drawn, "seed {seed}");
        let other = sensor
            .expose_gray_drawn(&frame, &standard_normals(seed + 1, pixels))
            .unwrap();
        assert_ne!(inline, other, "another seed, other noise");
    }
    let short = sensor.expose_gray_drawn(&frame, &standard_normals(3, pixels - 1));
    assert!(
        short.unwrap_err().to_string().contains("noise draws"),
        "too few draws are refused"
    );
}
