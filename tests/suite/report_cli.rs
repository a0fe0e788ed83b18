//! `geoloop report` on synthetic results files: the table's figures against
//! values this test computes itself (a sort and its own reading of the type-7 percentile, plus
//! one group checked by hand), the plots' files, the page, and the refusals.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use geoloop::sweep::{RunFailure, RunMetrics, RunStatus, SweepKey, SweepLine};

const SPHERE: &str = "scenes/sphere_square30.toml";
const SADDLE: &str = "scenes/plate_saddle.toml";

/// A deterministic value in 0..1 for (draw, salt): a small integer hash, no RNG crate.
fn unit(draw: usize, salt: u64) -> f64 {
    let mut x = (draw as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ salt.wrapping_mul(0xD1B5_4A32_D192_ED69);
    x ^= x >> 29;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 32;
    (x % 1_000_000) as f64 / 1_000_000.0
}

fn key(scene: &str, strategies: &[&str]) -> SweepKey {
    SweepKey {
        seed: 11,
        scenes: vec![scene.to_string()],
        vary: vec!["cameras".into(), "placement".into()],
        strategies: strategies.iter().map(|s| s.to_string()).collect(),
        force: false,
    }
}

fn ok_line(
    sweep: &SweepKey,
    scene: &str,
    draw: usize,
    strategy: &str,
    trace_error_mm: Option<f64>,
    salt: u64,
) -> SweepLine {
    let metrics = RunMetrics {
        closure_gap_mm: 0.01 * unit(draw, salt + 1),
        trace_error_mm,
        trace_heading_fit_deg: None,
        side_errors_mm: vec![0.01; 4],
        turn_errors_deg: vec![0.1; 4],
        max_orientation_error_deg: 2.0 * unit(draw, salt + 2),
        max_height_error_mm: 0.3 * unit(draw, salt + 3),
        start_error_mm: Some(0.2),
        placement_error_mm: None,
        placement_rms_mm: None,
        heading_error_deg: None,
        spots_used: 49,
        view_rms_px: vec![0.3, 0.4],
        lens_k1: Vec::new(),
        arm_strain_ppm: None,
        fit: "quadric".into(),
        fit_rms_mm: 0.02,
        fit_bandwidth_mm: None,
        predicted: None,
        forced: false,
        exposure_scales: Vec::new(),
        marker_exposure_scales: Vec::new(),
        correction_visits: None,
        correction_visits_dropped: None,
        correction_exposure_scales: None,
        calibration_poses: 12,
        calibration_replacement_poses: 0,
    };
    SweepLine {
        sweep: sweep.clone(),
        index: draw,
        scene: scene.to_string(),
        draw,
        strategy: strategy.to_string(),
        seed: 1000 + draw as u64,
        perturbation: BTreeMap::new(),
        perturbation_sizes: BTreeMap::from([
            ("placement_mm".to_string(), 5.0 * unit(draw, 90)),
            ("cameras_deg".to_string(), 3.0 * unit(draw, 91)),
        ]),
        path_length_mm: if scene == SPHERE { 120.0 } else { 200.0 },
        status: RunStatus::Ok,
        metrics: Some(metrics),
        cycle_s: Some(40.0),
        error: None,
    }
}

fn failed_line(
    sweep: &SweepKey,
    scene: &str,
    draw: usize,
    strategy: &str,
    step: &str,
    message: &str,
) -> SweepLine {
    SweepLine {
        status: RunStatus::Failed,
        metrics: None,
        cycle_s: None,
        error: Some(RunFailure {
            step: Some(step.to_string()),
            message: message.to_string(),
        }),
        ..ok_line(sweep, scene, draw, strategy, None, 0)
    }
}

/// File one: `sphere_square30` with paper (21 ok, 3 failed) and naive (20 ok, every fifth
/// without a trace error). File two: `plate_saddle` with balanced, trace errors 0.1 .. 1.1.
fn synthetic_runs() -> (Vec<SweepLine>, Vec<SweepLine>) {
    let sphere = key(SPHERE, &["naive", "paper"]);
    let mut first = Vec::new();
    for draw in 0..24 {
        first.push(match draw {
            3 | 17 => failed_line(
                &sphere,
                SPHERE,
                draw,
                "paper",
                "calibrate",
                "no markers seen by camera 1",
            ),
            9 => failed_line(
                &sphere,
                SPHERE,
                draw,
                "paper",
                "capture_spots",
                "7 spots of 49",
            ),
            _ => ok_line(
                &sphere,
                SPHERE,
                draw,
                "paper",
                Some(0.8 * unit(draw, 7)),
                10,
            ),
        });
        if draw < 20 {
            let trace = (draw % 5 != 4).then(|| 0.9 * unit(draw, 8));
            first.push(ok_line(&sphere, SPHERE, draw, "naive", trace, 20));
        }
    }
    let saddle = key(SADDLE, &["balanced"]);
    // Shuffled on purpose: the report sorts.
    let second = [5, 0, 10, 3, 8, 1, 6, 9, 2, 7, 4]
        .into_iter()
        .map(|i| {
            ok_line(
                &saddle,
                SADDLE,
                i,
                "balanced",
                Some(0.1 * (i + 1) as f64),
                30,
            )
        })
        .collect();
    (first, second)
}

fn write_lines(path: &Path, lines: &[SweepLine]) {
    let text: String = lines
        .iter()
        .map(|line| serde_json::to_string(line).unwrap() + "\n")
        .collect();
    std::fs::write(path, text).unwrap();
}

fn geoloop(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .arg("report")
        .args(args)
        .output()
        .expect("run geoloop")
}

/// The type-7 percentile read as the piecewise-linear curve through (k / (n - 1), x_k): find
/// the segment that holds p and interpolate along it.
fn percentile(values: &[f64], p: f64) -> f64 {
    let mut x = values.to_vec();
    x.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = x.len();
    if n == 1 {
        return x[0];
    }
    let step = 1.0 / (n - 1) as f64;
    for (k, pair) in x.windows(2).enumerate() {
        let (p0, p1) = (k as f64 * step, (k + 1) as f64 * step);
        if p <= p1 + 1e-12 {
            return pair[0] + (pair[1] - pair[0]) * (p - p0) / (p1 - p0);
        }
    }
    x[n - 1]
}

/// The summary.md row of (scene, strategy), split into cells.
fn row(table: &str, scene: &str, strategy: &str) -> Vec<String> {
    table
        .lines()
        .filter(|line| line.starts_with("| "))
        .map(|line| {
            line.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .find(|cells| cells[0] == scene && cells[1] == strategy)
        .unwrap_or_else(|| panic!("no row for {scene} {strategy} in\n{table}"))
}

/// "median / p95 / max" as three numbers.
fn spread(cell: &str) -> [f64; 3] {
    let v: Vec<f64> = cell.split(" / ").map(|s| s.parse().unwrap()).collect();
    [v[0], v[1], v[2]]
}

fn assert_spread(cell: &str, values: &[f64], what: &str) {
    let max = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let expected = [percentile(values, 0.5), percentile(values, 0.95), max];
    let got = spread(cell);
    for (g, e) in got.iter().zip(expected) {
        // The table prints four decimals.
        assert!(
            (g - e).abs() <= 0.5e-4 + 1e-12,
            "{what}: table {cell}, expected {expected:?}"
        );
    }
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let image = image::load_from_memory(&bytes).unwrap().to_rgb8();
    assert_eq!(image.dimensions(), (800, 500));
    // The caption is drawn with the embedded font: dark pixels in the top band.
    let dark_in_caption = (0..800)
        .flat_map(|u| (0..36).map(move |v| (u, v)))
        .filter(|&(u, v)| image.get_pixel(u, v).0.iter().all(|&c| c < 100))
        .count();
    assert!(
        dark_in_caption > 50,
        "{}: no caption text ({dark_in_caption} dark px)",
        path.display()
    );
}

fn assert_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.contains("<svg"), "{}", path.display());
    assert!(text.contains("</svg>"), "{}", path.display());
}

#[test]
fn report_figures_match_an_independent_computation() {
    let dir = tempfile::tempdir().unwrap();
    let (first, second) = synthetic_runs();
    let (a, b) = (dir.path().join("a.jsonl"), dir.path().join("b.jsonl"));
    write_lines(&a, &first);
    write_lines(&b, &second);
    let out = dir.path().join("report");
    let output = geoloop(&[
        a.as_os_str(),
        b.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let table = std::fs::read_to_string(out.join("summary.md")).unwrap();

    for (lines, scene, strategy) in [
        (&first, SPHERE, "paper"),
        (&first, SPHERE, "naive"),
        (&second, SADDLE, "balanced"),
    ] {
        let runs: Vec<&SweepLine> = lines.iter().filter(|l| l.strategy == strategy).collect();
        let ok: Vec<&RunMetrics> = runs.iter().filter_map(|l| l.metrics.as_ref()).collect();
        let traces: Vec<f64> = ok.iter().filter_map(|m| m.trace_error_mm).collect();
        let cells = row(&table, scene, strategy);
        let what = format!("{scene} {strategy}");
        assert_eq!(cells[2], runs.len().to_string(), "{what} runs");
        assert_eq!(
            cells[3],
            (runs.len() - ok.len()).to_string(),
            "{what} failed"
        );
        assert_spread(
            &cells[5],
            &ok.iter().map(|m| m.closure_gap_mm).collect::<Vec<_>>(),
            &what,
        );
        assert_spread(&cells[6], &traces, &what);
        assert_spread(
            &cells[9],
            &ok.iter()
                .map(|m| m.max_orientation_error_deg)
                .collect::<Vec<_>>(),
            &what,
        );
        assert_spread(
            &cells[10],
            &ok.iter().map(|m| m.max_height_error_mm).collect::<Vec<_>>(),
            &what,
        );
        let within = traces.iter().filter(|&&t| t <= 0.5).count();
        assert_eq!(
            cells[11],
            format!(
                "{within}/{} ({:.1}%)",
                traces.len(),
                100.0 * within as f64 / traces.len() as f64
            ),
            "{what} share"
        );
    }

    // By hand: paper failed 3 of 24, twice in calibrate; naive has 16 trace errors of 20 ok
    // runs; balanced's traces 0.1 .. 1.1 have median 0.6, p95 at rank 9.5 (1.0 + 0.5 * 0.1)
    // and 5 of 11 (0.1 .. 0.5) within 0.5 mm.
    let paper = row(&table, SPHERE, "paper");
    assert_eq!(paper[4], "calibrate: no markers seen by camera # (2 of 3)");
    assert!(row(&table, SPHERE, "naive")[11].contains("/16 "), "{table}");
    let balanced = row(&table, SADDLE, "balanced");
    assert_eq!(balanced[6], "0.6000 / 1.0500 / 1.1000");
    assert_eq!(balanced[11], "5/11 (45.5%)");
    assert_eq!(row(&table, SADDLE, "balanced")[4], "-");

    let plots = out.join("plots");
    let stems = [
        "trace_error_cdf_sphere_square30",
        "trace_error_cdf_plate_saddle",
        "closure_gap_vs_path_length",
        "trace_error_vs_placement_mm",
        "trace_error_vs_cameras_deg",
    ];
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(
        html.contains("<table>") && html.contains("<td>scenes/plate_saddle.toml</td>"),
        "{html}"
    );
    for stem in stems {
        assert_png(&plots.join(format!("{stem}.png")));
        assert_svg(&plots.join(format!("{stem}.svg")));
        assert!(
            html.contains(&format!("src=\"plots/{stem}.svg\"")),
            "{stem} not on the page"
        );
    }
}

fn report_error(results: &[PathBuf]) -> String {
    let out = tempfile::tempdir().unwrap();
    let mut args: Vec<&std::ffi::OsStr> = results.iter().map(|p| p.as_os_str()).collect();
    args.extend(["--out".as_ref(), out.path().as_os_str()]);
    let output = geoloop(&args);
    assert_eq!(output.status.code(), Some(1), "expected a refusal");
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn a_corrupt_line_is_named_by_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let (first, _) = synthetic_runs();
    let file = dir.path().join("cut.jsonl");
    let good = serde_json::to_string(&first[0]).unwrap();
    let cut = &good[..good.len() / 2];
    std::fs::write(&file, format!("{good}\n\n{cut}\n")).unwrap();
    let stderr = report_error(std::slice::from_ref(&file));
    assert!(
        stderr.contains(&format!("{}:3: not a sweep result line", file.display())),
        "{stderr}"
    );
    assert!(stderr.contains("EOF"), "serde's reason is kept: {stderr}");

    let mut ok_without_metrics = serde_json::to_value(&first[0]).unwrap();
    ok_without_metrics
        .as_object_mut()
        .unwrap()
        .remove("metrics");
    std::fs::write(&file, format!("{good}\n{ok_without_metrics}\n")).unwrap();
    let stderr = report_error(std::slice::from_ref(&file));
    assert!(
        stderr.contains(
            ":2: not a sweep result line: status is \"ok\" but the line has no \"metrics\""
        ),
        "{stderr}"
    );
}

#[test]
fn missing_empty_duplicate_and_all_failed_inputs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.jsonl");
    let stderr = report_error(std::slice::from_ref(&missing));
    assert!(
        stderr.contains(&format!("cannot read results file {}", missing.display())),
        "{stderr}"
    );

    let empty = dir.path().join("empty.jsonl");
    std::fs::write(&empty, "\n  \n").unwrap();
    let stderr = report_error(std::slice::from_ref(&empty));
    assert!(stderr.contains("no sweep result lines in"), "{stderr}");

    let (first, _) = synthetic_runs();
    let once = dir.path().join("once.jsonl");
    write_lines(&once, &first[..2]);
    let stderr = report_error(&[once.clone(), once.clone()]);
    assert!(
        stderr.contains(&format!(
            "{}:1: run (scene {SPHERE}, draw 0, strategy paper) was already read at {}:1",
            once.display(),
            once.display()
        )),
        "{stderr}"
    );

    let failed: Vec<SweepLine> = first
        .iter()
        .filter(|l| l.status == RunStatus::Failed)
        .cloned()
        .collect();
    let all_failed = dir.path().join("failed.jsonl");
    write_lines(&all_failed, &failed);
    let stderr = report_error(std::slice::from_ref(&all_failed));
    assert!(stderr.contains("none of the 3 runs succeeded (most common failure, 2 times: calibrate: no markers seen by camera #)"), "{stderr}");
}
