//! Sweeps on the real twin: the closure-accuracy test as statistics over seeded sweeps
//! (item 5), one sweep line reproduced by `geoloop run --seed` (item 1), and the same run twice
//! while the machine is loaded giving byte-identical JSON.
//!
//! The sweeps vary what differs between two cells built to the same drawing: the arm's
//! geometric errors (another arm of the model) and the cameras' noise (seed and level, 0.5 to
//! 1.5 times the scene's). Set-up changes (placement, camera and laser poses, the operator's
//! click) still make the sphere's start fall outside the spots both cameras characterize in
//! about one run in five (`geoloop sweep --vary all`; the README's sweep section): that is
//! measured by the report, not held here.
//!
//! The limits come from the paper (trace within +-0.5 mm), the closure the strategies promise
//! (< 0.1 mm), and the exact geometry of naive tracing on the R120 sphere (DESIGN section 5:
//! 1.305 mm for the 30 mm square). Percentiles are computed here, by nearest rank, from the
//! JSON lines themselves.

use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use geoloop::sweep::{RunStatus, SweepLine, read_results};

const EXE: &str = env!("CARGO_BIN_EXE_geoloop");

/// Nearest-rank percentile (the smallest value with at least `p` percent of the values at or
/// below it).
fn percentile(values: &[f64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted[rank - 1]
}

fn sweep(out: &std::path::Path, scene: &str, strategies: &str, runs: usize) -> Vec<SweepLine> {
    let status = Command::new(EXE)
        .args([
            "sweep",
            scene,
            "--runs",
            &runs.to_string(),
            "--strategies",
            strategies,
        ])
        .args([
            "--seed",
            "1",
            "--vary",
            "arm,noise",
            "--jobs",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(out)
        .status()
        .unwrap();
    assert!(status.success());
    read_results(out).unwrap().0
}

/// Figures of one scene and strategy; every run must have run (a failed run fails the test:
/// its error is printed).
fn figures(lines: &[SweepLine], strategy: &str) -> (Vec<f64>, Vec<f64>) {
    let mut gaps = Vec::new();
    let mut traces = Vec::new();
    for line in lines.iter().filter(|l| l.strategy == strategy) {
        assert_eq!(
            line.status,
            RunStatus::Ok,
            "{} draw {} ({strategy}, seed {}) failed: {:?}",
            line.scene,
            line.draw,
            line.seed,
            line.error
        );
        let metrics = line.metrics.as_ref().unwrap();
        gaps.push(metrics.closure_gap_mm);
        traces.push(metrics.trace_error_mm.unwrap());
    }
    (gaps, traces)
}

fn check_closing_strategies(lines: &[SweepLine], scene: &str) {
    for strategy in ["paper", "balanced"] {
        let (gaps, traces) = figures(lines, strategy);
        assert_eq!(gaps.len(), 12);
        let (gap_p95, trace_p95) = (percentile(&gaps, 95.0), percentile(&traces, 95.0));
        println!(
            "{scene} {strategy}: closure gap p95 {gap_p95:.4} mm (max {:.4}), trace error p95 {trace_p95:.3} mm (median {:.3}, max {:.3})",
            percentile(&gaps, 100.0),
            percentile(&traces, 50.0),
            percentile(&traces, 100.0)
        );
        assert!(gap_p95 < 0.1, "{scene} {strategy}: gap p95 {gap_p95} mm");
        assert!(
            trace_p95 < 0.5,
            "{scene} {strategy}: trace p95 {trace_p95} mm"
        );
    }
}

#[test]
fn sphere_square30_over_12_seeded_draws_closes_and_traces_within_the_paper() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sphere.jsonl");
    let lines = sweep(
        &out,
        "scenes/sphere_square30.toml",
        "naive,paper,balanced",
        12,
    );
    assert_eq!(lines.len(), 36);
    check_closing_strategies(&lines, "sphere_square30");
    let (naive_gaps, _) = figures(&lines, "naive");
    let median = percentile(&naive_gaps, 50.0);
    println!("sphere_square30 naive: closure gap median {median:.4} mm (exact geometry 1.305)");
    assert!(
        (median - 1.305).abs() < 0.15 * 1.305,
        "naive median gap {median} mm"
    );

    // One line reproduced by `geoloop run --seed`, twice, with both cores kept busy: the
    // same figures as the sweep's thread, to the last digit.
    let line = lines
        .iter()
        .find(|l| l.strategy == "paper" && l.draw == 3)
        .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let spinners: Vec<_> = (0..2)
        .map(|_| {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                    std::hint::black_box(x);
                }
            })
        })
        .collect();
    let run = || {
        let output = Command::new(EXE)
            .args([
                "run",
                "scenes/sphere_square30.toml",
                "--strategy",
                "paper",
                "--json",
            ])
            .args(["--seed", &line.seed.to_string(), "--vary", "arm,noise"])
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        output.stdout
    };
    let first = run();
    let second = run();
    stop.store(true, Ordering::Relaxed);
    for spinner in spinners {
        spinner.join().unwrap();
    }
    assert_eq!(first, second, "the same run twice differs");
    let json: serde_json::Value = serde_json::from_slice(&first).unwrap();
    assert!(json.get("timings_ms").is_none());
    assert!(json["adapter"].as_str().is_some_and(|a| !a.is_empty()));
    let metrics = serde_json::to_value(line.metrics.as_ref().unwrap()).unwrap();
    for (key, value) in metrics.as_object().unwrap() {
        assert_eq!(
            &json[key], value,
            "{key}: geoloop run --seed vs the sweep line"
        );
    }
    assert_eq!(json["cycle_s"]["total"].as_f64(), line.cycle_s);
    assert_eq!(
        serde_json::to_value(&line.perturbation).unwrap(),
        json["perturbation"]
    );
}

#[test]
fn plate_saddle_over_12_seeded_draws_closes_and_traces_within_the_paper() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("saddle.jsonl");
    let lines = sweep(&out, "scenes/plate_saddle.toml", "paper,balanced", 12);
    assert_eq!(lines.len(), 24);
    check_closing_strategies(&lines, "plate_saddle");
}
