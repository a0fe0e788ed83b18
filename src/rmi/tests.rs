//! Packet tests: the wire shapes of Fanuc's documentation, and each parse refusal's message.

use super::*;

#[test]
fn packets_serialize_to_fanuc_shapes() {
    let connect = serde_json::to_string(&Communication::Connect).unwrap();
    assert_eq!(connect, r#"{"Communication":"FRC_Connect"}"#);
    let dout = serde_json::to_value(Command::WriteDout {
        port_number: 3,
        port_value: OnOff::On,
    })
    .unwrap();
    assert_eq!(
        dout,
        serde_json::json!({"Command": "FRC_WriteDOUT", "PortNumber": 3, "PortValue": "ON"})
    );
    let wait = serde_json::to_value(Instruction::WaitTime {
        sequence_id: 4,
        time: 0.5,
    })
    .unwrap();
    assert_eq!(
        wait,
        serde_json::json!({"Instruction": "FRC_WaitTime", "SequenceID": 4, "Time": 0.5})
    );
}

#[test]
fn joint_angle_carries_the_j2_j3_coupling() {
    let joints = [0.0, 30f64.to_radians(), 10f64.to_radians(), 0.0, 0.0, 0.0];
    let wire = JointAngle::from_joints(&joints);
    assert!((wire.j2 - 30.0).abs() < 1e-12);
    assert!((wire.j3 - (-20.0)).abs() < 1e-12, "{}", wire.j3);
    let back = wire.to_joints();
    for i in 0..6 {
        assert!((back[i] - joints[i]).abs() < 1e-15);
    }
}

#[test]
fn parse_accepts_a_jrep_with_defaults() {
    let line = r#"{"Instruction":"FRC_JointMotionJRep","SequenceID":1,"JointAngle":{"J1":1,"J2":2,"J3":3,"J4":4,"J5":5,"J6":6},"SpeedType":"Percent","Speed":50,"TermType":"FINE"}"#;
    let Request::Instruction(Instruction::JointMotionJRep {
        sequence_id,
        joint_angle,
        term_value,
        ..
    }) = parse_request(line).unwrap()
    else {
        panic!("not a JRep");
    };
    assert_eq!(
        (sequence_id, joint_angle.j6, joint_angle.j9, term_value),
        (1, 6.0, 0.0, 0)
    );
}

#[test]
fn parse_refusals_name_what_was_wrong() {
    let garbled = parse_request("{not json").unwrap_err();
    assert_eq!(garbled.error_id(), error_id::GARBLED);
    assert!(
        garbled
            .to_string()
            .starts_with("garbled packet: key must be a string"),
        "{garbled}"
    );
    let array = parse_request("[1,2]").unwrap_err();
    assert_eq!(
        array.to_string(),
        "garbled packet: a JSON array is not an object; expected one JSON object such as {\"Command\":\"FRC_GetStatus\"}"
    );
    let unknown = parse_request(r#"{"Command":"FRC_Dance"}"#).unwrap_err();
    assert_eq!(unknown.error_id(), error_id::UNKNOWN_PACKET);
    assert!(
        unknown
            .to_string()
            .starts_with("unknown packet Command:FRC_Dance"),
        "{unknown}"
    );
    let no_family = parse_request(r#"{"Hello":1}"#).unwrap_err();
    assert!(
        no_family
            .to_string()
            .starts_with("unknown packet none:{\"Hello\":1}"),
        "{no_family}"
    );
    let missing = parse_request(r#"{"Instruction":"FRC_WaitTime","SequenceID":3}"#).unwrap_err();
    assert_eq!(missing.error_id(), error_id::BAD_FIELD);
    assert!(matches!(
        missing,
        ParseError::BadField {
            sequence_id: Some(3),
            ..
        }
    ));
    assert_eq!(
        missing.to_string(),
        "Instruction:FRC_WaitTime has a missing or bad field: missing field `Time`"
    );
}

#[test]
fn reply_parse_reads_error_id_and_text() {
    let reply = Reply::parse(
        r#"{"Instruction":"FRC_WaitTime","ErrorID":111,"SequenceID":5,"ErrorText":"gap"}"#,
    )
    .unwrap();
    assert_eq!(
        (reply.error_id, reply.sequence_id, reply.error_text.as_str()),
        (111, Some(5), "gap")
    );
    assert!(Reply::parse("[]").is_none());
}
