//! `geoloop serve` as a user runs it: the real binary on free ports, driven by the RMI client;
//! its refusals are logged on stderr, the laser's DOUT on stdout.

use std::io::{BufRead, BufReader, Read};
use std::net::SocketAddr;
use std::process::{Command, Stdio};

use geoloop::rmi::{ClientConfig, RmiClient, Term};

#[test]
fn serve_drives_the_twin_and_logs_refusals() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        "[robot]\nerror_seed = 3\n[laser]\ndout = 5\n[other]\nx = 1\n",
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args([
            "serve",
            scene.to_str().unwrap(),
            "--port",
            "0",
            "--speedup",
            "50",
            "--exit-after-s",
            "1.5",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert!(
        first.contains("laser on DOUT[5], true arm seed 3"),
        "{first}"
    );
    let addr: SocketAddr = first
        .split("controller on ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let mut client = RmiClient::connect(addr, ClientConfig::default()).unwrap();
    client.initialize().unwrap();
    client.write_dout(5, true).unwrap();
    client
        .joint_motion(&[0.1, 0.0, 0.0, 0.0, 0.0, 0.0], 100.0, Term::Fine)
        .unwrap();
    client.wait_all().unwrap();
    let reply = client.send_raw_line("{\"Command\":\"FRC_Dance\"}").unwrap();
    assert_ne!(reply.error_id, 0);
    client.disconnect().unwrap();
    let status = child.wait().unwrap();
    assert!(status.success());
    let mut rest = String::new();
    stdout.read_to_string(&mut rest).unwrap();
    assert!(rest.contains("laser ON"), "{rest}");
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert!(
        stderr.contains(
            "serve: refused Command:FRC_Dance (ErrorID 101): unknown packet Command:FRC_Dance"
        ),
        "{stderr}"
    );
}
