//! The lamp's shadows, on and off (`RenderSettings::shadows`, compiled in or out of the scene
//! shader by its SHADOWS override constant): with shadows, the table where analytic geometry
//! puts the sphere's shadow loses exactly the lamp's share, albedo * diffuse * cos(incidence)
//! of full white, and stays as it was where the lamp reaches; without shadows nothing is
//! darkened.

use crate::render_support;

use geoloop::sim::render::{RenderSettings, Renderer};
use nalgebra::Point3;
use render_support::{MARKER_RADIUS_MM, SPHERE_RADIUS_MM, SyntheticScene};

/// The table's albedo in `SyntheticScene::upload`.
const TABLE_ALBEDO: f64 = 0.45;

#[test]
fn the_sphere_shadows_the_table_only_with_shadows_on() {
    let scene = SyntheticScene::new(640, 480);
    let settings = RenderSettings::default();
    let light = settings.light_towards_in_world.normalize();
    let frame = |shadows: bool| {
        let mut renderer = Renderer::new(RenderSettings {
            shadows,
            ..settings.clone()
        })
        .unwrap();
        let draws = scene.upload(&mut renderer);
        scene
            .cameras
            .iter()
            .map(|camera| renderer.render(camera, &draws, &[]).unwrap().gray())
            .collect::<Vec<_>>()
    };
    let (lit_frames, shadowed_frames) = (frame(false), frame(true));
    // The lamp's share on the table (normal +z), in gray levels.
    let lamp_gray = 255.0 * TABLE_ALBEDO * settings.diffuse * light.z;
    let (mut inside, mut outside) = (0, 0);
    for (c, camera) in scene.cameras.iter().enumerate() {
        let (lit, shadowed) = (&lit_frames[c], &shadowed_frames[c]);
        for i in -100..=100 {
            for j in -100..=100 {
                let p = Point3::new(f64::from(i) * 4.0, f64::from(j) * 4.0, 0.0);
                // Distance from the sphere centre to the line from p towards the lamp.
                let to_centre = scene.sphere_centre_in_world - p;
                let along = to_centre.dot(&light);
                let miss_mm = (to_centre - light * along).norm();
                let Some(px) = camera.project_in_frame(&p) else {
                    continue;
                };
                // Away from the shadow's edge (the 2 x 2 filtered map blurs it over a few mm).
                let in_shadow = along > 0.0 && miss_mm < SPHERE_RADIUS_MM - 15.0;
                let in_light = along <= 0.0 || miss_mm > SPHERE_RADIUS_MM + 15.0;
                if !scene.analytically_visible(camera, &p) || !(in_shadow || in_light) {
                    continue;
                }
                // Away from the markers (in view and in the lamp's path).
                let near_marker = scene.marker_centres_in_world.iter().any(|m| {
                    let to_marker = m - p;
                    let miss_mm = (to_marker - light * to_marker.dot(&light)).norm();
                    let seen_px = camera.project(m).map_or(f64::INFINITY, |q| (q - px).norm());
                    miss_mm < MARKER_RADIUS_MM + 15.0 || seen_px < 25.0
                });
                if near_marker {
                    continue;
                }
                // Away from the sphere's outline too (its antialiased edge mixes colours).
                let nearby_visible = [(-3.0, 0.0), (3.0, 0.0), (0.0, -3.0), (0.0, 3.0)]
                    .iter()
                    .all(|(du, dv)| {
                        let q = nalgebra::Point2::new(px.x + du, px.y + dv);
                        let (origin, direction) = camera.ray_through(&q);
                        render_support::ray_sphere(
                            &origin,
                            &direction.into_inner(),
                            &scene.sphere_centre_in_world,
                        )
                        .is_none()
                    });
                if !nearby_visible {
                    continue;
                }
                let (u, v) = (px.x as u32, px.y as u32);
                let a = f64::from(lit.get_pixel(u, v).0[0]);
                let b = f64::from(shadowed.get_pixel(u, v).0[0]);
                if in_shadow {
                    assert!(
                        (a - b - lamp_gray).abs() <= 2.0,
                        "camera {c}: table at {p} in shadow: {a} lit, {b} shadowed, expected a drop of {lamp_gray:.1}"
                    );
                    inside += 1;
                } else {
                    assert!(
                        (a - b).abs() <= 1.0,
                        "camera {c}: table at {p} in the light: {a} without shadows, {b} with"
                    );
                    outside += 1;
                }
            }
        }
    }
    println!("{inside} table points in the shadow, {outside} in the light");
    assert!(inside >= 20 && outside >= 500, "{inside} / {outside}");
}
