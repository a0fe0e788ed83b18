//! `genicam:` cameras against Aravis's own simulator, `arv-fake-gv-camera-0.8 -i 127.0.0.1`
//! (Debian `aravis-tools`), which each test starts and kills itself; what the device holds is
//! read back with Aravis's own tool, `arv-tool-0.8` (Debian `aravis-tools-cli`). Both are
//! required: `.ci/run` installs them, and a machine without them fails here with the install
//! line.
//!
//! The fake camera's frames are a diagonal ramp, Aravis 0.8.26's `arv_fake_camera_diagonal_ramp`
//! (src/arvfakecamera.c): pixel (x, y) of frame f is `(x + y + f) mod 255` times
//! `1 + GainRaw + log10(ExposureTimeAbs / 10000 us)`, truncated to 0..255, in Mono8; RGB8 and
//! the Bayer formats carry the colour of that value in a jet colour map (MATLAB's `jet`, to
//! within 3 levels). The tests check geoloop's frames against that formula, not against
//! geoloop's own decoder. (Its BayerRG8 and BayerBG8 mosaics are laid out the other way round
//! from their names; BayerGR8 is right, and is the one checked.)

use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use geoloop::cell::camera_uri::open_camera;
use geoloop::cell::genicam_uri::{Acquisition, parse_genicam_uri};
use geoloop::cell::{
    CameraError, CameraSource, CellError, CellSession, FanucCell, GenicamSource,
    list_genicam_cameras,
};
use geoloop::maneuver::characterize::capture_spots;
use geoloop::maneuver::{ManeuverSettings, NoObserver};
use geoloop::plan::Strategy;
use geoloop::rmi::ClientConfig;
use geoloop::robot::JointLimits;
use geoloop::scene::Scene;
use geoloop::sim::controller::{KinematicArm, RmiServer, ServerConfig};
use image::GrayImage;

const FAKE_CAMERA: &str = "arv-fake-gv-camera-0.8";
const ARV_TOOL: &str = "arv-tool-0.8";
const INSTALL: &str = "apt-get install aravis-tools aravis-tools-cli (.ci/run installs them)";
/// The id Aravis gives the fake camera (vendor, model, serial GV01).
const FAKE_ID: &str = "Aravis-Fake-GV01";
const FAKE_URI: &str = "genicam:Aravis-Fake-GV01";
/// The fake camera's sensor.
const FAKE_SIZE_PX: (u32, u32) = (512, 512);

/// One fake camera at a time can serve 127.0.0.1 (GVCP port 3956): the tests take turns.
static FAKE_CAMERA_TURN: Mutex<()> = Mutex::new(());

/// A running `arv-fake-gv-camera-0.8 -i 127.0.0.1`, killed when dropped.
struct FakeCamera {
    child: Option<Child>,
    _turn: MutexGuard<'static, ()>,
}

impl FakeCamera {
    /// Started, and answering `arv-tool-0.8` (within 10 s).
    fn start() -> Self {
        Self::start_with(&[])
    }

    /// Started with more of its options.
    fn start_with(options: &[&str]) -> Self {
        let turn = FAKE_CAMERA_TURN.lock().unwrap_or_else(|e| e.into_inner());
        let child = Command::new(FAKE_CAMERA)
            .args(["-i", "127.0.0.1"])
            .args(options)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {FAKE_CAMERA} ({e}): {INSTALL}"));
        let mut camera = FakeCamera {
            child: Some(child),
            _turn: turn,
        };
        let started = Instant::now();
        while started.elapsed() < Duration::from_secs(10) {
            if let Some(child) = camera.child.as_mut()
                && let Ok(Some(status)) = child.try_wait()
            {
                panic!(
                    "{FAKE_CAMERA} -i 127.0.0.1 exited ({status}): is another fake camera \
                     serving 127.0.0.1 (UDP port 3956)?"
                );
            }
            if arv_control("Width").is_some() {
                return camera;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("{FAKE_CAMERA} -i 127.0.0.1 did not answer {ARV_TOOL} within 10 s");
    }

    /// Killed now (SIGKILL: as a camera unplugged, it says nothing more).
    fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

impl Drop for FakeCamera {
    fn drop(&mut self) {
        self.kill();
    }
}

/// `arv-tool-0.8 -a 127.0.0.1 ARGS`, its stdout (panics with the install line without it).
fn arv_tool(args: &[&str]) -> String {
    let output = Command::new(ARV_TOOL)
        .args(["-a", "127.0.0.1"])
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {ARV_TOOL} ({e}): {INSTALL}"));
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// Features' values as `arv-tool-0.8 control FEATURE...` prints them ("Width = 512 min:1
/// ..."), `None` where the camera does not answer. While geoloop holds the camera, arv-tool
/// reads without the control it asks for, after 5 s of timeouts: ask for several at once.
fn arv_controls(features: &[&str]) -> Vec<Option<String>> {
    let text = arv_tool(&[&["control"], features].concat());
    features
        .iter()
        .map(|feature| {
            text.lines().find_map(|line| {
                let rest = line.trim().strip_prefix(feature)?.trim_start();
                Some(
                    rest.strip_prefix('=')?
                        .split_whitespace()
                        .next()?
                        .to_owned(),
                )
            })
        })
        .collect()
}

/// One feature's value ([`arv_controls`]).
fn arv_control(feature: &str) -> Option<String> {
    arv_controls(&[feature]).pop().flatten()
}

/// A number as `arv-tool-0.8 control FEATURE` prints it ("5e+06").
fn arv_number(feature: &str) -> f64 {
    let text = arv_control(feature).unwrap_or_else(|| panic!("{feature}: no answer"));
    text.parse()
        .unwrap_or_else(|_| panic!("{feature} = {text}: not a number"))
}

/// A feature written with `arv-tool-0.8 control FEATURE=VALUE` (while no other controller
/// holds the camera), read back.
fn arv_set(feature: &str, value: &str) {
    arv_tool(&["control", &format!("{feature}={value}")]);
    assert_eq!(arv_control(feature).as_deref(), Some(value), "{feature}");
}

/// The fake camera's Mono8 pixel for `x + y + frame id` at the pattern's `scale`.
fn ramp_gray(sum: u32, scale: f64) -> u8 {
    (f64::from(sum % 255) * scale).clamp(0.0, 255.0) as u8
}

/// The pattern's scale at an exposure (µs) and GainRaw.
fn ramp_scale(exposure_us: f64, gain_raw: f64) -> f64 {
    1.0 + gain_raw + (exposure_us / 10000.0).log10()
}

/// The frame id (mod 255) at which `frame` is exactly the fake camera's Mono8 ramp at `scale`.
fn ramp_offset(frame: &GrayImage, scale: f64) -> Option<u32> {
    (0..255).find(|&offset| {
        frame
            .enumerate_pixels()
            .all(|(x, y, p)| p[0] == ramp_gray(x + y + offset, scale))
    })
}

/// MATLAB's jet colour map at index 0..=255 of 256, 0..255 per channel.
fn jet(index: u32) -> [f64; 3] {
    let t = (f64::from(index) + 0.5) / 256.0;
    let channel = |centre: f64| (1.5 - (4.0 * t - centre).abs()).clamp(0.0, 1.0) * 255.0;
    [channel(3.0), channel(2.0), channel(1.0)]
}

/// The BT.601 luma of the jet colour of the ramp value at (x, y).
fn jet_luma(sum: u32) -> f64 {
    let [r, g, b] = jet(sum % 255);
    0.299 * r + 0.587 * g + 0.114 * b
}

/// The largest gap between `frame` and the jet ramp's luma at the best frame id, over the
/// pixels `keep` accepts (x, y, ramp value).
fn jet_ramp_error(frame: &GrayImage, keep: impl Fn(u32, u32, u32) -> bool) -> f64 {
    (0..255)
        .map(|offset| {
            frame
                .enumerate_pixels()
                .filter(|(x, y, _)| keep(*x, *y, (x + y + offset) % 255))
                .map(|(x, y, p)| (f64::from(p[0]) - jet_luma(x + y + offset)).abs())
                .fold(0.0, f64::max)
        })
        .fold(f64::INFINITY, f64::min)
}

fn open_fake(query: &str) -> GenicamSource {
    let uri = parse_genicam_uri(&format!("{FAKE_ID}{query}")).unwrap();
    GenicamSource::open(&uri).unwrap()
}

fn geoloop(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn geoloop_cameras_lists_the_fake_camera_as_arv_tool_does() {
    let _camera = FakeCamera::start();
    // arv-tool with no command lists "ID (ADDRESS)".
    let listed = Command::new(ARV_TOOL).output().unwrap();
    let listed = String::from_utf8_lossy(&listed.stdout);
    assert!(
        listed
            .lines()
            .any(|l| l.trim() == format!("{FAKE_ID} (127.0.0.1)")),
        "{listed}"
    );
    let output = geoloop(&["cameras"]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    assert!(
        stdout.contains(&format!(
            "  {FAKE_URI}  vendor Aravis, model Fake, serial GV01, GigEVision at 127.0.0.1"
        )),
        "{stdout}"
    );
    assert!(stdout.contains("V4L2 cameras: "), "{stdout}");
    let fake = list_genicam_cameras()
        .into_iter()
        .find(|c| c.id == FAKE_ID)
        .unwrap();
    assert_eq!(
        (fake.vendor.as_str(), fake.model.as_str()),
        (
            arv_control("DeviceVendorName").unwrap().as_str(),
            arv_control("DeviceModelName").unwrap().as_str()
        )
    );
}

#[test]
fn a_grabbed_frame_is_the_fake_camera_s_ramp_at_its_size() {
    let _camera = FakeCamera::start();
    let size_px = (
        arv_control("Width").unwrap().parse::<u32>().unwrap(),
        arv_control("Height").unwrap().parse::<u32>().unwrap(),
    );
    assert_eq!(size_px, FAKE_SIZE_PX);
    let exposure_us = arv_number("ExposureTimeAbs");
    let gain_raw = arv_number("GainRaw");
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("frame.png");
    let started = Instant::now();
    let output = geoloop(&[
        "cameras",
        "--grab",
        FAKE_URI,
        "--out",
        png.to_str().unwrap(),
    ]);
    eprintln!("geoloop cameras --grab: {:?}", started.elapsed());
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("one 512x512 frame written to"), "{stdout}");
    let frame = image::open(&png).unwrap().to_luma8();
    assert_eq!(frame.dimensions(), size_px);
    let scale = ramp_scale(exposure_us, gain_raw);
    assert!(
        ramp_offset(&frame, scale).is_some(),
        "not the ramp at {scale}"
    );
    // The job's size is checked before anything moves.
    let error = open_camera(FAKE_URI, 1, (640, 480))
        .err()
        .unwrap()
        .to_string();
    assert!(
        error.contains("gives (512, 512) pixel frames, the job's camera 1 is (640, 480)"),
        "{error}"
    );
}

#[test]
fn every_frame_is_triggered_and_the_region_and_formats_are_set() {
    let _camera = FakeCamera::start();
    let mut source = open_fake("?size=256x128&offset=8x4");
    assert_eq!(source.acquisition(), Acquisition::Trigger);
    assert_eq!(source.size_px(), (256, 128));
    let held = arv_controls(&["TriggerMode", "TriggerSource", "Width", "Height", "OffsetX"]);
    let expected = ["On", "Software", "256", "128", "8"];
    assert_eq!(held, expected.map(|v| Some(v.to_owned())));
    // One frame per trigger, each the next frame id.
    let offsets: Vec<u32> = (0..3)
        .map(|_| ramp_offset(&source.capture().unwrap(), 1.0).unwrap())
        .collect();
    assert!(
        offsets.windows(2).all(|w| (w[1] + 255 - w[0]) % 255 == 1),
        "{offsets:?}"
    );
    drop(source);
    // Closed: free-running again.
    assert_eq!(arv_control("TriggerMode").as_deref(), Some("Off"));

    let mut single = open_fake("?acquisition=single_frame");
    assert_eq!(single.acquisition(), Acquisition::SingleFrame);
    assert!(ramp_offset(&single.capture().unwrap(), 1.0).is_some());
    assert!(ramp_offset(&single.capture().unwrap(), 1.0).is_some());
    drop(single);
    assert_eq!(
        arv_control("AcquisitionMode").as_deref(),
        Some("SingleFrame")
    );
}

#[test]
fn colour_frames_are_the_luma_of_the_fake_camera_s_jet_ramp() {
    let _camera = FakeCamera::start();
    let mut rgb = open_fake("?pixel_format=RGB8");
    let error = jet_ramp_error(&rgb.capture().unwrap(), |_, _, _| true);
    assert!(error <= 4.0, "RGB8: {error} gray from the jet ramp's luma");
    drop(rgb);
    assert_eq!(arv_control("PixelFormat").as_deref(), Some("RGB8"));
    let mut bayer = open_fake("?pixel_format=BayerGR8");
    let frame = bayer.capture().unwrap();
    drop(bayer);
    assert_eq!(arv_control("PixelFormat").as_deref(), Some("BayerGR8"));
    // Bilinear demosaicking is exact on the ramp's linear stretches: away from the frame's
    // edge and from the diagonals where the ramp wraps from 254 to 0.
    let error = jet_ramp_error(&frame, |x, y, value| {
        (1..511).contains(&x) && (1..511).contains(&y) && (2..=252).contains(&value)
    });
    assert!(
        error <= 6.0,
        "BayerGR8: {error} gray from the jet ramp's luma"
    );
    // Its Mono8 frame, for scale: the luma is not the ramp itself.
    let error = jet_ramp_error(&frame, |_, _, _| true);
    assert!(error > 20.0, "{error}");
}

#[test]
fn bad_settings_are_refused_by_name_with_what_is_accepted() {
    let _camera = FakeCamera::start();
    let refused = |query: &str| {
        open_camera(&format!("{FAKE_URI}{query}"), 0, FAKE_SIZE_PX)
            .err()
            .unwrap()
            .to_string()
    };
    let error = refused("?pixel_format=Mono12");
    assert!(
        error.contains("pixel_format=Mono12: geoloop converts Mono8, Mono16, BayerRG8"),
        "{error}"
    );
    // Converted by geoloop, not offered by the fake camera.
    let error = refused("?pixel_format=BGR8");
    assert!(
        error.contains(
            "camera genicam:Aravis-Fake-GV01: pixel_format: BGR8 is not one the camera offers \
             (BayerBG8, BayerGB8, BayerGR8, BayerRG8, Mono8, RGB8, Mono16); of those geoloop \
             converts: BayerBG8, BayerGB8, BayerGR8, BayerRG8, Mono8, RGB8, Mono16"
        ),
        "{error}"
    );
    let error = refused("?exposure_us=20000000");
    assert!(
        error.contains(
            "camera genicam:Aravis-Fake-GV01: exposure 20000000 µs is outside what its \
             ExposureTimeAbs accepts: 10 to 10000000 µs"
        ),
        "{error}"
    );
    let error = refused("?gain_db=3");
    assert!(
        error.contains("gain_db: the camera has no Gain feature in dB (it has GainRaw"),
        "{error}"
    );
    let error = refused("?size=4096x512");
    assert!(
        error.contains("size: width 4096 is outside the camera's limits, 1 to 2048"),
        "{error}"
    );
    let error = open_camera("genicam:Nobody-There-01", 0, FAKE_SIZE_PX)
        .err()
        .unwrap()
        .to_string();
    assert!(
        error.contains("no GenICam camera Nobody-There-01: ")
            && error.contains("cameras found: Aravis-Fake-GV01"),
        "{error}"
    );
    // The device kept its own after the refusals.
    assert_eq!(arv_number("ExposureTimeAbs"), 10000.0);
}

/// A `FanucCell` on the twin's RMI server (kinematic arm) whose one camera is `source`.
fn cell_with(server: &RmiServer, source: GenicamSource) -> FanucCell {
    FanucCell::new(
        server.startup_addr(),
        vec![Box::new(source)],
        5,
        ClientConfig::default(),
    )
}

fn kinematic_server() -> RmiServer {
    RmiServer::start(
        ServerConfig::ephemeral(f64::INFINITY),
        Box::new(KinematicArm::new(JointLimits::arcmate_100ib(), [0.0; 6])),
    )
    .unwrap()
}

#[test]
fn the_cell_s_exposure_reaches_the_device_and_is_restored() {
    let _camera = FakeCamera::start();
    let source = open_fake("?exposure_us=8000");
    assert_eq!(source.exposure_us(), Some(8000.0));
    let server = kinematic_server();
    let mut session = CellSession::connect(cell_with(&server, source)).unwrap();
    // The URI's exposure: the ramp at 1 + log10(0.8).
    let frame = session.capture(0).unwrap();
    assert!(ramp_offset(&frame, ramp_scale(8000.0, 0.0)).is_some());
    assert!(session.set_exposure_scale(0, 0.5).unwrap());
    assert_eq!(arv_number("ExposureTimeAbs"), 4000.0);
    // The device exposes at it: the ramp at 1 + log10(0.4).
    let frame = session.capture(0).unwrap();
    assert!(ramp_offset(&frame, ramp_scale(4000.0, 0.0)).is_some());
    // Longer too (up to the cell's 4 times): 10000 us, the ramp itself.
    assert!(session.set_exposure_scale(0, 1.25).unwrap());
    assert!(ramp_offset(&session.capture(0).unwrap(), 1.0).is_some());
    assert!(session.set_exposure_scale(0, 1.0).unwrap());
    assert_eq!(arv_number("ExposureTimeAbs"), 8000.0);
    drop(session);

    // Beyond the device's own limits: refused, the limits named, the exposure kept.
    let source = open_fake("?exposure_us=5000000");
    let mut session = CellSession::connect(cell_with(&server, source)).unwrap();
    let error = session.set_exposure_scale(0, 4.0).unwrap_err();
    assert!(
        matches!(error, CellError::InvalidRequest { .. }),
        "{error:?}"
    );
    assert_eq!(
        error.to_string(),
        "invalid request to set the exposure of camera 0: camera genicam:Aravis-Fake-GV01: \
         exposure 20000000 µs is outside what its ExposureTimeAbs accepts: 10 to 10000000 µs"
    );
    drop(session);
    assert_eq!(arv_number("ExposureTimeAbs"), 5e6);
}

/// The laser capture on a cell whose camera is GenICam: the fake camera at GainRaw 1 reads
/// within 20 gray of full scale over 54 % of its frame (its ramp doubled), so the maneuver
/// shortens the exposure four times (0.6 each, to 0.1296: 1296 us, the ramp at
/// 2 + log10(0.1296) = 1.11, 17 % still that bright, under the 25 % refused) and restores it.
#[test]
fn the_laser_capture_shortens_a_genicam_exposure_on_the_device_and_restores_it() {
    let _camera = FakeCamera::start();
    arv_set("GainRaw", "1");
    let source = open_fake("");
    let server = kinematic_server();
    let cell = cell_with(&server, source);
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    let mut settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    settings.regions = vec![None];
    // One frame on and one off: the fake camera's ramp moves from frame to frame, and the
    // mean of four is no ramp to read the exposure from.
    settings.laser_frames = 1;
    let spots = capture_spots(&mut session, &settings, &mut NoObserver).unwrap();
    let shortest = 0.6f64.powi(4);
    assert!((spots.exposure_scales[0] - shortest).abs() < 1e-12);
    // The frames were exposed at 1296 us on the device (the pattern says so), and the device
    // is back at its own 10000 us.
    let scale = ramp_scale(1296.0, 1.0);
    assert!(ramp_offset(&spots.frames[0], scale).is_some(), "{scale}");
    assert!(ramp_offset(&spots.dark_frames[0], scale).is_some());
    assert!(!server.dout(5), "the laser is off after the capture");
    // Restored before the source closes (which would restore it too): the next frame is at
    // the camera's own exposure.
    let frame = session.capture(0).unwrap();
    assert!(ramp_offset(&frame, ramp_scale(10000.0, 1.0)).is_some());
    drop(session.deactivate().unwrap());
    assert_eq!(arv_number("ExposureTimeAbs"), 10000.0);
}

#[test]
fn a_fake_camera_killed_mid_run_is_a_lost_camera_named_with_the_step() {
    let mut camera = FakeCamera::start();
    let source = open_fake("");
    let server = kinematic_server();
    let mut session = CellSession::connect(cell_with(&server, source))
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    assert!(ramp_offset(&session.capture(0).unwrap(), 1.0).is_some());
    camera.kill();
    let started = Instant::now();
    let error = session.capture(0).unwrap_err();
    eprintln!("capture after the kill: {:?}", started.elapsed());
    assert!(matches!(error, CellError::Lost { .. }), "{error:?}");
    let text = error.to_string();
    assert!(
        text.starts_with(
            "capture from camera 0 failed, the cell is lost: camera genicam:Aravis-Fake-GV01 \
             stopped answering at the software trigger: "
        ),
        "{text}"
    );
    // Not asked again: the next capture answers at once, and the maneuver's step is named.
    let started = Instant::now();
    let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let error = capture_spots(&mut session, &settings, &mut NoObserver)
        .err()
        .unwrap()
        .to_string();
    assert!(started.elapsed() < Duration::from_secs(1));
    assert!(
        error.contains("characterization: capture")
            && error.contains("camera genicam:Aravis-Fake-GV01 stopped answering"),
        "{error}"
    );
    assert!(
        !server.dout(5),
        "the laser is switched off after the failed capture"
    );
}

/// The fake camera told to lose every stream packet (`-r 1000`): it answers its control
/// channel, and no frame arrives whole.
#[test]
fn a_camera_that_answers_but_sends_no_frame_is_a_retry() {
    let _camera = FakeCamera::start_with(&["-r", "1000"]);
    let mut source = open_fake("?timeout_ms=300");
    let started = Instant::now();
    let error = source.capture().unwrap_err();
    eprintln!("no frame: {error} after {:?}", started.elapsed());
    let text = error.to_string();
    assert!(
        matches!(
            error,
            CameraError::FrameTimeout {
                timeout_ms: 310,
                ..
            }
        ) || text.contains("arrived incomplete"),
        "{error:?}"
    );
    assert!(
        text.starts_with("camera genicam:Aravis-Fake-GV01"),
        "{text}"
    );
    assert!(error.into_cell_error(0).is_retryable());
    // Still answering: its settings read back.
    assert_eq!(source.exposure_us(), Some(10000.0));
    assert!(source.set_exposure_scale(0.5).unwrap());
}
