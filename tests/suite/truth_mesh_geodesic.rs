//! Polyhedral geodesics on meshes: exact against closed forms where the surface
//! unfolds (a cube, a prism, a flat grid, a cylinder plate), near great circles on a fine sphere
//! mesh, the naive square30 gap of DESIGN section 5, exact vertex and edge hits (seeded), the
//! boundary error and broken meshes.

use std::path::PathBuf;

use geoloop::cad::{CadPath, Segment};
use geoloop::sim::truth::mesh_geodesic::{MeshPoint, MeshSurface};
use geoloop::sim::world::mesh::Mesh;
use geoloop::sim::world::shape::AnalyticSurface;
use geoloop::sim::world::tessellate::{
    SphereTessellation, plate_mesh, plate_steps_mm, sphere_mesh,
};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn mesh(vertices: Vec<Point3<f64>>, faces: &[[i64; 3]]) -> Mesh {
    Mesh::from_raw("test", vertices, faces).unwrap()
}

/// The cube [0, a]^3, each face two triangles (fan from its first corner), outward.
fn cube(a: f64) -> MeshSurface {
    let v = |x: f64, y: f64, z: f64| Point3::new(x * a, y * a, z * a);
    let vertices = vec![
        v(0.0, 0.0, 0.0),
        v(1.0, 0.0, 0.0),
        v(1.0, 1.0, 0.0),
        v(0.0, 1.0, 0.0),
        v(0.0, 0.0, 1.0),
        v(1.0, 0.0, 1.0),
        v(1.0, 1.0, 1.0),
        v(0.0, 1.0, 1.0),
    ];
    let quads = [
        [0, 3, 2, 1],
        [4, 5, 6, 7],
        [0, 1, 5, 4],
        [1, 2, 6, 5],
        [2, 3, 7, 6],
        [3, 0, 4, 7],
    ];
    let faces: Vec<[i64; 3]> = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    MeshSurface::new(&mesh(vertices, &faces), "cube").unwrap()
}

fn start_on(surface: &MeshSurface, p: Point3<f64>) -> MeshPoint {
    let start = surface.project(&p);
    assert!((start.point - p).norm() < 1e-12, "{start:?} vs {p}");
    start
}

#[test]
fn cube_top_side_bottom_lands_where_the_unfolding_says() {
    let cube = cube(10.0);
    // Unfolded: u runs over the top (x = u), down the face x = 10 (z = 20 - u), then along the
    // bottom (x = 30 - u); y is the same in all three.
    let dir = Vector3::new(1.0, 0.2, 0.0).normalize();
    let start = start_on(&cube, Point3::new(2.0, 3.0, 10.0));
    let length = 25.0 / dir.x;
    let trace = cube.trace(&start, &dir, length).unwrap();
    let (u, y) = (2.0 + length * dir.x, 3.0 + length * dir.y);
    let expected = Point3::new(30.0 - u, y, 0.0);
    assert!(
        (trace.end.point - expected).norm() < 1e-9,
        "{} vs {expected}",
        trace.end.point
    );
    let expected_dir = Vector3::new(-dir.x, dir.y, 0.0);
    assert!((trace.end_dir.into_inner() - expected_dir).norm() < 1e-9);
    // Polyline length equals the traced length (straight in every face).
    let polyline: f64 = trace.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    assert!((polyline - length).abs() < 1e-9, "{polyline}");
}

#[test]
fn cube_belt_around_four_faces_wraps_exactly() {
    let cube = cube(10.0);
    // Around the side faces y = 0, x = 10, y = 10, x = 0 (perimeter 40), climbing 0.1 per mm.
    let start = start_on(&cube, Point3::new(5.0, 0.0, 2.0));
    let dir = Vector3::new(1.0, 0.0, 0.1).normalize();
    let length = 36.0 / dir.x;
    let trace = cube.trace(&start, &dir, length).unwrap();
    let expected = Point3::new(1.0, 0.0, 2.0 + length * dir.z);
    assert!(
        (trace.end.point - expected).norm() < 1e-9,
        "{} vs {expected}",
        trace.end.point
    );
    assert!((trace.end_dir.into_inner() - dir).norm() < 1e-9);
}

#[test]
fn cube_corner_splits_its_270_degrees_in_half() {
    let cube = cube(10.0);
    // Along the top's diagonal (an edge of the triangulation) into the corner (10, 10, 10):
    // 135 degrees from the backward ray on either side is the vertical edge down.
    let start = start_on(&cube, Point3::new(5.0, 5.0, 10.0));
    let dir = Vector3::new(1.0, 1.0, 0.0);
    let length = 50.0_f64.sqrt() + 3.0;
    let trace = cube.trace(&start, &dir, length).unwrap();
    assert!(
        (trace.end.point - Point3::new(10.0, 10.0, 7.0)).norm() < 1e-9,
        "{}",
        trace.end.point
    );
    assert!((trace.end_dir.into_inner() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
}

#[test]
fn prism_belt_unrolls_to_a_strip() {
    // Equilateral cross-section of side 20 (perimeter 60), height 40, lateral faces split.
    let h = 10.0 * 3.0_f64.sqrt();
    let base = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(20.0, 0.0, 0.0),
        Point3::new(10.0, h, 0.0),
    ];
    let mut vertices: Vec<Point3<f64>> = base.to_vec();
    vertices.extend(base.iter().map(|p| p + Vector3::new(0.0, 0.0, 40.0)));
    let mut faces = vec![[0, 2, 1], [3, 4, 5]];
    for k in 0..3i64 {
        let k1 = (k + 1) % 3;
        faces.extend([[k, k1, k1 + 3], [k, k1 + 3, k + 3]]);
    }
    let prism = MeshSurface::new(&mesh(vertices, &faces), "prism").unwrap();
    let strip = |u: f64, z: f64| {
        let k = (u / 20.0).floor() as usize % 3;
        let w = u - 20.0 * (u / 20.0).floor();
        base[k] + (base[(k + 1) % 3] - base[k]) * (w / 20.0) + Vector3::new(0.0, 0.0, z)
    };
    let start = start_on(&prism, strip(5.0, 5.0));
    let dir = Vector3::new(1.0, 0.0, 0.2).normalize();
    let length = 50.0 / dir.x;
    let trace = prism.trace(&start, &dir, length).unwrap();
    let expected = strip(55.0, 15.0);
    assert!(
        (trace.end.point - expected).norm() < 1e-9,
        "{} vs {expected}",
        trace.end.point
    );
}

/// A flat grid on z = 0 over [-half, half]^2 with cells of `step` and alternating diagonals.
fn flat_grid(half: f64, cells: usize) -> MeshSurface {
    let n = cells;
    let step = 2.0 * half / n as f64;
    let mut vertices = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            vertices.push(Point3::new(
                -half + step * i as f64,
                -half + step * j as f64,
                0.0,
            ));
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as i64;
    let mut faces = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                faces.extend([[a, b, c], [a, c, d]]);
            } else {
                faces.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    MeshSurface::new(&mesh(vertices, &faces), "grid").unwrap()
}

#[test]
fn seeded_aims_at_vertices_and_along_edges_stay_straight() {
    let grid = flat_grid(20.0, 20); // 2 mm cells
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut vertex_hits = 0;
    for case in 0..200 {
        let start_xy = Point3::new(
            rng.random_range(-8.0..8.0),
            rng.random_range(-8.0..8.0),
            0.0,
        );
        let (start_xy, dir) = match case % 3 {
            // Aim exactly at a grid vertex.
            0 => {
                let v = Point3::new(
                    2.0 * rng.random_range(-4..=4) as f64,
                    2.0 * rng.random_range(-4..=4) as f64,
                    0.0,
                );
                (start_xy, v - start_xy)
            }
            // Start on a grid line and run along it (through every vertex on it).
            1 => {
                let y = 2.0 * rng.random_range(-4..=4) as f64;
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                (
                    Point3::new(start_xy.x, y, 0.0),
                    Vector3::new(sign, 0.0, 0.0),
                )
            }
            // Start on a vertex and run along the diagonals (edges in every other cell).
            _ => {
                let v = Point3::new(
                    2.0 * rng.random_range(-4..=4) as f64,
                    2.0 * rng.random_range(-4..=4) as f64,
                    0.0,
                );
                (v, Vector3::new(1.0, 1.0, 0.0))
            }
        };
        if dir.norm() < 1e-6 {
            continue;
        }
        let d = dir.normalize();
        let length = rng.random_range(2.0..9.0);
        let start = grid.project(&start_xy);
        let trace = grid.trace(&start, &d, length).unwrap();
        let expected = start_xy + d * length;
        assert!(
            (trace.end.point - expected).norm() < 1e-9,
            "case {case}: {} vs {expected}",
            trace.end.point
        );
        assert!(
            (trace.end_dir.into_inner() - d).norm() < 1e-9,
            "case {case}"
        );
        vertex_hits += trace
            .points
            .iter()
            .filter(|p| {
                ((p.x / 2.0).round() * 2.0 - p.x).abs() < 1e-12
                    && ((p.y / 2.0).round() * 2.0 - p.y).abs() < 1e-12
            })
            .count();
    }
    assert!(vertex_hits > 300, "only {vertex_hits} vertex hits");
}

#[test]
fn through_a_curved_vertex_and_back_returns_to_the_start() {
    // The straightest rule splits the vertex angle in half on both sides, so it is reversible.
    let sphere = sphere_mesh(
        120.0,
        &SphereTessellation {
            fine_edge_mm: 3.0,
            fine_cap_deg: 40.0,
            coarse_edge_mm: 12.0,
        },
    );
    let surface = MeshSurface::new(&sphere, "sphere").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for case in 0..30 {
        // A face in the cap, a start inside it, aimed exactly at one of its corners (the
        // direction lies in the face's plane, so the path meets the vertex).
        let (face, tri) = loop {
            let f = rng.random_range(0..surface.triangle_count());
            let tri = surface.triangles()[f];
            if surface.vertices()[tri[0] as usize].z > 120.0 * 25f64.to_radians().cos() {
                break (f as u32, tri);
            }
        };
        let p = tri.map(|i| surface.vertices()[i as usize]);
        let (w0, w1) = (rng.random_range(0.1..0.45), rng.random_range(0.1..0.45));
        let inside = p[0] + (p[1] - p[0]) * w0 + (p[2] - p[0]) * w1;
        let v = p[case % 3];
        let start = MeshPoint {
            face,
            point: inside,
        };
        let to_vertex = v - start.point;
        let there = surface
            .trace(&start, &to_vertex, to_vertex.norm() + 5.0)
            .unwrap();
        assert!(
            there.points.iter().any(|p| (p - v).norm() < 1e-9),
            "case {case}: the path missed the vertex it aimed at"
        );
        let back = surface
            .trace(&there.end, &-there.end_dir.into_inner(), there.length_mm)
            .unwrap();
        assert!(
            (back.end.point - start.point).norm() < 1e-8,
            "case {case}: back at {} instead of {}",
            back.end.point,
            start.point
        );
    }
}

#[test]
fn leaving_the_part_names_the_point_and_the_length() {
    let grid = flat_grid(20.0, 20);
    let start = grid.project(&Point3::new(0.0, 0.3, 0.0));
    let e = grid
        .trace(&start, &Vector3::x(), 30.0)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "the geodesic leaves the mesh at (20.0000, 0.3000, 0.0000) mm after 20.0000 mm of 30.0000 mm: it reached the mesh boundary; accepted: a path that stays on the part"
    );
    let e = grid
        .trace(&start, &Vector3::x(), -1.0)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "invalid geodesic length -1 mm; accepted: a finite length >= 0 mm"
    );
    let e = grid
        .trace(&start, &Vector3::z(), 1.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("direction (0, 0, 1) at face ")
            && e.ends_with("has no component in the face's plane; accepted: a finite direction not parallel to the face normal (0.000000, 0.000000, 1.000000)"),
        "{e}"
    );
    let bad = MeshPoint {
        face: 100_000,
        point: Point3::origin(),
    };
    let e = grid
        .trace(&bad, &Vector3::x(), 1.0)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "face 100000 does not exist: the mesh has 800 triangles");
}

#[test]
fn broken_meshes_are_refused_with_the_edge_named() {
    let v = vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
        Point3::new(0.0, -1.0, 0.0),
        Point3::new(0.0, 0.0, 1.0),
    ];
    let fins = mesh(v.clone(), &[[0, 1, 2], [1, 0, 3], [0, 1, 4]]);
    let e = MeshSurface::new(&fins, "fins.stl").unwrap_err().to_string();
    assert_eq!(
        e,
        "fins.stl: the edge from vertex 0 (0, 0, 0) to vertex 1 is shared by 3 triangles; accepted: a manifold surface, each edge in one or two triangles"
    );
    let flipped = mesh(v.clone(), &[[0, 1, 2], [0, 1, 3]]);
    let e = MeshSurface::new(&flipped, "flip.obj")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "flip.obj: triangles 0 and 1 both run the edge from vertex 0 to vertex 1 the same way; accepted: consistently oriented triangles (counter-clockwise seen from outside)"
    );
    let empty = Mesh::default();
    let e = MeshSurface::new(&empty, "e.stl").unwrap_err().to_string();
    assert_eq!(
        e,
        "e.stl: the mesh has no triangles: at least one is needed"
    );
    // Two vertices welded into one make a degenerate triangle.
    let mut welded = mesh(v, &[[0, 1, 2]]);
    welded.vertices[2] = welded.vertices[1];
    let e = MeshSurface::new(&welded, "w.stl").unwrap_err().to_string();
    assert!(
        e.starts_with("w.stl: triangle 0 is degenerate (area 0e0 mm^2)"),
        "{e}"
    );
}

/// Edges of the triangles whose three vertices lie within `cap_deg` of +z, the longest.
fn longest_cap_edge_mm(surface: &MeshSurface, radius_mm: f64, cap_deg: f64) -> f64 {
    let cos_cap = cap_deg.to_radians().cos();
    let mut longest = 0.0f64;
    for tri in surface.triangles() {
        let p = tri.map(|i| surface.vertices()[i as usize]);
        if p.iter().all(|v| v.z / radius_mm >= cos_cap) {
            for k in 0..3 {
                longest = longest.max((p[(k + 1) % 3] - p[k]).norm());
            }
        }
    }
    longest
}

fn fine_sphere() -> MeshSurface {
    let sphere = sphere_mesh(
        120.0,
        &SphereTessellation {
            fine_edge_mm: 0.95,
            fine_cap_deg: 60.0,
            coarse_edge_mm: 6.0,
        },
    );
    let surface = MeshSurface::new(&sphere, "sphere").unwrap();
    let longest = longest_cap_edge_mm(&surface, 120.0, 60.0);
    assert!(longest <= 1.5, "longest edge {longest} mm");
    surface
}

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

#[test]
fn sphere_mesh_geodesics_follow_great_circles_and_square30_gap() {
    let r = 120.0;
    let surface = fine_sphere();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut worst = 0.0f64;
    for _ in 0..20 {
        // A start within 10 degrees of the pole, a random heading: 100 mm (47.7 degrees) stay
        // in the fine cap.
        let polar: f64 = rng.random_range(0.0..10.0f64).to_radians();
        let azimuth: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let n0 = Vector3::new(
            polar.sin() * azimuth.cos(),
            polar.sin() * azimuth.sin(),
            polar.cos(),
        );
        let east = Vector3::z()
            .cross(&n0)
            .try_normalize(1e-12)
            .unwrap_or(Vector3::y());
        let north = n0.cross(&east);
        let heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let d0 = east * heading.cos() + north * heading.sin();
        let start = surface.project(&Point3::from(n0 * r));
        let trace = surface.trace(&start, &d0, 100.0).unwrap();
        let a = 100.0 / r;
        let great = Point3::from((n0 * a.cos() + d0 * a.sin()) * r);
        worst = worst.max((trace.end.point - great).norm());
    }
    println!("sphere mesh: worst distance from the great circle after 100 mm: {worst:.4} mm");
    assert!(worst < 0.2, "{worst} mm");

    let cad = CadPath::load(&repo("scenes/paths/square30.toml")).unwrap();
    let start = surface.project(&Point3::new(0.0, 0.0, r));
    let walk = surface.walk_cad(&start, &Vector3::x(), &cad).unwrap();
    println!(
        "sphere mesh: naive square30 closure gap {:.4} mm (exact sphere: 1.305 mm)",
        walk.closure_gap_mm
    );
    assert!(
        (walk.closure_gap_mm - 1.305).abs() < 0.03,
        "{}",
        walk.closure_gap_mm
    );
    assert_eq!(walk.vertices.len(), 5);
}

fn segment(length_mm: f64, turn_deg: f64) -> Segment {
    Segment {
        length_mm,
        turn_rad: turn_deg.to_radians(),
        height_mm: 0.0,
        speed_mm_s: 10.0,
        process: true,
        arc: None,
    }
}

#[test]
fn cylinder_mesh_closes_naive_closed_paths() {
    let s = AnalyticSurface::Cylinder {
        bend_radius_mm: 120.0,
    };
    let steps = plate_steps_mm(Some(120.0), None, 0.0018, 5.0);
    let plate = plate_mesh(&s, 200.0, 160.0, 4.0, steps);
    let surface = MeshSurface::new(&plate, "cylinder plate").unwrap();
    assert_eq!(surface.boundary_edge_count(), 0, "plate_mesh is closed");
    let square = CadPath::load(&repo("scenes/paths/square30.toml")).unwrap();
    let triangle = CadPath::new(vec![
        segment(40.0, 10.0),
        segment(40.0, 120.0),
        segment(40.0, 120.0),
    ])
    .unwrap();
    let hexagon = CadPath::new(
        (0..6)
            .map(|i| segment(15.0, if i == 0 { 30.0 } else { 60.0 }))
            .collect(),
    )
    .unwrap();
    let mut worst = 0.0f64;
    for (cad, start_xy, heading_deg) in [
        (&square, (0.0, 0.0), 0.0),
        (&square, (-20.0, 10.0), 37.0),
        (&triangle, (-10.0, -30.0), 15.0),
        (&hexagon, (20.0, 5.0), 200.0),
    ] {
        let (p, _) = s.point_at(start_xy.0, start_xy.1);
        let h = f64::to_radians(heading_deg);
        let start = surface.project(&p);
        let walk = surface
            .walk_cad(&start, &Vector3::new(h.cos(), h.sin(), 0.0), cad)
            .unwrap();
        worst = worst.max(walk.closure_gap_mm);
    }
    println!("cylinder mesh: worst naive closure gap {worst:.2e} mm");
    assert!(worst < 0.01, "{worst}");
}
