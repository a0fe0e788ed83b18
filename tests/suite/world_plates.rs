//! Plates (cylinder, dome, saddle) and the wavy mesh plate: tessellation error against the
//! analytic surfaces, the analytic projections against independent geometry, the shipped STL
//! against its generator, and the mesh ground truth.

use geoloop::scene::{Scene, WorkpieceShape};
use geoloop::sim::world::mesh_file::{parse_stl, stl_binary_bytes};
use geoloop::sim::world::shape::AnalyticSurface;
use geoloop::sim::world::tessellate::sampled_error_mm;
use geoloop::sim::world::wavy::{WAVY_PLATE_STL_HEADER, WavyPlate};
use geoloop::sim::world::{BodyKind, Visibility, World};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn world(name: &str) -> World {
    World::from_scene(&Scene::load(format!("scenes/{name}.toml")).unwrap()).unwrap()
}

#[test]
fn plate_tessellation_error_below_2_micrometres() {
    for name in ["plate_cylinder", "plate_dome", "plate_saddle"] {
        let w = world(name);
        let surface = w.workpiece.analytic.unwrap();
        let mesh = &w.workpiece.mesh_in_workpiece;
        // The top surface: triangles whose three vertices lie on it.
        let on_top =
            |p: &[Point3<f64>; 3]| p.iter().all(|v| surface.project(v).height_mm.abs() < 1e-9);
        let (err_mm, top) = sampled_error_mm(mesh, &surface, 8, on_top);
        println!(
            "{name}: {} triangles, {top} on the top surface, max error {:.3} um",
            mesh.triangles.len(),
            err_mm * 1e3
        );
        assert!(err_mm <= 0.002, "{name}: {err_mm}");
        assert!(top > 1000);
        // The bottom lies one thickness below the top, along the normal.
        let t = match w.workpiece.shape {
            WorkpieceShape::CylinderPlate { thickness_mm, .. }
            | WorkpieceShape::DoublePlate { thickness_mm, .. } => thickness_mm,
            _ => unreachable!(),
        };
        let below = mesh
            .vertices
            .iter()
            .filter(|v| (surface.project(v).height_mm + t).abs() < 1e-9)
            .count();
        assert!(below >= top / 2, "{name}: {below} bottom vertices");
    }
}

#[test]
fn analytic_curvatures_match_the_radii() {
    // Independent check of the parametrisation: near the origin z ~ -(s^2 / (2 Rx) + t^2 / (2 Ry)),
    // and a point of arc length s along x lies on the circle of radius Rx about (0, 0, -Rx).
    for (rx, ry) in [(400.0, 300.0), (400.0, -300.0), (-250.0, 500.0)] {
        let s = AnalyticSurface::Torus {
            radius_x_mm: rx,
            radius_y_mm: ry,
        };
        let h: f64 = 2.0;
        let z_x = s.point_at(h, 0.0).0.z;
        let z_y = s.point_at(0.0, h).0.z;
        assert!((z_x + h * h / (2.0 * rx)).abs() < 1e-6, "{rx} {ry}: {z_x}");
        assert!((z_y + h * h / (2.0 * ry)).abs() < 1e-6, "{rx} {ry}: {z_y}");
        let p = s.point_at(100.0, 0.0).0;
        assert!(((p - Point3::new(0.0, 0.0, -rx)).norm() - rx.abs()).abs() < 1e-9);
        let p = s.point_at(0.0, 80.0).0;
        assert!(((p - Point3::new(0.0, 0.0, -ry)).norm() - ry.abs()).abs() < 1e-9);
    }
    let c = AnalyticSurface::Cylinder {
        bend_radius_mm: -300.0,
    };
    let (p, n) = c.point_at(60.0, 10.0);
    assert!(((p - Point3::new(0.0, 10.0, 300.0)).norm() - 300.0).abs() < 1e-9);
    assert!(n.z > 0.0 && p.z > 0.0, "hollow: the edges rise");
}

#[test]
fn analytic_projection_recovers_offsets_along_the_normal() {
    let shapes = [
        AnalyticSurface::Sphere { radius_mm: 120.0 },
        AnalyticSurface::Cylinder {
            bend_radius_mm: 300.0,
        },
        AnalyticSurface::Cylinder {
            bend_radius_mm: -300.0,
        },
        AnalyticSurface::Torus {
            radius_x_mm: 400.0,
            radius_y_mm: 300.0,
        },
        AnalyticSurface::Torus {
            radius_x_mm: 400.0,
            radius_y_mm: -300.0,
        },
        AnalyticSurface::Torus {
            radius_x_mm: -400.0,
            radius_y_mm: 300.0,
        },
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for s in shapes {
        for _ in 0..200 {
            let (a, b) = (rng.random_range(-80.0..80.0), rng.random_range(-60.0..60.0));
            let (foot, n) = s.point_at(a, b);
            assert!((n.norm() - 1.0).abs() < 1e-12);
            let h = rng.random_range(-2.5..20.0);
            let q = foot + n * h;
            let sp = s.project(&q);
            assert!(
                (sp.height_mm - h).abs() < 1e-9,
                "{s:?}: {} vs {h}",
                sp.height_mm
            );
            assert!((sp.foot - foot).norm() < 1e-9);
            assert!((sp.normal.into_inner() - n).norm() < 1e-9);
            // The normal is perpendicular to the surface: finite differences of point_at.
            let e = 1e-4;
            let ds = s.point_at(a + e, b).0 - s.point_at(a - e, b).0;
            let dt = s.point_at(a, b + e).0 - s.point_at(a, b - e).0;
            assert!(ds.normalize().dot(&n).abs() < 1e-7 && dt.normalize().dot(&n).abs() < 1e-7);
            // Arc-length parametrisation along the centre lines.
            if b == 0.0 {
                assert!((ds.norm() / (2.0 * e) - 1.0).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn plates_rest_on_the_table_and_spots_are_seen() {
    for name in ["plate_cylinder", "plate_dome", "plate_saddle", "wavy_plate"] {
        let w = world(name);
        let (lo, _) = w.bodies[0].mesh_in_world.bounding_box().unwrap();
        assert!((lo.z - 400.0).abs() < 0.05, "{name}: lowest point {}", lo.z);
        let spots = w.laser_beams();
        let seen = spots
            .iter()
            .filter_map(|s| s.hit)
            .filter(|h| h.body == BodyKind::Workpiece)
            .filter(|h| {
                w.cameras.iter().all(|c| {
                    w.visibility(c, &h.point_in_world, &h.normal_in_world) == Visibility::Visible
                })
            })
            .count();
        println!("{name}: {seen} of 49 spots on the part and visible to both cameras");
        assert!(seen >= 40, "{name}: {seen}");
    }
}

#[test]
fn shipped_wavy_stl_matches_its_generator() {
    let plate = WavyPlate::default();
    let mesh = plate.mesh();
    let shipped = std::fs::read("scenes/meshes/wavy_plate.stl").unwrap();
    assert!(
        shipped == stl_binary_bytes(&mesh, WAVY_PLATE_STL_HEADER),
        "regenerate: cargo run --example gen_wavy_plate"
    );
    let loaded = parse_stl(&shipped, "wavy_plate.stl").unwrap();
    assert_eq!(loaded.triangles.len(), mesh.triangles.len());
    // Tessellation error of the top against z = f(x, y), sampled (vertical distance; the slope
    // is below 0.1, so the normal distance is within 0.5% of it).
    let mut worst = 0.0f64;
    let mut top = 0;
    for t in &loaded.triangles {
        let p = t.map(|i| loaded.vertices[i as usize]);
        if !p
            .iter()
            .all(|v| (v.z - plate.height_mm(v.x, v.y)).abs() < 1e-4)
        {
            continue;
        }
        top += 1;
        for (u, v) in [
            (1.0 / 3.0, 1.0 / 3.0),
            (0.5, 0.0),
            (0.0, 0.5),
            (0.5, 0.5),
            (0.25, 0.25),
        ] {
            let q = p[0] + (p[1] - p[0]) * u + (p[2] - p[0]) * v;
            worst = worst.max((q.z - plate.height_mm(q.x, q.y)).abs());
        }
    }
    println!(
        "wavy plate: {} triangles, {top} on top, max error {:.3} um (f32 file)",
        loaded.triangles.len(),
        worst * 1e3
    );
    assert!(worst <= 0.002, "{worst}");
}

#[test]
fn mesh_ground_truth_heights_and_normals() {
    let w = world("wavy_plate");
    let plate = WavyPlate::default();
    let w_from_p = w.workpiece.world_from_workpiece;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..50 {
        let (x, y) = (rng.random_range(-60.0..60.0), rng.random_range(-50.0..50.0));
        let h = rng.random_range(-1.5..10.0);
        let n = plate.normal(x, y);
        let q = w_from_p * (Point3::new(x, y, plate.height_mm(x, y)) + n * h);
        let sp = w.workpiece_surface_point(&q);
        assert!((sp.height_mm - h).abs() < 0.01, "{} vs {h}", sp.height_mm);
        assert!(
            sp.normal.dot(&(w_from_p * n)) > (0.2f64).to_radians().cos(),
            "normal off by more than 0.2 deg"
        );
    }
    // Far below the plate (inside the table): negative height.
    let q = w_from_p * Point3::new(0.0, 0.0, -5.0);
    assert!(w.workpiece_surface_point(&q).height_mm < 0.0);
    let _ = Vector3::<f64>::zeros();
}

#[test]
fn missing_mesh_file_names_the_file() {
    let text = std::fs::read_to_string("scenes/wavy_plate.toml")
        .unwrap()
        .replace("meshes/wavy_plate.stl", "meshes/missing.stl");
    let scene = Scene::parse(&text, std::path::Path::new("scenes/wavy_plate.toml")).unwrap();
    let e = World::from_scene(&scene).unwrap_err().to_string();
    assert!(
        e.starts_with("scenes/meshes/missing.stl: cannot read the mesh file:"),
        "{e}"
    );
}

#[test]
fn arm_chain_from_base_points() {
    use geoloop::sim::world::LinkSegment;
    let base = nalgebra::Isometry3::translation(0.0, 0.0, 450.0);
    let links = LinkSegment::chain(
        &base,
        &[
            Point3::origin(),
            Point3::new(150.0, 0.0, 0.0),
            Point3::new(150.0, 0.0, 600.0),
        ],
        60.0,
    );
    assert_eq!(links.len(), 2);
    assert_eq!(links[1].end_in_world, Point3::new(150.0, 0.0, 1050.0));
    let mut w = world("plate_cylinder");
    w.set_arm(&links, None).unwrap();
    // A ray along world -x at the upper arm's height hits the upper arm's +x side, r = 60 away.
    let dir = nalgebra::Unit::new_normalize(-Vector3::x());
    let hit = w
        .cast_ray(&Point3::new(600.0, 0.0, 800.0), &dir, 1000.0)
        .unwrap();
    assert_eq!(hit.body, BodyKind::Arm);
    assert!(
        (hit.point_in_world.x - 210.0).abs() < 1e-6,
        "{:?}",
        hit.point_in_world
    );
    // Replacing the arm removes the old links.
    w.set_arm(&[], None).unwrap();
    assert!(
        w.cast_ray(&Point3::new(600.0, 0.0, 800.0), &dir, 1000.0)
            .is_none()
    );
}
