//! `geoloop serve` as a whole twin cell in a process of its own: a planner in
//! this process drives it only as it would drive a real cell (`FanucCell`: RMI to the printed
//! address, `HttpCameraSource`s on the printed URLs) and gets the figures of the in-process
//! run of the same scene, both as the server's own report (from the arm's true motion and the
//! torch alone) and as this side sees them (its planned motion through the true arm).
//! Then: a garbage RMI line is refused without motion, HEAD takes no frame index, an unknown
//! camera is a 404 that names the cameras there are.

use std::io::Write;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use geoloop::cad::CadPath;
use geoloop::cell::http_camera::{HttpResponse, read_response};
use geoloop::cell::{CameraError, CameraSource, CellSession, FanucCell, HttpCameraSource};
use geoloop::maneuver::{ManeuverReport, ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::rmi::{ClientConfig, RmiClient};
use geoloop::scene::Scene;
use geoloop::sim::truth::evaluate::{
    Evaluation, evaluate_on_twin, executed_path_from_waypoints, true_arm,
};
use geoloop::sweep::run_trial;

const SCENE: &str = "scenes/sphere_square30.toml";

use crate::serve_support;
use serve_support::Served;

/// One raw HTTP request.
fn http(addr: &str, method: &str, path: &str) -> HttpResponse {
    let mut stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(60)))
        .unwrap();
    write!(
        stream,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    read_response(&stream, method == "HEAD").unwrap()
}

/// The planner's side: its motion through the true arm (what the cell would do if it reached
/// every waypoint), evaluated against the truth.
fn client_view(scene: &Scene, settings: &ManeuverSettings, report: &ManeuverReport) -> Evaluation {
    let executed =
        executed_path_from_waypoints(&true_arm(scene, 1.0), &settings.tool, &report.motion);
    evaluate_on_twin(scene, settings, report, &executed).unwrap()
}

fn report_number(report: &serde_json::Value, key: &str) -> f64 {
    report[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {report}"))
}

#[test]
fn a_planner_in_another_process_gets_the_in_process_figures() {
    let started = Instant::now();
    let scene = Scene::load(SCENE).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let report_file = dir.path().join("R.json");
    let mut served = Served::start(SCENE, &report_file, &[]);
    println!(
        "serve up after {:.1} s: RMI {}, cameras {:?}",
        started.elapsed().as_secs_f64(),
        served.rmi,
        served.cameras
    );
    assert_eq!(served.cameras.len(), scene.cameras.len());

    // The in-process run of the same scene, meanwhile.
    let in_process = {
        let scene = scene.clone();
        std::thread::spawn(move || {
            let cad = CadPath::load(&scene.job.path_file).unwrap();
            let trial = run_trial(&scene, cad, Strategy::Paper, &mut NoObserver, None).unwrap();
            let view = client_view(&scene, &trial.settings, &trial.report);
            println!(
                "in-process run and evaluation: {:.1} s",
                started.elapsed().as_secs_f64()
            );
            (trial, view)
        })
    };

    // The planner, told only the job and the cell's addresses.
    let job = &scene.job;
    let cameras: Vec<Box<dyn CameraSource>> = served
        .cameras
        .iter()
        .zip(&job.cameras)
        .map(|(url, lens)| {
            let size_px = Some((lens.width_px, lens.height_px));
            Box::new(HttpCameraSource::open(url, size_px, Duration::from_secs(60)).unwrap())
                as Box<dyn CameraSource>
        })
        .collect();
    let mut cell = FanucCell::new(served.rmi, cameras, job.laser_dout, ClientConfig::default());
    cell.set_process_dout(Some(job.laser_dout + 1));
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let two_process = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    session.deactivate().unwrap().disconnect().unwrap();
    let report_line = served.wait_for("serve: report ");
    let two_process_s = started.elapsed().as_secs_f64();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_file).unwrap()).unwrap();
    let view = client_view(&scene, &settings, &two_process);
    let (trial, in_process_view) = in_process.join().unwrap();
    let truth = &trial.evaluation;
    println!("{report_line}\nreport {report:#}");
    println!(
        "in-process: gap {:.6} mm, trace {:?} mm, sides {:?} mm, turns {:?} deg, {} spots, fit rms {:.5} mm; client view: gap {:.6} mm, trace {:?} mm",
        truth.closure_gap_mm,
        truth.trace_error_mm,
        truth.side_errors_mm,
        truth.turn_errors_deg,
        trial.report.spots_used(),
        trial.report.fit.rms_mm,
        in_process_view.closure_gap_mm,
        in_process_view.trace_error_mm
    );
    println!(
        "two-process: {} spots, fit rms {:.5} mm; client view: gap {:.6} mm, trace {:?} mm; maneuver done {two_process_s:.1} s after the start",
        two_process.spots_used(),
        two_process.fit.rms_mm,
        view.closure_gap_mm,
        view.trace_error_mm
    );
    assert_eq!(report["status"], "ok", "{report}");
    let close = |a: f64, b: f64, what: &str| {
        assert!((a - b).abs() < 0.05, "{what}: {a} vs {b} in-process");
    };
    close(
        report_number(&report, "closure_gap_mm"),
        truth.closure_gap_mm,
        "report gap",
    );
    close(
        report_number(&report, "trace_error_mm"),
        truth.trace_error_mm.unwrap(),
        "report trace",
    );
    close(
        view.closure_gap_mm,
        in_process_view.closure_gap_mm,
        "client gap",
    );
    close(
        view.trace_error_mm.unwrap(),
        in_process_view.trace_error_mm.unwrap(),
        "client trace",
    );
    assert_eq!(two_process.spots_used(), trial.report.spots_used());
    assert_eq!(
        report["side_errors_mm"].as_array().map(Vec::len),
        Some(truth.side_errors_mm.len())
    );

    // A garbage line: refused, logged, nothing moves; the session's report says why it could
    // not judge anything.
    let mut client = RmiClient::connect(served.rmi, ClientConfig::default()).unwrap();
    let before = client.read_joints().unwrap();
    let reply = client.send_raw_line("this is not JSON").unwrap();
    assert_ne!(reply.error_id, 0, "{reply:?}");
    assert_eq!(client.read_joints().unwrap(), before);
    client.disconnect().unwrap();
    let line = served.wait_for("serve: report ");
    assert!(line.contains("failed: no torch-on samples"), "{line}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_file).unwrap()).unwrap();
    assert_eq!(report["status"], "failed");
    assert!(
        report["detail"]
            .as_str()
            .unwrap()
            .starts_with("no torch-on samples"),
        "{report}"
    );
    assert!(
        served.stderr_shows("serve: refused", Duration::from_secs(10)),
        "{}",
        served.stderr.lock().unwrap_or_else(|p| p.into_inner())
    );

    // HEAD takes no frame index; GET takes the next one.
    let addr = served.http_addr();
    let index = |response: &HttpResponse| -> u64 {
        response.header("x-frame-index").unwrap().parse().unwrap()
    };
    let first = http(&addr, "GET", "/camera/1.png");
    assert_eq!(first.status, 200);
    assert_eq!(first.header("content-type"), Some("image/png"));
    let frame = image::load_from_memory(&first.body).unwrap();
    let lens = &job.cameras[1];
    assert_eq!(
        (frame.width(), frame.height()),
        (lens.width_px, lens.height_px)
    );
    for _ in 0..3 {
        let head = http(&addr, "HEAD", "/camera/1.png");
        assert_eq!((head.status, head.body.len()), (200, 0));
        assert_eq!(head.header("x-frame-index"), None);
    }
    let second = http(&addr, "GET", "/camera/1.png");
    assert_eq!(index(&second), index(&first) + 1);
    println!("camera 1 had taken {} frames", index(&first));

    // An unknown camera, another method.
    let missing = http(&addr, "GET", "/camera/2.png");
    assert_eq!(missing.status, 404);
    let said = "no camera at /camera/2.png: this twin serves /camera/0.png, /camera/1.png";
    assert_eq!(String::from_utf8_lossy(&missing.body).trim(), said);
    let error = HttpCameraSource::open(
        &format!("http://{addr}/camera/2.png"),
        None,
        Duration::from_secs(10),
    )
    .unwrap_err();
    assert!(matches!(error, CameraError::HttpStatus { status: 404, .. }));
    assert!(error.to_string().contains(said), "{error}");
    assert_eq!(http(&addr, "POST", "/camera/0.png").status, 405);
    println!("test wall time {:.1} s", started.elapsed().as_secs_f64());
}
