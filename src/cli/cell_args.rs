//! The real cell's arguments, checked before anything opens (`geoloop run --job`, `geoloop
//! console --job`).

use std::net::{SocketAddr, ToSocketAddrs};

use anyhow::Context;

use crate::rmi::DEFAULT_STARTUP_PORT;
use crate::scene::Job;

/// Refuse, before anything opens, camera URIs that are not one per camera of `job` and a speed
/// override outside 1 ..= 100 percent.
pub fn check_cell_args(
    job: &Job,
    cameras: &[String],
    speed_override: Option<u32>,
) -> anyhow::Result<()> {
    if cameras.len() != job.cameras.len() {
        anyhow::bail!(
            "{} --camera URI(s) given, the job {} describes {} camera(s): give one per [[camera]] table, in order",
            cameras.len(),
            job.file.display(),
            job.cameras.len()
        );
    }
    if let Some(percent) = speed_override
        && !(1..=100).contains(&percent)
    {
        anyhow::bail!("--speed-override {percent}: accepted 1 ..= 100 (percent)");
    }
    Ok(())
}

/// `HOST[:PORT]` (default port 16001, the RMI startup port) into one socket address.
pub fn robot_address(robot: &str) -> anyhow::Result<SocketAddr> {
    let with_port = if robot
        .rsplit_once(':')
        .is_some_and(|(_, p)| p.parse::<u16>().is_ok())
    {
        robot.to_owned()
    } else {
        format!("{robot}:{DEFAULT_STARTUP_PORT}")
    };
    with_port
        .to_socket_addrs()
        .with_context(|| format!("--robot {robot}: not a host name or address (HOST[:PORT])"))?
        .next()
        .with_context(|| format!("--robot {robot}: the name resolves to no address"))
}
