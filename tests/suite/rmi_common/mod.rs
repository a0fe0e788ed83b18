//! Shared helpers of the RMI loopback tests: a twin controller on ephemeral ports driving a
//! kinematic arm, and a client connected to it.

#![allow(dead_code)]

use std::time::{Duration, Instant};

use geoloop::rmi::{ClientConfig, RmiClient};
use geoloop::robot::{JointLimits, Joints};
use geoloop::sim::controller::{KinematicArm, RmiServer, ServerConfig};

pub fn server(speedup: f64) -> RmiServer {
    server_at(speedup, [0.0; 6])
}

pub fn server_at(speedup: f64, joints: Joints) -> RmiServer {
    let mut config = ServerConfig::ephemeral(speedup);
    config.controller.initial_joints = joints;
    let drive = KinematicArm::new(JointLimits::arcmate_100ib(), joints);
    RmiServer::start(config, Box::new(drive)).unwrap()
}

pub fn client(server: &RmiServer) -> RmiClient {
    let config = ClientConfig {
        motion_timeout: Duration::from_secs(30),
        ..ClientConfig::default()
    };
    RmiClient::connect(server.startup_addr(), config).unwrap()
}

/// Wait until the server's simulated clock has advanced by `seconds`.
pub fn wait_sim(server: &RmiServer, seconds: f64) {
    let start = server.sim_time_s();
    let deadline = Instant::now() + Duration::from_secs(10);
    while server.sim_time_s() < start + seconds {
        assert!(Instant::now() < deadline, "simulated time stalled");
        std::thread::sleep(Duration::from_millis(1));
    }
}
