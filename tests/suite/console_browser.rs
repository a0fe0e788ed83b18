//! The operator's console, driven in a real browser (Debian's headless Chromium over
//! the DevTools protocol, `console_support/cdp.rs`). On the twin of sphere_square30 whose job
//! has lost its clicks and regions, the page clicks the start and the direction at the scene's
//! pixels, draws both regions, runs Calibrate to Execute, and must read the closure gap and the
//! trace error of `geoloop run` on the scene as shipped; Save job writes a job and a scene that
//! `geoloop run` gives the same figures on. Bad requests are refused with their message and
//! nothing moves (the twin's log of admitted motions); a second browser only watches.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::Value;

#[path = "console_support/cdp.rs"]
mod cdp;

use cdp::{Browser, Page, element_center};

const SCENE: &str = "scenes/sphere_square30.toml";
/// The scene's clicks and regions (scenes/jobs/sphere_square30.toml), in camera pixels.
const START_PX: [f64; 2] = [296.61, 249.02];
const DIRECTION_PX: [f64; 2] = [319.13, 254.57];
const REGION_0: [[f64; 2]; 4] = [
    [243.0, 191.0],
    [395.0, 191.0],
    [395.0, 311.0],
    [243.0, 311.0],
];
const REGION_1: [[f64; 2]; 4] = [
    [245.0, 191.0],
    [397.0, 191.0],
    [397.0, 311.0],
    [245.0, 311.0],
];

fn repo(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(file)
}

/// The scene, its path and its job without regions and with the start elsewhere, in `dir`.
fn workspace(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir.join("jobs")).unwrap();
    std::fs::create_dir_all(dir.join("paths")).unwrap();
    std::fs::copy(repo(SCENE), dir.join("sphere_square30.toml")).unwrap();
    for path in ["square30.toml", "hexagon25.toml"] {
        std::fs::copy(
            repo(&format!("scenes/paths/{path}")),
            dir.join("paths").join(path),
        )
        .unwrap();
    }
    let job = std::fs::read_to_string(repo("scenes/jobs/sphere_square30.toml")).unwrap();
    let mut table: toml::Table = toml::from_str(&job).unwrap();
    table.remove("region");
    table.insert(
        "start".into(),
        toml::from_str::<toml::Value>("pixel = [320.0, 240.0]\ndirection_pixel = [340.0, 240.0]")
            .unwrap(),
    );
    std::fs::write(
        dir.join("jobs/sphere_square30.toml"),
        toml::to_string(&table).unwrap(),
    )
    .unwrap();
    dir.join("sphere_square30.toml")
}

fn run_json(runtime: &Path, scene: &Path) -> Value {
    let output = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .env("XDG_RUNTIME_DIR", runtime)
        .args(["run", scene.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "geoloop run {}: {}",
        scene.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// `geoloop console` killed when dropped.
struct Console {
    child: Child,
    url: String,
}

impl Drop for Console {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_console(runtime: &Path, scene: &Path) -> Console {
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .env("XDG_RUNTIME_DIR", runtime)
        .args(["console", scene.to_str().unwrap(), "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut line = String::new();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    stdout.read_line(&mut line).unwrap();
    // Whatever else it prints is read and dropped.
    std::thread::spawn(move || std::io::copy(&mut stdout, &mut std::io::sink()));
    let url = line
        .trim()
        .strip_prefix("geoloop console: ")
        .unwrap_or_else(|| panic!("the console printed {line:?}"))
        .to_owned();
    Console { child, url }
}

/// The page's state, fetched by the page.
fn state(page: &Page) -> Value {
    page.evaluate("fetch('/api/state').then(r => r.json())")
        .unwrap()
}

/// Click image pixel `px` of camera `camera`'s canvas (shown at its natural size).
fn click_pixel(page: &Page, camera: usize, px: [f64; 2]) {
    let rect = page
        .evaluate(&format!(
            "(() => {{ const r = document.getElementById('camera-{camera}').getBoundingClientRect(); return [r.left, r.top, r.width]; }})()"
        ))
        .unwrap();
    let left = rect[0].as_f64().unwrap();
    let top = rect[1].as_f64().unwrap();
    assert_eq!(rect[2].as_f64().unwrap(), 640.0, "the canvas is shown 1:1");
    page.click_at(left + px[0], top + px[1]).unwrap();
}

/// Drag a region corner of camera `camera` from image pixel `from` to `to` (mouse down, move,
/// up: pointer events, as a hand would).
fn drag_pixel(page: &Page, camera: usize, from: [f64; 2], to: [f64; 2]) {
    let rect = page
        .evaluate(&format!(
            "(() => {{ const r = document.getElementById('camera-{camera}').getBoundingClientRect(); return [r.left, r.top]; }})()"
        ))
        .unwrap();
    let (left, top) = (rect[0].as_f64().unwrap(), rect[1].as_f64().unwrap());
    for (kind, px, buttons) in [
        ("mousePressed", from, 1),
        (
            "mouseMoved",
            [(from[0] + to[0]) / 2.0, (from[1] + to[1]) / 2.0],
            1,
        ),
        ("mouseMoved", to, 1),
        ("mouseReleased", to, 0),
    ] {
        page.call(
            "Input.dispatchMouseEvent",
            serde_json::json!({
                "type": kind, "x": left + px[0], "y": top + px[1],
                "button": "left", "buttons": buttons, "clickCount": 1,
            }),
        )
        .unwrap();
    }
}

fn click(page: &Page, selector: &str) {
    let (x, y) = element_center(page, selector).unwrap();
    page.click_at(x, y).unwrap();
}

/// The message the page shows once it contains `expected`.
fn message_containing(page: &Page, expected: &str) -> String {
    page.wait_for(
        &format!(
            "(() => {{ const t = document.getElementById('message').textContent; return t.includes({expected:?}) ? t : null; }})()"
        ),
        Duration::from_secs(10),
    )
    .unwrap_or_else(|e| {
        panic!(
            "the page did not show {expected:?}: {e}; it shows {:?}",
            page.evaluate("document.getElementById('message').textContent")
        )
    })
    .as_str()
    .unwrap()
    .to_owned()
}

/// The twin's count of admitted motion instructions, read from the cell after new frames.
fn motions_admitted(page: &Page) -> u64 {
    let before = state(page)["frames_version"].as_u64().unwrap();
    click(page, "#refresh");
    page.wait_for(
        &format!("fetch('/api/state').then(r => r.json()).then(s => s.frames_version > {before} && !s.busy)"),
        Duration::from_secs(60),
    )
    .unwrap();
    state(page)["cell"]["log"]["motions_admitted"]
        .as_u64()
        .unwrap()
}

fn run_stage(page: &Page, stage: &str) {
    click(page, &format!("button[data-stage={stage}]"));
    let outcome = page
        .wait_for(
            &format!(
                "(() => {{ const s = document.getElementById('stage-status'); return s.dataset.stage === '{stage}' && !document.querySelector('button.stage').disabled ? s.textContent : null; }})()"
            ),
            Duration::from_secs(600),
        )
        .unwrap();
    let text = outcome.as_str().unwrap();
    assert!(text.ends_with(": done"), "{stage}: {text}");
}

fn metric(page: &Page, key: &str) -> f64 {
    let value = page
        .wait_for(
            &format!("(() => {{ const r = document.getElementById('metric-{key}'); return r ? r.dataset.value : null; }})()"),
            Duration::from_secs(30),
        )
        .unwrap();
    serde_json::from_str::<Value>(value.as_str().unwrap())
        .unwrap()
        .as_f64()
        .unwrap()
}

#[test]
fn the_console_clicks_draws_runs_and_reads_the_figures_of_geoloop_run() {
    let browser_binary = cdp::find_browser().expect(
        "no Chromium: install Debian's chromium-headless-shell (or chromium), or set GEOLOOP_CHROMIUM",
    );
    eprintln!("browser: {}", browser_binary.display());
    let dir = tempfile::tempdir().unwrap();
    let runtime = dir.path().join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    let scene = workspace(&dir.path().join("cell"));
    // The reference: `geoloop run` on the scene as shipped, beside the browser.
    let reference = {
        let runtime = runtime.clone();
        std::thread::spawn(move || run_json(&runtime, &repo(SCENE)))
    };
    let console = start_console(&runtime, &scene);
    let browser = Browser::launch(&dir.path().join("browser")).unwrap();
    let page = browser.new_page(&console.url).unwrap();
    page.wait_for(
        "document.body.dataset.ready === 'true' && document.getElementById('camera-1') !== null && document.getElementById('commander').className === 'you'",
        Duration::from_secs(60),
    )
    .unwrap();

    // A second browser watches and is told so when it tries to command.
    let watcher = browser.new_page(&console.url).unwrap();
    watcher
        .wait_for(
            "document.body.dataset.ready === 'true' && document.getElementById('commander').className === 'another'",
            Duration::from_secs(30),
        )
        .unwrap();
    click(&watcher, "button[data-stage=calibrate]");
    let told = message_containing(&watcher, "another browser commands this cell");
    assert!(told.contains("watches"), "{told}");
    assert_eq!(
        state(&page)["busy"],
        Value::Null,
        "the watcher started nothing"
    );

    // The clicks on camera 0 and the two regions.
    click(&page, "input[name=mode][value=start]");
    click_pixel(&page, 0, START_PX);
    message_containing(&page, "start set");
    click(&page, "input[name=mode][value=direction]");
    click_pixel(&page, 0, DIRECTION_PX);
    message_containing(&page, "direction set");
    let clicked = state(&page);
    for (got, want) in [
        (&clicked["start_px"], START_PX),
        (&clicked["direction_px"], DIRECTION_PX),
    ] {
        for axis in 0..2 {
            let got = got[axis].as_f64().unwrap();
            assert!((got - want[axis]).abs() < 0.005, "{clicked}");
        }
    }
    click(&page, "input[name=mode][value=region]");
    let moved_before = motions_admitted(&page);
    // Two points are not a region.
    click_pixel(&page, 1, REGION_1[0]);
    click_pixel(&page, 1, REGION_1[1]);
    click(&page, "#finish-region-1");
    let refused = message_containing(&page, "needs at least 3 points");
    assert!(refused.contains("got 2"), "{refused}");
    // The draft keeps its two points: two more corners make it a region.
    for (camera, corners) in [(0, &REGION_0[..]), (1, &REGION_1[2..])] {
        for &corner in corners {
            click_pixel(&page, camera, corner);
        }
        click(&page, &format!("#finish-region-{camera}"));
        message_containing(&page, &format!("region of camera {camera} set (4 points)"));
    }
    // Move a corner away and back (drag), delete camera 1's region and draw it again.
    drag_pixel(&page, 0, REGION_0[2], [400.0, 318.0]);
    message_containing(&page, "region of camera 0 moved");
    let moved = state(&page)["cameras"][0]["region"][2].clone();
    assert!(
        (moved[0].as_f64().unwrap() - 400.0).abs() < 0.01
            && (moved[1].as_f64().unwrap() - 318.0).abs() < 0.01,
        "{moved}"
    );
    drag_pixel(&page, 0, [400.0, 318.0], REGION_0[2]);
    page.wait_for(
        "state.cameras[0].region[2][0] === 395 && state.cameras[0].region[2][1] === 311",
        Duration::from_secs(10),
    )
    .unwrap();
    click(&page, "#delete-region-1");
    message_containing(&page, "region of camera 1 deleted");
    assert_eq!(state(&page)["cameras"][1]["region"], Value::Null);
    // The page itself holds the new state once it says so (a click on an old corner would drag it).
    assert_eq!(
        page.evaluate("state.cameras[1].region").unwrap(),
        Value::Null
    );
    for corner in REGION_1 {
        click_pixel(&page, 1, corner);
    }
    click(&page, "#finish-region-1");
    message_containing(&page, "region of camera 1 set (4 points)");
    // A click outside the image and a path outside the job's folder, sent as the page sends.
    page.evaluate("api('/api/click', {what: 'start', camera: 0, x: 700.0, y: 100.0})")
        .unwrap();
    let outside = message_containing(&page, "outside camera 0's image");
    assert!(outside.contains("0 <= x < 640"), "{outside}");
    page.evaluate("api('/api/path', {file: '../../etc/passwd'})")
        .unwrap();
    message_containing(&page, "outside the job's folder");
    let after = state(&page);
    assert_eq!(
        after["start_px"], clicked["start_px"],
        "a refused click changed nothing"
    );
    assert_eq!(after["path"], "paths/square30.toml");
    assert_eq!(
        motions_admitted(&page),
        moved_before,
        "nothing moved on the refused requests"
    );
    let regions = state(&page);
    for (camera, region) in [(0, REGION_0), (1, REGION_1)] {
        let got: Vec<[f64; 2]> =
            serde_json::from_value(regions["cameras"][camera]["region"].clone()).unwrap();
        for (g, w) in got.iter().zip(region) {
            assert!(
                (g[0] - w[0]).abs() < 0.005 && (g[1] - w[1]).abs() < 0.005,
                "{got:?}"
            );
        }
    }

    for stage in ["calibrate", "characterize", "plan", "dry_run", "execute"] {
        run_stage(&page, stage);
    }
    let closure_gap_mm = metric(&page, "closure_gap_mm");
    let trace_error_mm = metric(&page, "trace_error_mm");
    let start_error_mm = metric(&page, "start_error_mm");
    let shot = Path::new(env!("CARGO_TARGET_TMPDIR")).join("console_after_run.png");
    page.screenshot_png(&shot).unwrap();
    eprintln!("screenshot: {}", shot.display());
    let reference = reference.join().unwrap();
    eprintln!(
        "console: closure gap {closure_gap_mm} mm, trace error {trace_error_mm} mm; geoloop run: {} / {}",
        reference["closure_gap_mm"], reference["trace_error_mm"]
    );
    for (got, key) in [
        (closure_gap_mm, "closure_gap_mm"),
        (trace_error_mm, "trace_error_mm"),
        (start_error_mm, "start_error_mm"),
    ] {
        let want = reference[key].as_f64().unwrap();
        assert!(
            (got - want).abs() < 0.01,
            "{key}: page {got}, geoloop run {want}"
        );
    }

    // Save job, then `geoloop run` on the scene written beside it.
    page.evaluate("document.getElementById('job-file').value = 'jobs/console.toml'")
        .unwrap();
    click(&page, "#save-job");
    message_containing(&page, "written: jobs/console.toml, console.scene.toml");
    let saved = run_json(&runtime, &scene.with_file_name("console.scene.toml"));
    for (got, key) in [
        (closure_gap_mm, "closure_gap_mm"),
        (trace_error_mm, "trace_error_mm"),
    ] {
        let want = saved[key].as_f64().unwrap();
        assert!(
            (got - want).abs() < 0.01,
            "saved job, {key}: page {got}, geoloop run {want}"
        );
    }
}

/// The console on a real cell: the twin in another process (`geoloop serve`) reached as a
/// Fanuc controller and HTTP cameras, exactly as a workshop's cell. Its frames are shown, and
/// Execute asks for the confirmation that shows the speed override; without it the server
/// refuses and nothing runs.
#[test]
fn on_a_real_cell_the_console_shows_the_frames_and_asks_before_executing() {
    let dir = tempfile::tempdir().unwrap();
    let served = super::serve_support::Served::start(SCENE, &dir.path().join("served.json"), &[]);
    let rmi = served.rmi.to_string();
    let mut args = vec![
        "console".to_string(),
        "--job".into(),
        "scenes/jobs/sphere_square30.toml".into(),
        "--folder".into(),
        "scenes".into(),
        "--robot".into(),
        rmi,
        "--speed-override".into(),
        "20".into(),
        "--port".into(),
        "0".into(),
    ];
    for camera in &served.cameras {
        args.push("--camera".into());
        args.push(camera.clone());
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("XDG_RUNTIME_DIR", dir.path())
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    std::thread::spawn(move || std::io::copy(&mut stdout, &mut std::io::sink()));
    let console = Console {
        child,
        url: line
            .trim()
            .strip_prefix("geoloop console: ")
            .unwrap_or_else(|| panic!("the console printed {line:?}"))
            .to_owned(),
    };
    let browser = Browser::launch(&dir.path().join("browser")).unwrap();
    let page = browser.new_page(&console.url).unwrap();
    page.wait_for(
        "document.body.dataset.ready === 'true' && document.getElementById('commander').className === 'you'",
        Duration::from_secs(60),
    )
    .unwrap();
    let first = state(&page);
    assert_eq!(first["cell"]["kind"], "real", "{first}");
    assert_eq!(first["cell"]["speed_override"], "20 %");
    // Both frames came from the cell's HTTP cameras and are drawn.
    let sizes = page
        .wait_for(
            "Promise.all([0, 1].map(i => new Promise(ok => { const im = new Image(); im.onload = () => ok([im.naturalWidth, im.naturalHeight]); im.onerror = () => ok(null); im.src = '/api/frame/' + i + '.png'; }))).then(s => s.every(x => x) ? s : null)",
            Duration::from_secs(30),
        )
        .unwrap();
    assert_eq!(sizes, serde_json::json!([[640, 480], [640, 480]]));
    click(&page, "button[data-stage=execute]");
    let asked = page
        .wait_for(
            "!document.getElementById('confirm').hidden && document.getElementById('confirm').textContent",
            Duration::from_secs(10),
        )
        .unwrap();
    assert!(asked.as_str().unwrap().contains("20 %"), "{asked}");
    click(&page, "#confirm-no");
    message_containing(&page, "execute cancelled: nothing moved");
    page.evaluate("api('/api/stage', {stage: 'execute'})")
        .unwrap();
    let refused = message_containing(&page, "needs the operator's confirmation");
    assert!(refused.contains("speed override 20 %"), "{refused}");
    let after = state(&page);
    assert_eq!(after["busy"], Value::Null, "{after}");
    assert_eq!(after["done"], Value::Null, "nothing ran: {after}");
}
