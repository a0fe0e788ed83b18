//! The generated mesh scenes (`scenes/ridged_panel.toml`, `scenes/pipe_elbow.toml`):
//! the shipped STL files match their generators byte for byte, the meshes are manifold
//! surfaces the geodesic tracer accepts, at least 40 laser spots hit each part and are seen by
//! both cameras, the start pixels look at the part, the regions hold every seen spot, and the
//! naive square30 walked on the true mesh gives its closure gap (reported).

use std::path::PathBuf;

use geoloop::cad::CadPath;
use geoloop::scene::Scene;
use geoloop::sim::truth::mesh_geodesic::MeshSurface;
use geoloop::sim::truth::parts::{
    PIPE_ELBOW_STL_HEADER, PipeElbow, RIDGED_PANEL_STL_HEADER, RidgedPanel,
};
use geoloop::sim::world::mesh_file::{load_mesh_file, stl_binary_bytes};
use geoloop::sim::world::{BodyKind, Visibility, World};
use nalgebra::{Point2, Point3, Vector3};

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn volume(mesh: &geoloop::sim::world::Mesh) -> f64 {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize].coords);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum()
}

#[test]
fn shipped_meshes_match_their_generators() {
    for (file, mesh, header) in [
        (
            "scenes/meshes/ridged_panel.stl",
            RidgedPanel::default().mesh(),
            RIDGED_PANEL_STL_HEADER,
        ),
        (
            "scenes/meshes/pipe_elbow.stl",
            PipeElbow::default().mesh(),
            PIPE_ELBOW_STL_HEADER,
        ),
    ] {
        let shipped = std::fs::read(repo(file)).unwrap();
        assert!(
            shipped == stl_binary_bytes(&mesh, header),
            "{file} differs from its generator: run `cargo run --example gen_truth_parts`"
        );
    }
}

#[test]
fn generated_parts_are_closed_and_outward() {
    // Divergence theorem: the enclosed volume against the closed forms.
    let elbow = PipeElbow::default();
    let mesh = elbow.mesh();
    let (rb, r, r_in) = (160.0, 50.0, 46.0);
    let exact = std::f64::consts::FRAC_PI_2 * rb * std::f64::consts::PI * (r * r - r_in * r_in);
    // The inner surface is cut in 7.5 degree steps along the bend: its chords shrink the bore
    // by O(step^2) (measured +1.5% on the wall's volume).
    let v = volume(&mesh);
    assert!(
        (v - exact).abs() < 0.02 * exact,
        "elbow volume {v} vs {exact}"
    );
    assert_eq!(
        MeshSurface::new(&mesh, "elbow")
            .unwrap()
            .boundary_edge_count(),
        0
    );
    let panel = RidgedPanel::default();
    let mesh = panel.mesh();
    // Volume over the bottom plane z = -11.5: the mean of the top height is
    // -A0 (1 - mean(r)) with mean(r) = 3/8 over whole ridge periods (240 mm = 2 periods) and
    // A(y) averaging A0 over the symmetric width.
    let exact = 240.0 * 180.0 * (11.5 - 6.0 * (1.0 - 3.0 / 8.0));
    let v = volume(&mesh);
    assert!(
        (v - exact).abs() < 1e-3 * exact,
        "panel volume {v} vs {exact}"
    );
    assert_eq!(
        MeshSurface::new(&mesh, "panel")
            .unwrap()
            .boundary_edge_count(),
        0
    );
}

/// Spots that hit the workpiece and both cameras see.
fn seen_spots(world: &World) -> Vec<Point3<f64>> {
    world
        .laser_beams()
        .iter()
        .filter_map(|beam| beam.hit)
        .filter(|hit| hit.body == BodyKind::Workpiece)
        .filter(|hit| {
            world.cameras.iter().take(2).all(|camera| {
                world.visibility(camera, &hit.point_in_world, &hit.normal_in_world)
                    == Visibility::Visible
            })
        })
        .map(|hit| hit.point_in_world)
        .collect()
}

fn inside_polygon(p: &Point2<f64>, polygon: &[Point2<f64>]) -> bool {
    let mut inside = false;
    for k in 0..polygon.len() {
        let (a, b) = (polygon[k], polygon[(k + 1) % polygon.len()]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

#[test]
fn mesh_scenes_see_the_laser_and_walk_the_square() {
    for name in ["ridged_panel", "pipe_elbow"] {
        let scene = Scene::load(repo(&format!("scenes/{name}.toml"))).unwrap();
        let world = World::from_scene(&scene).unwrap();
        let spots = seen_spots(&world);
        assert!(
            spots.len() >= 40,
            "{name}: {} spots seen by both cameras",
            spots.len()
        );
        for region in &scene.job.regions {
            let camera = &world.cameras[region.camera];
            let mut lo = Point2::new(f64::MAX, f64::MAX);
            let mut hi = Point2::new(f64::MIN, f64::MIN);
            for spot in &spots {
                let uv = camera.project(spot).unwrap();
                lo = lo.inf(&uv);
                hi = hi.sup(&uv);
                assert!(
                    inside_polygon(&uv, &region.polygon_px),
                    "{name}: spot pixel {uv} outside the region of camera {}",
                    region.camera
                );
            }
            println!("{name}: camera {} spots span {lo} .. {hi}", region.camera);
        }
        // The surface points 15 mm before the centre in x and y, and 20 mm further along x.
        let w_from_p = &scene.workpiece.world_from_workpiece;
        let centre = w_from_p * Point3::origin();
        let above = |dx: f64, dy: f64| {
            let top = centre + Vector3::new(dx, dy, 200.0);
            world
                .cast_ray(&top, &-Vector3::z_axis(), 400.0)
                .unwrap()
                .point_in_world
        };
        let (start, towards) = (above(-15.0, -15.0), above(5.0, -15.0));
        let camera = &world.cameras[0];
        println!(
            "{name}: start pixel {} direction pixel {}",
            camera.project(&start).unwrap(),
            camera.project(&towards).unwrap()
        );
        // The scene's start pixel looks at the part, within 0.5 mm of that point.
        let (origin, ray) = camera.ray_through(&scene.job.start.pixel);
        let hit = world.cast_ray(&origin, &ray, 5000.0).unwrap();
        assert_eq!(hit.body, BodyKind::Workpiece, "{name}");
        assert!(
            (hit.point_in_world - start).norm() < 0.5,
            "{name}: start pixel sees {} instead of {start}",
            hit.point_in_world
        );
        // The naive square30 walked on the true mesh from there.
        let mesh = load_mesh_file(&repo(&format!("scenes/meshes/{name}.stl"))).unwrap();
        let surface = MeshSurface::new(&mesh, name).unwrap();
        let cad = CadPath::load(&scene.job.path_file).unwrap();
        let start_in_part = w_from_p.inverse_transform_point(&start);
        let towards_in_part = w_from_p.inverse_transform_point(&towards);
        let walk = surface
            .walk_cad(
                &surface.project(&start_in_part),
                &(towards_in_part - start_in_part),
                &cad,
            )
            .unwrap();
        println!(
            "{name}: naive square30 on the true mesh: closure gap {:.4} mm",
            walk.closure_gap_mm
        );
        assert!(walk.closure_gap_mm < 5.0, "{name}: {}", walk.closure_gap_mm);
    }
}
