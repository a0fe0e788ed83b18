//! DXF outlines: drawings written by an independent writer (ezdxf, the script and the files in
//! tests/fixtures/dxf/) load to the outline of the equivalent TOML path; bulges, inches,
//! chaining of shuffled and reversed entities, ellipses and splines within the tolerance
//! (against ezdxf's own evaluation of the curves); and every refusal, named.

use std::path::PathBuf;

use geoloop::cad::dxf::{DxfOptions, DxfUnits, OutlineChoice, list_outlines, load_dxf};
use geoloop::cad::{CadPath, PlanarPoint};
use nalgebra::Vector2;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/dxf")
        .join(name)
}

fn shipped(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/paths")
        .join(name)
}

fn toml_path(segments: &str) -> CadPath {
    let text =
        format!("[defaults]\nheight_mm = 3.0\nspeed_mm_s = 10.0\nprocess = true\n{segments}");
    CadPath::from_toml_str(&text, "equivalent.toml").unwrap()
}

/// The same outline: every segment's length, turn and bend, and the planar points 0.25 mm
/// apart, within `tolerance_mm`.
fn assert_same_outline(loaded: &CadPath, expected: &CadPath, tolerance_mm: f64) {
    assert_eq!(loaded.len(), expected.len(), "{loaded:?}");
    for (i, (a, b)) in loaded.segments.iter().zip(&expected.segments).enumerate() {
        assert!(
            (a.length_mm - b.length_mm).abs() < tolerance_mm,
            "segment {i}: {a:?} {b:?}"
        );
        assert!(
            (a.turn_rad - b.turn_rad).abs() < 1e-9,
            "segment {i}: {a:?} {b:?}"
        );
        assert_eq!(
            a.arc.map(|arc| arc.side),
            b.arc.map(|arc| arc.side),
            "segment {i}"
        );
        if let (Some(x), Some(y)) = (a.arc, b.arc) {
            assert!(
                (x.radius_mm - y.radius_mm).abs() < tolerance_mm,
                "segment {i}"
            );
        }
    }
    let (p, q): (Vec<PlanarPoint>, Vec<PlanarPoint>) = (
        loaded.planar_points(0.0, 0.25),
        expected.planar_points(0.0, 0.25),
    );
    assert_eq!(p.len(), q.len());
    for (a, b) in p.iter().zip(&q) {
        assert!(
            (a.position_mm - b.position_mm).norm() < tolerance_mm,
            "{a:?} {b:?}"
        );
    }
}

const SLOT: &str = r#"
[[segment]]
length_mm = 30.0
turn_deg = 0.0
[[segment]]
arc = { radius_mm = 10.0, sweep_deg = 180.0, side = "left" }
turn_deg = 0.0
[[segment]]
length_mm = 30.0
turn_deg = 0.0
[[segment]]
arc = { radius_mm = 10.0, sweep_deg = 180.0, side = "left" }
turn_deg = 0.0
"#;

fn rounded_rect() -> CadPath {
    let corner = "[[segment]]\narc = { radius_mm = 6.0, sweep_deg = 90.0, side = \"left\" }\nturn_deg = 0.0\n";
    let side = |length: f64| format!("[[segment]]\nlength_mm = {length}\nturn_deg = 0.0\n");
    toml_path(
        &[
            side(32.0),
            corner.into(),
            side(18.0),
            corner.into(),
            side(32.0),
            corner.into(),
            side(18.0),
            corner.into(),
        ]
        .concat(),
    )
}

#[test]
fn shipped_drawings_load_to_their_toml_outlines() {
    let options = DxfOptions::default();
    let circle = load_dxf(&shipped("circle50.dxf"), &options).unwrap();
    // A circle starts at its 0 degree point heading +Y and runs counter-clockwise once.
    let expected = toml_path(
        "[[segment]]\narc = { radius_mm = 25.0, sweep_deg = 360.0, side = \"left\" }\nturn_deg = 90.0\n",
    );
    assert_same_outline(&circle, &expected, 1e-9);
    assert!((circle.total_length_mm() - 50.0 * std::f64::consts::PI).abs() < 1e-9);

    assert_same_outline(
        &load_dxf(&shipped("slot50x20.dxf"), &options).unwrap(),
        &toml_path(SLOT),
        1e-9,
    );
    assert_same_outline(
        &CadPath::load(&shipped("slot50x20.toml")).unwrap(),
        &toml_path(SLOT),
        1e-12,
    );
    assert_same_outline(
        &load_dxf(&shipped("rounded_rect44x30.dxf"), &options).unwrap(),
        &rounded_rect(),
        1e-9,
    );
    // CadPath::load reads a .dxf name as a drawing.
    assert_same_outline(
        &CadPath::load(&shipped("rounded_rect44x30.dxf")).unwrap(),
        &rounded_rect(),
        1e-9,
    );
    for name in ["circle50.dxf", "slot50x20.dxf", "rounded_rect44x30.dxf"] {
        let path = load_dxf(&shipped(name), &options).unwrap();
        assert!(path.planar_closure_gap_mm() < 1e-9, "{name}");
        path.check_closed().unwrap();
    }
}

#[test]
fn polylines_units_and_shuffled_entities_give_the_same_outline() {
    let options = DxfOptions::default();
    // Inches ($INSUNITS 1): the same rounded rectangle drawn in inches.
    assert_same_outline(
        &load_dxf(&fixture("rounded_rect_inch.dxf"), &options).unwrap(),
        &rounded_rect(),
        1e-9,
    );
    // The old-style POLYLINE with bulges on its vertices.
    assert_same_outline(
        &load_dxf(&fixture("rounded_rect_polyline.dxf"), &options).unwrap(),
        &rounded_rect(),
        1e-9,
    );
    // $INSUNITS 5 (cm): a 2.5 cm circle is the 25 mm one.
    let circle = load_dxf(&fixture("circle_unitless_cm.dxf"), &options).unwrap();
    assert!((circle.segments[0].arc.unwrap().radius_mm - 25.0).abs() < 1e-12);
    // --units overrides the header: the same file read as mm is ten times smaller.
    let as_mm = DxfOptions {
        units: Some(DxfUnits::Millimetres),
        ..DxfOptions::default()
    };
    let small = load_dxf(&fixture("circle_unitless_cm.dxf"), &as_mm).unwrap();
    assert!((small.segments[0].arc.unwrap().radius_mm - 2.5).abs() < 1e-12);
    // Drawn left end first, the top line reversed: chained, the outline starts with the left
    // half circle at (-15, 10) heading -X.
    let shuffled = load_dxf(&fixture("slot_shuffled.dxf"), &options).unwrap();
    let expected = toml_path(
        r#"
[[segment]]
arc = { radius_mm = 10.0, sweep_deg = 180.0, side = "left" }
turn_deg = 180.0
[[segment]]
length_mm = 30.0
turn_deg = 0.0
[[segment]]
arc = { radius_mm = 10.0, sweep_deg = 180.0, side = "left" }
turn_deg = 0.0
[[segment]]
length_mm = 30.0
turn_deg = 0.0
"#,
    );
    assert_same_outline(&shuffled, &expected, 1e-9);
    // The slot started at its second vertex: the right half circle first, heading +X.
    let second = DxfOptions {
        start_vertex: Some(2),
        ..DxfOptions::default()
    };
    let from_second = load_dxf(&shipped("slot50x20.dxf"), &second).unwrap();
    let expected = toml_path(
        r#"
[[segment]]
arc = { radius_mm = 10.0, sweep_deg = 180.0, side = "left" }
turn_deg = 0.0
[[segment]]
length_mm = 30.0
turn_deg = 0.0
[[segment]]
arc = { radius_mm = 10.0, sweep_deg = 180.0, side = "left" }
turn_deg = 0.0
[[segment]]
length_mm = 30.0
turn_deg = 0.0
"#,
    );
    assert_same_outline(&from_second, &expected, 1e-9);
    let beyond = DxfOptions {
        start_vertex: Some(5),
        ..DxfOptions::default()
    };
    let error = load_dxf(&shipped("slot50x20.dxf"), &beyond)
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("start_vertex = 5; accepted: 1 ..= 4"),
        "{error}"
    );
}

fn reference_points(name: &str) -> Vec<Vector2<f64>> {
    std::fs::read_to_string(fixture(name))
        .unwrap()
        .lines()
        .map(|line| {
            let (x, y) = line.split_once(',').unwrap();
            Vector2::new(x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

/// Every reference point within `tolerance` of the path's planar points, and every path point
/// within `tolerance` of the reference polyline (both ways), in the drawing's frame: the path
/// starts at `start` heading the drawing's +X turned by its theta_1.
fn assert_follows(path: &CadPath, reference: &[Vector2<f64>], start: Vector2<f64>, tolerance: f64) {
    let points: Vec<Vector2<f64>> = path
        .planar_points(0.0, 0.05)
        .iter()
        .map(|p| p.position_mm + start)
        .collect();
    let nearest = |p: &Vector2<f64>, set: &[Vector2<f64>]| {
        set.windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let t = ((p - w[0]).dot(&d) / d.norm_squared().max(1e-300)).clamp(0.0, 1.0);
                (w[0] + d * t - p).norm()
            })
            .fold(f64::INFINITY, f64::min)
    };
    for p in reference {
        assert!(
            nearest(p, &points) < tolerance,
            "reference {p} is {} off",
            nearest(p, &points)
        );
    }
    for p in &points {
        // The path's own closing line (spline_cap) is not on the curve's reference.
        if p.y.abs() < 1e-9 {
            continue;
        }
        assert!(
            nearest(p, reference) < tolerance + 2e-3,
            "path point {p} is {} off",
            nearest(p, reference)
        );
    }
}

#[test]
fn ellipses_and_splines_become_arcs_within_the_curve_tolerance() {
    let options = DxfOptions::default();
    let ellipse = load_dxf(&fixture("ellipse30x12.dxf"), &options).unwrap();
    assert!(
        ellipse
            .segments
            .iter()
            .all(|s| s.arc.is_some() || s.length_mm > 0.0)
    );
    assert!(ellipse.len() < 64, "{} pieces", ellipse.len());
    ellipse.check_closed().unwrap();
    let mut reference = reference_points("ellipse30x12_points.csv");
    reference.push(reference[0]);
    assert_follows(&ellipse, &reference, Vector2::new(15.0, 0.0), 0.011);

    let cap = load_dxf(&fixture("spline_cap.dxf"), &options).unwrap();
    cap.check_closed().unwrap();
    assert_follows(
        &cap,
        &reference_points("spline_cap_points.csv"),
        Vector2::new(-20.0, 0.0),
        0.011,
    );
    // A tighter tolerance takes more pieces.
    let fine = load_dxf(
        &fixture("ellipse30x12.dxf"),
        &DxfOptions {
            curve_tolerance_mm: 0.001,
            ..DxfOptions::default()
        },
    )
    .unwrap();
    assert!(fine.len() > ellipse.len());
    assert_follows(&fine, &reference, Vector2::new(15.0, 0.0), 0.0011);
}

#[test]
fn several_outlines_are_listed_and_picked_by_number_or_layer() {
    let file = fixture("two_outlines.dxf");
    let outlines = list_outlines(&file, &DxfOptions::default()).unwrap();
    assert_eq!(outlines.len(), 2);
    assert_eq!(
        (outlines[0].layer.as_str(), outlines[0].entities),
        ("HOLES", 1)
    );
    assert_eq!(
        (outlines[1].layer.as_str(), outlines[1].entities),
        ("CUT", 8)
    );
    assert!(outlines.iter().all(|o| o.closed));
    assert!((outlines[0].length_mm - 20.0 * std::f64::consts::PI).abs() < 1e-9);
    assert!(
        (outlines[1].extent_mm[0] - 44.0).abs() < 1e-6
            && (outlines[1].extent_mm[1] - 30.0).abs() < 1e-6
    );

    let error = load_dxf(&file, &DxfOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("2 outlines in the drawing; pick one with --outline N or --layer NAME"),
        "{error}"
    );
    let by_layer = DxfOptions {
        outline: OutlineChoice::Layer("CUT".into()),
        ..DxfOptions::default()
    };
    assert_same_outline(&load_dxf(&file, &by_layer).unwrap(), &rounded_rect(), 1e-9);
    let by_number = DxfOptions {
        outline: OutlineChoice::Number(1),
        ..DxfOptions::default()
    };
    assert_eq!(load_dxf(&file, &by_number).unwrap().len(), 1);
    let beyond = DxfOptions {
        outline: OutlineChoice::Number(3),
        ..DxfOptions::default()
    };
    let error = load_dxf(&file, &beyond).unwrap_err().to_string();
    assert!(
        error.ends_with("outline 3 asked for; accepted: 1 ..= 2"),
        "{error}"
    );
}

#[test]
fn every_refusal_names_the_entity_and_the_place() {
    let refusal = |name: &str| {
        load_dxf(&fixture(name), &DxfOptions::default())
            .unwrap_err()
            .to_string()
    };
    let open = refusal("open_gap.dxf");
    assert!(
        open.contains(
            "the outline is open: it ends at (0.0000, 0.5000) mm, after LWPOLYLINE (handle"
        ) && open.contains(
            "layer \"CUT\"), 0.5000 mm from where it starts; accepted: ends within 0.01 mm"
        ),
        "{open}"
    );
    let bow = refusal("bow_tie.dxf");
    assert!(
        bow.contains("the outline crosses itself at (15.0000, 15.0000) mm, where LWPOLYLINE"),
        "{bow}"
    );
    let text = refusal("with_text.dxf");
    assert!(
        text.contains("TEXT (handle") && text.contains("is text, which is not part of an outline"),
        "{text}"
    );
    let block = refusal("with_block.dxf");
    assert!(
        block.contains("INSERT (handle")
            && block.contains("blocks are not expanded: explode it in CAD"),
        "{block}"
    );
    let zero = refusal("zero_length.dxf");
    assert!(
        zero.contains("LINE (handle")
            && zero.contains(
                "piece 1 at (30.0000, 0.0000) mm has length 0.000e0 mm; accepted: at least 0.01 mm"
            ),
        "{zero}"
    );
    let point = refusal("with_point.dxf");
    assert!(
        point.contains("POINT (handle")
            && point.contains("is not supported in an outline; accepted: LINE, ARC"),
        "{point}"
    );
    let feet = refusal("feet.dxf");
    assert!(
        feet.contains("the drawing's unit ($INSUNITS) is Feet; accepted: mm, cm, m, inch"),
        "{feet}"
    );
    let missing = load_dxf(&fixture("no_such.dxf"), &DxfOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("no_such.dxf: not a readable DXF drawing"),
        "{missing}"
    );
}

/// `geoloop plan` with `args`: exit success, stdout, stderr.
fn plan(args: &[&str]) -> (bool, String, String) {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .arg("plan")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn the_binary_lists_maps_and_refuses_drawings_naming_the_entity() {
    let d = "tests/fixtures/dxf";
    let (ok, out, _) = plan(&[&format!("{d}/two_outlines.dxf"), "--list"]);
    assert!(ok);
    assert!(
        out.contains("  1  layer \"HOLES\"  1 pieces  closed  length 62.832 mm"),
        "{out}"
    );
    assert!(
        out.contains(
            "  2  layer \"CUT\"  8 pieces  closed  length 137.699 mm  extent 44.000 x 30.000 mm"
        ),
        "{out}"
    );
    let (ok, out, _) = plan(&[
        &format!("{d}/two_outlines.dxf"),
        "--layer",
        "CUT",
        "--sphere",
        "120",
        "--json",
    ]);
    assert!(ok);
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(report["closure_gap_mm"].as_f64().unwrap() < 1e-6);
    assert_eq!(report["side_lengths_mm"].as_array().unwrap().len(), 8);
    // The shipped circle on a plane, from the binary: one arc of 50 pi mm, closed.
    let (ok, out, _) = plan(&["scenes/paths/circle50.dxf", "--strategy", "naive", "--json"]);
    assert!(ok);
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        (report["side_lengths_mm"][0].as_f64().unwrap() - 50.0 * std::f64::consts::PI).abs() < 1e-9
    );
    assert!(report["closure_gap_mm"].as_f64().unwrap() < 1e-6);
    for (file, expected) in [
        (
            "two_outlines.dxf",
            "2 outlines in the drawing; pick one with --outline N or --layer NAME",
        ),
        (
            "open_gap.dxf",
            "the outline is open: it ends at (0.0000, 0.5000) mm, after LWPOLYLINE (handle",
        ),
        (
            "bow_tie.dxf",
            "the outline crosses itself at (15.0000, 15.0000) mm, where LWPOLYLINE (handle",
        ),
        ("with_text.dxf", "is text, which is not part of an outline"),
        (
            "with_block.dxf",
            "is a block reference; blocks are not expanded: explode it in CAD",
        ),
        (
            "zero_length.dxf",
            "has length 0.000e0 mm; accepted: at least 0.01 mm",
        ),
        ("with_point.dxf", "POINT (handle"),
        (
            "feet.dxf",
            "the drawing's unit ($INSUNITS) is Feet; accepted: mm, cm, m, inch",
        ),
    ] {
        let (ok, out, err) = plan(&[&format!("{d}/{file}")]);
        assert!(!ok && out.is_empty(), "{file}: {out}");
        assert!(err.contains(expected), "{file}: {err}");
    }
    // Feet are read once the unit is given.
    let (ok, _, err) = plan(&[&format!("{d}/feet.dxf"), "--units", "mm"]);
    assert!(ok, "{err}");
    let (ok, _, err) = plan(&[&format!("{d}/feet.dxf"), "--units", "yard"]);
    assert!(
        !ok && err.contains("unknown DXF unit `yard`; accepted: mm, cm, m, inch"),
        "{err}"
    );
}

#[test]
fn a_run_takes_the_path_from_the_command_line_as_toml_or_dxf() {
    // The slot as TOML in place of the scene's DXF: the same outline, the same figures.
    let run = |extra: &[&str]| {
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_geoloop"))
            .args(["run", "scenes/sphere_slot50x20.toml", "--json"])
            .args(extra)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("XDG_RUNTIME_DIR", std::env::temp_dir())
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        (
            report["closure_gap_mm"].as_f64().unwrap(),
            report["trace_error_mm"].as_f64().unwrap(),
        )
    };
    let (dxf, toml) = (run(&[]), run(&["--path", "scenes/paths/slot50x20.toml"]));
    assert!(
        (dxf.0 - toml.0).abs() < 1e-6 && (dxf.1 - toml.1).abs() < 1e-6,
        "{dxf:?} {toml:?}"
    );
    assert!(dxf.0 < 0.1 && dxf.1 < 0.25, "{dxf:?}");
}

#[test]
fn a_job_names_the_drawing_s_outline_layer_and_units_in_its_drawing_table() {
    use geoloop::scene::Job;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let file = root.join("scenes/jobs/plate_slot50x20.toml");
    let text = std::fs::read_to_string(&file).unwrap().replace(
        "../paths/slot50x20.dxf",
        "../../tests/fixtures/dxf/two_outlines.dxf",
    );
    let job = |extra: &str| Job::parse(&format!("{text}\n{extra}"), &file);
    // Two outlines and no [drawing]: the job loads, its path is refused with the remedy.
    let error = job("").unwrap().load_path().unwrap_err().to_string();
    assert!(
        error.contains("2 outlines in the drawing; pick one"),
        "{error}"
    );
    let by_layer = job("[drawing]\nlayer = \"CUT\"\n").unwrap();
    assert_same_outline(&by_layer.load_path().unwrap(), &rounded_rect(), 1e-9);
    let by_number = job("[drawing]\noutline = 1\nunits = \"cm\"\n").unwrap();
    let circle = by_number.load_path().unwrap();
    assert!((circle.segments[0].arc.unwrap().radius_mm - 100.0).abs() < 1e-9);
    // What the job file writes back reads the same options.
    let written = toml::to_string(&geoloop::scene::job::job_file_of(&by_layer, &file)).unwrap();
    assert!(written.contains("[drawing]\nlayer = \"CUT\""), "{written}");
    for (extra, expected) in [
        ("[drawing]\noutline = 0\n", "drawing.outline"),
        ("[drawing]\noutline = 1\nlayer = \"CUT\"\n", "not both"),
        ("[drawing]\nunits = \"yard\"\n", "must be mm, cm, m or inch"),
        (
            "[drawing]\njoin_tolerance_mm = 5.0\n",
            "drawing.join_tolerance_mm",
        ),
        ("[drawing]\nlayers = \"CUT\"\n", "layers"),
    ] {
        let error = job(extra).unwrap_err().to_string();
        assert!(error.contains(expected), "{extra}: {error}");
    }
}
