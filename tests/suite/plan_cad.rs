//! CAD paths: the shipped files, validation errors (one test per error, asserting its
//! message), the closedness check and eq 7 reversal.

use std::path::PathBuf;

use geoloop::cad::{CadError, CadPath, Segment};
use nalgebra::Vector2;

const SHIPPED: [&str; 7] = [
    "square30",
    "square60",
    "rect40x20",
    "hexagon25",
    "star5",
    "circle50",
    "ell",
];

fn shipped(name: &str) -> CadPath {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/paths/{name}.toml"));
    CadPath::load(&file).unwrap()
}

fn segment(length_mm: f64, turn_deg: f64) -> Segment {
    Segment {
        length_mm,
        turn_rad: turn_deg.to_radians(),
        height_mm: 2.0,
        speed_mm_s: 10.0,
        process: true,
        arc: None,
    }
}

fn parse_error(text: &str) -> String {
    CadPath::from_toml_str(text, "test.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn shipped_paths_close_in_the_plane() {
    for name in SHIPPED {
        let path = shipped(name);
        assert!(path.planar_closure_gap_mm() < 1e-9, "{name}");
        path.check_closed().unwrap();
    }
}

#[test]
fn shipped_paths_have_the_named_shapes() {
    // Independent planar geometry: vertex positions from the shape's definition.
    let square = shipped("square30").planar_vertices(0.0);
    let expected = [
        (0.0, 0.0),
        (30.0, 0.0),
        (30.0, 30.0),
        (0.0, 30.0),
        (0.0, 0.0),
    ];
    for (vertex, (x, y)) in square.iter().zip(expected) {
        assert!((vertex - Vector2::new(x, y)).norm() < 1e-12);
    }
    // Hexagon: every vertex 25 mm from the centre (12.5, 12.5 sqrt 3).
    let centre = Vector2::new(12.5, 12.5 * 3f64.sqrt());
    for vertex in shipped("hexagon25").planar_vertices(0.0) {
        assert!(((vertex - centre).norm() - 25.0).abs() < 1e-9);
    }
    // Circle: the 72-gon's vertices lie on a circle of 25 mm radius.
    let circle = shipped("circle50");
    assert_eq!(circle.len(), 72);
    let vertices = circle.planar_vertices(0.0);
    // The first side is a chord along +x: the centre lies above its midpoint.
    let half_angle = std::f64::consts::PI / 72.0;
    let centre = Vector2::new(25.0 * half_angle.sin(), 25.0 * half_angle.cos());
    for vertex in &vertices {
        assert!(((vertex - centre).norm() - 25.0).abs() < 1e-9);
    }
    // Star: 10 sides, non-convex (turns of both signs).
    let star = shipped("star5");
    assert_eq!(star.len(), 10);
    assert!(star.segments.iter().any(|segment| segment.turn_rad < 0.0));
    // Ell: area 40 * 40 - 20 * 20 by the shoelace formula.
    let ell = shipped("ell").planar_vertices(0.0);
    let area: f64 = ell
        .windows(2)
        .map(|pair| pair[0].x * pair[1].y - pair[1].x * pair[0].y)
        .sum::<f64>()
        / 2.0;
    assert!((area - 1200.0).abs() < 1e-9);
}

#[test]
fn corner_turns_include_the_closing_corner() {
    let turns = shipped("square30").corner_turns_rad();
    assert_eq!(turns.len(), 4);
    for turn in turns {
        assert!((turn - 90f64.to_radians()).abs() < 1e-12);
    }
    let star: Vec<f64> = shipped("star5")
        .corner_turns_rad()
        .iter()
        .map(|turn| turn.to_degrees())
        .collect();
    assert!((star[0] - 144.0).abs() < 1e-9 && (star[9] + 72.0).abs() < 1e-9);
}

#[test]
fn reversing_twice_gives_the_original() {
    for name in SHIPPED {
        let path = shipped(name);
        let twice = path.reversed().reversed();
        for (a, b) in path.segments.iter().zip(&twice.segments) {
            assert!((a.length_mm - b.length_mm).abs() < 1e-12);
            // Equal modulo 360 deg (a turn of 270 deg comes back as -90 deg).
            let turn_difference = geoloop::cad::normalize_turn_rad(a.turn_rad - b.turn_rad);
            assert!(turn_difference.abs() < 1e-9);
        }
    }
}

#[test]
fn reversed_path_visits_the_vertices_in_reverse_order() {
    for name in SHIPPED {
        let path = shipped(name);
        let forward = path.planar_vertices(0.3);
        let reverse = path.reversed().planar_vertices(0.3);
        let n = path.len();
        for i in 0..=n {
            assert!(
                (forward[i] - reverse[n - i]).norm() < 1e-9,
                "{name}: forward vertex {i} vs reversed vertex {}",
                n - i
            );
        }
        for turn in path
            .reversed()
            .segments
            .iter()
            .map(|segment| segment.turn_rad)
        {
            assert!(turn > -std::f64::consts::PI && turn <= std::f64::consts::PI + 1e-12);
        }
    }
}

#[test]
fn reversal_keeps_heights_and_speeds_with_their_segments() {
    let mut segments = vec![segment(10.0, 0.0), segment(20.0, 90.0), segment(30.0, 90.0)];
    segments[0].height_mm = 1.0;
    segments[2].speed_mm_s = 7.0;
    let reversed = CadPath { segments }.reversed();
    assert_eq!(reversed.segments[0].length_mm, 30.0);
    assert_eq!(reversed.segments[0].speed_mm_s, 7.0);
    assert_eq!(reversed.segments[2].height_mm, 1.0);
}

#[test]
fn error_not_closed() {
    let path = CadPath::new(vec![segment(10.0, 0.0), segment(10.0, 90.0)]).unwrap();
    assert_eq!(
        path.check_closed().unwrap_err().to_string(),
        "the CAD path does not close in the plane: its end lies 1.414e1 mm from its start; accepted: at most 1e-6 mm"
    );
}

#[test]
fn error_empty() {
    assert_eq!(
        parse_error("[defaults]\nheight_mm = 1.0\n"),
        "test.toml: the CAD path is empty: add at least one [[segment]] table"
    );
    assert!(matches!(CadPath::new(vec![]), Err(CadError::Empty { .. })));
}

#[test]
fn error_non_finite() {
    assert_eq!(
        parse_error(
            "[[segment]]\nlength_mm = 5.0\nturn_deg = 0.0\nheight_mm = nan\nspeed_mm_s = 1.0\nprocess = true\n"
        ),
        "test.toml: segment 1: `height_mm` = NaN is not finite; accepted: a finite number"
    );
}

#[test]
fn error_non_positive_length() {
    assert_eq!(
        parse_error(
            "[defaults]\nheight_mm = 1.0\nspeed_mm_s = 2.0\nprocess = false\n[[segment]]\nlength_mm = 5.0\nturn_deg = 0.0\n[[segment]]\nlength_mm = -3\nturn_deg = 90.0\n"
        ),
        "test.toml: segment 2: `length_mm` = -3 mm; accepted: length_mm > 0"
    );
}

#[test]
fn error_turn_out_of_range() {
    assert_eq!(
        parse_error(
            "[[segment]]\nlength_mm = 5.0\nturn_deg = -360.0\nheight_mm = 1.0\nspeed_mm_s = 1.0\nprocess = true\n"
        ),
        "test.toml: segment 1: `turn_deg` = -360 deg; accepted: -360 < turn_deg <= 360"
    );
    // 360 itself is accepted.
    CadPath::from_toml_str(
        "[[segment]]\nlength_mm = 5.0\nturn_deg = 360\nheight_mm = 1.0\nspeed_mm_s = 1.0\nprocess = true\n",
        "test.toml",
    )
    .unwrap();
}

#[test]
fn error_non_positive_speed() {
    assert_eq!(
        parse_error(
            "[[segment]]\nlength_mm = 5.0\nturn_deg = 0.0\nheight_mm = 1.0\nspeed_mm_s = 0.0\nprocess = true\n"
        ),
        "test.toml: segment 1: `speed_mm_s` = 0 mm/s; accepted: speed_mm_s > 0"
    );
}

#[test]
fn error_missing_field_wrong_type_unknown_key_and_syntax() {
    assert_eq!(
        parse_error(
            "[[segment]]\nlength_mm = 5.0\nturn_deg = 0.0\nspeed_mm_s = 1.0\nprocess = true\n"
        ),
        "test.toml: segment 1 has no `height_mm` (and [defaults] gives none)"
    );
    assert_eq!(
        parse_error(
            "[[segment]]\nlength_mm = \"5\"\nturn_deg = 0.0\nheight_mm = 1.0\nspeed_mm_s = 1.0\nprocess = true\n"
        ),
        "test.toml: segment 1: `length_mm` = \"5\" has the wrong type; accepted: a number"
    );
    assert_eq!(
        parse_error(
            "[[segment]]\nlength = 5.0\nturn_deg = 0.0\nheight_mm = 1.0\nspeed_mm_s = 1.0\nprocess = true\n"
        ),
        "test.toml: unknown key `length` in segment 1; accepted: length_mm, turn_deg, height_mm, speed_mm_s, process, arc"
    );
    assert!(parse_error("[[segment]\n").starts_with("test.toml: not a valid TOML CAD path: "));
    let missing = CadPath::load(std::path::Path::new("/nonexistent/path.toml"))
        .unwrap_err()
        .to_string();
    assert!(missing.starts_with("/nonexistent/path.toml: cannot read the CAD path file: "));
}

/// A closed path through random planar points (seeded): lengths and turns from the polygon.
fn random_closed_path(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> CadPath {
    use rand::Rng;
    let points: Vec<Vector2<f64>> = (0..n)
        .map(|_| Vector2::new(rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0)))
        .collect();
    let mut segments = Vec::new();
    let mut heading = 0.0_f64;
    for i in 0..n {
        let edge = points[(i + 1) % n] - points[i];
        let edge_heading = edge.y.atan2(edge.x);
        let turn = if i == 0 {
            edge_heading
        } else {
            geoloop::cad::normalize_turn_rad(edge_heading - heading)
        };
        heading = if i == 0 { edge_heading } else { heading + turn };
        segments.push(segment(edge.norm(), turn.to_degrees()));
    }
    CadPath::new(segments).unwrap()
}

#[test]
fn reversal_of_random_closed_paths_is_seeded_and_exact() {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for n in 3..12 {
        let path = random_closed_path(&mut rng, n);
        // Self-intersecting random polygons turn more than once: eq 7 leaves (-360, 360] there
        // unless normalized.
        let reversed = path.reversed();
        CadPath::new(reversed.segments.clone()).unwrap();
        let start_heading = 0.7;
        let forward = path.planar_vertices(start_heading);
        let backward = reversed.planar_vertices(start_heading);
        assert!(path.planar_closure_gap_mm() < 1e-9);
        for i in 0..=n {
            assert!(
                (forward[i] - backward[n - i]).norm() < 1e-9,
                "n = {n}, vertex {i}"
            );
        }
        let twice = reversed.reversed();
        for (a, b) in path.segments.iter().zip(&twice.segments) {
            assert!(geoloop::cad::normalize_turn_rad(a.turn_rad - b.turn_rad).abs() < 1e-9);
        }
    }
}
