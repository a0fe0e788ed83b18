//! Faults in the middle of a run, against the twin cell in a process of its own:
//! `geoloop serve SCENE --fault KIND` raises one fault once (a dropped RMI connection or a
//! motion alarm with the torch on, cameras that go down or change size; the E-stop, the speed
//! override, the slow abort, the silent second connect and the knocked camera are in
//! `cell_faults_operator.rs`, on the helpers here), and
//! `geoloop run --job JOB --robot ... --camera ... --execute --report --record` runs the job on
//! it as on a real cell. Each run must fail naming the step (and, in the trace, the waypoint),
//! switch the torch off after the fault and leave it off, leave the arm at rest (both read from
//! the twin's log, which prints every output written and every instruction admitted), and
//! write its report with what it measured before the fault, and its recording.
//!
//! The waypoints the client says it completed are checked against the controller's own count:
//! the twin's fault line says how many instructions it held when the fault hit, so that the
//! trace instructions completed are the ones sent before, less those in flight.

use std::process::{Command, Output};
use std::time::Instant;

use geoloop::scene::Job;
use serde_json::Value;

use crate::serve_support;
use serve_support::Served;

const SCENE: &str = "scenes/sphere_square30.toml";
const JOB: &str = "scenes/jobs/sphere_square30.toml";

/// The laser's 7x7 grid of rays (DESIGN section 6): every spot is located on this scene.
const LASER_SPOTS: u64 = 49;

/// What one run against a faulty twin left.
pub(crate) struct FaultRun {
    pub(crate) fault: &'static str,
    pub(crate) client: Output,
    /// The client's report (`--report`).
    pub(crate) report: Value,
    /// The size of the recording (`--record`); `None` when the binary was built without the
    /// recorder and said so.
    pub(crate) recording_bytes: Option<u64>,
    /// The twin's log (its stdout) and its stderr.
    pub(crate) log: Vec<String>,
    pub(crate) server_stderr: String,
    /// The torch's output, as the twin names it (`DOUT[2]`).
    pub(crate) torch: String,
    pub(crate) served_cameras: String,
    /// The twin, still serving (a second run on the same process).
    pub(crate) served: Served,
    /// The client's arguments without `--report` and `--record`.
    pub(crate) robot_and_cameras: Vec<String>,
    /// The twin's report file (`geoloop serve --report`), rewritten at each session's end.
    pub(crate) served_report: std::path::PathBuf,
    /// Holds the files of the run (the twin writes its report there until it is dropped).
    pub(crate) _dir: tempfile::TempDir,
}

impl FaultRun {
    pub(crate) fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.client.stderr).into_owned()
    }

    /// Everything, for a failed assertion.
    pub(crate) fn dump(&self) -> String {
        format!(
            "fault {}: client stderr:\n{}\nclient report: {:#}\ntwin log:\n{}\ntwin stderr:\n{}",
            self.fault,
            self.stderr(),
            self.report,
            self.log.join("\n"),
            self.server_stderr
        )
    }

    /// The index of the first log line that contains `text`.
    pub(crate) fn line_of(&self, text: &str) -> Option<usize> {
        self.log.iter().position(|l| l.contains(text))
    }

    /// The index of the twin's line for the fault.
    pub(crate) fn fault_line(&self) -> usize {
        let kind = self.fault.split(':').next().unwrap();
        self.line_of(&format!("s: fault {kind}"))
            .unwrap_or_else(|| panic!("no fault line in the log\n{}", self.dump()))
    }

    /// The torch writes logged, in order: (line index, on).
    pub(crate) fn torch_writes(&self) -> Vec<(usize, bool)> {
        let written = format!("{} written ", self.torch);
        self.log
            .iter()
            .enumerate()
            .filter(|(_, l)| l.starts_with("serve: t = ") && l.contains(&written))
            .map(|(i, l)| (i, l.ends_with(" ON")))
            .collect()
    }

    /// The log lines of admitted motion instructions from line `from` on.
    pub(crate) fn motion_after(&self, from: usize) -> Vec<&String> {
        self.log[from..]
            .iter()
            .filter(|l| l.starts_with("serve: t = ") && l.contains(": admitted FRC_"))
            .filter(|l| !l.contains("FRC_WaitTime"))
            .collect()
    }
}

pub(crate) fn geoloop(args: &[String]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args(args)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

/// `geoloop run --job JOB ... --execute` against a twin served with `--fault fault`, once the
/// twin has logged the end of `sessions` sessions (the run's, and a fresh one that switches
/// the outputs off after a lost connection).
fn run_against(fault: &'static str, sessions: usize) -> FaultRun {
    run_against_on(SCENE, JOB, fault, &[], sessions)
}

/// [`run_against`] on `scene` and its `job`, with `--fault` `extra` faults served too.
pub(crate) fn run_against_on(
    scene: &str,
    job: &str,
    fault: &'static str,
    extra: &[&str],
    sessions: usize,
) -> FaultRun {
    let started = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let mut faults = vec!["--fault", fault];
    for other in extra {
        faults.extend(["--fault", other]);
    }
    let served_report = dir.path().join("R.json");
    let mut served = Served::start(scene, &served_report, &faults);
    let torch = served.log[0]
        .split("torch on ")
        .nth(1)
        .and_then(|rest| rest.split(',').next())
        .unwrap_or_else(|| panic!("no torch output in {:?}", served.log[0]))
        .to_string();
    let armed = format!("serve: fault armed: {fault}");
    assert!(
        served.log.iter().any(|l| l.starts_with(&armed)),
        "{:#?}",
        served.log
    );
    let report_file = dir.path().join("CLIENT.json");
    let recording = dir.path().join("RUN.rrd");
    let mut args: Vec<String> = ["run", "--job", job, "--robot"].map(String::from).to_vec();
    args.push(served.rmi.to_string());
    for url in &served.cameras {
        args.extend(["--camera".to_string(), url.clone()]);
    }
    args.push("--execute".to_string());
    let robot_and_cameras = args.clone();
    args.push("--report".to_string());
    args.push(report_file.display().to_string());
    let with_record = [
        args.clone(),
        vec!["--record".to_string(), recording.display().to_string()],
    ]
    .concat();
    let mut client = geoloop(&with_record);
    let mut recorded = true;
    if String::from_utf8_lossy(&client.stderr).contains("built without the `record` feature") {
        // Refused before anything moved: the same run without a recording.
        assert!(!report_file.exists() && !recording.exists());
        recorded = false;
        client = geoloop(&args);
    }
    wait_for_sessions(&mut served, sessions);
    let report: Value = std::fs::read_to_string(&report_file)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or(Value::Null);
    let recording_bytes = recorded.then(|| std::fs::metadata(&recording).map_or(0, |m| m.len()));
    println!(
        "fault {fault}: the run failed and the twin logged it after {:.1} s",
        started.elapsed().as_secs_f64()
    );
    let server_stderr = served.stderr.lock().unwrap().clone();
    FaultRun {
        fault,
        client,
        report,
        recording_bytes,
        log: served.log.clone(),
        server_stderr,
        torch,
        served_cameras: served.http_addr(),
        served,
        robot_and_cameras,
        served_report,
        _dir: dir,
    }
}

/// Waits until the twin has logged `count` session summaries in all.
pub(crate) fn wait_for_sessions(served: &mut Served, count: usize) {
    while served
        .log
        .iter()
        .filter(|l| l.starts_with("serve: session: "))
        .count()
        < count
    {
        served.next_line();
    }
}

/// What every fault must leave: a failed client that names `step`, a report with the status,
/// the step and the steps done before it, the torch written off after the fault and off at
/// the end, no motion after the client's switch-off, every session ending with the arm at
/// rest, and a recording.
pub(crate) fn check_failure_path(run: &FaultRun, step: &str) {
    let dump = run.dump();
    let stderr = run.stderr();
    println!("fault {}: client: {}", run.fault, stderr.trim());
    assert!(!run.client.status.success(), "{dump}");
    assert!(
        stderr.contains(&format!("the run stopped in step {step}: ")),
        "{dump}"
    );
    let report = &run.report;
    assert_eq!(report["status"], "failed", "{dump}");
    assert_eq!(report["mode"], "execute", "{dump}");
    assert_eq!(report["failed_step"], step, "{dump}");
    let error = report["error"].as_str().unwrap_or_else(|| panic!("{dump}"));
    assert!(
        stderr.contains(error),
        "the report's error is the client's: {dump}"
    );
    assert!(report["waypoints_done"].is_u64(), "{dump}");
    let all = [
        "capture_spots",
        "calibrate",
        "locate",
        "fit",
        "start",
        "map",
        "correct",
        "motion",
        "check",
        "execute",
    ];
    let before: Vec<&str> = all.iter().copied().take_while(|s| *s != step).collect();
    let done: Vec<&str> = report["steps_done"]
        .as_array()
        .unwrap_or_else(|| panic!("{dump}"))
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(
        done, before,
        "the steps done are those before {step}: {dump}"
    );

    let fault = run.fault_line();
    let writes = run.torch_writes();
    let off_after = writes
        .iter()
        .find(|&&(i, on)| i > fault && !on)
        .map(|&(i, _)| i)
        .unwrap_or_else(|| panic!("the torch was not written off after the fault: {dump}"));
    assert_eq!(writes.last().map(|w| w.1), Some(false), "{dump}");
    assert!(
        run.motion_after(off_after).is_empty(),
        "motion after the torch was switched off: {dump}"
    );
    let summaries: Vec<&String> = run
        .log
        .iter()
        .filter(|l| l.starts_with("serve: session: "))
        .collect();
    assert!(!summaries.is_empty(), "{dump}");
    for summary in summaries {
        assert!(summary.ends_with("; arm at rest"), "{summary}: {dump}");
    }
    match run.recording_bytes {
        Some(bytes) => assert!(bytes > 0, "RUN.rrd missing or empty: {dump}"),
        None => println!(
            "fault {}: built without the recorder: no RUN.rrd",
            run.fault
        ),
    }
}

/// The figures measured before the fault (calibration, spots, fit, mapping) are there.
fn check_measured_up_to_correct(run: &FaultRun) {
    let dump = run.dump();
    let report = &run.report;
    let views = report["view_rms_px"]
        .as_array()
        .unwrap_or_else(|| panic!("{dump}"));
    assert_eq!(views.len(), 2, "{dump}");
    for rms in views {
        let rms = rms.as_f64().unwrap();
        assert!(rms > 0.0 && rms < 0.5, "view rms {rms} px: {dump}");
    }
    // Every spot is located; the fit may leave out one or two it finds off the others (the
    // grid's unequal, speckled spots).
    let used = report["spots_used"].as_u64().unwrap_or(0);
    assert!(
        (45..=LASER_SPOTS).contains(&used),
        "{used} spots used: {dump}"
    );
    let fit_mm = report["fit_rms_mm"]
        .as_f64()
        .unwrap_or_else(|| panic!("{dump}"));
    assert!(fit_mm > 0.0 && fit_mm < 0.2, "fit rms {fit_mm} mm: {dump}");
    assert!(report["mapped_closure_gap_mm"].is_f64(), "{dump}");
}

/// A trace fault: the client names the waypoint the controller's count gives, the torch went
/// on once before the fault, and nothing moved after it.
pub(crate) fn check_trace_fault(run: &FaultRun, motion: usize) {
    let dump = run.dump();
    check_failure_path(run, "execute");
    check_measured_up_to_correct(run);
    let trajectory = run.report["trajectory"]
        .as_array()
        .unwrap_or_else(|| panic!("{dump}"));
    let total = trajectory.len();
    let before_torch = trajectory
        .iter()
        .position(|w| w["process"] == true)
        .unwrap_or_else(|| panic!("no torch waypoint: {dump}"));
    // The controller's count when the fault hit: the instructions sent with the torch on
    // before the one hit, less those it still held.
    let fault_line = &run.log[run.fault_line()];
    let in_flight: usize = fault_line
        .split(" instructions in flight")
        .next()
        .and_then(|before| before.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{fault_line}: {dump}"));
    let done = before_torch + (motion - 1) - in_flight;
    assert_eq!(
        run.report["waypoints_done"].as_u64(),
        Some(done as u64),
        "{dump}"
    );
    let waypoint = format!(
        "(after {done} of {total} waypoints: waypoint {} was not reached)",
        done + 1
    );
    assert!(run.stderr().contains(&waypoint), "{waypoint}: {dump}");
    // The torch went on once, before the fault, and was written off after it.
    let writes = run.torch_writes();
    let on: Vec<usize> = writes.iter().filter(|w| w.1).map(|w| w.0).collect();
    assert_eq!(on.len(), 1, "{dump}");
    assert!(on[0] < run.fault_line(), "{dump}");
    // The arm stopped at the fault: nothing was admitted after it, and it came to rest.
    assert!(
        run.motion_after(run.fault_line()).is_empty(),
        "motion after the fault: {dump}"
    );
    assert!(
        run.log[run.fault_line()..]
            .iter()
            .any(|l| l.ends_with(": ArmAtRest")),
        "{dump}"
    );
}

#[test]
fn a_connection_dropped_in_the_trace_stops_the_run_and_the_torch_goes_off_over_a_fresh_one() {
    // The run's session, then the client's fresh one that switches the outputs off.
    let run = run_against("drop-in-trace", 2);
    let dump = run.dump();
    check_trace_fault(&run, 20);
    assert!(run.stderr().contains("the cell is lost"), "{dump}");
    let ended = run
        .line_of("serve: session ended: Dropped(\"fault drop-in-trace:20")
        .unwrap_or_else(|| panic!("{dump}"));
    let lost = run
        .line_of(": ClientLost")
        .unwrap_or_else(|| panic!("{dump}"));
    let reopened = run.log[ended..]
        .iter()
        .position(|l| l.starts_with("serve: session opened by "))
        .map(|i| i + ended)
        .unwrap_or_else(|| panic!("no fresh session after the drop: {dump}"));
    assert!(run.fault_line() < lost && lost < ended, "{dump}");
    let off = run
        .torch_writes()
        .iter()
        .find(|w| !w.1 && w.0 > run.fault_line())
        .map(|w| w.0)
        .unwrap();
    assert!(
        off > reopened,
        "the torch went off over the fresh session: {dump}"
    );
}

#[test]
fn a_limit_alarm_in_the_trace_stops_the_run_with_the_torch_off_and_a_second_run_succeeds() {
    let mut run = run_against("alarm-in-trace", 1);
    let dump = run.dump();
    check_trace_fault(&run, 20);
    let stderr = run.stderr();
    assert!(stderr.contains("the arm is stopped"), "{dump}");
    // The manual's alarm: an unsolicited FRC_SystemFault, named by FRC_ReadError; the line
    // that came in after it is refused as held (RMIT-024), not as failed.
    assert!(
        stderr.contains("the controller raised an alarm while instruction SequenceID ")
            && stderr.contains("MOTN-017 Limit error")
            && stderr.contains("RMI is held until FRC_Reset"),
        "{dump}"
    );
    assert!(
        run.server_stderr
            .contains("refused Instruction:FRC_JointMotionJRep (ErrorID 2556952)"),
        "{dump}"
    );
    assert!(run.line_of(": SystemFault(\"MOTN-017").is_some(), "{dump}");
    // The session stayed open: the client switched the torch off on it and disconnected.
    assert!(
        run.line_of("serve: session ended: Disconnected").is_some(),
        "{dump}"
    );
    // The operator's reset and jog home, as an RMI client of the same `geoloop serve`
    // process: the robust start (FRC_GetStatus, FRC_Abort, FRC_Reset, FRC_Initialize) ends
    // the HOLD; then the next run goes to the end.
    let scene = geoloop::scene::Scene::load(SCENE).unwrap();
    let world = geoloop::sim::world::World::from_scene(&scene).unwrap();
    let home = scene
        .robot
        .home_joints_rad
        .unwrap_or_else(|| geoloop::sim::cell::default_home_joints(&scene, &world));
    let mut operator =
        geoloop::rmi::RmiClient::connect(run.served.rmi, Default::default()).unwrap();
    operator.start().unwrap();
    operator
        .joint_motion(&home, 20.0, geoloop::rmi::Term::Fine)
        .unwrap();
    operator.wait_all().unwrap();
    operator.disconnect().unwrap();
    let second = geoloop(&run.robot_and_cameras);
    let second_stderr = String::from_utf8_lossy(&second.stderr).into_owned();
    assert!(
        second.status.success(),
        "second run: {second_stderr}\n{dump}"
    );
    while run
        .served
        .log
        .iter()
        .filter(|l| l.starts_with("serve: session: "))
        .count()
        < 3
    {
        run.served.next_line();
    }
    let log = &run.served.log;
    let reset = log
        .iter()
        .rposition(|l| l.ends_with(": Reset"))
        .unwrap_or_else(|| panic!("no FRC_Reset: {log:#?}"));
    assert!(reset > run.fault_line(), "{log:#?}");
    assert!(
        log.last().is_some_and(|l| l.ends_with("; arm at rest")),
        "{log:#?}"
    );
}

#[test]
fn cameras_that_go_down_stop_the_correction_with_the_torch_never_on() {
    // 16 frames of laser spots (four on and four off, two cameras) and 24 of calibration (12
    // poses) come before the correction; 12 of its frames, then the cameras go down.
    let run = run_against("camera-down-after:52", 1);
    let dump = run.dump();
    check_failure_path(&run, "correct");
    check_measured_up_to_correct(&run);
    let stderr = run.stderr();
    assert!(
        stderr.contains(&format!("cannot connect to {}", run.served_cameras))
            && stderr.contains("refused"),
        "{dump}"
    );
    assert_eq!(run.report["waypoints_done"], 0, "{dump}");
    assert!(run.torch_writes().iter().all(|w| !w.1), "{dump}");
    let frames = |lines: &[String]| lines.iter().filter(|l| l.contains(" served (")).count();
    assert_eq!(frames(&run.log[..run.fault_line()]), 52, "{dump}");
    assert_eq!(frames(&run.log[run.fault_line()..]), 0, "{dump}");
}

#[test]
fn frames_of_another_size_stop_the_calibration_with_the_torch_never_on() {
    // After the 16 laser frames and 6 of the calibration's.
    let run = run_against("wrong-size-after:22", 1);
    let dump = run.dump();
    check_failure_path(&run, "calibrate");
    let report = &run.report;
    // Only the laser spots' frames were taken: their blobs, and nothing calibrated.
    assert_eq!(
        report["region_blobs"],
        serde_json::json!([LASER_SPOTS, LASER_SPOTS]),
        "{dump}"
    );
    for key in ["view_rms_px", "spots_used", "fit_rms_mm"] {
        assert!(report[key].is_null(), "{key}: {dump}");
    }
    assert_eq!(report["waypoints_done"], 0, "{dump}");
    assert!(run.torch_writes().iter().all(|w| !w.1), "{dump}");
    // The twin sent the job's size before the fault and half of it after.
    let lens = &Job::load(JOB).unwrap().cameras[0];
    let (width, height) = (lens.width_px, lens.height_px);
    let (job_size, half_size) = (
        format!("{width}x{height}"),
        format!("{}x{}", width / 2, height / 2),
    );
    let sizes: Vec<(usize, &str)> = run
        .log
        .iter()
        .enumerate()
        .filter_map(|(i, l)| Some((i, l.split(" served (").nth(1)?.strip_suffix(" px)")?)))
        .collect();
    let fault = run.fault_line();
    assert_eq!(sizes.iter().filter(|s| s.0 < fault).count(), 22, "{dump}");
    assert!(
        sizes.iter().all(|s| (s.0 < fault) == (s.1 == job_size)),
        "{dump}"
    );
    assert!(
        sizes.iter().any(|s| s.0 > fault && s.1 == half_size),
        "{dump}"
    );
    let said = format!(
        "is ({}, {}) pixels, the camera's frames are ({width}, {height})",
        width / 2,
        height / 2
    );
    assert!(run.stderr().contains(&said), "{said}: {dump}");
}
