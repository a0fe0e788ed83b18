//! The planner's strategies on true meshes through the twin's mesh walker:
//! `paper` and `balanced` on a fine sphere mesh (R 120 mm, edges <= 1.5 mm) against the same
//! strategies on the exact sphere, closure on the shipped mesh parts, the walker's naive path
//! against `MeshSurface::walk_cad` (an independent walk), and the errors.

use std::path::PathBuf;

use geoloop::cad::CadPath;
use geoloop::plan::{
    MappedPath, PlanError, PlanSettings, Strategy, map_path_in_base, map_path_on,
    map_path_on_in_base,
};
use geoloop::sim::truth::mesh_geodesic::{MeshGeodesicError, MeshSurface};
use geoloop::sim::truth::mesh_walker::MeshWalker;
use geoloop::sim::world::mesh_file::load_mesh_file;
use geoloop::sim::world::shape::AnalyticSurface;
use geoloop::sim::world::tessellate::{
    SphereTessellation, plate_mesh, plate_steps_mm, sphere_mesh,
};
use geoloop::surface::SphereCap;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn shipped(name: &str) -> CadPath {
    CadPath::load(&repo(&format!("scenes/paths/{name}.toml"))).unwrap()
}

/// The sphere of radius 120 mm about the origin, edges of 0.95 mm over the 60 degree cap about
/// +z (at most 1.5 mm, checked), coarse elsewhere.
fn fine_sphere() -> MeshSurface {
    let mesh = sphere_mesh(
        120.0,
        &SphereTessellation {
            fine_edge_mm: 0.95,
            fine_cap_deg: 60.0,
            coarse_edge_mm: 6.0,
        },
    );
    let surface = MeshSurface::new(&mesh, "sphere").unwrap();
    let cos_cap = 60f64.to_radians().cos();
    let mut longest = 0.0f64;
    for tri in surface.triangles() {
        let p = tri.map(|i| surface.vertices()[i as usize]);
        if p.iter().all(|v| v.z / 120.0 >= cos_cap) {
            for k in 0..3 {
                longest = longest.max((p[(k + 1) % 3] - p[k]).norm());
            }
        }
    }
    assert!(longest <= 1.5, "longest edge {longest} mm");
    surface
}

fn largest_vertex_distance_mm(a: &MappedPath, b: &MappedPath) -> f64 {
    a.vertices
        .iter()
        .zip(&b.vertices)
        .map(|(p, q)| (p.in_base - q.in_base).norm())
        .fold(0.0, f64::max)
}

#[test]
fn sphere_mesh_paper_and_balanced_agree_with_the_exact_sphere() {
    let surface = fine_sphere();
    // The mesh in the base frame as it stands; the exact cap with its apex at (0, 0, 120).
    let walker = MeshWalker::new(&surface, Isometry3::identity());
    let exact = SphereCap::new(120.0)
        .unwrap()
        .placed(Isometry3::from(Translation3::new(0.0, 0.0, 120.0)));
    let settings = PlanSettings::default();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst_vertex = [0.0f64; 3];
    let mut worst_gap = [0.0f64; 3];
    let mut worst_turn_deg = [0.0f64; 3];
    let mut worst_side_mm = [0.0f64; 3];
    for name in ["square30", "hexagon25", "rect40x20", "square60"] {
        let cad = shipped(name);
        for _ in 0..3 {
            // A start within 15 degrees of the pole, a random heading.
            let polar: f64 = rng.random_range(0.0..15.0f64).to_radians();
            let azimuth: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let up = Vector3::new(
                polar.sin() * azimuth.cos(),
                polar.sin() * azimuth.sin(),
                polar.cos(),
            );
            let east = Vector3::z()
                .cross(&up)
                .try_normalize(1e-12)
                .unwrap_or(Vector3::x());
            let north = up.cross(&east);
            let start = Point3::from(up * 120.0);
            let reference = east * heading.cos() + north * heading.sin();
            for (k, strategy) in Strategy::ALL.into_iter().enumerate() {
                let on_sphere =
                    map_path_in_base(&exact, &start, &reference, &cad, strategy, &settings)
                        .unwrap_or_else(|e| panic!("{name} {strategy} exact: {e}"));
                let on_mesh =
                    map_path_on_in_base(&walker, &start, &reference, &cad, strategy, &settings)
                        .unwrap_or_else(|e| panic!("{name} {strategy} mesh: {e}"));
                let distance = largest_vertex_distance_mm(&on_sphere, &on_mesh);
                worst_vertex[k] = worst_vertex[k]
                    .max(distance / cad.segments.iter().map(|s| s.length_mm).sum::<f64>());
                worst_gap[k] = worst_gap[k].max(if strategy == Strategy::Naive {
                    (on_mesh.closure_gap_mm - on_sphere.closure_gap_mm).abs()
                } else {
                    on_mesh.closure_gap_mm
                });
                let turns = on_mesh
                    .turns_rad
                    .iter()
                    .zip(&on_sphere.turns_rad)
                    .map(|(a, b)| (a - b).abs().to_degrees())
                    .fold(0.0, f64::max);
                worst_turn_deg[k] = worst_turn_deg[k].max(turns);
                let sides = on_mesh
                    .side_lengths_mm
                    .iter()
                    .zip(&on_sphere.side_lengths_mm)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                worst_side_mm[k] = worst_side_mm[k].max(sides);
            }
        }
    }
    for (k, strategy) in Strategy::ALL.into_iter().enumerate() {
        println!(
            "sphere mesh vs exact sphere, {strategy}: vertices {:.2e} mm per mm of path, closure {} {:.2e} mm, turns {:.3} deg, sides {:.4} mm",
            worst_vertex[k],
            if strategy == Strategy::Naive {
                "gap difference"
            } else {
                "gap on the mesh"
            },
            worst_gap[k],
            worst_turn_deg[k],
            worst_side_mm[k]
        );
    }
    // The polyhedral allowance: geodesics on this mesh stay within 0.2 mm of great circles
    // after 100 mm (truth_mesh_geodesic.rs), 2e-3 mm per mm of path.
    for (strategy, worst) in Strategy::ALL.into_iter().zip(worst_vertex) {
        assert!(worst < 2e-3, "{strategy}: {worst} mm per mm");
    }
    assert!(worst_gap[0] < 0.03, "naive gap difference {}", worst_gap[0]);
    assert!(worst_gap[1] < 0.1 && worst_gap[2] < 0.1, "{worst_gap:?}");
}

#[test]
fn walker_naive_is_the_mesh_walk() {
    let surface = fine_sphere();
    let walker = MeshWalker::new(&surface, Isometry3::identity());
    let cad = shipped("star5");
    let start = Point3::new(3.0, -4.0, 120.0);
    let reference = Vector3::new(0.6, 0.8, 0.0);
    let mapped = map_path_on(
        &walker,
        &start,
        &reference,
        &cad,
        Strategy::Naive,
        &PlanSettings::default(),
    )
    .unwrap();
    let walk = surface
        .walk_cad(&surface.project(&start), &reference, &cad)
        .unwrap();
    for (mapped, walked) in mapped.vertices.iter().zip(&walk.vertices) {
        assert!(
            (mapped.in_local - walked).norm() < 1e-12,
            "{mapped:?} {walked}"
        );
    }
    assert!((mapped.closure_gap_mm - walk.closure_gap_mm).abs() < 1e-12);
    // Dense points at most 1 mm apart, on the mesh, both ends of every side.
    for pair in mapped.points.windows(2) {
        if pair[0].side == pair[1].side {
            assert!((pair[1].in_base - pair[0].in_base).norm() <= 1.0 + 1e-9);
        }
    }
    for (side, segment) in cad.segments.iter().enumerate() {
        let on_side: Vec<_> = mapped.points.iter().filter(|p| p.side == side).collect();
        assert!((on_side[0].in_local - mapped.vertices[side].in_local).norm() < 1e-9);
        let last = on_side[on_side.len() - 1];
        assert!((last.s_mm - segment.length_mm).abs() < 1e-12);
        assert!((last.in_local - mapped.vertices[side + 1].in_local).norm() < 1e-9);
    }
}

#[test]
fn paper_and_balanced_close_on_the_mesh_parts_and_a_cylinder_plate() {
    let settings = PlanSettings::default();
    let cylinder = AnalyticSurface::Cylinder {
        bend_radius_mm: 120.0,
    };
    let plate = plate_mesh(
        &cylinder,
        200.0,
        160.0,
        4.0,
        plate_steps_mm(Some(120.0), None, 0.0018, 5.0),
    );
    let mut parts = vec![("cylinder plate", plate)];
    for name in ["ridged_panel", "pipe_elbow", "wavy_plate"] {
        parts.push((
            name,
            load_mesh_file(&repo(&format!("scenes/meshes/{name}.stl"))).unwrap(),
        ));
    }
    let turned = Isometry3::from_parts(
        Translation3::new(850.0, 0.0, -40.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4),
    );
    for (name, mesh) in &parts {
        let surface = MeshSurface::new(mesh, name).unwrap();
        let walker = MeshWalker::new(&surface, turned);
        // The top point above (-15, -15) mm, heading +x (mesh frame), as in the scenes.
        let top = surface.project(&Point3::new(-15.0, -15.0, 50.0)).point;
        for path in ["square30", "hexagon25"] {
            let cad = shipped(path);
            let mut gaps = Vec::new();
            for strategy in Strategy::ALL {
                let mapped = map_path_on_in_base(
                    &walker,
                    &(turned * top),
                    &(turned * Vector3::x()),
                    &cad,
                    strategy,
                    &settings,
                )
                .unwrap_or_else(|e| panic!("{name} {path} {strategy}: {e}"));
                gaps.push(mapped.closure_gap_mm);
                if strategy != Strategy::Naive {
                    assert!(
                        mapped.closure_gap_mm < 0.1,
                        "{name} {path} {strategy}: {}",
                        mapped.closure_gap_mm
                    );
                }
                if strategy == Strategy::Balanced {
                    assert!(mapped.max_side_error_mm() < 0.01, "{name} {path}");
                }
            }
            println!(
                "{name} {path}: closure gaps naive {:.3e}, paper {:.3e}, balanced {:.3e} mm",
                gaps[0], gaps[1], gaps[2]
            );
            if *name == "cylinder plate" {
                assert!(gaps[0] < 0.01, "developable: naive closes, {}", gaps[0]);
            }
        }
    }
}

#[test]
fn error_leaving_the_part_is_named_by_stage_and_segment() {
    // An open 10 mm patch: the first side of a 30 mm square leaves it 8 mm after the start.
    let mesh = geoloop::sim::world::mesh::Mesh::from_raw(
        "patch",
        vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(10.0, 0.0, 0.0),
            Point3::new(10.0, 10.0, 0.0),
            Point3::new(0.0, 10.0, 0.0),
        ],
        &[[0, 1, 2], [0, 2, 3]],
    )
    .unwrap();
    let surface = MeshSurface::new(&mesh, "patch").unwrap();
    let walker = MeshWalker::new(&surface, Isometry3::identity());
    let error = map_path_on(
        &walker,
        &Point3::new(2.0, 3.0, 0.0),
        &Vector3::x(),
        &shipped("square30"),
        Strategy::Paper,
        &PlanSettings::default(),
    )
    .unwrap_err();
    assert!(matches!(error, PlanError::Segment { segment: 1, .. }));
    assert_eq!(
        error.to_string(),
        "forward trace, segment 1: mesh geodesic: the geodesic leaves the mesh at (10.0000, 3.0000, 0.0000) mm after 8.0000 mm of 30.0000 mm: it reached the mesh boundary; accepted: a path that stays on the part"
    );
    let error = geoloop::sim::truth::evaluate::EvaluationError::Mesh(MeshGeodesicError::BadFace {
        face: 9,
        face_count: 2,
    });
    assert_eq!(
        error.to_string(),
        "evaluation: true mesh: face 9 does not exist: the mesh has 2 triangles"
    );
}
