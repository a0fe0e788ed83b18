//! Arcs on surfaces, against independent geometry: on a plane the planar arc; on a sphere the
//! small circle (closed form: geodesic curvature cot(r/R)/R, circumference 2 pi R sin(r/R),
//! every point at geodesic distance r from the centre), also on a fine sphere mesh through the
//! twin's mesh walker; on a cylinder the planar circle wrapped round it (the cylinder is
//! developable, so geodesic curvature survives the unrolling). Then the strategies on mixed
//! paths (slot, rounded rectangle, circle): closure, exact curvature, the side errors.

use std::f64::consts::PI;
use std::path::PathBuf;

use geoloop::cad::CadPath;
use geoloop::geodesic::{GeodesicState, Integrator, trace, trace_curve};
use geoloop::plan::{PlanSettings, Strategy, map_path, map_path_on_in_base};
use geoloop::sim::truth::mesh_geodesic::MeshSurface;
use geoloop::sim::truth::mesh_walker::MeshWalker;
use geoloop::sim::world::tessellate::{SphereTessellation, sphere_mesh};
use geoloop::surface::{AnalyticQuadratic, Cylinder, SphereCap, SurfaceModel};
use nalgebra::{Isometry3, Point3, Translation3, Vector2, Vector3};

fn shipped(name: &str) -> CadPath {
    CadPath::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("scenes/paths")
            .join(name),
    )
    .unwrap()
}

fn circle_path(radius_mm: f64) -> CadPath {
    CadPath::from_toml_str(
        &format!(
            "[[segment]]\narc = {{ radius_mm = {radius_mm}, sweep_deg = 360.0, side = \"left\" }}\nturn_deg = 0.0\nheight_mm = 3.0\nspeed_mm_s = 10.0\nprocess = true\n"
        ),
        "circle.toml",
    )
    .unwrap()
}

fn along_x() -> GeodesicState {
    GeodesicState {
        x_mm: 0.0,
        y_mm: 0.0,
        dx_ds: 1.0,
        dy_ds: 0.0,
    }
}

#[test]
fn on_a_plane_every_strategy_traces_the_planar_outline() {
    let plane = AnalyticQuadratic::new([0.0; 6]).unwrap();
    for name in [
        "slot50x20.dxf",
        "rounded_rect44x30.dxf",
        "circle50.dxf",
        "slot50x20.toml",
    ] {
        let cad = shipped(name);
        let planar = cad.planar_points(0.0, 0.5);
        for strategy in Strategy::ALL {
            let mapped = map_path(
                &plane,
                [0.0, 0.0],
                &Vector3::x(),
                &cad,
                strategy,
                &PlanSettings::default(),
            )
            .unwrap_or_else(|e| panic!("{name} {strategy}: {e}"));
            assert!(
                mapped.closure_gap_mm < 1e-6,
                "{name} {strategy}: gap {}",
                mapped.closure_gap_mm
            );
            assert!(mapped.max_side_error_mm() < 1e-6, "{name} {strategy}");
            assert!(mapped.max_turn_error_deg() < 1e-6, "{name} {strategy}");
            // Each dense point where the planar outline has it at the same arc length.
            let mut worst = 0.0f64;
            for point in &mapped.points {
                let exact = planar
                    .iter()
                    .filter(|p| p.segment == point.side)
                    .min_by(|a, b| {
                        (a.s_mm - point.s_mm)
                            .abs()
                            .total_cmp(&(b.s_mm - point.s_mm).abs())
                    })
                    .unwrap();
                if (exact.s_mm - point.s_mm).abs() < 1e-9 {
                    let d = (Vector2::new(point.in_local.x, point.in_local.y) - exact.position_mm)
                        .norm();
                    worst = worst.max(d.hypot(point.in_local.z));
                }
            }
            assert!(
                worst < 1e-6,
                "{name} {strategy}: {worst} mm off the planar outline"
            );
        }
    }
}

/// The geodesic distance on the sphere of radius `r` about `centre` between two of its points.
fn on_sphere_distance(a: &Point3<f64>, b: &Point3<f64>, centre: &Point3<f64>, r: f64) -> f64 {
    let (u, v) = ((a - centre) / r, (b - centre) / r);
    r * u.cross(&v).norm().atan2(u.dot(&v))
}

#[test]
fn on_a_sphere_a_circle_of_geodesic_radius_r_closes_with_the_small_circle_s_length() {
    let big_r = 120.0;
    let sphere = SphereCap::new(big_r).unwrap();
    let centre_of_sphere = Point3::new(0.0, 0.0, -big_r);
    for r in [10.0, 25.0, 40.0] {
        let curvature = (r / big_r).tan().recip() / big_r;
        let length = 2.0 * PI * big_r * (r / big_r).sin();
        let traced = trace_curve(
            &sphere,
            along_x(),
            length,
            curvature,
            &Integrator::default(),
            Some(0.5),
        )
        .unwrap();
        let end = traced.end;
        assert!(
            (end.x_mm.hypot(end.y_mm)) < 1e-6,
            "r {r}: ends at ({}, {})",
            end.x_mm,
            end.y_mm
        );
        assert!(
            (end.dx_ds - 1.0).abs() < 1e-6 && end.dy_ds.abs() < 1e-6,
            "r {r}: {end:?}"
        );
        // The circle's centre: r along the geodesic leaving the start to the left (+y).
        let left = GeodesicState {
            dx_ds: 0.0,
            dy_ds: 1.0,
            ..along_x()
        };
        let c = trace(&sphere, left, r, &Integrator::default(), None)
            .unwrap()
            .end;
        let c = sphere.point_in_local(c.x_mm, c.y_mm).unwrap();
        for sample in &traced.samples {
            let p = sphere
                .point_in_local(sample.state.x_mm, sample.state.y_mm)
                .unwrap();
            let distance = on_sphere_distance(&p, &c, &centre_of_sphere, big_r);
            assert!(
                (distance - r).abs() < 1e-6,
                "r {r}: {distance} at s {}",
                sample.s_mm
            );
        }
        // Without the arc term the same start and a quarter of the length leave the circle.
        let quarter = trace(
            &sphere,
            along_x(),
            length / 4.0,
            &Integrator::default(),
            None,
        )
        .unwrap()
        .end;
        let q = sphere.point_in_local(quarter.x_mm, quarter.y_mm).unwrap();
        assert!((on_sphere_distance(&q, &c, &centre_of_sphere, big_r) - r).abs() > 0.5);
    }
}

/// The centre of the circle through three points, and its radius.
fn circumcircle(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> (Point3<f64>, f64) {
    let (u, v) = (b - a, c - a);
    let w = u.cross(&v);
    let centre = a
        + (v.cross(&w) * u.norm_squared() + w.cross(&u) * v.norm_squared())
            / (2.0 * w.norm_squared());
    (centre, (a - centre).norm())
}

#[test]
fn on_a_sphere_a_cad_circle_closes_as_the_small_circle_of_its_curvature() {
    let big_r = 120.0;
    let sphere = SphereCap::new(big_r).unwrap();
    for radius in [10.0, 25.0, 40.0] {
        let cad = circle_path(radius);
        // `paper` and `balanced` keep the curvature 1 / R_cad and solve the length: the small
        // circle of geodesic radius r with tan(r/R) = R_cad / R, circumference 2 pi R sin(r/R),
        // its plane cutting the sphere in a circle of radius R sin(r/R).
        let length = 2.0 * PI * big_r * radius / big_r.hypot(radius);
        for strategy in [Strategy::Paper, Strategy::Balanced] {
            let mapped = map_path(
                &sphere,
                [0.0, 0.0],
                &Vector3::x(),
                &cad,
                strategy,
                &PlanSettings::default(),
            )
            .unwrap();
            assert!(
                mapped.closure_gap_mm < 1e-6,
                "R {radius} {strategy}: {}",
                mapped.closure_gap_mm
            );
            assert!(
                (mapped.side_lengths_mm[0] - length).abs() < 1e-6,
                "R {radius} {strategy}: {} vs {length}",
                mapped.side_lengths_mm[0]
            );
            assert!((mapped.side_curvatures_per_mm[0] - 1.0 / radius).abs() < 1e-15);
            let points: Vec<Point3<f64>> = mapped.points.iter().map(|p| p.in_local).collect();
            let m = points.len();
            let (centre, euclidean) = circumcircle(&points[0], &points[m / 3], &points[2 * m / 3]);
            let expected = length / (2.0 * PI);
            assert!(
                (euclidean - expected).abs() < 1e-6,
                "R {radius}: {euclidean}"
            );
            for p in &points {
                assert!(
                    ((p - centre).norm() - expected).abs() < 1e-6,
                    "R {radius} {strategy}: {p}"
                );
            }
        }

        // `naive` runs the CAD length at the CAD curvature: past its start by the difference.
        let naive = map_path(
            &sphere,
            [0.0, 0.0],
            &Vector3::x(),
            &cad,
            Strategy::Naive,
            &PlanSettings::default(),
        )
        .unwrap();
        let overshoot = cad.total_length_mm() - length;
        let chord = 2.0 * radius * big_r / big_r.hypot(radius)
            * (overshoot / (2.0 * radius * big_r / big_r.hypot(radius))).sin();
        assert!(
            (naive.closure_gap_mm - chord).abs() < 1e-3 * chord,
            "R {radius}: gap {} vs {chord}",
            naive.closure_gap_mm
        );
    }
}

#[test]
fn on_a_sphere_mesh_the_walker_s_arcs_stay_within_the_mesh_s_own_error() {
    let mesh = sphere_mesh(
        120.0,
        &SphereTessellation {
            fine_edge_mm: 0.95,
            fine_cap_deg: 40.0,
            coarse_edge_mm: 6.0,
        },
    );
    let surface = MeshSurface::new(&mesh, "sphere").unwrap();
    let walker = MeshWalker::new(&surface, Isometry3::identity());
    let exact = SphereCap::new(120.0)
        .unwrap()
        .placed(Isometry3::from(Translation3::new(0.0, 0.0, 120.0)));
    // Off the pole, where the mesh has a vertex (a start on a vertex has no one tangent plane).
    let up = Vector3::new(0.05, 0.03, 1.0).normalize();
    let start = Point3::from(up * 120.0);
    let reference = Vector3::z().cross(&up).normalize();
    for (name, cad) in [
        ("circle", circle_path(25.0)),
        ("slot", shipped("slot50x20.dxf")),
        ("rounded", shipped("rounded_rect44x30.dxf")),
    ] {
        for strategy in Strategy::ALL {
            let on_mesh = map_path_on_in_base(
                &walker,
                &start,
                &reference,
                &cad,
                strategy,
                &PlanSettings::default(),
            );
            let on_sphere = geoloop::plan::map_path_in_base(
                &exact,
                &start,
                &reference,
                &cad,
                strategy,
                &PlanSettings::default(),
            )
            .unwrap();
            let on_mesh = on_mesh.unwrap_or_else(|e| panic!("{name} {strategy}: {e}"));
            let worst = on_mesh
                .points
                .iter()
                .map(|p| {
                    let q = on_sphere
                        .points
                        .iter()
                        .map(|q| (q.in_base - p.in_base).norm())
                        .fold(f64::INFINITY, f64::min);
                    q.min((p.in_base - Point3::origin()).norm() - 120.0)
                })
                .fold(0.0f64, f64::max);
            // Faces of 0.95 mm edges sit up to 1 um inside the sphere; the walked circle stays within
            // a few of them of the exact one.
            assert!(worst < 0.01, "{name} {strategy}: {worst} mm");
            if strategy != Strategy::Naive {
                // A circle alone closes by its length: what the facets leave across its
                // tangent stays (the exact sphere leaves nothing).
                let bound = if name == "circle" { 0.01 } else { 1e-6 };
                assert!(
                    on_mesh.closure_gap_mm < bound,
                    "{name} {strategy}: gap {}",
                    on_mesh.closure_gap_mm
                );
                for (a, b) in on_mesh
                    .side_lengths_mm
                    .iter()
                    .zip(&on_sphere.side_lengths_mm)
                {
                    assert!((a - b).abs() < 0.02, "{name} {strategy}: sides {a} {b}");
                }
            }
        }
    }
}

#[test]
fn on_a_cylinder_a_circle_is_the_planar_circle_wrapped_round_it() {
    let rc = 80.0;
    let cylinder = Cylinder::new(rc).unwrap();
    let radius = 20.0;
    for heading_deg in [0.0f64, 30.0, 90.0] {
        let h = heading_deg.to_radians();
        let start = GeodesicState {
            x_mm: 0.0,
            y_mm: 0.0,
            dx_ds: h.cos(),
            dy_ds: h.sin(),
        };
        let length = 2.0 * PI * radius;
        let traced = trace_curve(
            &cylinder,
            start,
            length,
            -1.0 / radius,
            &Integrator::default(),
            Some(0.5),
        )
        .unwrap();
        for sample in &traced.samples {
            // The planar circle (turning right) in the unrolled (u, v) = (arc along x, y).
            let s = sample.s_mm;
            let heading = h - s / radius;
            let u = -radius * (heading.sin() - h.sin());
            let v = radius * (heading.cos() - h.cos());
            let wrapped = Point3::new(rc * (u / rc).sin(), v, rc * (u / rc).cos() - rc);
            let p = cylinder
                .point_in_local(sample.state.x_mm, sample.state.y_mm)
                .unwrap();
            assert!(
                (p - wrapped).norm() < 1e-6,
                "heading {heading_deg}, s {s}: {p} vs {wrapped}"
            );
        }
    }
}

#[test]
fn mixed_paths_close_on_a_sphere_and_keep_their_arcs_curvature() {
    let sphere = SphereCap::new(120.0).unwrap();
    for name in ["slot50x20.dxf", "rounded_rect44x30.dxf", "circle50.dxf"] {
        let cad = shipped(name);
        let naive = map_path(
            &sphere,
            [0.0, 0.0],
            &Vector3::x(),
            &cad,
            Strategy::Naive,
            &PlanSettings::default(),
        )
        .unwrap();
        assert!(
            naive.closure_gap_mm > 0.1,
            "{name}: naive gap {}",
            naive.closure_gap_mm
        );
        for strategy in [Strategy::Paper, Strategy::Balanced] {
            let mapped = map_path(
                &sphere,
                [0.0, 0.0],
                &Vector3::x(),
                &cad,
                strategy,
                &PlanSettings::default(),
            )
            .unwrap_or_else(|e| panic!("{name} {strategy}: {e}"));
            assert!(
                mapped.closure_gap_mm < 1e-6,
                "{name} {strategy}: {}",
                mapped.closure_gap_mm
            );
            // The side, turn and curvature errors absorb the closure: a few tenths at most.
            // (A circle's length is the small circle's: tested above.)
            assert!(
                cad.len() == 1 || mapped.max_side_error_mm() < 1.0,
                "{name} {strategy}: {:?}",
                mapped.side_errors_mm()
            );
            assert!(
                mapped.max_turn_error_deg() < 15.0,
                "{name} {strategy}: {:?}",
                mapped.turn_errors_rad()
            );
            for (side, error) in mapped.curvature_errors_per_mm().iter().enumerate() {
                // `balanced` keeps every arc's curvature, and `paper` those of arcs up to
                // 120 degrees; `paper` solves a half circle's with its length fixed.
                let segment = &cad.segments[side];
                let k = segment.curvature_per_mm();
                let bound = if strategy == Strategy::Balanced || segment.sweep_rad().abs() <= 2.1 {
                    1e-15
                } else {
                    0.05 * k.abs()
                };
                assert!(
                    error.abs() <= bound,
                    "{name} {strategy} side {side}: {error} of {k}"
                );
            }
            // Each side's curvature as traced: the turn of the tangent per mm about the
            // normal, measured on the dense points.
            for side in 0..cad.len() {
                let points: Vec<_> = mapped.points.iter().filter(|p| p.side == side).collect();
                let traced = mapped.side_curvatures_per_mm[side];
                for w in points.windows(2) {
                    let ds = w[1].s_mm - w[0].s_mm;
                    if ds < 0.1 {
                        continue;
                    }
                    let n = w[0].normal_in_base.into_inner() + w[1].normal_in_base.into_inner();
                    let turn = geoloop::geodesic::signed_turn_rad(
                        &w[0].tangent_in_base,
                        &w[1].tangent_in_base,
                        &n,
                    );
                    let k = turn / ds;
                    assert!(
                        (k - traced).abs() < 1e-4,
                        "{name} {strategy} side {side}: {k} vs {traced}"
                    );
                }
            }
        }
    }
}
