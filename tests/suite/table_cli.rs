//! `geoloop table`: one measured row for a real scene, one failed row for a missing scene file,
//! and the same table written to `--out`.

use std::process::Command;

#[test]
fn the_table_measures_a_scene_and_reports_a_missing_one_as_a_failed_row() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results.md");
    let missing = dir.path().join("no_such_scene.toml");
    let output = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("XDG_RUNTIME_DIR", dir.path())
        .args(["table", "scenes/sphere_square30.toml"])
        .arg(&missing)
        .args(["--strategies", "naive", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let table = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 4, "header, rule and two rows:\n{table}");
    let measured: Vec<&str> = rows[2].split('|').map(str::trim).collect();
    assert_eq!(&measured[1..3], ["sphere_square30", "naive"], "{table}");
    // The naive square30 gap on the sphere R120 is 1.305 mm analytically (DESIGN section 8);
    // the twin's measured gap carries noise and arm errors, so a wide band only.
    let gap_mm: f64 = measured[3].parse().unwrap();
    assert!(
        (gap_mm - 1.305).abs() < 0.3,
        "naive gap {gap_mm} mm\n{table}"
    );
    assert!(
        rows[3].contains("no_such_scene | naive | failed:"),
        "{table}"
    );
    assert!(rows[3].contains("cannot read the scene file"), "{table}");
}
