//! `geoloop run --job JOB --robot HOST[:PORT] --camera URI [--camera URI ...] [--execute]
//! [--speed-override PCT] [--strategy S] [--record FILE.rrd] [--report FILE.json] [--json]`:
//! the maneuver on a real cell (a Fanuc controller with the RMI option, or `geoloop serve`)
//! through [`FanucCell`], the same planner code the twin runs.
//!
//! Safety first: everything that can be refused is refused before the arm moves (the job, the
//! path's speeds against the job's cap, the camera URIs, each camera answering with frames of
//! the job's size, the controller answering, every calibration pose reachable). Without
//! `--execute` the run is a dry run: the arm moves through the calibration poses and the
//! correction visits (torch off), the path is planned to the joint trajectory and printed, and
//! nothing traces and the torch is never switched. `--speed-override` sets the controller's
//! override (FRC_SetOverRide) on activation, before any motion.
//!
//! When a step fails, the torch and the laser are switched off (over a fresh connection when
//! the first was lost), the arm is brought to rest (FRC_Abort), and the report (`--report`,
//! `--json`) is still written with `"status": "failed"`, the failed step, the waypoints done
//! and every figure measured until then; the recording keeps what it had logged.

use std::net::SocketAddr;
use std::time::Duration;

use anyhow::Context;
use serde_json::json;

use crate::cell::camera_uri::open_camera;
use crate::cell::rmi_link::RmiLink;
use crate::cell::{CameraSource, CellSession, FanucCell};
use crate::maneuver::{
    ManeuverError, ManeuverRecord, ManeuverSettings, RunMode, Step, run_maneuver_recorded,
};
use crate::plan::Strategy;
use crate::record::Recorder;
use crate::rmi::ClientConfig;
use crate::robot::{XyzWpr, fanuc_deg_from_joints};
use crate::scene::Job;
use crate::sweep::PredictedBounds;

use super::cell_args::{check_cell_args, robot_address};
use super::run_args::{Progress, RunArgs};

/// Run `geoloop run --job ... --robot ...`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let (Some(job_file), Some(robot)) = (&args.job, &args.robot) else {
        anyhow::bail!(
            "a real cell needs --job JOB.toml, --robot HOST[:PORT] and one --camera URI per camera of the job"
        );
    };
    if args.scene.is_some()
        || args.seed.is_some()
        || args.vary.is_some()
        || args.effects.is_some()
        || args.ideal.is_some()
    {
        anyhow::bail!(
            "--robot runs the job on a real cell: a SCENE, --seed, --vary, --effects and --ideal are for the twin (`geoloop run SCENE`)"
        );
    }
    let mut job = Job::load(job_file)?;
    if let Some(path) = &args.path {
        job.path_file = path.clone();
    }
    let strategy = args.strategy.or(job.strategy).unwrap_or(Strategy::Paper);
    let mut settings = ManeuverSettings::from_job(&job, strategy)?;
    settings.force = args.force;
    check_cell_args(&job, &args.cameras, args.speed_override)?;
    // Opened first, so that a build without the `record` feature or a bad path is refused
    // before anything moves.
    let recorder = match &args.record {
        Some(file) => Some(
            Recorder::create(file, "geoloop")
                .with_context(|| format!("--record {}", file.display()))?,
        ),
        None => None,
    };
    let (mut session, controller) = open_cell(args, &job, robot)?;

    let mode = if args.execute {
        RunMode::Execute
    } else {
        RunMode::DryRun
    };
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(Duration::from_millis(120));
    let mut progress = Progress::new(bar, args.images.clone());
    let mut record = ManeuverRecord::default();
    // A recording error is told after the outputs are off and the arm is at rest.
    let (result, recorded) = match &recorder {
        Some(recorder) => {
            let mut recording = crate::record::RecordingObserver::new(recorder);
            let result = run_maneuver_recorded(
                &mut session,
                &settings,
                mode,
                &mut crate::sweep::BothObservers(&mut progress, &mut recording),
                &mut record,
            );
            (result, recording.finish())
        }
        None => (
            run_maneuver_recorded(&mut session, &settings, mode, &mut progress, &mut record),
            Ok(()),
        ),
    };
    progress.finish();
    // The path's waypoints: the backend counts the last trajectory it executed, which is a
    // calibration or correction move when the run stopped before the execute step.
    let traced = record.execution.is_some() || record.failed_step == Some(Step::Execute);
    let waypoints_done = match traced {
        true => session.backend().last_waypoints_done(),
        false => 0,
    };
    if result.is_err() {
        switch_off(&mut session, controller, &job);
    }
    // FRC_Abort (the arm at rest) and FRC_Disconnect; a lost connection has nothing to close.
    let closed = session.deactivate().and_then(|s| s.disconnect().map(drop));
    let object = report_json(
        &job,
        strategy,
        mode,
        &record,
        result.as_ref().err(),
        waypoints_done,
    );
    if let Some(file) = &args.report {
        crate::files::write_json_atomically(file, &object)
            .with_context(|| format!("--report {}: cannot write the report", file.display()))?;
    }
    if args.json {
        println!("{object}");
    } else {
        print_text(&job, strategy, mode, &record);
    }
    // After the report: a recording that cannot be finished loses no figure.
    recorded?;
    if let Some(recorder) = recorder {
        recorder.finish()?;
    }
    match result {
        Ok(_) => {
            closed.map_err(|e| anyhow::anyhow!(e).context("closing the session"))?;
            Ok(())
        }
        Err(error) => Err(anyhow::Error::new(error).context(format!(
            "robot {robot}: the run stopped{}",
            record
                .failed_step
                .map(|s| format!(" in step {}", s.name()))
                .unwrap_or_default()
        ))),
    }
}

/// The real cell of `job`: its controller at `robot` and one camera per `--camera`, connected
/// and activated (an error names what does not answer).
fn open_cell(
    args: &RunArgs,
    job: &Job,
    robot: &str,
) -> anyhow::Result<(CellSession<FanucCell, crate::cell::Active>, SocketAddr)> {
    let controller = robot_address(robot)?;
    let mut cameras: Vec<Box<dyn CameraSource>> = Vec::new();
    for (index, (uri, lens)) in args.cameras.iter().zip(&job.cameras).enumerate() {
        cameras.push(open_camera(uri, index, (lens.width_px, lens.height_px))?);
    }
    let mut cell = FanucCell::new(controller, cameras, job.laser_dout, ClientConfig::default());
    cell.set_process_dout(Some(job.process_dout));
    cell.set_joint_limits(job.arm.limits.clone());
    cell.set_speed_override(args.speed_override);
    let connected = CellSession::connect(cell)
        .map_err(|e| anyhow::anyhow!(e))
        .with_context(|| {
            format!(
                "robot {robot}: no RMI controller answers at {controller} (check the address, that the controller's RMI option runs, and the network)"
            )
        })?;
    let session = connected
        .activate()
        .map_err(|(_, e)| anyhow::anyhow!(e))
        .with_context(|| format!("robot {robot}: the controller refused to activate"))?;
    Ok((session, controller))
}

/// The torch (process output) and the laser switched off after a failure: on the session if
/// it still answers, else over a fresh RMI connection. Best effort: a cell that answers on
/// neither is left as its controller left it (a real controller stops the program and the
/// motion when its RMI client goes away).
fn switch_off(
    session: &mut CellSession<FanucCell, crate::cell::Active>,
    at: SocketAddr,
    job: &Job,
) {
    let outputs = [job.process_dout, job.laser_dout];
    let on_session = outputs
        .iter()
        .all(|&dout| session.write_output(dout, false).is_ok());
    if on_session {
        return;
    }
    let mut link = RmiLink::new(at, ClientConfig::default());
    if link.connect().is_ok() {
        for dout in outputs {
            let _ = link.write_output(dout, false);
        }
        let _ = link.disconnect();
    }
}

/// The run's JSON: status, the failed step and error, and every figure measured so far.
fn report_json(
    job: &Job,
    strategy: Strategy,
    mode: RunMode,
    record: &ManeuverRecord,
    error: Option<&ManeuverError>,
    waypoints_done: usize,
) -> serde_json::Value {
    let views: Option<Vec<f64>> = record.calibration.as_ref().map(|c| {
        c.views
            .iter()
            .map(|v| v.estimate().rms_residual_px)
            .collect()
    });
    let mut cycle: serde_json::Map<String, serde_json::Value> = record
        .cycle_s
        .iter()
        .map(|(step, s)| (step.name().to_owned(), json!(s)))
        .collect();
    cycle.insert(
        "total".into(),
        json!(record.cycle_s.iter().map(|(_, s)| s).sum::<f64>()),
    );
    let planned_path: Option<Vec<[f64; 3]>> = record.mapped.as_ref().map(|m| {
        m.vertices
            .iter()
            .map(|v| [v.in_base.x, v.in_base.y, v.in_base.z])
            .collect()
    });
    let trajectory: Option<Vec<serde_json::Value>> = record.motion.as_ref().map(|motion| {
        motion
            .trajectory
            .waypoints
            .iter()
            .zip(&motion.base_from_tcp)
            .map(|(w, pose)| {
                let p = XyzWpr::from_isometry(pose);
                json!({
                    "joints_deg": fanuc_deg_from_joints(&w.joints_rad),
                    "tool_xyzwpr": [p.x_mm, p.y_mm, p.z_mm, p.w_deg, p.p_deg, p.r_deg],
                    "duration_s": w.duration_s,
                    "process": w.process,
                })
            })
            .collect()
    });
    json!({
        "job": job.file.display().to_string(),
        "arm": job.arm.name,
        "strategy": strategy.name(),
        "mode": match mode { RunMode::Execute => "execute", RunMode::DryRun => "dry_run" },
        "status": if error.is_some() { "failed" } else { "ok" },
        "failed_step": record.failed_step.map(Step::name),
        "error": error.map(|e| e.to_string()),
        // The timings include the failed step's.
        "steps_done": record
            .timings
            .iter()
            .map(|&(s, _)| s)
            .filter(|&s| Some(s) != record.failed_step)
            .map(Step::name)
            .collect::<Vec<_>>(),
        "waypoints_done": waypoints_done,
        "view_rms_px": views,
        "arm_strain_ppm": record
            .calibration
            .as_ref()
            .and_then(|c| c.flange_correction)
            .map(|c| c.largest_strain_ppm()),
        "region_blobs": record.region_blobs,
        "spots_used": record.spots.as_ref().map(Vec::len),
        "fit_rms_mm": record.fit.as_ref().map(|f| f.rms_mm),
        "mapped_closure_gap_mm": record.mapped.as_ref().map(|m| m.closure_gap_mm),
        "predicted": record
            .prediction
            .as_ref()
            .and_then(|p| PredictedBounds::of(p, &job.tolerance)),
        "planned_path_in_base_mm": planned_path,
        "trajectory": trajectory,
        "cycle_s": cycle,
    })
}

/// The planned path, the tool poses and the joint trajectory, as text.
fn print_text(job: &Job, strategy: Strategy, mode: RunMode, record: &ManeuverRecord) {
    println!(
        "geoloop run: job {} ({strategy}, arm {}, {})",
        job.file.display(),
        job.arm.name,
        match mode {
            RunMode::Execute => "executed",
            RunMode::DryRun => "dry run: nothing traced, the torch never switched",
        }
    );
    if let Some(calibration) = &record.calibration {
        let rms: Vec<String> = calibration
            .views
            .iter()
            .map(|v| format!("{:.3}", v.estimate().rms_residual_px))
            .collect();
        println!("view rms:    [{}] px", rms.join(", "));
    }
    if let Some(fit) = &record.fit {
        println!(
            "fit:         {} (rms {:.4} mm, {} spots)",
            fit.surface.kind(),
            fit.rms_mm,
            record.spots.as_ref().map_or(0, Vec::len)
        );
    }
    if let Some(prediction) = &record.prediction {
        println!("predicted:   {}", prediction.summary(&job.tolerance));
    }
    if let Some(mapped) = &record.mapped {
        println!(
            "planned path (base frame, mm), closure gap {:.4} mm:",
            mapped.closure_gap_mm
        );
        for (i, v) in mapped.vertices.iter().enumerate() {
            println!(
                "  vertex {i}: ({:.3}, {:.3}, {:.3})",
                v.in_base.x, v.in_base.y, v.in_base.z
            );
        }
    }
    if let Some(motion) = &record.motion {
        println!(
            "joint trajectory: {} waypoints, {:.2} s (J1..J6 deg, Fanuc convention; tool X Y Z W P R):",
            motion.trajectory.waypoints.len(),
            motion.duration_s()
        );
        for (i, (w, pose)) in motion
            .trajectory
            .waypoints
            .iter()
            .zip(&motion.base_from_tcp)
            .enumerate()
        {
            let j = fanuc_deg_from_joints(&w.joints_rad);
            println!(
                "  {i:4} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} | {} | {:.3} s{}",
                j[0],
                j[1],
                j[2],
                j[3],
                j[4],
                j[5],
                XyzWpr::from_isometry(pose),
                w.duration_s,
                if w.process { " torch" } else { "" }
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::robot_address;

    #[test]
    fn a_robot_without_a_port_gets_the_rmi_startup_port() {
        assert_eq!(robot_address("127.0.0.1").unwrap().port(), 16001);
        assert_eq!(robot_address("127.0.0.1:17001").unwrap().port(), 17001);
        let error = format!("{:#}", robot_address("no host here:x:y").unwrap_err());
        assert!(error.contains("HOST[:PORT]"), "{error}");
    }
}
