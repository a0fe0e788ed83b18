//! `geoloop console [SCENE | --job JOB --robot HOST[:PORT] --camera URI ...] [--port P]
//! [--listen ADDR] [--folder DIR] [--strategy S] [--speed-override PCT]`: the operator's page
//! in the browser ([`crate::console`]), on the twin of a scene or on a real cell. It listens on
//! 127.0.0.1 unless `--listen` says otherwise and prints the page's address; files are read
//! and written inside the job's folder only (the scene's folder on the twin, else the job
//! file's; `--folder` names another that holds them).

use std::io::Write;
use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::json;

use crate::cell::camera_uri::open_camera;
use crate::cell::{CameraSource, CellSession, FanucCell};
use crate::console::state::ConsoleCell;
use crate::console::workspace::Workspace;
use crate::console::{CellHooks, Console, Shared, serve, spawn_driver};
use crate::plan::Strategy;
use crate::rmi::ClientConfig;
use crate::scene::{Job, Scene};
use crate::sim::truth::evaluate::evaluate_on_twin;
use crate::sim::{SimCell, SimCellConfig};
use crate::sweep::RunMetrics;

use super::cell_args::{check_cell_args, robot_address};

/// Arguments of `geoloop console`.
#[derive(Debug, clap::Args)]
pub struct ConsoleArgs {
    /// The twin of this scene file (TOML).
    pub scene: Option<PathBuf>,
    /// Real cell: the job file; needs --robot and one --camera per camera of the job.
    #[arg(long, value_name = "JOB.toml")]
    pub job: Option<PathBuf>,
    /// Real cell: the controller's RMI address (HOST or HOST:PORT, port default 16001).
    #[arg(long, value_name = "HOST[:PORT]")]
    pub robot: Option<String>,
    /// Real cell: one camera source per camera of the job, in order (v4l2:, folder:, http://).
    #[arg(long = "camera", value_name = "URI")]
    pub cameras: Vec<String>,
    /// Real cell: the controller's speed override, percent, set before any motion; the page
    /// shows it when it asks to confirm Execute.
    #[arg(long, value_name = "PCT")]
    pub speed_override: Option<u32>,
    /// The strategy the page starts with (default: the job's, else paper).
    #[arg(long)]
    pub strategy: Option<Strategy>,
    /// The port (0: any free one).
    #[arg(long, default_value_t = 8437)]
    pub port: u16,
    /// The address to listen on; the default serves this machine only.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1")]
    pub listen: IpAddr,
    /// The folder the page may read and write files in (default: the scene's folder on the
    /// twin, the job file's on a real cell).
    #[arg(long, value_name = "DIR")]
    pub folder: Option<PathBuf>,
}

/// Run `geoloop console`.
pub fn run(args: &ConsoleArgs) -> anyhow::Result<()> {
    let real = args.job.is_some() || args.robot.is_some() || !args.cameras.is_empty();
    let (shared, commands) = match (&args.scene, real) {
        (Some(scene), false) => twin(args, scene)?,
        (None, true) => real_cell(args)?,
        (Some(_), true) => anyhow::bail!(
            "a SCENE is the twin; --job, --robot and --camera are a real cell: give one or the other"
        ),
        (None, false) => anyhow::bail!(
            "geoloop console needs a SCENE (the twin) or --job JOB --robot HOST --camera URI ... (a real cell)"
        ),
    };
    wait_until_open(&shared)?;
    let server = serve(SocketAddr::new(args.listen, args.port))?;
    let banner = {
        let console = shared.lock();
        format!(
            "geoloop console: http://{}/\ncell: {}; files inside {}\n",
            server.address(),
            console.cell_name,
            console.workspace.folder().display()
        )
    };
    // The page works on whether anybody reads this or not (a closed stdout is no error).
    let mut stdout = std::io::stdout();
    let _ = stdout
        .write_all(banner.as_bytes())
        .and_then(|()| stdout.flush());
    server.run(&shared, &commands);
    Ok(())
}

/// Wait until the cell's thread has opened the cell (or says why it could not).
fn wait_until_open(shared: &Shared) -> anyhow::Result<()> {
    let started = Instant::now();
    loop {
        {
            let console = shared.lock();
            if let Some(error) = &console.cell_error {
                anyhow::bail!("the cell could not be opened: {error}");
            }
            if !console.previews.is_empty() {
                return Ok(());
            }
        }
        if started.elapsed() > Duration::from_secs(120) {
            anyhow::bail!("the cell did not open within 120 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The workspace: `--folder`, else `default`; the job and its path file must lie inside.
fn workspace(args: &ConsoleArgs, default: &Path, job: &Job) -> anyhow::Result<Workspace> {
    let folder = args.folder.as_deref().unwrap_or(default);
    let workspace = Workspace::new(if folder.as_os_str().is_empty() {
        Path::new(".")
    } else {
        folder
    })?;
    for (what, file) in [("the job", &job.file), ("its CAD path", &job.path_file)] {
        let real = file
            .canonicalize()
            .with_context(|| format!("{what} {}", file.display()))?;
        if !real.starts_with(workspace.folder()) {
            anyhow::bail!(
                "{what} {} lies outside the console's folder {}: the console reads and writes only there; give --folder DIR that holds the job, its path and the scene",
                file.display(),
                workspace.folder().display()
            );
        }
    }
    Ok(workspace)
}

type Started = (
    Arc<Shared>,
    std::sync::mpsc::Sender<crate::console::driver::Command>,
);

fn twin(args: &ConsoleArgs, scene_file: &Path) -> anyhow::Result<Started> {
    if args.speed_override.is_some() {
        anyhow::bail!("--speed-override is for a real cell (--job, --robot, --camera)");
    }
    let scene = Scene::load(scene_file)?;
    let text = std::fs::read_to_string(scene_file)
        .with_context(|| format!("{}: cannot be read", scene_file.display()))?;
    let scene_toml: toml::Table =
        toml::from_str(&text).with_context(|| format!("{}: not TOML", scene_file.display()))?;
    let strategy = args
        .strategy
        .or(scene.job.strategy)
        .unwrap_or(Strategy::Paper);
    let folder = scene_file.parent().unwrap_or(Path::new(""));
    let workspace = workspace(args, folder, &scene.job)?;
    let cell = ConsoleCell::Twin {
        scene_file: scene_file.to_path_buf(),
        scene_toml,
    };
    let console = Console::new(workspace, cell, scene.job.clone(), strategy);
    let shared = Arc::new(Shared::new(console));
    let commands = spawn_driver(Arc::clone(&shared), move || {
        let cell =
            SimCell::new(scene.clone(), SimCellConfig::default()).map_err(|e| e.to_string())?;
        let session = CellSession::connect(cell)
            .map_err(|e| e.to_string())?
            .activate()
            .map_err(|(_, e)| e.to_string())?;
        let truth_scene = scene.clone();
        let hooks = CellHooks::<SimCell> {
            measure: Some(Box::new(move |cell, settings, report| {
                let executed = cell.truth().executed_path(&report.motion);
                let evaluation = evaluate_on_twin(&truth_scene, settings, report, &executed)
                    .map_err(|e| e.to_string())?;
                serde_json::to_value(RunMetrics::measure(report, &evaluation))
                    .map_err(|e| e.to_string())
            })),
            log: Some(Box::new(|cell| {
                json!({
                    "motions_admitted": cell.admitted_instructions().len(),
                    "output_writes": cell.output_writes().len(),
                    "process_on": cell.process_on(),
                })
            })),
            process_dout: Some(scene.job.process_dout),
        };
        Ok((session, hooks))
    });
    Ok((shared, commands))
}

fn real_cell(args: &ConsoleArgs) -> anyhow::Result<Started> {
    let (Some(job_file), Some(robot)) = (&args.job, &args.robot) else {
        anyhow::bail!(
            "a real cell needs --job JOB.toml, --robot HOST[:PORT] and one --camera URI per camera of the job"
        );
    };
    let job = Job::load(job_file)?;
    check_cell_args(&job, &args.cameras, args.speed_override)?;
    let strategy = args.strategy.or(job.strategy).unwrap_or(Strategy::Paper);
    let controller = robot_address(robot)?;
    let folder = job_file.parent().unwrap_or(Path::new(""));
    let workspace = workspace(args, folder, &job)?;
    let cell = ConsoleCell::Real {
        robot: robot.clone(),
        speed_override: args.speed_override,
    };
    let console = Console::new(workspace, cell, job.clone(), strategy);
    let shared = Arc::new(Shared::new(console));
    let uris = args.cameras.clone();
    let speed_override = args.speed_override;
    let commands = spawn_driver(Arc::clone(&shared), move || {
        let mut cameras: Vec<Box<dyn CameraSource>> = Vec::new();
        for (index, (uri, lens)) in uris.iter().zip(&job.cameras).enumerate() {
            cameras.push(
                open_camera(uri, index, (lens.width_px, lens.height_px))
                    .map_err(|e| format!("{e:#}"))?,
            );
        }
        let mut cell = FanucCell::new(controller, cameras, job.laser_dout, ClientConfig::default());
        cell.set_process_dout(Some(job.process_dout));
        cell.set_joint_limits(job.arm.limits.clone());
        cell.set_speed_override(speed_override);
        let session = CellSession::connect(cell)
            .map_err(|e| format!("no RMI controller answers at {controller}: {e}"))?
            .activate()
            .map_err(|(_, e)| format!("the controller refused to activate: {e}"))?;
        let hooks = CellHooks::<FanucCell> {
            process_dout: Some(job.process_dout),
            ..CellHooks::default()
        };
        Ok((session, hooks))
    });
    Ok((shared, commands))
}
