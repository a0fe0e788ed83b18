//! Laser spots and markers in rendered frames land where the pinhole projection puts them.
//!
//! A synthetic scene (tests/render_support: clay sphere of radius 120 mm at about 1 m, table,
//! 7x7 laser grid cast analytically, 4 bright markers), two 640x480 cameras. Spots: the
//! intensity-weighted centroid of laser-on minus laser-off in a window around each spot,
//! against `PinholeCamera::project` of the true centre: median < 0.2 px and max < 0.5 px over
//! the spots that analytic geometry says are visible and seen less than 75 degrees from
//! head-on (beyond that a real spot is foreshortened to a sliver, as here). Each spot's flux
//! matches the Gaussian's integral foreshortened by cos(incidence). A spot on the far side of
//! the sphere adds nothing to either frame.

use crate::render_support;

use geoloop::sim::render::{RenderSettings, Renderer};
use nalgebra::{Point2, Point3, Vector3};
use render_support::{SyntheticScene, difference, median, weighted_centroid};

const MAX_INCIDENCE_DEG: f64 = 75.0;

#[test]
fn spot_centroids_match_the_pinhole_projection_and_hidden_spots_stay_hidden() {
    let scene = SyntheticScene::new(640, 480);
    let mut renderer = Renderer::new(RenderSettings::default()).unwrap();
    println!("adapter: {}", renderer.adapter());
    let draws = scene.upload(&mut renderer);
    let spots = scene.all_spots();
    let mut errors_px = Vec::new();
    for (index, camera) in scene.cameras.iter().enumerate() {
        let off = renderer.render(camera, &draws, &[]).unwrap().gray();
        let on = renderer.render(camera, &draws, &spots).unwrap().gray();
        let diff = difference(&on, &off);
        let eye = Point3::from(camera.world_from_camera.translation.vector);
        let (mut visible, mut measured, mut grazing) = (0, 0, 0);
        for spot in &scene.grid_spots {
            let p = spot.centre_in_world_mm;
            if !scene.analytically_visible(camera, &p) {
                continue;
            }
            visible += 1;
            let normal = if p.z.abs() < 1e-9 {
                Vector3::z()
            } else {
                (p - scene.sphere_centre_in_world).normalize()
            };
            let cos_incidence = normal.dot(&(eye - p).normalize());
            if cos_incidence.acos().to_degrees() > MAX_INCIDENCE_DEG {
                grazing += 1;
                continue;
            }
            let expected = camera.project(&p).unwrap();
            let depth_mm = camera.world_from_camera.inverse_transform_point(&p).z;
            let sigma_px = spot.sigma_mm * camera.focal_px / depth_mm;
            let half = (4.0 * sigma_px).ceil() as i64 + 2;
            let (centroid, flux) =
                weighted_centroid(camera.width_px, camera.height_px, &diff, &expected, half)
                    .unwrap();
            let error_px = (centroid - expected).norm();
            // Flux of the spot's image: intensity * 255 * 2 pi sigma^2, foreshortened.
            let expected_flux = spot.intensity
                * 255.0
                * std::f64::consts::TAU
                * sigma_px
                * sigma_px
                * cos_incidence;
            assert!(
                (flux / expected_flux - 1.0).abs() < 0.1,
                "cam{index} spot at {expected}: flux {flux:.0}, expected {expected_flux:.0}"
            );
            errors_px.push(error_px);
            measured += 1;
        }
        println!(
            "cam{index}: {visible} of {} grid spots visible, {measured} measured, {grazing} beyond {MAX_INCIDENCE_DEG} deg",
            scene.grid_spots.len()
        );
        assert!(measured >= 25, "cam{index}: only {measured} spots measured");

        let hidden = renderer
            .render(camera, &draws, std::slice::from_ref(&scene.hidden_spot))
            .unwrap()
            .gray();
        assert!(!scene.analytically_visible(camera, &scene.hidden_spot.centre_in_world_mm));
        let hidden_flux: f64 = difference(&hidden, &off).iter().sum();
        assert_eq!(hidden_flux, 0.0, "cam{index}: the hidden spot shows");
    }
    let max = errors_px.iter().cloned().fold(0.0, f64::max);
    let med = median(&mut errors_px.clone());
    println!(
        "spot centroid error against project(): median {med:.3} px, max {max:.3} px over {} spots",
        errors_px.len()
    );
    assert!(med < 0.2, "median {med} px");
    assert!(max < 0.5, "max {max} px");
}

#[test]
fn markers_are_bright_and_centred_on_their_projection() {
    let mut renderer = Renderer::new(RenderSettings::default()).unwrap();
    let mut errors_px = Vec::new();
    // 333 px rows are 1332 bytes, padded to 1536 for the GPU copy: a wrong unpadding would
    // shear the image and move the markers.
    let wide = SyntheticScene::new(640, 480);
    let odd = SyntheticScene::new(333, 250);
    let draws = wide.upload(&mut renderer);
    let scene = &wide;
    for camera in wide.cameras.iter().chain(&odd.cameras) {
        let gray = renderer.render(camera, &draws, &[]).unwrap().gray();
        for centre in &scene.marker_centres_in_world {
            let expected = camera.project(centre).unwrap();
            assert!(camera.contains_px(&expected));
            let (u, v) = (expected.x as u32, expected.y as u32);
            assert_eq!(
                gray.get_pixel(u, v).0[0],
                255,
                "marker at {expected} not saturated"
            );
            // Centroid of the saturated blob: pixels at 255 near the projection.
            let radius_px = render_support::MARKER_RADIUS_MM * camera.focal_px
                / camera.world_from_camera.inverse_transform_point(centre).z;
            let half = radius_px.ceil() as i64 + 3;
            let saturated: Vec<f64> = gray
                .iter()
                .map(|&g| if g == 255 { 1.0 } else { 0.0 })
                .collect();
            let (centroid, area_px) = weighted_centroid(
                camera.width_px,
                camera.height_px,
                &saturated,
                &expected,
                half,
            )
            .unwrap();
            // The disc of the marker, area pi r^2 within a pixel ring.
            let disc = std::f64::consts::PI * radius_px * radius_px;
            assert!(
                (area_px - disc).abs() < std::f64::consts::TAU * radius_px,
                "area {area_px} vs {disc}"
            );
            errors_px.push((centroid - expected).norm());
        }
    }
    let max = errors_px.iter().cloned().fold(0.0, f64::max);
    println!(
        "marker centroid error: max {max:.3} px over {} markers",
        errors_px.len()
    );
    assert!(max < 0.3, "max {max} px");
}

#[test]
fn the_image_is_where_the_camera_looks_and_world_up_is_up() {
    // Independent of the spot test: the sphere's top is above its bottom in the image, and
    // the projected sphere centre is on the clay (not background, not table).
    let scene = SyntheticScene::new(640, 480);
    let mut renderer = Renderer::new(RenderSettings::default()).unwrap();
    let draws = scene.upload(&mut renderer);
    let camera = &scene.cameras[0];
    let gray = renderer.render(camera, &draws, &[]).unwrap().gray();
    let top = camera
        .project(&(scene.sphere_centre_in_world + Vector3::z() * 119.0))
        .unwrap();
    let above_top = camera
        .project(&(scene.sphere_centre_in_world + Vector3::z() * 135.0))
        .unwrap();
    let centre = camera.project(&scene.sphere_centre_in_world).unwrap();
    let at = |p: Point2<f64>| f64::from(gray.get_pixel(p.x as u32, p.y as u32).0[0]);
    assert!(top.y < centre.y);
    // Lit from above: the top of the ball is brighter than the table behind it; background
    // beyond the sphere top is the (darker) table.
    assert!(
        at(top) > at(above_top) + 20.0,
        "top {} vs above {}",
        at(top),
        at(above_top)
    );
    assert!(at(centre) > 60.0);
}
