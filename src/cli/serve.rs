//! `geoloop serve SCENE [--port P]`: the twin's RMI controller alone (`sim::controller`), so that
//! any RMI client can drive the simulated arm. It logs every refused packet and why.
//!
//! Until the scene schema lands, the scene is read with a small local struct that ignores every
//! other key: `[robot] error_seed` (u64, default 0), `link_error_mm` (f64, default 0.5),
//! `zero_offset_deg` (f64, default 0.05) and `[laser] dout` (u32, default 1).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use serde::Deserialize;

use crate::robot::{
    ArmGeometry, DEFAULT_LINK_ERROR_MM, DEFAULT_ZERO_OFFSET_DEG, JointLimits, XyzWpr,
};
use crate::sim::controller::{ControllerEvent, KinematicArm, RmiServer, ServerConfig};

/// Arguments of `geoloop serve`.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Scene file (TOML): `[robot] error_seed, link_error_mm, zero_offset_deg`, `[laser] dout`.
    pub scene: PathBuf,
    /// Startup port (the session port is the next one); 0 picks free ports.
    #[arg(long, default_value_t = 16001)]
    pub port: u16,
    /// Simulated seconds per real second while the arm moves.
    #[arg(long, default_value_t = 1.0)]
    pub speedup: f64,
    /// Stop after this many real seconds (tests); runs until killed when absent.
    #[arg(long, hide = true)]
    pub exit_after_s: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
struct RobotSection {
    error_seed: Option<u64>,
    link_error_mm: Option<f64>,
    zero_offset_deg: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
struct LaserSection {
    dout: Option<u32>,
}

#[derive(Debug, Default, Deserialize)]
struct SceneForServe {
    #[serde(default)]
    robot: RobotSection,
    #[serde(default)]
    laser: LaserSection,
}

/// What `serve` takes from the scene, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeScene {
    /// Seed of the true arm's geometric errors.
    pub error_seed: u64,
    /// Bound of the link-length errors, mm.
    pub link_error_mm: f64,
    /// Bound of the joint zero-offset errors, degrees.
    pub zero_offset_deg: f64,
    /// The digital output the laser hangs on.
    pub laser_dout: u32,
}

/// Read the fields `serve` needs from a scene file's text; `path` names it in errors.
pub fn parse_scene(text: &str, path: &Path) -> anyhow::Result<ServeScene> {
    let raw: SceneForServe = toml::from_str(text)
        .with_context(|| format!("scene {} is not valid for serve", path.display()))?;
    let link_error_mm = raw.robot.link_error_mm.unwrap_or(DEFAULT_LINK_ERROR_MM);
    let zero_offset_deg = raw.robot.zero_offset_deg.unwrap_or(DEFAULT_ZERO_OFFSET_DEG);
    anyhow::ensure!(
        link_error_mm.is_finite() && (0.0..=10.0).contains(&link_error_mm),
        "scene {}: [robot] link_error_mm = {link_error_mm}; accepted 0..10 mm",
        path.display()
    );
    anyhow::ensure!(
        zero_offset_deg.is_finite() && (0.0..=5.0).contains(&zero_offset_deg),
        "scene {}: [robot] zero_offset_deg = {zero_offset_deg}; accepted 0..5 degrees",
        path.display()
    );
    let laser_dout = raw.laser.dout.unwrap_or(1);
    anyhow::ensure!(
        laser_dout >= 1,
        "scene {}: [laser] dout = 0; accepted 1 or more",
        path.display()
    );
    Ok(ServeScene {
        error_seed: raw.robot.error_seed.unwrap_or(0),
        link_error_mm,
        zero_offset_deg,
        laser_dout,
    })
}

/// Run the controller until killed (or `--exit-after-s`).
pub fn run(args: &ServeArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.scene)
        .with_context(|| format!("cannot read scene {}", args.scene.display()))?;
    let scene = parse_scene(&text, &args.scene)?;
    anyhow::ensure!(
        args.speedup > 0.0,
        "--speedup {}: accepted a number > 0",
        args.speedup
    );
    let session_port = if args.port == 0 {
        0
    } else {
        args.port.checked_add(1).with_context(|| {
            format!(
                "--port {}: the session port {} + 1 does not exist",
                args.port, args.port
            )
        })?
    };
    let nominal = ArmGeometry::arcmate_100ib();
    let truth = nominal.perturbed(scene.error_seed, scene.link_error_mm, scene.zero_offset_deg);
    let mut config = ServerConfig {
        startup_port: args.port,
        session_port,
        speedup: args.speedup,
        ..ServerConfig::default()
    };
    config.controller.model = nominal.clone();
    config.controller.reading_model = nominal.clone();
    let drive = KinematicArm::new(
        JointLimits::arcmate_100ib(),
        config.controller.initial_joints,
    );
    let server = RmiServer::start(config, Box::new(drive))?;
    server.with_core(|core| core.set_refusal_log(Box::new(|line| eprintln!("serve: {line}"))));
    let zero = [0.0; 6];
    let offset_mm = (truth.base_from_flange(&zero).translation.vector
        - nominal.base_from_flange(&zero).translation.vector)
        .norm();
    println!(
        "serve: RMI controller on {} (session port {}), laser on DOUT[{}], true arm seed {} (faceplate at zero {:.3} mm from nominal {})",
        server.startup_addr(),
        server.session_addr().port(),
        scene.laser_dout,
        scene.error_seed,
        offset_mm,
        XyzWpr::from_isometry(&nominal.base_from_flange(&zero)),
    );
    let started = Instant::now();
    let mut seen_events = 0;
    let mut laser_on = false;
    loop {
        if let Some(limit_s) = args.exit_after_s
            && started.elapsed().as_secs_f64() >= limit_s
        {
            break;
        }
        let events = server.events();
        for (time_s, event) in events.iter().skip(seen_events) {
            match event {
                ControllerEvent::Refused(..) => {}
                other => println!("serve: t = {time_s:.3} s: {other:?}"),
            }
        }
        seen_events = events.len();
        let laser = server.dout(scene.laser_dout);
        if laser != laser_on {
            laser_on = laser;
            println!(
                "serve: t = {:.3} s: laser {}",
                server.sim_time_s(),
                if laser { "ON" } else { "OFF" }
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    server.shutdown();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_robot_and_laser_and_ignores_the_rest() {
        let text = "[robot]\nerror_seed = 9\nlink_error_mm = 0.2\nmodel = \"m6ib\"\n[laser]\ndout = 4\nspots = 7\n[camera.a]\nfov_deg = 40\n";
        let scene = parse_scene(text, Path::new("s.toml")).unwrap();
        assert_eq!(
            scene,
            ServeScene {
                error_seed: 9,
                link_error_mm: 0.2,
                zero_offset_deg: DEFAULT_ZERO_OFFSET_DEG,
                laser_dout: 4
            }
        );
        let empty = parse_scene("", Path::new("e.toml")).unwrap();
        assert_eq!(
            (empty.error_seed, empty.link_error_mm, empty.laser_dout),
            (0, 0.5, 1)
        );
    }

    #[test]
    fn bad_values_name_the_file_and_the_field() {
        let error =
            parse_scene("[robot]\nlink_error_mm = 50.0\n", Path::new("big.toml")).unwrap_err();
        assert_eq!(
            error.to_string(),
            "scene big.toml: [robot] link_error_mm = 50; accepted 0..10 mm"
        );
        let error = parse_scene("[robot]\nerror_seed = \"x\"\n", Path::new("t.toml")).unwrap_err();
        assert_eq!(error.to_string(), "scene t.toml is not valid for serve");
        assert!(
            format!("{error:#}").contains("invalid type: string"),
            "{error:#}"
        );
    }
}
