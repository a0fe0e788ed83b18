//! `geoloop run --job JOB --robot HOST:PORT --camera URI ...` against `geoloop serve SCENE`: the
//! planner and the twin as two processes that share nothing but RMI and HTTP, as the planner
//! and a real cell do. The server's report (judged from the arm's true motion and
//! the torch alone) gives the figures of the in-process `geoloop run SCENE`; a dry run moves
//! the arm without tracing or switching the torch and prints the planned trajectory; bad input
//! is refused before the arm moves.

use std::path::Path;
use std::process::{Command, Output};
use std::time::Instant;

use geoloop::rmi::{ClientConfig, RmiClient};

use crate::serve_support;
use serve_support::Served;

fn geoloop<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args(args)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

fn json_of(output: &Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "not one JSON object ({e}): {stdout}\nstderr: {}",
            String::from_utf8_lossy(&output.stderr)
        )
    })
}

fn number(value: &serde_json::Value, key: &str) -> f64 {
    value[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {value}"))
}

/// The client's arguments against a served twin.
fn client_args(job: &str, served: &Served, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = ["run", "--job", job, "--robot"].map(String::from).to_vec();
    args.push(served.rmi.to_string());
    for url in &served.cameras {
        args.extend(["--camera".to_owned(), url.clone()]);
    }
    args.extend(extra.iter().map(|a| a.to_string()));
    args
}

/// The two-process run of `scene` with its job, executed, against the in-process run.
fn two_processes_agree_with_one(scene: &str, job: &str) {
    let started = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let report_file = dir.path().join("R.json");
    let mut served = Served::start(scene, &report_file, &[]);
    let in_process = {
        let scene = scene.to_owned();
        std::thread::spawn(move || json_of(&geoloop(&["run", &scene, "--json"])))
    };
    let client = geoloop(&client_args(job, &served, &["--execute", "--json"]));
    assert!(
        client.status.success(),
        "{}",
        String::from_utf8_lossy(&client.stderr)
    );
    let client = json_of(&client);
    served.wait_for("serve: report ");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_file).unwrap()).unwrap();
    let in_process = in_process.join().unwrap();
    println!(
        "{scene}: in-process gap {} trace {}; two processes (server's report) gap {} trace {}; client {} in {:.1} s",
        in_process["closure_gap_mm"],
        in_process["trace_error_mm"],
        report["closure_gap_mm"],
        report["trace_error_mm"],
        client["status"],
        started.elapsed().as_secs_f64()
    );
    assert_eq!(client["status"], "ok", "{client}");
    assert_eq!(client["mode"], "execute");
    assert_eq!(report["status"], "ok", "{report}");
    for key in ["closure_gap_mm", "trace_error_mm"] {
        let (a, b) = (number(&report, key), number(&in_process, key));
        assert!((a - b).abs() < 0.05, "{scene}: {key} {a} vs {b} in-process");
    }
    assert_eq!(client["spots_used"], in_process["spots_used"], "{scene}");
    assert_eq!(client["fit_rms_mm"], in_process["fit_rms_mm"], "{scene}");
    let torch = served.log.iter().filter(|l| l.contains("torch ON")).count();
    assert_eq!(
        torch, 1,
        "{scene}: the torch went on once:\n{:#?}",
        served.log
    );
}

#[test]
fn sphere_square30_in_two_processes_gives_the_in_process_figures() {
    two_processes_agree_with_one(
        "scenes/sphere_square30.toml",
        "scenes/jobs/sphere_square30.toml",
    );
}

#[test]
fn plate_saddle_in_two_processes_gives_the_in_process_figures() {
    two_processes_agree_with_one("scenes/plate_saddle.toml", "scenes/jobs/plate_saddle.toml");
}

#[test]
fn a_dry_run_moves_no_trace_switches_no_torch_and_prints_the_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let report_file = dir.path().join("R.json");
    let client_report = dir.path().join("client.json");
    let mut served = Served::start("scenes/sphere_square30.toml", &report_file, &[]);
    let job = "scenes/jobs/sphere_square30.toml";
    let client_file = client_report.display().to_string();
    let output = geoloop(&client_args(
        job,
        &served,
        &["--speed-override", "50", "--report", &client_file],
    ));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("dry run: nothing traced"), "{stdout}");
    assert!(stdout.contains("planned path (base frame, mm)"), "{stdout}");
    assert!(stdout.contains("joint trajectory: "), "{stdout}");
    assert!(
        stdout.contains(" torch\n"),
        "the path waypoints are marked: {stdout}"
    );
    let line = served.wait_for("serve: report ");
    // The twin saw no torch-on motion at all, and the torch output was never written.
    assert!(line.contains("failed: no torch-on samples"), "{line}");
    let log = served.log.join("\n");
    assert!(!log.contains("torch ON"), "{log}");
    // No write of the torch's output at all (the twin logs every DOUT write with its time).
    assert!(
        !served
            .log
            .iter()
            .any(|l| l.starts_with("serve: t = ") && l.contains("DOUT[2]")),
        "{log}"
    );
    assert!(log.contains("laser ON"), "{log}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&client_report).unwrap()).unwrap();
    assert_eq!(report["mode"], "dry_run");
    assert_eq!(report["status"], "ok");
    let steps: Vec<&str> = report["steps_done"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|s| s.as_str())
        .collect();
    // The dry run plans the motion and holds its prediction against the tolerance.
    assert_eq!(steps.last(), Some(&"check"), "{report}");
    assert!(!steps.contains(&"execute"), "{report}");
    let trajectory = report["trajectory"].as_array().unwrap();
    assert!(trajectory.iter().any(|w| w["process"] == true));
    assert!(report["planned_path_in_base_mm"].as_array().unwrap().len() >= 5);
}

/// The served arm's joints, read over a session of their own.
fn joints_of(served: &Served) -> [f64; 6] {
    let mut client = RmiClient::connect(served.rmi, ClientConfig::default()).unwrap();
    let joints = client.read_joints().unwrap();
    client.disconnect().unwrap();
    joints
}

#[test]
fn bad_input_is_refused_before_the_arm_moves() {
    let job = "scenes/jobs/sphere_square30.toml";
    let fails_with = |args: &[&str], parts: &[&str]| {
        let output = geoloop(args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?} was accepted");
        for part in parts {
            assert!(stderr.contains(part), "{args:?}: {part:?} not in {stderr}");
        }
    };
    // Nothing listening: a closed port of this machine.
    let closed = {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        listener.local_addr().unwrap().port()
    };
    let nobody = format!("127.0.0.1:{closed}");
    let down = format!("http://127.0.0.1:{closed}/camera/0.png");
    fails_with(
        &[
            "run",
            "--job",
            job,
            "--robot",
            &nobody,
            "--camera",
            "rtsp://cam/0",
            "--camera",
            "folder:x",
        ],
        &[
            "unknown scheme \"rtsp\"",
            "folder:DIR",
            "http://host[:port]/path",
        ],
    );
    fails_with(
        &[
            "run", "--job", job, "--robot", &nobody, "--camera", &down, "--camera", &down,
        ],
        &["camera URI", &down],
    );
    fails_with(
        &[
            "run",
            "--job",
            job,
            "--robot",
            &nobody,
            "--camera",
            "folder:scenes",
        ],
        &["1 --camera URI(s) given", "describes 2 camera(s)"],
    );

    let dir = tempfile::tempdir().unwrap();
    let mut served = Served::start(
        "scenes/sphere_square30.toml",
        &dir.path().join("R.json"),
        &[],
    );
    let cameras: Vec<&str> = served.cameras.iter().map(String::as_str).collect();
    // A controller that is not there, with cameras that are.
    fails_with(
        &[
            "run", "--job", job, "--robot", &nobody, "--camera", cameras[0], "--camera", cameras[1],
        ],
        &[&format!("no RMI controller answers at {nobody}")],
    );
    // A job whose calibration region lies beyond the arm's reach (2.5 m out; the ArcMate's
    // wrist reaches 1.37 m).
    let before = joints_of(&served);
    let text = std::fs::read_to_string(job)
        .unwrap()
        .replace(
            "centre_in_base_mm = [850.0, 0.0, 230.0]",
            "centre_in_base_mm = [2500.0, 0.0, 230.0]",
        )
        .replace(
            "path = \"../paths/square30.toml\"",
            &format!(
                "path = \"{}\"",
                Path::new("scenes/paths/square30.toml")
                    .canonicalize()
                    .unwrap()
                    .display()
            ),
        );
    let far_job = dir.path().join("far.toml");
    std::fs::write(&far_job, text).unwrap();
    let far = far_job.display().to_string();
    let rmi = served.rmi.to_string();
    fails_with(
        &[
            "run",
            "--job",
            &far,
            "--robot",
            &rmi,
            "--camera",
            cameras[0],
            "--camera",
            cameras[1],
            "--execute",
        ],
        &["cannot be reached", "calibration"],
    );
    // Two sessions ended by now: the joints read before, and the refused job's.
    while served
        .log
        .iter()
        .filter(|l| l.starts_with("serve: session ended"))
        .count()
        < 2
    {
        served.next_line();
    }
    // Held at rest while the controller's slow replies (FRC_Reset, FRC_Abort) are awaited:
    // the servos keep it within numerical noise.
    let after = joints_of(&served);
    let moved_rad = (0..6)
        .map(|j| (after[j] - before[j]).abs())
        .fold(0.0, f64::max);
    assert!(moved_rad < 1e-12, "the arm moved: {before:?} -> {after:?}");
    let log = served.log.join("\n");
    assert!(!log.contains("torch ON"), "{log}");
}
