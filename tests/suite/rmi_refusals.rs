//! Every bad RMI input is refused with a non-zero ErrorID and moves nothing (one test
//! each), and the server survives seeded garbage.

use crate::rmi_common;

use geoloop::rmi::{Reply, RmiClient, Term, error_id};
use geoloop::sim::controller::RmiServer;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rmi_common::{client, server, wait_sim};
use serde_json::json;

const START: [f64; 6] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];

fn setup(initialize: bool) -> (RmiServer, RmiClient) {
    let server = rmi_common::server_at(f64::INFINITY, START);
    let mut client = client(&server);
    if initialize {
        client.initialize().unwrap();
    }
    (server, client)
}

fn jrep(sequence_id: u32, j1_deg: f64) -> String {
    json!({
        "Instruction": "FRC_JointMotionJRep", "SequenceID": sequence_id,
        "JointAngle": {"J1": j1_deg, "J2": 0.0, "J3": 0.0, "J4": 0.0, "J5": 0.0, "J6": 0.0},
        "SpeedType": "Percent", "Speed": 100, "TermType": "FINE", "TermValue": 0
    })
    .to_string()
}

/// Send `line`, expect a refusal with `code` whose text contains `text`, then check that the
/// arm has not moved after 0.2 s of simulated time.
fn assert_refused_without_motion(
    server: &RmiServer,
    client: &mut RmiClient,
    line: &str,
    code: u32,
    text: &str,
) -> Reply {
    let before = server.joints();
    let reply = client.send_raw_line(line).unwrap();
    assert_eq!(reply.error_id, code, "{reply:?}");
    assert!(
        reply.error_text.contains(text),
        "{:?} lacks {text:?}",
        reply.error_text
    );
    wait_sim(server, 0.2);
    assert_eq!(server.joints(), before, "the arm moved");
    assert!(server.velocities().iter().all(|v| *v == 0.0));
    reply
}

#[test]
fn malformed_json_is_refused() {
    let (server, mut client) = setup(true);
    let reply = assert_refused_without_motion(
        &server,
        &mut client,
        r#"{"Instruction":"FRC_JointMotionJRep","#,
        error_id::GARBLED,
        "garbled packet: EOF while parsing",
    );
    assert_eq!(
        (reply.family.as_str(), reply.name.as_str()),
        ("Command", "Unknown")
    );
}

#[test]
fn unknown_packet_is_refused() {
    let (server, mut client) = setup(true);
    let reply = assert_refused_without_motion(
        &server,
        &mut client,
        r#"{"Instruction":"FRC_Teleport","SequenceID":1}"#,
        error_id::UNKNOWN_INSTRUCTION,
        "unknown packet Instruction:FRC_Teleport",
    );
    // The manual's answer: {"Instruction": "Unknown", "SequenceID": n}.
    assert_eq!(
        (
            reply.family.as_str(),
            reply.name.as_str(),
            reply.sequence_id
        ),
        ("Instruction", "Unknown", Some(1))
    );
    assert_refused_without_motion(
        &server,
        &mut client,
        r#"{"Motion":"go"}"#,
        error_id::UNKNOWN_PACKET,
        "unknown packet none:",
    );
}

#[test]
fn missing_fields_are_refused() {
    let (server, mut client) = setup(true);
    let line = r#"{"Instruction":"FRC_JointMotionJRep","SequenceID":1,"SpeedType":"Percent","Speed":50,"TermType":"FINE"}"#;
    let reply = assert_refused_without_motion(
        &server,
        &mut client,
        line,
        error_id::BAD_FIELD,
        "missing field `JointAngle`",
    );
    assert_eq!(reply.sequence_id, Some(1));
    let line = r#"{"Command":"FRC_WriteDOUT","PortNumber":1}"#;
    assert_refused_without_motion(
        &server,
        &mut client,
        line,
        error_id::BAD_FIELD,
        "missing field `PortValue`",
    );
    // The refused instruction did not use up its SequenceID: 1 is accepted and completes.
    let done = client.send_raw_line(&jrep(1, 5.0)).unwrap();
    assert_eq!(
        (done.name.as_str(), done.error_id, done.sequence_id),
        ("FRC_JointMotionJRep", 0, Some(1))
    );
    assert!((server.joints()[0] - 5f64.to_radians()).abs() < 1e-12);
}

/// Send a motion the arm cannot make: as a real controller, the twin raises an alarm
/// (unsolicited FRC_SystemFault with its SequenceID, the instruction not answered), RMI is
/// held, FRC_ReadError names `alarm` and `text`, and the arm has not moved; the robust start
/// recovers.
fn assert_alarm_without_motion(
    server: &RmiServer,
    client: &mut RmiClient,
    line: &str,
    alarm: &str,
    text: &str,
) {
    let before = server.joints();
    let reply = client.send_raw_line(line).unwrap();
    assert_eq!(
        (
            reply.family.as_str(),
            reply.name.as_str(),
            reply.sequence_id
        ),
        ("Communication", "FRC_SystemFault", Some(1)),
        "{reply:?}"
    );
    let errors = client.read_errors(5).unwrap();
    assert!(
        errors
            .iter()
            .any(|e| e.starts_with(alarm) && e.contains(text)),
        "{errors:?} lacks {alarm:?} with {text:?}"
    );
    let held = client.send_raw_line(&jrep(2, 1.0)).unwrap();
    assert_eq!(held.error_id, error_id::HOLD, "{held:?}");
    wait_sim(server, 0.2);
    assert_eq!(server.joints(), before, "the arm moved");
    client.start().unwrap();
}

#[test]
fn joints_out_of_range_raise_a_limit_alarm() {
    let (server, mut client) = setup(true);
    assert_alarm_without_motion(
        &server,
        &mut client,
        &jrep(1, 200.0),
        "MOTN-017 Limit error",
        "J1 target 200.0000 deg (ROS-Industrial convention) is outside its limits -170.0..170.0 deg",
    );
    // Fanuc J3 = -150 with J2 = 30 is J3 = -120 for us: inside; J3 = -190 + 10 = -180: outside.
    let line = json!({
        "Instruction": "FRC_JointMotionJRep", "SequenceID": 1,
        "JointAngle": {"J1": 0.0, "J2": 10.0, "J3": -190.0, "J4": 0.0, "J5": 0.0, "J6": 0.0},
        "SpeedType": "Percent", "Speed": 100, "TermType": "FINE"
    });
    assert_alarm_without_motion(
        &server,
        &mut client,
        &line.to_string(),
        "MOTN-017 Limit error",
        "J3 target -180.0000 deg",
    );
}

#[test]
fn an_unreachable_cartesian_target_raises_an_alarm() {
    let (server, mut client) = setup(true);
    let line = json!({
        "Instruction": "FRC_JointMotion", "SequenceID": 1,
        "Configuration": {"UToolNumber": 1, "UFrameNumber": 0, "Front": 1, "Up": 1, "Left": 0, "Flip": 0, "Turn4": 0, "Turn5": 0, "Turn6": 0},
        "Position": {"X": 3000.0, "Y": 0.0, "Z": 500.0, "W": 180.0, "P": 0.0, "R": 0.0},
        "SpeedType": "Percent", "Speed": 50, "TermType": "FINE"
    });
    assert_alarm_without_motion(
        &server,
        &mut client,
        &line.to_string(),
        "MOTN-018 Position not reachable",
        "is out of reach",
    );
    let linear = json!({
        "Instruction": "FRC_LinearMotion", "SequenceID": 1,
        "Position": {"X": 3000.0, "Y": 0.0, "Z": 500.0, "W": 180.0, "P": 0.0, "R": 0.0},
        "SpeedType": "mmSec", "Speed": 100, "TermType": "FINE"
    });
    assert_alarm_without_motion(
        &server,
        &mut client,
        &linear.to_string(),
        "MOTN-018 Position not reachable",
        "is out of reach",
    );
}

#[test]
fn sequence_gap_is_refused() {
    let (server, mut client) = setup(true);
    assert_refused_without_motion(
        &server,
        &mut client,
        &jrep(2, 10.0),
        error_id::SEQUENCE_GAP,
        "SequenceID 2 out of order; expected 1",
    );
}

#[test]
fn instruction_before_initialize_is_refused() {
    let (server, mut client) = setup(false);
    assert_refused_without_motion(
        &server,
        &mut client,
        &jrep(1, 10.0),
        error_id::NOT_INITIALIZED,
        "instruction before FRC_Initialize",
    );
}

#[test]
fn ninth_instruction_in_flight_is_refused() {
    let server = rmi_common::server_at(1.0, START);
    let mut client = client(&server);
    client.initialize().unwrap();
    for _ in 0..8 {
        client.wait_time(1000.0).unwrap();
    }
    assert_eq!(client.in_flight(), 8);
    assert_refused_without_motion(
        &server,
        &mut client,
        &jrep(9, 10.0),
        error_id::QUEUE_FULL,
        "8 instructions already in flight",
    );
    client.abort().unwrap();
    wait_sim(&server, 0.1);
    assert_eq!(server.joints(), START);
}

#[test]
fn too_long_line_is_refused_and_the_session_goes_on() {
    let (server, mut client) = setup(true);
    let long = format!(
        "{{\"Command\":\"FRC_GetStatus\",\"Pad\":\"{}\"}}",
        "x".repeat(10_000)
    );
    assert_refused_without_motion(
        &server,
        &mut client,
        &long,
        error_id::GARBLED,
        "line longer than 4096 bytes",
    );
    assert_eq!(client.status().unwrap().next_sequence_id, 1);
}

#[test]
fn startup_port_refuses_everything_but_connect() {
    use std::io::{BufRead, BufReader, Write};
    let server = server(f64::INFINITY);
    let mut stream = std::net::TcpStream::connect(server.startup_addr()).unwrap();
    stream
        .write_all(b"{\"Command\":\"FRC_GetStatus\"}\r\n")
        .unwrap();
    let mut line = String::new();
    BufReader::new(stream).read_line(&mut line).unwrap();
    let reply = Reply::parse(line.trim_end()).unwrap();
    assert_eq!(reply.error_id, error_id::UNKNOWN_PACKET);
    assert_eq!(
        reply.error_text,
        "the startup port only answers FRC_Connect"
    );
}

#[test]
fn a_second_client_is_never_answered_by_default_or_refused_when_switched() {
    use geoloop::rmi::{ClientConfig, RmiError};
    use geoloop::sim::controller::{ControllerBehaviour, SecondConnect, ServerConfig};
    let server = server(f64::INFINITY);
    let mut first = client(&server);
    first.status().unwrap();
    let quick = ClientConfig {
        reply_timeout: std::time::Duration::from_millis(300),
        ..ClientConfig::default()
    };
    // As a real R-30iB may do: accepted, never answered.
    let error = RmiClient::connect(server.startup_addr(), quick).unwrap_err();
    assert!(matches!(error, RmiError::Timeout { .. }), "{error}");
    first.status().unwrap();
    let mut config = ServerConfig::ephemeral(f64::INFINITY);
    config.controller.behaviour = ControllerBehaviour {
        second_connect: SecondConnect::Refuse,
        ..ControllerBehaviour::default()
    };
    let drive = geoloop::sim::controller::KinematicArm::new(
        geoloop::robot::JointLimits::arcmate_100ib(),
        [0.0; 6],
    );
    let refusing = RmiServer::start(config, Box::new(drive)).unwrap();
    let mut held = client(&refusing);
    held.status().unwrap();
    let error = RmiClient::connect(refusing.startup_addr(), quick).unwrap_err();
    assert!(
        error
            .to_string()
            .contains("ErrorID 2556954: another client holds the session"),
        "{error}"
    );
}

#[test]
fn seeded_garbage_never_kills_the_server_or_moves_the_arm() {
    let (server, mut client) = setup(true);
    let mut rng = ChaCha8Rng::seed_from_u64(55);
    let pieces = [
        "{",
        "}",
        "\"Instruction\"",
        "\"Command\"",
        ":",
        ",",
        "\"FRC_JointMotionJRep\"",
        "\"SequenceID\"",
        "1e999",
        "-1",
        "\"JointAngle\"",
        "{\"J1\":1}",
        "null",
        "[",
        "]",
        "\"Speed\"",
        "\u{e9}",
        "\"FRC_WaitTime\"",
        "\"Time\"",
        "NaN",
    ];
    for _ in 0..300 {
        let n = rng.random_range(1..12);
        let line: String = (0..n)
            .map(|_| pieces[rng.random_range(0..pieces.len())])
            .collect();
        let reply = client.send_raw_line(&line);
        if let Ok(reply) = reply {
            assert_ne!(reply.error_id, 0, "accepted garbage {line:?}");
        }
    }
    assert_eq!(server.joints(), START);
    let status = client.status().unwrap();
    assert_eq!(status.next_sequence_id, 1);
    client.joint_motion(&[0.0; 6], 100.0, Term::Fine).unwrap();
    client.wait_all().unwrap();
    assert_eq!(server.joints(), [0.0; 6]);
}
