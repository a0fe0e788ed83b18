//! `geoloop serve SCENE [--port P] [--http-port P] [--report FILE.json] [--strategy S]
//! [--fault KIND ...]`: the whole twin cell of a scene in this process
//! ([`crate::sim::cell_server`]), reachable only as a real cell is: the arm over Fanuc RMI
//! (startup port P, session port P + 1) and the cameras as HTTP snapshot URLs, all on
//! 127.0.0.1. Time advances in lock-step with the client (the module doc of
//! `sim::cell_server` says how), so a planner in another process gets the figures of the
//! same run in-process.
//!
//! On start it prints, on stdout and flushed, the RMI address and one line per camera URL
//! (`serve: camera 0: http://127.0.0.1:8080/camera/0.png`), then `serve: ready`. It logs every
//! refused packet and why on stderr; on stdout, the sessions, the laser and the torch
//! (`serve: t = 5.556 s: torch ON`), every digital output written with its simulated time
//! (`serve: t = 5.556 s: DOUT[2] written ON`), every instruction admitted
//! (`serve: t = 5.560 s: admitted FRC_JointMotionJRep SequenceID 3`) and every one answered
//! completed (`serve: t = 5.812 s: completed FRC_JointMotionJRep SequenceID 3`), the faults as they take
//! effect (`serve: t = 9.120 s: fault drop-in-trace:20: ...`), every frame served
//! (`serve: t = 0.000 s: camera 1 frame 0 served (640x480 px)`), and at each session's end what
//! it admitted and whether the arm is at rest (`serve: session: 138 instructions admitted; arm
//! at rest`). With `--report`, each session's end writes the run judged from the arm's true
//! motion and the torch alone (the keys of `geoloop run --json`, plus `status` and `detail`).
//!
//! `--fault KIND` (repeatable, each kind once) raises a fault in the middle of a run, to test a
//! client's failure path against the whole cell ([`crate::sim::cell_server`]'s `faults.rs`
//! says exactly what each does). In the trace (at the N-th motion instruction with the torch
//! on, default 20): `drop-in-trace[:N]` drops the RMI connection; `alarm-in-trace[:N]` raises a
//! motion alarm ("MOTN-017 Limit error"): the motion stops, an unsolicited FRC_SystemFault goes
//! out and RMI is held until the next client's FRC_Reset; `estop-in-trace[:N]` is the operator
//! pressing the E-stop: servos off, the arm brakes to rest, "SRVO-001 Operator panel E-stop" as
//! FRC_SystemFault, FRC_GetStatus ServoReady 0 and FRC_ReadError's text; the E-stop is released
//! when that session ends, and RMI stays held until the next FRC_Reset;
//! `override-in-trace:N:PCT` is the operator turning the speed override to PCT percent on the
//! pendant: the rest of the trace takes 100 / PCT times as long along the same path. On the
//! RMI ports: `slow-abort[:S]` answers every FRC_Abort S seconds of simulated time after it
//! came (default 6.5; the arm stops at once, packets meanwhile get RMIT-027);
//! `silent-second-connect` accepts an FRC_Connect that comes while a session is open and never
//! answers it. On the cameras: `camera-down-after:N` closes the cameras' port after N frames
//! served in all (connections refused); `wrong-size-after:N` serves every later frame at half
//! the width and half the height; `camera-bump:C[:N]` knocks camera C on its mount (2 mm, 0.2
//! degree) once N frames were served in all, by default right after the view calibration's
//! frames (the job's `[capture] laser_frames` twice per camera for the laser spots, then one
//! per camera at each of the job's calibration poses).

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use crate::plan::Strategy;
use crate::scene::Scene;
use crate::sim::cell_server::{
    CellFault, CellServer, CellServerConfig, DEFAULT_QUIET, ServerEvent, check_faults,
};
use crate::sim::controller::{AdmittedInstruction, ControllerEvent, DEFAULT_STARTUP_PORT};
use crate::sim::{SimCell, SimCellConfig};

/// Arguments of `geoloop serve`.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Scene file (TOML): the twin's truth and its job.
    pub scene: PathBuf,
    /// RMI startup port (the session port is the next one); 0 picks free ports.
    #[arg(long, default_value_t = DEFAULT_STARTUP_PORT)]
    pub port: u16,
    /// The cameras' HTTP port; 0 picks a free one.
    #[arg(long, default_value_t = 8080)]
    pub http_port: u16,
    /// Write the session's evaluation (from the arm's true motion and the torch alone) to this
    /// JSON file when the RMI session ends.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// The strategy of the ideal path the report measures the trace against: naive, paper or
    /// balanced (default: the job's, else paper).
    #[arg(long)]
    pub strategy: Option<Strategy>,
    /// Stop after this many real seconds (tests); runs until killed when absent.
    #[arg(long)]
    pub exit_after_s: Option<f64>,
    /// Raise a fault in the middle of a run (repeatable, each kind once). In the trace, at the
    /// N-th motion instruction with the torch on: drop-in-trace:N (drop the RMI connection),
    /// alarm-in-trace:N (the alarm MOTN-017: FRC_SystemFault, RMI held until FRC_Reset),
    /// estop-in-trace:N (the operator's E-stop: servos off, SRVO-001, released when that
    /// session ends, RMI held until FRC_Reset), each N = 20 when ":N" is left out;
    /// override-in-trace:N:PCT (the operator sets the speed override to PCT percent). On the
    /// RMI ports: slow-abort:S (every FRC_Abort answered after S simulated seconds, 6.5 when
    /// ":S" is left out), silent-second-connect (an FRC_Connect while a session is open is
    /// never answered). On the cameras: camera-down-after:N (the cameras' port closes after N
    /// frames served in all), wrong-size-after:N (frames at half the width and height after N
    /// frames), camera-bump:C:N (camera C knocked by 2 mm and 0.2 degree after N frames; right
    /// after the view calibration's frames when ":N" is left out).
    #[arg(long = "fault", value_name = "KIND")]
    pub faults: Vec<CellFault>,
}

/// What the log has printed so far.
#[derive(Debug, Default)]
struct Log {
    events_seen: usize,
    writes_seen: usize,
    admitted_seen: usize,
    /// Instructions admitted before the session that is open now.
    admitted_before_session: usize,
    /// Admitted instructions (indices into the motion log) not yet answered completed.
    unanswered: Vec<usize>,
    laser_on: bool,
    torch_on: bool,
}

fn onoff(on: bool) -> &'static str {
    if on { "ON" } else { "OFF" }
}

impl Log {
    /// Prints the controller's new events, digital output writes, admitted instructions and
    /// those answered completed, and the laser's and torch's switches.
    fn follow(&mut self, cell: &SimCell) {
        let (events, writes, admitted, answered) = cell.controller().with_core(|core| {
            let log = core.admitted_instructions();
            let answered: Vec<_> = self
                .unanswered
                .iter()
                .chain(&(self.admitted_seen..log.len()).collect::<Vec<_>>())
                .filter_map(|&i| log.get(i).and_then(|a| a.completed_s.map(|t| (i, *a, t))))
                .collect();
            (
                core.events()[self.events_seen..].to_vec(),
                core.output_writes()[self.writes_seen..].to_vec(),
                log[self.admitted_seen..].to_vec(),
                answered,
            )
        });
        for (time_s, event) in &events {
            if !matches!(event, ControllerEvent::Refused(..)) {
                println!("serve: t = {time_s:.3} s: {event:?}");
            }
        }
        // In the order they happened: what was admitted earlier completes before outputs
        // written since; what is admitted now completes after its admission.
        let (earlier, later): (Vec<_>, Vec<_>) = answered
            .iter()
            .partition(|(index, _, _)| *index < self.admitted_seen);
        let completed = |answered: &[&(usize, AdmittedInstruction, f64)]| {
            for (_, instruction, completed_s) in answered {
                println!(
                    "serve: t = {completed_s:.3} s: completed {} SequenceID {}",
                    instruction.name, instruction.sequence_id
                );
            }
        };
        completed(&earlier);
        for write in &writes {
            println!(
                "serve: t = {:.3} s: DOUT[{}] written {}",
                write.time_s,
                write.port,
                onoff(write.on)
            );
        }
        for instruction in &admitted {
            println!(
                "serve: t = {:.3} s: admitted {} SequenceID {}",
                instruction.time_s, instruction.name, instruction.sequence_id
            );
        }
        completed(&later);
        self.unanswered
            .extend(self.admitted_seen..self.admitted_seen + admitted.len());
        self.unanswered
            .retain(|i| !answered.iter().any(|(index, _, _)| index == i));
        self.events_seen += events.len();
        self.writes_seen += writes.len();
        self.admitted_seen += admitted.len();
        let time_s = cell.sim_time_s();
        if cell.laser_on() != self.laser_on {
            self.laser_on = !self.laser_on;
            println!("serve: t = {time_s:.3} s: laser {}", onoff(self.laser_on));
        }
        if cell.process_on() != self.torch_on {
            self.torch_on = !self.torch_on;
            println!("serve: t = {time_s:.3} s: torch {}", onoff(self.torch_on));
        }
    }

    /// What the session that just ended admitted, and whether the arm is at rest.
    fn session_summary(&mut self, cell: &SimCell) {
        let admitted = self.admitted_seen - self.admitted_before_session;
        self.admitted_before_session = self.admitted_seen;
        // What the session's end dropped is never answered.
        self.unanswered.clear();
        let (busy, fastest_rad_s) = cell.controller().with_core(|core| {
            let fastest = core
                .velocities()
                .iter()
                .fold(0.0_f64, |m, v| m.max(v.abs()));
            (core.is_busy(), fastest)
        });
        let arm = if busy {
            format!(
                "arm still moving (fastest joint {:.3} deg/s)",
                fastest_rad_s.to_degrees()
            )
        } else {
            "arm at rest".to_string()
        };
        println!("serve: session: {admitted} instructions admitted; {arm}");
    }
}

/// Serve the twin until killed (or `--exit-after-s`).
pub fn run(args: &ServeArgs) -> anyhow::Result<()> {
    if let Some(limit_s) = args.exit_after_s {
        anyhow::ensure!(
            limit_s.is_finite() && limit_s > 0.0,
            "--exit-after-s {limit_s}: accepted a number of seconds > 0"
        );
    }
    // Before the twin is built (seconds).
    check_faults(&args.faults).map_err(anyhow::Error::msg)?;
    let scene = Scene::load(&args.scene)?;
    let strategy = args
        .strategy
        .or(scene.job.strategy)
        .unwrap_or(Strategy::Paper);
    let (laser_dout, seed) = (scene.laser.dout, scene.robot.error_seed);
    let cell = SimCell::new(scene, SimCellConfig::default())
        .with_context(|| format!("building the twin of {}", args.scene.display()))?;
    cell.controller()
        .with_core(|core| core.set_refusal_log(Box::new(|line| eprintln!("serve: {line}"))));
    let config = CellServerConfig {
        rmi_port: args.port,
        http_port: args.http_port,
        report: args.report.clone(),
        strategy,
        quiet: DEFAULT_QUIET,
        faults: args.faults.clone(),
    };
    let mut server = CellServer::bind(cell, config)?;
    println!(
        "serve: RMI controller on {} (session port {}), laser on DOUT[{laser_dout}], torch on DOUT[{}], true arm seed {seed}, cameras rendered on {}",
        server.rmi_addr(),
        server.session_addr().port(),
        server.cell().process_dout(),
        server.cell().adapter(),
    );
    for (camera, url) in server.camera_urls().iter().enumerate() {
        println!("serve: camera {camera}: {url}");
    }
    for fault in &args.faults {
        println!("serve: fault armed: {fault}");
    }
    println!("serve: ready");
    std::io::stdout().flush().context("writing to stdout")?;
    let started = Instant::now();
    let mut log = Log::default();
    server.serve(|cell, event| {
        match event {
            ServerEvent::Poll => log.follow(cell),
            ServerEvent::SessionOpened { peer } => {
                log.follow(cell);
                println!("serve: session opened by {peer}");
            }
            ServerEvent::LineHandled => log.follow(cell),
            ServerEvent::FrameServed {
                camera,
                frame_index,
                size_px: (width, height),
            } => println!(
                "serve: t = {:.3} s: camera {camera} frame {frame_index} served ({width}x{height} px)",
                cell.sim_time_s()
            ),
            ServerEvent::Fault(hit) => {
                // What came before the fault, then the fault (an alarm's stop is logged as
                // the controller's `Aborted` just after it).
                log.follow(cell);
                println!(
                    "serve: t = {:.3} s: fault {}: {}",
                    cell.sim_time_s(),
                    hit.fault,
                    hit.detail
                );
            }
            ServerEvent::SessionEnded { end, report } => {
                log.follow(cell);
                println!("serve: session ended: {end:?}");
                log.session_summary(cell);
                if let Some(report) = report {
                    match &report.written {
                        Ok(()) => println!(
                            "serve: report {}: {}",
                            report.file.display(),
                            report.summary
                        ),
                        Err(message) => eprintln!("serve: report: {message}"),
                    }
                }
            }
        }
        let _ = std::io::stdout().flush();
        args.exit_after_s
            .is_none_or(|limit_s| started.elapsed().as_secs_f64() < limit_s)
    });
    Ok(())
}
