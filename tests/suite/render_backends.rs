//! The same scene renders the same pixels on GL and Vulkan (Mesa's llvmpipe and lavapipe on a
//! CPU-only machine), when both adapters are present; frames are deterministic, and so is the
//! sensor noise for a seed.

use crate::render_support;

use geoloop::sim::render::{RenderError, RenderSettings, Renderer, with_sensor_noise};
use render_support::SyntheticScene;

fn frames_on(backends: wgpu::Backends) -> Result<(String, Vec<image::GrayImage>), RenderError> {
    let scene = SyntheticScene::new(640, 480);
    let mut renderer = Renderer::with_backends(backends, RenderSettings::default())?;
    let draws = scene.upload(&mut renderer);
    let spots = scene.all_spots();
    let frames = scene
        .cameras
        .iter()
        .map(|camera| renderer.render(camera, &draws, &spots).unwrap().gray())
        .collect();
    Ok((renderer.adapter().to_string(), frames))
}

#[test]
fn gl_and_vulkan_render_the_same_pixels() {
    let gl = frames_on(wgpu::Backends::GL);
    let vulkan = frames_on(wgpu::Backends::VULKAN);
    let ((gl_name, gl_frames), (vk_name, vk_frames)) = match (gl, vulkan) {
        (Ok(gl), Ok(vulkan)) => (gl, vulkan),
        (gl, vulkan) => {
            println!(
                "SKIPPED: needs both a GL and a Vulkan adapter; GL: {}; Vulkan: {}",
                gl.map(|(name, _)| name).unwrap_or_else(|e| e.to_string()),
                vulkan
                    .map(|(name, _)| name)
                    .unwrap_or_else(|e| e.to_string()),
            );
            return;
        }
    };
    println!("GL: {gl_name}\nVulkan: {vk_name}");
    for (index, (a, b)) in gl_frames.iter().zip(&vk_frames).enumerate() {
        let diffs: Vec<u8> = a
            .iter()
            .zip(b.iter())
            .map(|(x, y)| x.abs_diff(*y))
            .collect();
        let max = diffs.iter().copied().max().unwrap_or(0);
        let mean = diffs.iter().map(|&d| f64::from(d)).sum::<f64>() / diffs.len() as f64;
        let differing = diffs.iter().filter(|&&d| d > 0).count();
        println!(
            "cam{index}: GL vs Vulkan max abs difference {max} gray levels, mean {mean:.5}, {differing} of {} pixels differ",
            diffs.len()
        );
        assert!(max <= 2, "cam{index}: max difference {max}");
        assert!(mean < 0.01, "cam{index}: mean difference {mean}");
    }
}

#[test]
fn frames_are_deterministic_and_noise_is_deterministic_by_seed() {
    let scene = SyntheticScene::new(320, 240);
    let mut renderer = Renderer::new(RenderSettings::default()).unwrap();
    let draws = scene.upload(&mut renderer);
    let spots = scene.all_spots();
    let camera = &scene.cameras[0];
    let first = renderer.render(camera, &draws, &spots).unwrap();
    let second = renderer.render(camera, &draws, &spots).unwrap();
    assert_eq!(first, second);
    let gray = first.gray();
    let a = with_sensor_noise(&gray, 2.5, 99).unwrap();
    let b = with_sensor_noise(&gray, 2.5, 99).unwrap();
    let c = with_sensor_noise(&gray, 2.5, 100).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    // The noise is about the asked sigma (clamping at 0 and 255 only shrinks it).
    let n = gray.len() as f64;
    let sd = (a
        .iter()
        .zip(gray.iter())
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    assert!(sd > 2.2 && sd < 2.7, "noise sd {sd}");
}
