//! `geoloop serve SCENE [--port P] [--http-port P] [--report FILE.json] [--strategy S]`: the
//! whole twin cell of a scene in this process ([`crate::sim::cell_server`]), reachable only as
//! a real cell is: the arm over Fanuc RMI (startup port P, session port P + 1) and the cameras
//! as HTTP snapshot URLs, all on 127.0.0.1. Time advances in lock-step with the client (the
//! module doc of `sim::cell_server` says how), so a planner in another process gets the
//! figures of the same run in-process.
//!
//! On start it prints, on stdout and flushed, the RMI address and one line per camera URL
//! (`serve: camera 0: http://127.0.0.1:8080/camera/0.png`), then `serve: ready`. It logs every
//! refused packet and why on stderr, the sessions, the laser and the torch on stdout. With
//! `--report`, each session's end writes the run judged from the arm's true motion and the
//! torch alone (the keys of `geoloop run --json`, plus `status` and `detail`).

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use crate::cell::{SimCell, SimCellConfig};
use crate::plan::Strategy;
use crate::scene::Scene;
use crate::sim::cell_server::{CellServer, CellServerConfig, DEFAULT_QUIET, ServerEvent};
use crate::sim::controller::{ControllerEvent, DEFAULT_STARTUP_PORT};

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
}

/// What the log has printed so far.
#[derive(Debug, Default)]
struct Log {
    events_seen: usize,
    laser_on: bool,
    torch_on: bool,
}

impl Log {
    /// Prints the controller's new events and the laser's and torch's switches.
    fn follow(&mut self, cell: &SimCell) {
        let events = cell.controller().events();
        for (time_s, event) in events.iter().skip(self.events_seen) {
            if !matches!(event, ControllerEvent::Refused(..)) {
                println!("serve: t = {time_s:.3} s: {event:?}");
            }
        }
        self.events_seen = events.len();
        let time_s = cell.sim_time_s();
        let onoff = |on: bool| if on { "ON" } else { "OFF" };
        if cell.laser_on() != self.laser_on {
            self.laser_on = !self.laser_on;
            println!("serve: t = {time_s:.3} s: laser {}", onoff(self.laser_on));
        }
        if cell.process_on() != self.torch_on {
            self.torch_on = !self.torch_on;
            println!("serve: t = {time_s:.3} s: torch {}", onoff(self.torch_on));
        }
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
            ServerEvent::SessionEnded { end, report } => {
                log.follow(cell);
                println!("serve: session ended: {end:?}");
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
