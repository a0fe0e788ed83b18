//! Geodesics against analytic geometry: great circles on the sphere cap, helices on the
//! cylinder, eq 4 against the arc-length form, shooting, and one test per error.

use geoloop::geodesic::{
    GeodesicError, GeodesicState, Integrator, ShootingSettings, rotate_about_normal, shoot,
    slope_dy_dx, state_from_direction, tangent_in_local, trace, trace_eq4,
};
use geoloop::surface::{
    AnalyticQuadratic, Cylinder, SphereCap, SurfaceError, SurfaceJet, SurfaceModel,
};
use nalgebra::{Isometry3, Point3, Vector3};

const RADIUS_MM: f64 = 120.0;

fn integrators() -> [Integrator; 2] {
    [Integrator::Rk4 { step_mm: 0.5 }, Integrator::default()]
}

fn end_point(surface: &dyn SurfaceModel, state: &GeodesicState) -> Point3<f64> {
    surface.point_in_local(state.x_mm, state.y_mm).unwrap()
}

#[test]
fn sphere_geodesics_are_great_circles() {
    let sphere = SphereCap::new(RADIUS_MM).unwrap();
    let centre = Point3::new(0.0, 0.0, -RADIUS_MM);
    for (x0, y0, heading_deg) in [
        (0.0, 0.0, 0.0_f64),
        (12.0, -25.0, 37.0),
        (-30.0, 10.0, 200.0),
    ] {
        let start = state_from_direction(
            &sphere,
            x0,
            y0,
            &Vector3::new(
                heading_deg.to_radians().cos(),
                heading_deg.to_radians().sin(),
                0.0,
            ),
        )
        .unwrap();
        let u = (sphere.point_in_local(x0, y0).unwrap() - centre) / RADIUS_MM;
        let t = tangent_in_local(&sphere, &start).unwrap();
        let angle = 100.0 / RADIUS_MM;
        // Great circle: centre + R (cos(s / R) u + sin(s / R) t).
        let expected = centre + RADIUS_MM * (u * angle.cos() + t * angle.sin());
        let expected_tangent = -u * angle.sin() + t * angle.cos();
        for integrator in integrators() {
            let end = trace(&sphere, start, 100.0, &integrator, None).unwrap().end;
            let error_mm = (end_point(&sphere, &end) - expected).norm();
            println!(
                "great circle from ({x0}, {y0}) heading {heading_deg} deg, {integrator:?}: {error_mm:.2e} mm"
            );
            assert!(error_mm < 1e-6, "{integrator:?}: {error_mm:e} mm");
            let tangent_error =
                (tangent_in_local(&sphere, &end).unwrap() - expected_tangent).norm();
            assert!(tangent_error < 1e-8, "{integrator:?}: {tangent_error:e}");
        }
    }
}

#[test]
fn cylinder_geodesics_are_helices() {
    let cylinder = Cylinder::new(RADIUS_MM).unwrap();
    for (alpha0_deg, y0, beta_deg) in [(0.0, 0.0, 30.0), (-10.0, 5.0, 80.0), (20.0, -40.0, 135.0)] {
        let alpha0 = f64::to_radians(alpha0_deg);
        let beta = f64::to_radians(beta_deg);
        let x0 = RADIUS_MM * alpha0.sin();
        // Tangent: cos(beta) along the axis (+y), sin(beta) around it (towards +x at alpha = 0).
        let around = Vector3::new(alpha0.cos(), 0.0, -alpha0.sin());
        let direction = Vector3::y() * beta.cos() + around * beta.sin();
        let start = state_from_direction(&cylinder, x0, y0, &direction).unwrap();
        let length = 100.0;
        let alpha = alpha0 + length * beta.sin() / RADIUS_MM;
        let expected = Point3::new(
            RADIUS_MM * alpha.sin(),
            y0 + length * beta.cos(),
            RADIUS_MM * alpha.cos() - RADIUS_MM,
        );
        for integrator in integrators() {
            let end = trace(&cylinder, start, length, &integrator, None)
                .unwrap()
                .end;
            let error_mm = (end_point(&cylinder, &end) - expected).norm();
            println!(
                "helix alpha0 {alpha0_deg} deg, beta {beta_deg} deg, {integrator:?}: {error_mm:.2e} mm"
            );
            assert!(error_mm < 1e-6, "{integrator:?}: {error_mm:e} mm");
        }
    }
}

#[test]
fn eq4_agrees_with_the_arc_length_form_on_a_paraboloid() {
    // Paraboloid z = -(x^2 + y^2) / 400: dy/dx stays bounded for headings near +x.
    let paraboloid =
        AnalyticQuadratic::new([0.0, 0.0, 0.0, -1.0 / 400.0, 0.0, -1.0 / 400.0]).unwrap();
    for (x0, y0, heading_deg, length) in [(-10.0, 5.0, 20.0_f64, 60.0), (15.0, -20.0, -35.0, 80.0)]
    {
        let start = state_from_direction(
            &paraboloid,
            x0,
            y0,
            &Vector3::new(
                heading_deg.to_radians().cos(),
                heading_deg.to_radians().sin(),
                0.0,
            ),
        )
        .unwrap();
        let end = trace(&paraboloid, start, length, &Integrator::default(), None)
            .unwrap()
            .end;
        let eq4 = trace_eq4(
            &paraboloid,
            x0,
            y0,
            slope_dy_dx(&start).unwrap(),
            end.x_mm,
            2000,
        )
        .unwrap();
        println!(
            "eq 4 vs arc length from ({x0}, {y0}): dy {:.2e} mm, ds {:.2e} mm",
            eq4.y_mm - end.y_mm,
            eq4.length_mm - length
        );
        assert!(
            (eq4.y_mm - end.y_mm).abs() < 1e-6,
            "{} vs {}",
            eq4.y_mm,
            end.y_mm
        );
        assert!((eq4.length_mm - length).abs() < 1e-6, "{}", eq4.length_mm);
        assert!((eq4.slope - slope_dy_dx(&end).unwrap()).abs() < 1e-8);
    }
}

#[test]
fn dormand_prince_and_rk4_agree_on_a_saddle() {
    let saddle = AnalyticQuadratic::new([0.0, 0.0, 0.0, 1.0 / 300.0, 0.001, -1.0 / 300.0]).unwrap();
    let start = state_from_direction(&saddle, 3.0, -4.0, &Vector3::new(0.3, 1.0, 0.0)).unwrap();
    let a = trace(
        &saddle,
        start,
        80.0,
        &Integrator::Rk4 { step_mm: 0.25 },
        None,
    )
    .unwrap();
    let b = trace(&saddle, start, 80.0, &Integrator::default(), Some(1.0)).unwrap();
    assert!((a.end.x_mm - b.end.x_mm).hypot(a.end.y_mm - b.end.y_mm) < 1e-7);
    // Samples at most 1 mm apart along the arc, start and end included, on a unit tangent.
    assert_eq!(b.samples.first().unwrap().s_mm, 0.0);
    assert_eq!(b.samples.last().unwrap().s_mm, 80.0);
    for pair in b.samples.windows(2) {
        assert!(pair[1].s_mm - pair[0].s_mm <= 1.0 + 1e-12);
    }
    let speed = tangent_in_local(&saddle, &b.end).unwrap().norm();
    assert!((speed - 1.0).abs() < 1e-9);
}

#[test]
fn turns_are_counter_clockwise_seen_from_outside() {
    let sphere = SphereCap::new(RADIUS_MM).unwrap();
    let start = state_from_direction(&sphere, 0.0, 0.0, &Vector3::x()).unwrap();
    let turned = rotate_about_normal(&sphere, &start, 90f64.to_radians()).unwrap();
    assert!(turned.dx_ds.abs() < 1e-15 && (turned.dy_ds - 1.0).abs() < 1e-15);
    // Placed upside down in the base frame, the same local turn still goes counter-clockwise
    // about the (now downward) outside normal.
    let flipped = SphereCap::new(RADIUS_MM)
        .unwrap()
        .placed(Isometry3::rotation(Vector3::x() * std::f64::consts::PI));
    assert!(flipped.normal_in_base(0.0, 0.0).unwrap().z < -0.999);
}

#[test]
fn shooting_finds_great_circle_arcs() {
    let sphere = SphereCap::new(RADIUS_MM).unwrap();
    let centre = Point3::new(0.0, 0.0, -RADIUS_MM);
    let settings = ShootingSettings::default();
    for (from, to) in [
        ([0.0, 0.0], [30.0, 0.0]),
        ([5.0, -7.0], [-40.0, 35.0]),
        ([20.0, 20.0], [21.0, 60.0]),
    ] {
        let shot = shoot(&sphere, from, to, None, &Integrator::default(), &settings).unwrap();
        let a = (sphere.point_in_local(from[0], from[1]).unwrap() - centre) / RADIUS_MM;
        let b = (sphere.point_in_local(to[0], to[1]).unwrap() - centre) / RADIUS_MM;
        let expected_length = RADIUS_MM * a.dot(&b).clamp(-1.0, 1.0).acos();
        assert!((shot.length_mm - expected_length).abs() < 1e-6, "{shot:?}");
        let miss =
            (end_point(&sphere, &shot.end) - sphere.point_in_local(to[0], to[1]).unwrap()).norm();
        assert!(miss < 1e-6, "{miss:e}");
    }
}

#[test]
fn shooting_recovers_a_traced_geodesic_on_a_saddle() {
    let saddle = AnalyticQuadratic::new([0.0, 0.0, 0.0, 1.0 / 250.0, 0.0, -1.0 / 250.0]).unwrap();
    let start = state_from_direction(&saddle, -5.0, 2.0, &Vector3::new(1.0, 0.4, 0.0)).unwrap();
    let end = trace(&saddle, start, 45.0, &Integrator::default(), None)
        .unwrap()
        .end;
    let shot = shoot(
        &saddle,
        [-5.0, 2.0],
        [end.x_mm, end.y_mm],
        None,
        &Integrator::default(),
        &ShootingSettings::default(),
    )
    .unwrap();
    assert!((shot.length_mm - 45.0).abs() < 1e-6);
    assert!(
        (shot.start.dx_ds - start.dx_ds).abs() < 1e-7
            && (shot.start.dy_ds - start.dy_ds).abs() < 1e-7
    );
}

#[test]
fn error_outside_support_is_propagated() {
    let sphere = SphereCap::new(RADIUS_MM).unwrap();
    let start = state_from_direction(&sphere, 0.0, 0.0, &Vector3::x()).unwrap();
    let error = trace(&sphere, start, 300.0, &Integrator::default(), None).unwrap_err();
    assert!(matches!(
        error,
        GeodesicError::Surface(SurfaceError::OutsideSupport { .. })
    ));
    assert!(error.to_string().starts_with("surface model: point ("));
    assert!(
        error
            .to_string()
            .contains("lies outside the surface model's support (sphere cap of radius 120.0 mm")
    );
    let shot = shoot(
        &sphere,
        [0.0, 0.0],
        [130.0, 0.0],
        None,
        &Integrator::default(),
        &ShootingSettings::default(),
    );
    assert!(matches!(
        shot,
        Err(GeodesicError::Surface(SurfaceError::OutsideSupport { .. }))
    ));
}

#[test]
fn error_invalid_length_and_settings() {
    let sphere = SphereCap::new(RADIUS_MM).unwrap();
    let start = state_from_direction(&sphere, 0.0, 0.0, &Vector3::x()).unwrap();
    assert_eq!(
        trace(&sphere, start, -1.0, &Integrator::default(), None)
            .unwrap_err()
            .to_string(),
        "invalid geodesic length -1 mm; accepted: a finite length >= 0 mm"
    );
    assert_eq!(
        trace(&sphere, start, 1.0, &Integrator::Rk4 { step_mm: 0.0 }, None)
            .unwrap_err()
            .to_string(),
        "invalid integrator setting step_mm = 0; accepted: a finite step > 0 mm"
    );
    assert_eq!(
        trace(
            &sphere,
            start,
            1.0,
            &Integrator::DormandPrince {
                tolerance: f64::NAN,
                max_step_mm: 1.0
            },
            None
        )
        .unwrap_err()
        .to_string(),
        "invalid integrator setting tolerance = NaN; accepted: a finite tolerance > 0"
    );
}

#[test]
fn error_direction_along_normal() {
    let sphere = SphereCap::new(RADIUS_MM).unwrap();
    assert_eq!(
        state_from_direction(&sphere, 0.0, 0.0, &Vector3::z())
            .unwrap_err()
            .to_string(),
        "start direction (0.000, 0.000, 1.000) at (0.000, 0.000) mm has no component in the tangent plane; accepted: a finite direction not parallel to the surface normal"
    );
}

/// A model whose curvature is NaN: the adaptive step shrinks until it gives up.
struct Broken;

impl SurfaceModel for Broken {
    fn base_from_local(&self) -> Isometry3<f64> {
        Isometry3::identity()
    }
    fn jet(&self, _x_mm: f64, _y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        Ok(SurfaceJet {
            z_mm: 0.0,
            p: 0.0,
            q: 0.0,
            r: f64::NAN,
            s: 0.0,
            t: 0.0,
        })
    }
}

#[test]
fn error_step_size_underflow() {
    let start = GeodesicState {
        x_mm: 0.0,
        y_mm: 0.0,
        dx_ds: 1.0,
        dy_ds: 0.0,
    };
    let message = trace(&Broken, start, 10.0, &Integrator::default(), None)
        .unwrap_err()
        .to_string();
    assert!(
        message.starts_with("adaptive integration stalled at s = 0.000000 mm: step "),
        "{message}"
    );
    assert!(
        message.ends_with("mm is too small for tolerance 1.0e-10"),
        "{message}"
    );
}

#[test]
fn error_eq4_undefined() {
    let along_y = GeodesicState {
        x_mm: 1.0,
        y_mm: 0.0,
        dx_ds: 0.0,
        dy_ds: 1.0,
    };
    assert_eq!(
        slope_dy_dx(&along_y).unwrap_err().to_string(),
        "eq 4 (dy/dx form) undefined at x = 1.000 mm: dy/dx = inf; accepted: |dy/dx| <= 1e3"
    );
    let plane = AnalyticQuadratic::new([0.0; 6]).unwrap();
    assert!(matches!(
        trace_eq4(&plane, 0.0, 0.0, 2e3, 1.0, 10),
        Err(GeodesicError::Eq4Undefined { .. })
    ));
}

#[test]
fn error_target_at_start() {
    let sphere = SphereCap::new(RADIUS_MM).unwrap();
    assert_eq!(
        shoot(
            &sphere,
            [1.0, 2.0],
            [1.0, 2.0],
            None,
            &Integrator::default(),
            &ShootingSettings::default()
        )
        .unwrap_err()
        .to_string(),
        "shooting target (1.000000, 2.000000) mm coincides with the start; accepted: a target at least 1e-7 mm away"
    );
}

#[test]
fn error_shooting_did_not_converge() {
    let sphere = SphereCap::new(RADIUS_MM).unwrap();
    let settings = ShootingSettings {
        tolerance_mm: 1e-7,
        max_iterations: 1,
    };
    let message = shoot(
        &sphere,
        [0.0, 0.0],
        [60.0, 40.0],
        None,
        &Integrator::default(),
        &settings,
    )
    .unwrap_err()
    .to_string();
    assert!(
        message.starts_with("shooting to (60.000, 40.000) mm did not converge: missed by "),
        "{message}"
    );
    assert!(
        message.ends_with("mm after 1 iterations; accepted: a miss <= 1e-7 mm"),
        "{message}"
    );
}
