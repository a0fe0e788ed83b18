//! `geoloop serve` as a user runs it: the real binary on free ports, its whole twin cell driven
//! by the RMI client; its refusals are logged on stderr, the laser's DOUT on stdout.

use std::io::{BufRead, BufReader, Read};
use std::net::SocketAddr;
use std::process::{Command, Stdio};
use std::sync::mpsc::channel;
use std::time::Duration;

use geoloop::rmi::{ClientConfig, RmiClient, Term};

#[test]
fn serve_drives_the_twin_and_logs_refusals() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_geoloop"))
        .args([
            "serve",
            "scenes/sphere_square30.toml",
            "--port",
            "0",
            "--http-port",
            "0",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (sender, lines) = channel();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    std::thread::spawn(move || {
        for line in stdout.lines().map_while(Result::ok) {
            let _ = sender.send(line);
        }
    });
    let next = || lines.recv_timeout(Duration::from_secs(300)).unwrap();
    let first = next();
    assert!(
        first.contains("laser on DOUT[1], torch on DOUT[2]"),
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
    while next() != "serve: ready" {}

    let mut client = RmiClient::connect(addr, ClientConfig::default()).unwrap();
    client.initialize().unwrap();
    client.write_dout(1, true).unwrap();
    let mut target = client.read_joints().unwrap();
    target[0] += 0.05;
    client.joint_motion(&target, 100.0, Term::Fine).unwrap();
    client.wait_all().unwrap();
    let reached = client.read_joints().unwrap();
    assert!(
        (reached[0] - target[0]).abs() < 1e-3,
        "{reached:?} vs {target:?}"
    );
    let reply = client.send_raw_line("{\"Command\":\"FRC_Dance\"}").unwrap();
    assert_ne!(reply.error_id, 0);
    client.disconnect().unwrap();

    let mut seen = Vec::new();
    while !seen
        .iter()
        .any(|l: &String| l.starts_with("serve: session ended"))
    {
        seen.push(next());
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(seen.iter().any(|l| l.ends_with("laser ON")), "{seen:?}");
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert!(
        stderr.contains(
            "serve: refused Command:Unknown (ErrorID 2556941): unknown packet Command:FRC_Dance"
        ),
        "{stderr}"
    );
}
