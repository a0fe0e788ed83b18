//! `geoloop trace` end to end: the built binary on a cube OBJ (the geodesic over three faces
//! lands where the unfolding says), its JSON parsed, readable output, and errors on stderr with
//! a non-zero exit code.

use std::process::Command;

/// The cube [0, 10]^3 as OBJ quads (outward).
const CUBE_OBJ: &str = "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nv 0 0 10\nv 10 0 10\nv 10 10 10\nv 0 10 10\n\
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

/// One flat square (an open part).
const SQUARE_OBJ: &str = "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nf 1 2 3 4\n";

fn geoloop(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args(args)
        .output()
        .unwrap()
}

fn triple(value: &serde_json::Value) -> [f64; 3] {
    let v: Vec<f64> = value
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    [v[0], v[1], v[2]]
}

#[test]
fn trace_json_over_three_cube_faces() {
    let dir = tempfile::tempdir().unwrap();
    let cube = dir.path().join("cube.obj");
    std::fs::write(&cube, CUBE_OBJ).unwrap();
    // From (2, 3, 10.5) (projected onto the top: (2, 3, 10)) along (1, 0.2, 0): over the top,
    // down the face x = 10 and onto the bottom; unfolded, u = 2 + s cos a, y = 3 + s sin a.
    let d = [1.0 / 1.04f64.sqrt(), 0.2 / 1.04f64.sqrt()];
    let length = 25.0 / d[0];
    let length_text = format!("{length}");
    let output = geoloop(&[
        "trace",
        cube.to_str().unwrap(),
        "--from",
        "2,3,10.5",
        "--dir",
        "1,0.2,0",
        "--length",
        &length_text,
        "--json",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let end = triple(&json["end_mm"]);
    let expected = [30.0 - (2.0 + length * d[0]), 3.0 + length * d[1], 0.0];
    for k in 0..3 {
        assert!(
            (end[k] - expected[k]).abs() < 1e-9,
            "{end:?} vs {expected:?}"
        );
    }
    let end_dir = triple(&json["end_dir"]);
    for (k, e) in [-d[0], d[1], 0.0].into_iter().enumerate() {
        assert!((end_dir[k] - e).abs() < 1e-9, "{end_dir:?}");
    }
    let points = json["points_mm"].as_array().unwrap();
    assert_eq!(triple(&points[0]), [2.0, 3.0, 10.0]);
    assert_eq!(triple(points.last().unwrap()), end);
    // Two cube edges and at least the diagonals of the faces crossed.
    assert!(points.len() >= 4, "{}", points.len());

    let text = geoloop(&[
        "trace",
        cube.to_str().unwrap(),
        "--from=2,3,10",
        "--dir=1,0,0",
        "--length=5",
    ]);
    assert!(text.status.success());
    let stdout = String::from_utf8(text.stdout).unwrap();
    assert!(
        stdout.contains("end        (7.0000, 3.0000, 10.0000) mm"),
        "{stdout}"
    );
}

#[test]
fn trace_errors_go_to_stderr_with_a_failing_exit() {
    let dir = tempfile::tempdir().unwrap();
    let square = dir.path().join("square.obj");
    std::fs::write(&square, SQUARE_OBJ).unwrap();
    let output = geoloop(&[
        "trace",
        square.to_str().unwrap(),
        "--from",
        "2,5,0",
        "--dir",
        "1,0,0",
        "--length",
        "20",
    ]);
    assert!(!output.status.success());
    assert!(output.stdout.is_empty());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains(
            "the geodesic leaves the mesh at (10.0000, 5.0000, 0.0000) mm after 8.0000 mm of 20.0000 mm"
        ),
        "{stderr}"
    );
    let output = geoloop(&[
        "trace",
        "/nonexistent/part.stl",
        "--from",
        "0,0,0",
        "--dir",
        "1,0,0",
        "--length",
        "1",
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("/nonexistent/part.stl: cannot read the mesh file"),
        "{stderr}"
    );
    let output = geoloop(&[
        "trace",
        square.to_str().unwrap(),
        "--from",
        "0,0",
        "--dir",
        "1,0,0",
        "--length",
        "1",
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("`0,0`: expected three finite numbers separated by commas"),
        "{stderr}"
    );
}
