//! The sphere scene's acceptance figures: tessellation error over the fine cap, ray hits on the
//! mesh against the analytic sphere, laser spots visible to both cameras, the start pixel.

use std::sync::OnceLock;

use geoloop::scene::Scene;
use geoloop::sim::world::tessellate::{SphereTessellation, sphere_cap_error_mm, sphere_mesh};
use geoloop::sim::world::{BodyKind, LinkSegment, Visibility, World};
use nalgebra::{Point3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const R: f64 = 120.0;

fn world() -> &'static World {
    static W: OnceLock<World> = OnceLock::new();
    W.get_or_init(|| {
        World::from_scene(&Scene::load("scenes/sphere_square30.toml").unwrap()).unwrap()
    })
}

fn centre() -> Point3<f64> {
    Point3::new(850.0, 0.0, 520.0)
}

#[test]
fn sphere_cap_tessellation_error_below_2_micrometres() {
    let cut = SphereTessellation::for_radius(R);
    let mesh = sphere_mesh(R, &cut);
    // Vertices exactly on the sphere, normals radial.
    for (v, n) in mesh.vertices.iter().zip(&mesh.normals) {
        assert!((v.coords.norm() - R).abs() < 1e-9);
        assert!((v.coords / R - n).norm() < 1e-9);
    }
    let (err_mm, cap_triangles) = sphere_cap_error_mm(&mesh, R, cut.fine_cap_deg);
    println!(
        "sphere R {R}: {} triangles in all, {cap_triangles} in the {} deg cap, edge {:.3} mm, max error over the cap {:.3} um",
        mesh.triangles.len(),
        cut.fine_cap_deg,
        cut.fine_edge_mm,
        err_mm * 1e3
    );
    assert!(err_mm <= 0.002, "{err_mm}");
    assert!(err_mm > 0.0005, "the measure must see the sag: {err_mm}");
    // Closed and outward: volume from the divergence theorem near 4/3 pi R^3 (coarse part below).
    let vol: f64 = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize].coords);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum();
    let exact = 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    assert!((vol / exact - 1.0).abs() < 2e-3, "{vol} vs {exact}");
    // Every edge shared by exactly two triangles (watertight across the fine/coarse seam).
    let mut edges = std::collections::HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
            *edges.entry((a, b)).or_insert(0) += 1;
        }
    }
    assert!(edges.values().all(|&c| c == 2));
}

#[test]
fn ray_hits_on_sphere_mesh_within_2_micrometres() {
    let w = world();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst = 0.0f64;
    let mut hits = 0;
    for _ in 0..2000 {
        // A target on the cap (polar angle < 40 deg), a ray from 500 mm out along a random
        // direction within 50 deg of the outward normal there.
        let theta = rng.random::<f64>() * 40f64.to_radians();
        let phi = rng.random::<f64>() * std::f64::consts::TAU;
        let n = Vector3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        let target = centre() + n * R;
        let tilt = Vector3::new(
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
        ) * 1.2;
        let back = (n + tilt).normalize();
        let origin = target + back * 500.0;
        let dir = Unit::new_normalize(target - origin);
        let Some(hit) = w.cast_ray(&origin, &dir, 2000.0) else {
            continue;
        };
        if hit.body != BodyKind::Workpiece {
            continue;
        }
        hits += 1;
        let dev = (hit.point_in_world - centre()).norm() - R;
        worst = worst.max(dev.abs());
        // The analytic ground truth agrees.
        let sp = w.workpiece_surface_point(&hit.point_in_world);
        assert!((sp.height_mm - dev).abs() < 1e-9);
    }
    println!(
        "{hits} hits, largest distance from the analytic sphere {:.3} um",
        worst * 1e3
    );
    assert!(hits > 1800, "{hits}");
    assert!(worst <= 0.002, "{worst}");
}

#[test]
fn sphere_square30_spots_on_sphere_and_seen_by_both_cameras() {
    let w = world();
    let spots = w.laser_beams();
    assert_eq!(spots.len(), 49);
    let mut both = 0;
    let mut worst_um = 0.0f64;
    for s in &spots {
        let Some(hit) = s.hit else { continue };
        if hit.body != BodyKind::Workpiece {
            continue;
        }
        worst_um = worst_um.max(((hit.point_in_world - centre()).norm() - R).abs() * 1e3);
        // Independent visibility check: projection in frame, facing, and the camera's ray to
        // the hit meets nothing before it.
        let seen = w.cameras.iter().all(|cam| {
            let in_frame = cam.project_in_frame(&hit.point_in_world).is_some();
            let to_cam = cam.centre_in_world() - hit.point_in_world;
            let facing = (hit.point_in_world - centre()).dot(&to_cam) > 0.0;
            let dist = to_cam.norm();
            let first = w.cast_ray(
                &cam.centre_in_world(),
                &Unit::new_normalize(-to_cam),
                dist + 1.0,
            );
            let unoccluded = first.is_some_and(|f| {
                (f.distance_mm - dist).abs() < 0.01 && f.body == BodyKind::Workpiece
            });
            let agree =
                w.visibility(cam, &hit.point_in_world, &hit.normal_in_world) == Visibility::Visible;
            assert_eq!(agree, in_frame && facing && unoccluded);
            in_frame && facing && unoccluded
        });
        both += seen as usize;
    }
    println!(
        "sphere_square30: {both} of 49 spots on the sphere and visible to both cameras; hits within {worst_um:.3} um of the sphere"
    );
    assert!(both >= 40, "{both}");
    assert!(worst_um <= 2.0);
}

#[test]
fn start_pixel_lifts_to_the_square_corner() {
    let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    let w = world();
    let (o, d) = w.cameras[0].ray_through(&scene.job.start.pixel);
    let hit = w.cast_ray(&o, &d, 5000.0).unwrap();
    assert_eq!(hit.body, BodyKind::Workpiece);
    // The corner of the square centred on the top: above (-15, -15) mm from the apex.
    let corner = Point3::new(835.0, -15.0, 520.0 + (R * R - 450.0).sqrt());
    assert!(
        (hit.point_in_world - corner).norm() < 0.5,
        "{:?}",
        hit.point_in_world
    );
    let (o, d) = w.cameras[0].ray_through(&scene.job.start.direction_pixel);
    let ahead = w.cast_ray(&o, &d, 5000.0).unwrap().point_in_world;
    let heading = (ahead - hit.point_in_world).normalize();
    assert!(heading.x > 0.99, "{heading:?}");
}

#[test]
fn arm_and_tool_occlude_laser_and_cameras() {
    let mut w = world().clone();
    let spots_before = w.laser_beams();
    let centre_spot = spots_before[24].hit.unwrap();
    // A link across the central beam, 100 mm above the top.
    let y = Point3::new(850.0, 0.0, 740.0);
    w.set_arm(
        &[LinkSegment {
            start_in_world: y - Vector3::y() * 100.0,
            end_in_world: y + Vector3::y() * 100.0,
            radius_mm: 20.0,
        }],
        None,
    )
    .unwrap();
    let spots = w.laser_beams();
    assert_eq!(spots[24].hit.unwrap().body, BodyKind::Arm);
    assert!((spots[24].hit.unwrap().point_in_world.z - 760.0).abs() < 0.5);
    // The tool between camera 0 and the central spot hides it from camera 0 only.
    let cam0 = w.cameras[0].clone();
    let mid = cam0.centre_in_world() + (centre_spot.point_in_world - cam0.centre_in_world()) * 0.5;
    let world_from_flange = nalgebra::Isometry3::translation(mid.x, mid.y, mid.z - 100.0);
    w.set_arm(&[], Some(&world_from_flange)).unwrap();
    assert!(w.bodies.iter().any(|b| b.kind == BodyKind::Marker));
    assert_eq!(
        w.visibility(
            &cam0,
            &centre_spot.point_in_world,
            &centre_spot.normal_in_world
        ),
        Visibility::Occluded(BodyKind::Tool)
    );
    assert_eq!(
        w.visibility(
            &w.cameras[1].clone(),
            &centre_spot.point_in_world,
            &centre_spot.normal_in_world
        ),
        Visibility::Visible
    );
    // The underside of the sphere faces away from camera 0.
    let below = centre() + Vector3::new(0.0, -0.6, -0.8) * R;
    let v = w.visibility(&cam0, &below, &Vector3::new(0.0, -0.6, -0.8));
    assert!(
        matches!(v, Visibility::BackFacing | Visibility::OutOfFrame),
        "{v:?}"
    );
}

#[test]
fn the_cameras_draw_a_coarser_sphere_within_its_render_sag() {
    let workpiece = &world().workpiece;
    let render = workpiece.render_mesh_in_workpiece.as_ref().unwrap();
    // The same independent sag measure as the fine cap's, against the analytic radius.
    let (err_mm, cap_triangles) = sphere_cap_error_mm(render, R, 45.0);
    let fine = workpiece.mesh_in_workpiece.triangles.len();
    println!(
        "render sphere: {} triangles ({cap_triangles} in the cap) against {fine}, max sag over the cap {:.4} mm",
        render.triangles.len(),
        err_mm
    );
    assert!(
        err_mm <= 1.3 * geoloop::sim::world::RENDER_SAG_MM,
        "{err_mm} mm"
    );
    assert!(render.triangles.len() * 5 < fine);
    // The drawn body is the coarse mesh, the raycast one the fine mesh.
    let body = &world().bodies[0];
    assert_eq!(body.kind, BodyKind::Workpiece);
    assert_eq!(body.mesh_in_world.triangles.len(), fine);
    let drawn = world().render_meshes();
    assert_eq!(drawn[0].1.indices.len(), 3 * render.triangles.len());
}
