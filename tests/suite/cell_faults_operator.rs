//! Faults of the controller and the cell's operator in the middle of a run, against the twin
//! cell in a process of its own (`geoloop serve SCENE --fault KIND` and `geoloop run --job JOB
//! --robot ... --execute` in another, as `cell_faults.rs` runs them): the E-stop pressed in
//! the trace (SRVO-001) with an abort whose reply comes late, the speed override turned down
//! on the pendant in the trace, a second FRC_Connect never answered while a session is open,
//! and a camera knocked on its mount right after the view calibration.

use std::time::Instant;

use geoloop::rmi::{ClientConfig, RmiClient, Term, error_id};
use geoloop::scene::Job;
use serde_json::Value;

use crate::cell_faults::{
    FaultRun, check_failure_path, check_trace_fault, geoloop, run_against_on, wait_for_sessions,
};
use crate::serve_support::Served;

const SCENE: &str = "scenes/sphere_square30.toml";
const JOB: &str = "scenes/jobs/sphere_square30.toml";

/// The controller's tick, s (250 Hz): an instruction completes on a tick.
const TICK_S: f64 = 0.004;

/// The simulated time of a twin log line (`serve: t = 9.168 s: ...`).
fn time_of(line: &str) -> Option<f64> {
    line.strip_prefix("serve: t = ")?
        .split(" s: ")
        .next()?
        .parse()
        .ok()
}

/// Every `slow-abort` line of `log`: the client's next packet after it (the first line that is
/// not the abort's own stop) came no earlier than `reply_s` later, so the client waited for
/// the reply. Returns the abort's times.
fn check_aborts_waited(log: &[String], reply_s: f64, dump: &str) -> Vec<f64> {
    let own = [": Aborted", ": ArmAtRest", ": EmergencyStop(false)"];
    let mut times = Vec::new();
    for (i, line) in log.iter().enumerate() {
        if !line.contains(": fault slow-abort:") {
            continue;
        }
        let asked_s = time_of(line).unwrap_or_else(|| panic!("{line}"));
        let next = log[i + 1..]
            .iter()
            .find(|l| time_of(l).is_some() && !own.iter().any(|o| l.ends_with(o)))
            .unwrap_or_else(|| panic!("nothing after {line}: {dump}"));
        let next_s = time_of(next).unwrap();
        assert!(
            next_s >= asked_s + reply_s - 1e-3,
            "{next} came {:.3} s after the abort, before its reply ({reply_s} s): {dump}",
            next_s - asked_s
        );
        times.push(asked_s);
    }
    times
}

/// The operator's reset and jog home, as an RMI client of the same `geoloop serve` process:
/// the robust start (FRC_GetStatus, FRC_Abort while RMI is held, FRC_Reset, FRC_Initialize),
/// then the arm to the scene's home. Returns the status and the joints (rad) read first.
fn operator_resets_and_jogs_home(run: &FaultRun) -> (geoloop::rmi::Status, [f64; 6]) {
    let scene = geoloop::scene::Scene::load(SCENE).unwrap();
    let world = geoloop::sim::world::World::from_scene(&scene).unwrap();
    let home = scene
        .robot
        .home_joints_rad
        .unwrap_or_else(|| geoloop::sim::cell::default_home_joints(&scene, &world));
    let mut operator = RmiClient::connect(run.served.rmi, ClientConfig::default()).unwrap();
    let status = operator.status().unwrap();
    let joints_rad = operator.read_joints().unwrap();
    operator.start().unwrap();
    operator.joint_motion(&home, 20.0, Term::Fine).unwrap();
    operator.wait_all().unwrap();
    operator.disconnect().unwrap();
    (status, joints_rad)
}

/// The E-stop pressed at the 20th motion instruction with the torch on, and every FRC_Abort
/// answered 6.5 s after it came: the run stops naming SRVO-001, the torch goes off, the arm
/// brakes to rest where it is, the client waits out each slow abort (its failure path's and the
/// operator's robust start's) without taking a late reply for the next command's, and after
/// the E-stop's release and the operator's reset a second run goes to the end in the same
/// `geoloop serve` process.
#[test]
fn an_estop_in_the_trace_stops_the_run_naming_srvo_001_and_slow_aborts_are_waited_for() {
    let reply_s = 6.5;
    let mut run = run_against_on(SCENE, JOB, "estop-in-trace", &["slow-abort:6.5"], 1);
    let dump = run.dump();
    check_trace_fault(&run, 20);
    let stderr = run.stderr();
    // The manual's E-stop: an unsolicited FRC_SystemFault, named by FRC_ReadError.
    assert!(
        stderr.contains("the arm is stopped")
            && stderr.contains("the controller raised an alarm while instruction SequenceID ")
            && stderr.contains("SRVO-001 Operator panel E-stop")
            && stderr.contains("RMI is held until FRC_Reset"),
        "{dump}"
    );
    // The line that came in with the E-stop pressed was refused as servos off (RMIT-007).
    let servo_off = format!(
        "refused Instruction:FRC_JointMotionJRep (ErrorID {})",
        error_id::SERVO_OFF
    );
    assert!(run.server_stderr.contains(&servo_off), "{dump}");
    let fault = run.fault_line();
    let pressed = run.line_of(": EmergencyStop(true)").unwrap();
    let alarm = run
        .line_of(": SystemFault(\"SRVO-001 Operator panel E-stop\")")
        .unwrap_or_else(|| panic!("{dump}"));
    let at_rest = fault
        + run.log[fault..]
            .iter()
            .position(|l| l.ends_with(": ArmAtRest"))
            .unwrap();
    assert!(
        fault < pressed && pressed < alarm && alarm < at_rest,
        "{dump}"
    );
    // The arm braked to rest where it was: within 0.1 s of the E-stop.
    let braked_s = time_of(&run.log[at_rest]).unwrap() - time_of(&run.log[fault]).unwrap();
    assert!(
        (0.0..0.1).contains(&braked_s),
        "braked in {braked_s} s: {dump}"
    );
    // The E-stop was released when the failed session ended, not before.
    let closed = run
        .line_of(": SessionClosed")
        .unwrap_or_else(|| panic!("{dump}"));
    let released = run
        .line_of(": EmergencyStop(false)")
        .unwrap_or_else(|| panic!("{dump}"));
    let ended = run.line_of("serve: session ended: Disconnected").unwrap();
    assert!(closed < released && released < ended, "{dump}");
    // The failure path's FRC_Abort: the client waited for its reply before FRC_Disconnect.
    let aborts = check_aborts_waited(&run.log, reply_s, &dump);
    assert_eq!(aborts.len(), 1, "{dump}");
    let disconnect_s = time_of(&run.log[closed]).unwrap();
    println!(
        "estop-in-trace: braked to rest in {braked_s:.3} s; FRC_Abort at t = {:.3} s, FRC_Disconnect at t = {disconnect_s:.3} s",
        aborts[0]
    );

    // Released, RMI still held: ServoReady 0 until the operator's reset, whose robust start
    // waits out another slow abort.
    let (status, stopped_rad) = operator_resets_and_jogs_home(&run);
    assert_eq!(
        (status.servo_ready, status.rmi_motion_status),
        (0, 1),
        "{status:?}"
    );
    // Where it stopped: by the last waypoint the client counted done (the trace moves its
    // joints by hundredths of a degree per waypoint; 0.2 degree is a stop far off the path).
    let done = run.report["waypoints_done"].as_u64().unwrap() as usize;
    let reached: Vec<f64> = run.report["trajectory"][done - 1]["joints_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let stopped_deg = geoloop::robot::fanuc_deg_from_joints(&stopped_rad);
    let off_deg = (0..6)
        .map(|k| (stopped_deg[k] - reached[k]).abs())
        .fold(0.0, f64::max);
    println!("estop-in-trace: stopped {off_deg:.4} deg (largest joint) from waypoint {done}");
    assert!(off_deg < 0.2, "{stopped_deg:?} vs {reached:?}: {dump}");
    let second = geoloop(&run.robot_and_cameras);
    let second_stderr = String::from_utf8_lossy(&second.stderr).into_owned();
    assert!(
        second.status.success(),
        "second run: {second_stderr}\n{dump}"
    );
    wait_for_sessions(&mut run.served, 3);
    let log = run.served.log.clone();
    let dump = format!("{}\nlater:\n{}", dump, log.join("\n"));
    let aborts = check_aborts_waited(&log, reply_s, &dump);
    // The failed run's, the operator's robust start's, and the second run's end.
    assert_eq!(aborts.len(), 3, "{dump}");
    let reset = log
        .iter()
        .rposition(|l| l.ends_with(": Reset"))
        .unwrap_or_else(|| panic!("no FRC_Reset: {dump}"));
    assert!(
        time_of(&log[reset]).unwrap() >= aborts[1] + reply_s - 1e-3,
        "{dump}"
    );
    // Never RMIT-027: no command was sent while an abort's reply was due.
    let busy = format!("(ErrorID {})", error_id::COMMAND_BUSY);
    let server_stderr = run.served.stderr.lock().unwrap().clone();
    assert!(!server_stderr.contains(&busy), "{server_stderr}");
    assert!(
        log.last().is_some_and(|l| l.ends_with("; arm at rest")),
        "{dump}"
    );
    let judged: Value =
        serde_json::from_str(&std::fs::read_to_string(&run.served_report).unwrap()).unwrap();
    assert_eq!(judged["status"], "ok", "{judged:#}");
    println!(
        "estop-in-trace: second run ok, trace error {:.4} mm",
        judged["trace_error_mm"].as_f64().unwrap()
    );
}

/// A twin served with `faults`, one `geoloop run --job JOB --execute --report` against it
/// (which must succeed), and the twin's log, the client's report and the twin's report.
fn succeeding_run(faults: &[&str]) -> (Vec<String>, Value, Value) {
    let dir = tempfile::tempdir().unwrap();
    let served_report = dir.path().join("R.json");
    let mut served = Served::start(SCENE, &served_report, faults);
    let client_report = dir.path().join("CLIENT.json");
    let mut args: Vec<String> = ["run", "--job", JOB, "--robot"].map(String::from).to_vec();
    args.push(served.rmi.to_string());
    for url in &served.cameras {
        args.extend(["--camera".to_string(), url.clone()]);
    }
    args.extend(["--execute", "--report"].map(String::from));
    args.push(client_report.display().to_string());
    let client = geoloop(&args);
    let stderr = String::from_utf8_lossy(&client.stderr).into_owned();
    assert!(client.status.success(), "{faults:?}: {stderr}");
    wait_for_sessions(&mut served, 1);
    let read = |file: &std::path::Path| -> Value {
        serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap()
    };
    (
        served.log.clone(),
        read(&client_report),
        read(&served_report),
    )
}

/// The torch-on time in the twin's log: from the torch's DOUT written ON to OFF, s.
fn torch_on_s(log: &[String], torch: &str) -> (f64, f64) {
    let at = |state: &str| {
        log.iter()
            .find(|l| l.contains(&format!(": {torch} written {state}")))
            .and_then(|l| time_of(l))
            .unwrap_or_else(|| panic!("no {torch} {state}: {log:#?}"))
    };
    (at("ON"), at("OFF"))
}

/// The speed override turned to 50 % on the pendant at the 20th motion instruction with the
/// torch on: the run goes to the end, the rest of the trace takes twice its time, and the
/// path is the one traced without the fault.
///
/// The expectation comes from the client's own plan: the torch phase's waypoint durations
/// (the report's `trajectory`) sum to D; the change comes a = t_change - t_on into it, so the
/// torch is on for a + (D - a) * 100 / PCT. Tolerance: each of the n torch-phase instructions
/// completes on the controller's 4 ms tick (up to one tick late), and the last one (FINE)
/// settles within 0.1 s: n * 4 ms + 0.1 s (0.58 s on this path, against the override's
/// 11 s).
#[test]
fn a_speed_override_in_the_trace_stretches_its_time_not_its_path() {
    let percent = 50.0;
    let (base_log, base_client, base_judged) = succeeding_run(&[]);
    let (log, client, judged) = succeeding_run(&["--fault", "override-in-trace:20:50"]);
    let dump = format!("{}\n{judged:#}\n{base_judged:#}", log.join("\n"));
    let torch = format!("DOUT[{}]", Job::load(JOB).unwrap().process_dout);
    let waypoints = client["trajectory"].as_array().unwrap();
    let planned: Vec<f64> = waypoints
        .iter()
        .filter(|w| w["process"] == true)
        .map(|w| w["duration_s"].as_f64().unwrap())
        .collect();
    let planned_s: f64 = planned.iter().sum();
    // Both runs planned the same trace (the override is the controller's, not the plan's).
    let base_planned_s: f64 = base_client["trajectory"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| w["process"] == true)
        .map(|w| w["duration_s"].as_f64().unwrap())
        .sum();
    assert!(
        (base_planned_s - planned_s).abs() < 1e-6,
        "{base_planned_s} {planned_s}"
    );
    let tolerance_s = planned.len() as f64 * TICK_S + 0.1;
    // Without the fault: the torch is on for the plan's time.
    let (base_on_s, base_off_s) = torch_on_s(&base_log, &torch);
    let base_s = base_off_s - base_on_s;
    assert!(
        (base_s - planned_s).abs() <= tolerance_s,
        "without the override: {base_s} s, planned {planned_s} s"
    );
    // With it: the change, then every later motion at half speed.
    let fault = log
        .iter()
        .find(|l| l.contains(": fault override-in-trace:20:50: "))
        .unwrap_or_else(|| panic!("{dump}"));
    assert!(
        fault.contains("to 50 %") && fault.contains("(it was 100 %)"),
        "{fault}"
    );
    let (on_s, off_s) = torch_on_s(&log, &torch);
    let change_s = time_of(fault).unwrap() - on_s;
    let traced_s = off_s - on_s;
    let expected_s = change_s + (planned_s - change_s) * 100.0 / percent;
    let factor = (traced_s - change_s) / (planned_s - change_s);
    let base_factor = (traced_s - change_s) / (base_s - change_s);
    println!(
        "override-in-trace:20:50: {} torch-phase waypoints planned {planned_s:.3} s; torch on {base_s:.3} s without the fault, {traced_s:.3} s with it (change {change_s:.3} s in; expected {expected_s:.3} +- {tolerance_s:.3} s); factor after the change {factor:.4} on the plan, {base_factor:.4} on the run without the fault",
        planned.len()
    );
    assert!(
        (traced_s - expected_s).abs() <= tolerance_s,
        "torch on {traced_s} s, expected {expected_s} +- {tolerance_s} s: {dump}"
    );
    // The same path: the twin's judge of both runs within 0.05 mm.
    for key in ["trace_error_mm", "placement_error_mm"] {
        let (with, without) = (
            judged[key].as_f64().unwrap(),
            base_judged[key].as_f64().unwrap(),
        );
        println!("override-in-trace:20:50: {key} {with:.4} mm, {without:.4} mm without");
        assert!((with - without).abs() <= 0.05, "{key}: {dump}");
    }
    assert_eq!(judged["status"], "ok", "{dump}");
}

/// While one client holds the session, `geoloop run` finds a controller that accepts its
/// FRC_Connect and never answers: it fails within its reply timeout naming the address and
/// the other client, nothing moves, and the first session goes on.
#[test]
fn a_second_connect_never_answered_fails_the_run_naming_the_address_and_the_session_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let mut served = Served::start(
        SCENE,
        &dir.path().join("R.json"),
        &["--fault", "silent-second-connect"],
    );
    let mut holder = RmiClient::connect(served.rmi, ClientConfig::default()).unwrap();
    holder.start().unwrap();
    let joints_before = holder.read_joints().unwrap();
    let mut args: Vec<String> = ["run", "--job", JOB, "--robot"].map(String::from).to_vec();
    args.push(served.rmi.to_string());
    for url in &served.cameras {
        args.extend(["--camera".to_string(), url.clone()]);
    }
    args.push("--execute".to_string());
    let started = Instant::now();
    let client = geoloop(&args);
    let took_s = started.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&client.stderr).into_owned();
    let timeout = ClientConfig::default().reply_timeout;
    println!(
        "silent-second-connect: the run failed after {took_s:.1} s: {}",
        stderr.trim()
    );
    assert!(!client.status.success(), "{stderr}");
    let said = format!(
        "no reply to FRC_Connect from the controller at {} (it accepted the connection and did not answer: another client may hold its session",
        served.rmi
    );
    assert!(
        stderr.contains(&said) && stderr.contains(&format!("within {} ms", timeout.as_millis())),
        "{stderr}"
    );
    // It waited out its timeout, and not much more.
    assert!(
        took_s >= timeout.as_secs_f64() && took_s < timeout.as_secs_f64() + 10.0,
        "{took_s} s"
    );
    let fault = loop {
        let line = served.next_line();
        if line.contains(": fault silent-second-connect: ") {
            break line;
        }
    };
    assert!(
        fault.contains("while a session is open: accepted and never answered"),
        "{fault}"
    );
    // The first session is unaffected and nothing moved.
    let status = holder.status().unwrap();
    assert_eq!(status.servo_ready, 1, "{status:?}");
    assert_eq!(holder.read_joints().unwrap(), joints_before);
    holder.disconnect().unwrap();
    wait_for_sessions(&mut served, 1);
    let log = served.log.join("\n");
    assert!(!log.contains(": admitted "), "{log}");
    assert_eq!(log.matches("serve: session opened by ").count(), 1, "{log}");
    assert!(
        log.contains("serve: session: 0 instructions admitted; arm at rest"),
        "{log}"
    );
}

/// A camera knocked by 2 mm and 0.2 degree right after the view calibration's last frame
/// (`camera-bump:1` on a three-camera what-if scene, as `marker_sight.rs` knocks it in-process):
/// the run stops before the torch naming the camera, with its report and recording.
#[test]
fn a_camera_knocked_after_the_calibration_stops_the_served_run_before_the_torch_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    let made = geoloop(
        &[
            "new-scene",
            "--cylinder-plate",
            "200,200,3,250",
            "--path",
            "scenes/paths/star5.toml",
            "--cameras=-120:40,10:65,120:45",
            "--out",
        ]
        .map(String::from)
        .into_iter()
        .chain([scene.display().to_string()])
        .collect::<Vec<_>>(),
    );
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let job = dir.path().join("jobs/s.toml");
    let (scene, job) = (scene.display().to_string(), job.display().to_string());
    let run = run_against_on(&scene, &job, "camera-bump:1", &[], 1);
    let dump = run.dump();
    check_failure_path(&run, "correct");
    let stderr = run.stderr();
    assert!(
        stderr.contains("camera 1 moved after the view calibration")
            && stderr.contains("the torch never on"),
        "{dump}"
    );
    assert!(
        run.report["error"]
            .as_str()
            .is_some_and(|e| e.contains("camera 1 moved")),
        "{dump}"
    );
    assert!(run.torch_writes().iter().all(|w| !w.1), "{dump}");
    assert_eq!(run.report["waypoints_done"], 0, "{dump}");
    assert_eq!(
        run.report["view_rms_px"].as_array().map(Vec::len),
        Some(3),
        "{dump}"
    );
    // The knock came right after the calibration: the laser frames (four on, four off) and one
    // frame per camera at each of the job's 12 poses, three cameras; the correction visits'
    // frames came after.
    let read = Job::load(&job).unwrap();
    let poses = read.calibration.as_ref().unwrap().poses;
    let calibration_frames = read.cameras.len() * (2 * read.laser_frames + poses);
    assert_eq!(calibration_frames, 60);
    let fault = run.fault_line();
    assert!(
        run.log[fault].contains(&format!("fault camera-bump:1:{calibration_frames}: ")),
        "{dump}"
    );
    let frames = |lines: &[String]| lines.iter().filter(|l| l.contains(" served (")).count();
    assert_eq!(frames(&run.log[..fault]), calibration_frames, "{dump}");
    assert!(frames(&run.log[fault..]) > 0, "{dump}");
    println!(
        "camera-bump:1: after {calibration_frames} frames; client: {}",
        stderr.trim()
    );
}

/// A fault the scene cannot take, or a form `--fault` does not accept, is refused before the
/// twin serves, naming the value and what is accepted; `--help` lists every kind.
#[test]
fn faults_the_scene_cannot_take_are_refused_before_serving() {
    let serve = |fault: &str| {
        let args = [
            "serve",
            SCENE,
            "--port",
            "0",
            "--http-port",
            "0",
            "--exit-after-s",
            "1",
            "--fault",
            fault,
        ];
        let out = geoloop(&args.map(String::from));
        assert!(!out.status.success(), "--fault {fault} served");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let stderr = serve("camera-bump:2");
    assert!(
        stderr.contains(&format!(
            "--fault camera-bump:2: camera 2 does not exist in {SCENE}: it has cameras 0..2"
        )),
        "{stderr}"
    );
    let stderr = serve("override-in-trace:20:150");
    assert!(
        stderr.contains("the override \"150\" of \"override-in-trace:20:150\" is not a whole percent from 1 to 100")
            && stderr.contains("accepted: drop-in-trace[:N]"),
        "{stderr}"
    );
    let help = geoloop(&["serve".to_string(), "--help".to_string()]);
    let help = String::from_utf8_lossy(&help.stdout).into_owned();
    for kind in [
        "drop-in-trace",
        "alarm-in-trace",
        "estop-in-trace",
        "override-in-trace:N:PCT",
        "slow-abort:S",
        "silent-second-connect",
        "camera-down-after",
        "wrong-size-after",
        "camera-bump:C:N",
    ] {
        assert!(help.contains(kind), "{kind}: {help}");
    }
}
