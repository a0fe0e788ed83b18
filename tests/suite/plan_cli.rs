//! `geoloop plan` end to end: the built binary on shipped examples, its JSON parsed, and its
//! errors on stderr with a non-zero exit code.

use std::path::PathBuf;
use std::process::Command;

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/plan")
        .join(name)
}

fn plan_json(file: &std::path::Path, strategy: &str) -> serde_json::Value {
    let output = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args([
            "plan",
            file.to_str().unwrap(),
            "--strategy",
            strategy,
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

fn numbers(value: &serde_json::Value) -> Vec<f64> {
    value
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

#[test]
fn sphere_square30_json_has_the_issue_keys() {
    let file = example("sphere_square30.toml");
    let naive = plan_json(&file, "naive");
    assert_eq!(naive["strategy"], "naive");
    // The exact spherical value (DESIGN section 5).
    assert!((naive["closure_gap_mm"].as_f64().unwrap() - 1.305).abs() < 0.002);
    for strategy in ["paper", "balanced"] {
        let report = plan_json(&file, strategy);
        assert_eq!(report["strategy"], strategy);
        let vertices = report["vertices_mm"].as_array().unwrap();
        assert_eq!(vertices.len(), 5);
        let first = numbers(&vertices[0]);
        let last = numbers(&vertices[4]);
        let gap = first
            .iter()
            .zip(&last)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(gap < 1e-4);
        assert!((report["closure_gap_mm"].as_f64().unwrap() - gap).abs() < 1e-9);
        // Vertex 1 lies on the sphere of radius 120 about (0, 0, -120).
        let v1 = numbers(&vertices[1]);
        let radius = (v1[0].powi(2) + v1[1].powi(2) + (v1[2] + 120.0).powi(2)).sqrt();
        assert!((radius - 120.0).abs() < 1e-9);
        let sides = numbers(&report["side_lengths_mm"]);
        let turns = numbers(&report["turns_deg"]);
        assert_eq!((sides.len(), turns.len()), (4, 4));
        let max_side = sides.iter().fold(0.0_f64, |m, s| m.max((s - 30.0).abs()));
        let max_turn = turns.iter().fold(0.0_f64, |m, t| m.max((t - 90.0).abs()));
        assert!((report["max_side_error_mm"].as_f64().unwrap() - max_side).abs() < 1e-9);
        assert!((report["max_turn_error_deg"].as_f64().unwrap() - max_turn).abs() < 1e-9);
    }
}

#[test]
fn every_shipped_example_runs_with_every_strategy() {
    for entry in std::fs::read_dir(example("")).unwrap() {
        let file = entry.unwrap().path();
        for strategy in ["naive", "paper", "balanced"] {
            let report = plan_json(&file, strategy);
            if strategy != "naive" {
                assert!(
                    report["closure_gap_mm"].as_f64().unwrap() < 1e-4,
                    "{}",
                    file.display()
                );
            }
        }
    }
}

#[test]
fn readable_table_without_json() {
    let output = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args([
            "plan",
            example("plane_ell.toml").to_str().unwrap(),
            "--strategy",
            "balanced",
        ])
        .output()
        .unwrap();
    assert!(output.status.success());
    let text = String::from_utf8(output.stdout).unwrap();
    assert!(text.contains("6 segments on quadratic"), "{text}");
    assert!(text.contains("closure gap"), "{text}");
}

#[test]
fn errors_go_to_stderr_with_a_non_zero_exit() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, "path = \"missing.toml\"\n[surface]\nsphere_radius_mm = 120.0\ncylinder_radius_mm = 50.0\n[start]\nx_mm = 0\ny_mm = 0\nheading_deg = 0\n").unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args(["plan", file.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(output.stdout.is_empty());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("[surface] must hold exactly one of quadratic, sphere_radius_mm, cylinder_radius_mm; found 2"), "{stderr}");

    std::fs::write(&file, "path = \"missing.toml\"\n[surface]\nsphere_radius_mm = 120.0\n[start]\nx_mm = 0\ny_mm = 0\nheading_deg = 0\n").unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args(["plan", file.to_str().unwrap(), "--strategy", "balanced"])
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("missing.toml: cannot read the CAD path file"),
        "{stderr}"
    );

    let output = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args([
            "plan",
            example("sphere_square30.toml").to_str().unwrap(),
            "--strategy",
            "closed",
        ])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(
        String::from_utf8_lossy(&output.stderr)
            .contains("unknown strategy `closed`; accepted: naive, paper, balanced")
    );
}
