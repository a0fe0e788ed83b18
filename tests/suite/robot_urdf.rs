//! Arms from URDF: the M-6iB file against the hand-written ArcMate 100iB
//! table (forward kinematics to 1e-9 mm on 1,000 seeded joint sets, the data sheet's limits and
//! plate height), closed-form IK round trips on 1,000 seeded poses for each of the four
//! ROS-Industrial arms, the generalizations (flipped axes, rotated URDF frames, a wrist whose
//! origins slide along their axes, `flange` without `tool0`), and each refusal, made from the
//! M-6iB text.

use geoloop::robot::{
    ArmGeometry, BUILTIN_ROBOTS, JointLimits, Joints, RobotDescriptionError, RobotModel, Tool,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ARMS: [&str; 4] = ["m6ib", "lrmate200id7l", "m10ia", "m20ia"];

fn m6ib_text() -> &'static str {
    RobotModel::builtin_urdf("m6ib").unwrap()
}

/// The M-6iB text with one exact substring replaced (the substring must be there).
fn m6ib_with(old: &str, new: &str) -> String {
    let text = m6ib_text();
    assert!(text.contains(old), "{old:?} not in m6ib.urdf");
    text.replacen(old, new, 1)
}

fn position_error_mm(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
}

fn rotation_error_rad(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    a.rotation.angle_to(&b.rotation)
}

fn random_joints(rng: &mut ChaCha8Rng, limits: &JointLimits) -> Joints {
    [0, 1, 2, 3, 4, 5].map(|i| rng.random_range(limits.min_rad[i]..limits.max_rad[i]))
}

/// Random joints inside the limits, away from the three singularities, judged from the arm's
/// own joint positions: |sin J5| > sin 2 deg (wrist), the upper arm and the forearm (J3 to the
/// wrist centre) more than 3 deg from in line (elbow), the wrist centre 50 mm or more off J1's
/// axis (shoulder).
fn random_regular_joints(rng: &mut ChaCha8Rng, arm: &ArmGeometry, limits: &JointLimits) -> Joints {
    loop {
        let q = random_joints(rng, limits);
        let origins = arm.joint_origins_in_base(&q);
        let upper = (origins[2] - origins[1]).normalize();
        let fore = (origins[4] - origins[2]).normalize();
        let elbow_sin = upper.cross(&fore).norm();
        let wrist_off_axis_mm = origins[4].x.hypot(origins[4].y);
        if q[4].sin().abs() > 2f64.to_radians().sin()
            && elbow_sin > 3f64.to_radians().sin()
            && wrist_off_axis_mm > 50.0
        {
            return q;
        }
    }
}

fn a_tool() -> Tool {
    Tool {
        flange_from_tcp: Isometry3::from_parts(
            Translation3::new(12.0, -7.5, 230.0),
            UnitQuaternion::from_euler_angles(0.2, -0.4, 0.9),
        ),
        markers: Vec::new(),
    }
}

#[test]
fn m6ib_urdf_reproduces_the_builtin_arcmate_100ib_forward_kinematics() {
    let urdf = ArmGeometry::from_urdf_str(m6ib_text()).unwrap();
    let builtin = ArmGeometry::arcmate_100ib();
    let limits = JointLimits::arcmate_100ib();
    let tool = a_tool();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let (mut flange_mm, mut flange_rad, mut tcp_mm, mut tcp_rad) =
        (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for _ in 0..1000 {
        let q = random_joints(&mut rng, &limits);
        let (a, b) = (urdf.base_from_flange(&q), builtin.base_from_flange(&q));
        flange_mm = flange_mm.max(position_error_mm(&a, &b));
        flange_rad = flange_rad.max(rotation_error_rad(&a, &b));
        let (a, b) = (
            urdf.base_from_tcp(&q, &tool),
            builtin.base_from_tcp(&q, &tool),
        );
        tcp_mm = tcp_mm.max(position_error_mm(&a, &b));
        tcp_rad = tcp_rad.max(rotation_error_rad(&a, &b));
    }
    println!(
        "m6ib.urdf vs built-in ArcMate 100iB, 1000 joint sets: faceplate {flange_mm:.3e} mm {flange_rad:.3e} rad, tool point {tcp_mm:.3e} mm {tcp_rad:.3e} rad; tables equal: {}",
        urdf == builtin
    );
    assert!(flange_mm < 1e-9 && tcp_mm < 1e-9, "{flange_mm} {tcp_mm} mm");
    assert!(
        flange_rad < 1e-12 && tcp_rad < 1e-12,
        "{flange_rad} {tcp_rad} rad"
    );
    // Data sheet: the faceplate at zero joints sits at (865, 0, 700) mm in the world frame.
    let zero = urdf.base_from_flange(&[0.0; 6]).translation.vector;
    assert!(
        (zero - Vector3::new(865.0, 0.0, 700.0)).norm() < 1e-12,
        "{zero}"
    );
}

#[test]
fn m6ib_urdf_limits_match_the_data_sheet() {
    let model = RobotModel::builtin("m6ib").unwrap();
    assert_eq!(model.name, "m6ib");
    // Data sheet (degrees, deg/s); the URDF rounds radians to 4 decimals (0.006 deg).
    let min_deg = [-170.0, -90.0, -170.0, -190.0, -140.0, -360.0];
    let max_deg = [170.0, 160.0, 170.0, 190.0, 140.0, 360.0];
    let speed_deg_s = [150.0, 160.0, 170.0, 400.0, 400.0, 520.0];
    for i in 0..6 {
        assert!(
            (model.limits.min_rad[i].to_degrees() - min_deg[i]).abs() < 0.01,
            "J{}",
            i + 1
        );
        assert!(
            (model.limits.max_rad[i].to_degrees() - max_deg[i]).abs() < 0.01,
            "J{}",
            i + 1
        );
        let speed = model.limits.speed_rad_s[i].to_degrees();
        assert!((speed - speed_deg_s[i]).abs() < 0.01, "J{} {speed}", i + 1);
        // The ArcMate's rule: full speed in 0.25 s, stop from full speed in 0.08 s.
        let v = model.limits.speed_rad_s[i];
        assert!((model.limits.accel_rad_s2[i] * 0.25 - v).abs() < 1e-12);
        assert!((model.limits.stop_decel_rad_s2[i] * 0.08 - v).abs() < 1e-12);
    }
    // The world frame is 450 mm above the base plate, the wrist centre 1150 at zero joints.
    assert!((model.base_above_plate_mm() - 450.0).abs() < 1e-12);
    assert_eq!(model.joint_names[0], "joint_1");
    assert_eq!(model.joint_names[5], "joint_6");
}

#[test]
fn every_builtin_loads_and_the_arcmate_stays_the_hand_written_one() {
    for name in BUILTIN_ROBOTS {
        let model = RobotModel::builtin(name).unwrap();
        assert_eq!(model.name, name);
        assert_eq!(RobotModel::load(name).unwrap(), model);
    }
    let arcmate = RobotModel::builtin("ArcMate_100iB").unwrap();
    assert_eq!(arcmate.geometry, ArmGeometry::arcmate_100ib());
    assert_eq!(arcmate.limits, JointLimits::arcmate_100ib());
    assert!(RobotModel::builtin_urdf("arcmate_100ib").is_none());
    // Plate heights from the files' `base_link-base` joints (ROS-Industrial).
    for (name, height_mm) in [("lrmate200id7l", 330.0), ("m10ia", 450.0), ("m20ia", 525.0)] {
        let model = RobotModel::builtin(name).unwrap();
        assert!(
            (model.base_above_plate_mm() - height_mm).abs() < 1e-12,
            "{name}"
        );
    }
}

#[test]
fn urdf_file_and_text_give_the_same_model() {
    let folder = tempfile::tempdir().unwrap();
    let path = folder.path().join("lrmate.urdf");
    std::fs::write(&path, RobotModel::builtin_urdf("lrmate200id7l").unwrap()).unwrap();
    let from_file = RobotModel::from_urdf_file(&path).unwrap();
    let from_load = RobotModel::load(path.to_str().unwrap()).unwrap();
    let builtin = RobotModel::builtin("lrmate200id7l").unwrap();
    assert_eq!(from_file.geometry, builtin.geometry);
    assert_eq!(from_file.limits, builtin.limits);
    assert_eq!(from_file.name, "lrmate200id7l");
    assert_eq!(from_load, from_file);
}

/// IK round trips for one arm: every solution checked by FK, the nearest one equal to the
/// joints that made the pose. Returns (worst mm, worst rad, worst joint rad, solutions).
fn round_trips(
    arm: &ArmGeometry,
    limits: &JointLimits,
    seed: u64,
    count: usize,
) -> (f64, f64, f64, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut worst_mm, mut worst_rad, mut worst_joint_rad) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut solutions = 0;
    for _ in 0..count {
        let q = random_regular_joints(&mut rng, arm, limits);
        let target = arm.base_from_flange(&q);
        let all = arm.inverse_all(&target, limits).unwrap();
        assert!(!all.is_empty());
        solutions += all.len();
        for solution in &all {
            assert!(limits.contains(solution));
            let reached = arm.base_from_flange(solution);
            worst_mm = worst_mm.max(position_error_mm(&reached, &target));
            worst_rad = worst_rad.max(rotation_error_rad(&reached, &target));
        }
        let nearest = arm.inverse_nearest(&target, limits, &q).unwrap();
        for i in 0..6 {
            worst_joint_rad = worst_joint_rad.max((nearest[i] - q[i]).abs());
        }
    }
    (worst_mm, worst_rad, worst_joint_rad, solutions)
}

#[test]
fn ik_round_trips_1000_poses_on_each_of_the_four_arms() {
    for (k, name) in ARMS.iter().enumerate() {
        let model = RobotModel::builtin(name).unwrap();
        let (mm, rad, joint_rad, solutions) =
            round_trips(&model.geometry, &model.limits, 100 + k as u64, 1000);
        println!(
            "{name}: 1000 poses, {solutions} solutions: worst {mm:.3e} mm, {rad:.3e} rad; nearest solution vs generating joints {joint_rad:.3e} rad"
        );
        assert!(mm < 1e-6, "{name}: {mm} mm");
        assert!(rad < 1e-9, "{name}: {rad} rad");
        assert!(joint_rad < 1e-9, "{name}: {joint_rad} rad");
    }
}

#[test]
fn ik_round_trips_through_the_tool_point() {
    let model = RobotModel::builtin("m20ia").unwrap();
    let tool = a_tool();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..200 {
        let q = random_regular_joints(&mut rng, &model.geometry, &model.limits);
        let target = model.geometry.base_from_tcp(&q, &tool);
        let solved = model
            .geometry
            .inverse_tcp_nearest(&target, &tool, &model.limits, &q)
            .unwrap();
        let reached = model.geometry.base_from_tcp(&solved, &tool);
        assert!(position_error_mm(&reached, &target) < 1e-6);
        assert!(rotation_error_rad(&reached, &target) < 1e-9);
    }
}

#[test]
fn a_flipped_j3_axis_turns_j3_the_other_way_and_ik_follows() {
    let flipped_text = m6ib_with(
        "<child link=\"link_3\"/>\n    <axis xyz=\"0 -1 0\"/>",
        "<child link=\"link_3\"/>\n    <axis xyz=\"0 1 0\"/>",
    );
    let flipped = RobotModel::from_urdf_str(&flipped_text).unwrap();
    let builtin = ArmGeometry::arcmate_100ib();
    let q = [0.3, -0.4, 0.5, 0.6, -0.7, 0.8];
    let mirrored = [0.3, -0.4, -0.5, 0.6, -0.7, 0.8];
    let gap = position_error_mm(
        &flipped.geometry.base_from_flange(&mirrored),
        &builtin.base_from_flange(&q),
    );
    assert!(gap < 1e-9, "{gap}");
    let mut limits = flipped.limits.clone();
    limits.min_rad[2] = -2.9;
    limits.max_rad[2] = 2.9;
    let (mm, rad, joint_rad, _) = round_trips(&flipped.geometry, &limits, 31, 300);
    assert!(
        mm < 1e-6 && rad < 1e-9 && joint_rad < 1e-9,
        "{mm} {rad} {joint_rad}"
    );
}

#[test]
fn rotated_urdf_frames_give_the_same_arm() {
    // The M-6iB with link 1 onward turned by +90 deg about z: every later origin and axis is
    // written in the turned frames (x' = y, y' = -x), and the flange joint turns back.
    let text = m6ib_text()
        .replacen("<origin rpy=\"0 0 0\" xyz=\"0 0 0.450\"/>\n    <parent link=\"base_link\"/>\n    <child link=\"link_1\"/>",
            "<origin rpy=\"0 0 1.5707963267948966\" xyz=\"0 0 0.450\"/>\n    <parent link=\"base_link\"/>\n    <child link=\"link_1\"/>", 1)
        .replacen("<origin rpy=\"0 0 0\" xyz=\"0.150 0 0\"/>", "<origin rpy=\"0 0 0\" xyz=\"0 -0.150 0\"/>", 1)
        .replacen("<child link=\"link_2\"/>\n    <axis xyz=\"0 1 0\"/>", "<child link=\"link_2\"/>\n    <axis xyz=\"1 0 0\"/>", 1)
        .replacen("<child link=\"link_3\"/>\n    <axis xyz=\"0 -1 0\"/>", "<child link=\"link_3\"/>\n    <axis xyz=\"-1 0 0\"/>", 1)
        .replacen("<child link=\"link_4\"/>\n    <axis xyz=\"-1 0 0\"/>", "<child link=\"link_4\"/>\n    <axis xyz=\"0 1 0\"/>", 1)
        .replacen("<origin rpy=\"0 0 0\" xyz=\"0.615 0 0\"/>", "<origin rpy=\"0 0 0\" xyz=\"0 -0.615 0\"/>", 1)
        .replacen("<child link=\"link_5\"/>\n    <axis xyz=\"0 -1 0\"/>", "<child link=\"link_5\"/>\n    <axis xyz=\"-1 0 0\"/>", 1)
        .replacen("<origin rpy=\"0 0 0\" xyz=\"0.100 0 0\"/>", "<origin rpy=\"0 0 0\" xyz=\"0 -0.100 0\"/>", 1)
        .replacen("<child link=\"link_6\"/>\n    <axis xyz=\"-1 0 0\"/>", "<child link=\"link_6\"/>\n    <axis xyz=\"0 1 0\"/>", 1)
        .replacen("<origin rpy=\"0 0 0\" xyz=\"0 0 0\"/>\n    <parent link=\"link_6\"/>", "<origin rpy=\"0 0 -1.5707963267948966\" xyz=\"0 0 0\"/>\n    <parent link=\"link_6\"/>", 1);
    assert_eq!(
        text.matches("1.5707963267948966\"").count(),
        2,
        "both turns in place"
    );
    let turned = ArmGeometry::from_urdf_str(&text).unwrap();
    let builtin = ArmGeometry::arcmate_100ib();
    let limits = JointLimits::arcmate_100ib();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let (mut mm, mut rad) = (0.0_f64, 0.0_f64);
    for _ in 0..1000 {
        let q = random_joints(&mut rng, &limits);
        let (a, b) = (turned.base_from_flange(&q), builtin.base_from_flange(&q));
        mm = mm.max(position_error_mm(&a, &b));
        rad = rad.max(rotation_error_rad(&a, &b));
    }
    assert!(mm < 1e-9 && rad < 1e-12, "{mm} mm {rad} rad");
    let (mm, rad, joint_rad, _) = round_trips(&turned, &limits, 42, 200);
    assert!(
        mm < 1e-6 && rad < 1e-9 && joint_rad < 1e-9,
        "{mm} {rad} {joint_rad}"
    );
}

#[test]
fn a_wrist_whose_origins_slide_along_their_axes_is_still_spherical() {
    // J5's origin 40 mm along J5's axis (y), J6's 40 mm back: the axes still meet at one point.
    let text = m6ib_with("xyz=\"0.615 0 0\"", "xyz=\"0.615 0.040 0\"").replacen(
        "xyz=\"0.100 0 0\"",
        "xyz=\"0.100 -0.040 0\"",
        1,
    );
    let model = RobotModel::from_urdf_str(&text).unwrap();
    let builtin = ArmGeometry::arcmate_100ib();
    let q = [0.3, -0.4, 0.5, 0.6, -0.7, 0.8];
    let gap = position_error_mm(
        &model.geometry.base_from_flange(&q),
        &builtin.base_from_flange(&q),
    );
    assert!(gap < 1e-9, "{gap}");
    let (mm, rad, joint_rad, _) = round_trips(&model.geometry, &model.limits, 51, 300);
    assert!(
        mm < 1e-6 && rad < 1e-9 && joint_rad < 1e-9,
        "{mm} {rad} {joint_rad}"
    );
}

#[test]
fn flange_without_tool0_gets_the_ros_industrial_tool0_turn() {
    let start = m6ib_text().find("<!-- ROS-Industrial 'tool0'").unwrap();
    let end = m6ib_text().find("</robot>").unwrap();
    let text = format!("{}{}", &m6ib_text()[..start], &m6ib_text()[end..]);
    assert!(!text.contains("tool0"));
    let geometry = ArmGeometry::from_urdf_str(&text).unwrap();
    let builtin = ArmGeometry::arcmate_100ib();
    let q = [0.1, 0.2, -0.3, 0.4, 0.5, -0.6];
    let (a, b) = (geometry.base_from_flange(&q), builtin.base_from_flange(&q));
    assert!(position_error_mm(&a, &b) < 1e-12 && rotation_error_rad(&a, &b) < 1e-12);
}

// ---- Refusals: each names the joint (or the file, the link, the name) and what is accepted.

fn refusal(text: &str) -> RobotDescriptionError {
    RobotModel::from_urdf_str(text).unwrap_err()
}

fn assert_says(error: &RobotDescriptionError, parts: &[&str]) {
    let text = error.to_string();
    for part in parts {
        assert!(text.contains(part), "{part:?} missing from: {text}");
    }
}

#[test]
fn refuses_a_prismatic_joint() {
    let error = refusal(&m6ib_with(
        "<joint name=\"joint_3\" type=\"revolute\">",
        "<joint name=\"joint_3\" type=\"prismatic\">",
    ));
    assert!(
        matches!(&error, RobotDescriptionError::UnsupportedJoint { joint, .. } if joint == "joint_3"),
        "{error}"
    );
    assert_says(
        &error,
        &[
            "URDF text",
            "joint `joint_3` is prismatic",
            "accepted",
            "revolute joints (J1 to J6) and fixed joints",
        ],
    );
}

#[test]
fn refuses_a_continuous_joint() {
    let error = refusal(&m6ib_with(
        "<joint name=\"joint_6\" type=\"revolute\">",
        "<joint name=\"joint_6\" type=\"continuous\">",
    ));
    assert_says(
        &error,
        &[
            "joint `joint_6` is continuous",
            "no position limits",
            "revolute joints with <limit",
        ],
    );
}

#[test]
fn refuses_a_missing_joint() {
    // joint_6 made fixed: five revolute joints from base to tool0.
    let error = refusal(&m6ib_with(
        "<joint name=\"joint_6\" type=\"revolute\">",
        "<joint name=\"joint_6\" type=\"fixed\">",
    ));
    assert!(
        matches!(
            error,
            RobotDescriptionError::MissingJoint {
                found: 5,
                missing: 6,
                ..
            }
        ),
        "{error}"
    );
    assert_says(
        &error,
        &[
            "holds 5 revolute joints (joint_1, joint_2, joint_3, joint_4, joint_5)",
            "J6 is missing",
            "exactly 6 revolute joints",
        ],
    );
}

#[test]
fn refuses_a_chain_with_a_joint_taken_out() {
    // joint_6 removed: link_6 hangs from nothing, so tool0 is not below base.
    let start = m6ib_text().find("<joint name=\"joint_6\"").unwrap();
    let end = start + m6ib_text()[start..].find("</joint>").unwrap() + "</joint>".len();
    let text = format!("{}{}", &m6ib_text()[..start], &m6ib_text()[end..]);
    let error = refusal(&text);
    assert!(
        matches!(error, RobotDescriptionError::Disconnected { .. }),
        "{error}"
    );
    assert_says(
        &error,
        &[
            "`tool0` (tree root `link_6`)",
            "`base` (tree root `base_link`)",
        ],
    );
}

#[test]
fn refuses_a_seventh_revolute_joint() {
    let error = refusal(&m6ib_with(
        "<joint name=\"joint_6-flange\" type=\"fixed\">",
        "<joint name=\"joint_6-flange\" type=\"revolute\">\n    <axis xyz=\"0 0 1\"/>\n    <limit effort=\"0\" lower=\"-1\" upper=\"1\" velocity=\"1\"/>",
    ));
    assert_says(
        &error,
        &[
            "joint `joint_6-flange` is a 7th revolute joint",
            "exactly 6",
        ],
    );
}

#[test]
fn refuses_a_wrist_whose_axes_do_not_meet() {
    // J5's axis 20 mm above J4's.
    let error = refusal(&m6ib_with("xyz=\"0.615 0 0\"", "xyz=\"0.615 0 0.020\""));
    assert!(
        matches!(&error, RobotDescriptionError::WristNotSpherical { joint, index: 5, .. } if joint == "joint_5"),
        "{error}"
    );
    assert_says(
        &error,
        &[
            "joint `joint_5` (J5)",
            "passes 20.000000 mm from J4's axis",
            "must meet at one point",
        ],
    );
    // J6's axis 15 mm beside the point where J4 and J5 meet.
    let error = refusal(&m6ib_with("xyz=\"0.100 0 0\"", "xyz=\"0.100 0.015 0\""));
    assert!(
        matches!(&error, RobotDescriptionError::WristNotSpherical { joint, index: 6, .. } if joint == "joint_6"),
        "{error}"
    );
    assert_says(
        &error,
        &[
            "joint `joint_6` (J6)",
            "passes 15.000000 mm from the point where J4's and J5's axes meet",
        ],
    );
}

#[test]
fn refuses_axes_that_do_not_fit_the_family() {
    // J2 parallel to J1 instead of perpendicular.
    let error = refusal(&m6ib_with(
        "<child link=\"link_2\"/>\n    <axis xyz=\"0 1 0\"/>",
        "<child link=\"link_2\"/>\n    <axis xyz=\"0 0 1\"/>",
    ));
    assert!(
        matches!(&error, RobotDescriptionError::NotInFamily { joint, index: 2, .. } if joint == "joint_2"),
        "{error}"
    );
    assert_says(
        &error,
        &[
            "joint `joint_2` (J2) does not fit",
            "is not perpendicular to J1's axis",
            "they make 0.000000 deg",
            "needs J2 perpendicular to J1",
        ],
    );
    // J3 perpendicular to J2 instead of parallel.
    let error = refusal(&m6ib_with(
        "<child link=\"link_3\"/>\n    <axis xyz=\"0 -1 0\"/>",
        "<child link=\"link_3\"/>\n    <axis xyz=\"1 0 0\"/>",
    ));
    assert_says(
        &error,
        &[
            "joint `joint_3` (J3)",
            "is not parallel to J2's axis",
            "90.000000 deg",
        ],
    );
    // J1 tilted.
    let error = refusal(&m6ib_with(
        "<axis xyz=\"0 0 1\"/>",
        "<axis xyz=\"0 0.1 1\"/>",
    ));
    assert_says(
        &error,
        &["joint `joint_1` (J1)", "is not vertical", "(0, 0, +-1)"],
    );
    // A lateral offset at J3.
    let error = refusal(&m6ib_with("xyz=\"0 0 0.600\"", "xyz=\"0 0.030 0.600\""));
    assert_says(
        &error,
        &[
            "joint `joint_3` (J3)",
            "lateral offset y = 30.000000 mm",
            "y = 0 only",
        ],
    );
}

#[test]
fn refuses_text_that_does_not_parse() {
    let cut = &m6ib_text()[..m6ib_text().len() / 2];
    let error = refusal(cut);
    assert!(
        matches!(error, RobotDescriptionError::Parse { .. }),
        "{error}"
    );
    assert_says(&error, &["URDF text: not a readable URDF: "]);
    let error = refusal(
        "<robot name=\"x\"><joint name=\"j\" type=\"hinge\"><parent link=\"a\"/><child link=\"b\"/></joint></robot>",
    );
    assert!(
        matches!(error, RobotDescriptionError::Parse { .. }),
        "{error}"
    );
    let error = refusal("not xml at all");
    assert!(
        matches!(error, RobotDescriptionError::Parse { .. }),
        "{error}"
    );
}

#[test]
fn refuses_an_unknown_builtin_and_lists_the_accepted_names() {
    let error = RobotModel::builtin("m7ib").unwrap_err();
    assert!(
        matches!(error, RobotDescriptionError::UnknownBuiltin { .. }),
        "{error}"
    );
    assert_says(
        &error,
        &[
            "unknown built-in robot `m7ib`",
            "arcmate_100ib, m6ib, lrmate200id7l, m10ia, m20ia",
            "or a path to a .urdf file",
        ],
    );
    let error = RobotModel::load("m7ib").unwrap_err();
    assert!(
        matches!(error, RobotDescriptionError::UnknownBuiltin { .. }),
        "{error}"
    );
}

#[test]
fn refuses_a_missing_file_and_names_it() {
    let error = RobotModel::load("no/such/arm.urdf").unwrap_err();
    assert!(matches!(error, RobotDescriptionError::Io { .. }), "{error}");
    assert_says(
        &error,
        &["no/such/arm.urdf: cannot read the robot description"],
    );
}

#[test]
fn refuses_missing_frames() {
    let error = refusal(&m6ib_text().replace("\"base\"", "\"world\""));
    assert_says(
        &error,
        &[
            "robot `m6ib` has no link named `base`",
            "Fanuc's World frame",
        ],
    );
    let error = refusal(
        &m6ib_text()
            .replace("\"tool0\"", "\"tcp\"")
            .replace("\"flange\"", "\"plate\""),
    );
    assert_says(&error, &["no link named `tool0`", "or `flange`"]);
}

#[test]
fn refuses_bad_limits() {
    let error = refusal(&m6ib_with(
        "lower=\"-1.5707\" upper=\"2.7925\"",
        "lower=\"2.7925\" upper=\"-1.5707\"",
    ));
    assert_says(
        &error,
        &[
            "joint `joint_2` limit lower, upper = 2.7925, -1.5707",
            "lower < upper",
        ],
    );
    let error = refusal(&m6ib_with("velocity=\"9.0757\"", "velocity=\"0\""));
    assert_says(&error, &["joint `joint_6` limit velocity = 0", "positive"]);
    let error = refusal(&m6ib_with("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>"));
    assert_says(
        &error,
        &["joint `joint_1` axis xyz = \"0 0 0\"", "non-zero direction"],
    );
}

#[test]
fn refuses_a_moving_joint_under_base() {
    let error = refusal(&m6ib_with(
        "<joint name=\"base_link-base\" type=\"fixed\">",
        "<joint name=\"base_link-base\" type=\"revolute\">\n    <limit effort=\"0\" lower=\"-1\" upper=\"1\" velocity=\"1\"/>",
    ));
    assert!(
        matches!(error, RobotDescriptionError::MovingBase { .. }),
        "{error}"
    );
    assert_says(
        &error,
        &[
            "joint `base_link-base` (revolute) lies between `base` and the arm's chain",
            "fixed joints only",
        ],
    );
}

#[test]
fn refuses_a_link_with_two_parents() {
    let error = refusal(&m6ib_with(
        "<parent link=\"link_1\"/>\n    <child link=\"link_2\"/>",
        "<parent link=\"link_1\"/>\n    <child link=\"link_3\"/>",
    ));
    assert!(
        matches!(error, RobotDescriptionError::NotATree { .. }),
        "{error}"
    );
    assert_says(&error, &["link `link_3` is the child of joints"]);
}
