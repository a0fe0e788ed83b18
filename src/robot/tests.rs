//! Kinematics tests: numbers from the data sheet (faceplate at zero), analytic geometry, an
//! independent method (finite differences for the Jacobian) and seeded random round trips.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

fn nominal() -> (ArmGeometry, JointLimits) {
    (ArmGeometry::arcmate_100ib(), JointLimits::arcmate_100ib())
}

fn position_error_mm(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
}

fn rotation_error_rad(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    a.rotation.angle_to(&b.rotation)
}

/// Random joints inside the limits, away from the wrist singularity (|J5| > 2 deg) and the
/// elbow's stretched/folded poses, where closed forms lose digits by construction.
fn random_regular_joints(rng: &mut ChaCha8Rng, limits: &JointLimits) -> Joints {
    loop {
        let q: Joints =
            [0, 1, 2, 3, 4, 5].map(|i| rng.random_range(limits.min_rad[i]..limits.max_rad[i]));
        // Elbow: t3 - delta away from 0 and pi (delta = atan2(369000, 60000)).
        let delta = 369000.0_f64.atan2(60000.0);
        let elbow = (q[2] - delta).sin().abs();
        if q[4].sin().abs() > 2f64.to_radians().sin() && elbow > 0.05 {
            return q;
        }
    }
}

#[test]
fn faceplate_at_zero_is_865_0_700() {
    let (arm, _) = nominal();
    let flange = arm.base_from_flange(&[0.0; 6]);
    let p = flange.translation.vector;
    assert!((p - Vector3::new(865.0, 0.0, 700.0)).norm() < 1e-12, "{p}");
    // Faceplate z out along base +x, x up: W, P, R = 180, -90, 0.
    let z = flange.rotation * Vector3::z();
    let x = flange.rotation * Vector3::x();
    assert!((z - Vector3::x()).norm() < 1e-12, "{z}");
    assert!((x - Vector3::z()).norm() < 1e-12, "{x}");
    // 1150 mm above the base plate.
    assert!((p.z + BASE_ABOVE_PLATE_MM - 1150.0).abs() < 1e-12);
}

#[test]
fn wrist_centre_reaches_1373_mm() {
    // Data sheet: the wrist centre reaches 1373 mm from J1's axis. Stretched (J3 = delta, the
    // forearm in line with the upper arm) and level (J2 = 90 deg), it sits at 150 + 600 +
    // hypot(615, 100) = 1373.08 mm on the x axis, at J2's height.
    let (arm, _) = nominal();
    let delta = 369000.0_f64.atan2(60000.0);
    let stretched_level = [0.0, std::f64::consts::FRAC_PI_2, delta, 0.0, 0.0, 0.0];
    let wrist = arm.joint_origins_in_base(&stretched_level)[4];
    assert!(
        (wrist - Point3::new(1373.0, 0.0, 0.0)).norm() < 0.1,
        "{wrist}"
    );
    let expected = 150.0 + 600.0 + 615.0_f64.hypot(100.0);
    assert!(
        (wrist.x - expected).abs() < 1e-9 && wrist.z.abs() < 1e-9,
        "{wrist}"
    );
}

#[test]
fn fanuc_j3_zero_keeps_the_forearm_level() {
    let (arm, _) = nominal();
    for j2_deg in [-60.0, -10.0, 0.0, 25.0, 70.0] {
        let joints = joints_from_fanuc_deg(&[10.0, j2_deg, 0.0, 0.0, 30.0, 0.0]);
        let origins = arm.joint_origins_in_base(&joints);
        let forearm = origins[4] - origins[3];
        assert!(forearm.z.abs() < 1e-9, "J2 {j2_deg}: forearm {forearm}");
        let back = fanuc_deg_from_joints(&joints);
        assert!((back[1] - j2_deg).abs() < 1e-12 && back[2].abs() < 1e-12);
    }
    // Fanuc J3 = 30 lifts the forearm 30 deg above the horizon whatever J2 is.
    let joints = joints_from_fanuc_deg(&[0.0, 40.0, 30.0, 0.0, 0.0, 0.0]);
    let origins = arm.joint_origins_in_base(&joints);
    let forearm = origins[4] - origins[3];
    let elevation_deg = forearm.z.atan2(forearm.x).to_degrees();
    assert!((elevation_deg - 30.0).abs() < 1e-9, "{elevation_deg}");
}

#[test]
fn xyzwpr_round_trip_and_zero_pose_reads_180_minus90_0() {
    let (arm, _) = nominal();
    let reading = XyzWpr::from_isometry(&arm.base_from_flange(&[0.0; 6]));
    assert!((reading.x_mm - 865.0).abs() < 1e-9 && (reading.z_mm - 700.0).abs() < 1e-9);
    assert!((reading.w_deg.abs() - 180.0).abs() < 1e-6, "{reading}");
    assert!((reading.p_deg + 90.0).abs() < 1e-6, "{reading}");
    let pose = Isometry3::from_parts(
        Translation3::new(1.0, 2.0, 3.0),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
    );
    let back = XyzWpr::from_isometry(&pose).to_isometry();
    assert!(position_error_mm(&pose, &back) < 1e-12 && rotation_error_rad(&pose, &back) < 1e-12);
    // W about x first, then P about y, then R about z.
    let w_only = XyzWpr {
        x_mm: 0.0,
        y_mm: 0.0,
        z_mm: 0.0,
        w_deg: 90.0,
        p_deg: 0.0,
        r_deg: 0.0,
    };
    let y_image = w_only.to_isometry().rotation * Vector3::y();
    assert!((y_image - Vector3::z()).norm() < 1e-12);
}

#[test]
fn fk_ik_round_trip_10000_seeded_poses() {
    let (arm, limits) = nominal();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut worst_mm = 0.0_f64;
    let mut worst_rad = 0.0_f64;
    let mut worst_joint_rad = 0.0_f64;
    for _ in 0..10_000 {
        let q = random_regular_joints(&mut rng, &limits);
        let target = arm.base_from_flange(&q);
        let all = arm.inverse_all(&target, &limits).unwrap();
        assert!(!all.is_empty());
        for solution in &all {
            assert!(limits.contains(solution));
            let reached = arm.base_from_flange(solution);
            worst_mm = worst_mm.max(position_error_mm(&reached, &target));
            worst_rad = worst_rad.max(rotation_error_rad(&reached, &target));
        }
        let start: Joints = [0, 1, 2, 3, 4, 5].map(|i| q[i] + rng.random_range(-1e-3..1e-3));
        let nearest = arm.inverse_nearest(&target, &limits, &start).unwrap();
        for i in 0..6 {
            worst_joint_rad = worst_joint_rad.max((nearest[i] - q[i]).abs());
        }
    }
    println!(
        "10000 round trips: worst {worst_mm:.3e} mm, {worst_rad:.3e} rad, joints {worst_joint_rad:.3e} rad"
    );
    assert!(worst_mm < 1e-9, "position {worst_mm} mm");
    assert!(worst_rad < 1e-9, "rotation {worst_rad} rad");
    assert!(worst_joint_rad < 1e-9, "joints {worst_joint_rad} rad");
}

#[test]
fn ik_finds_eight_configurations_for_a_central_pose() {
    let (arm, _) = nominal();
    // Wide limits so that every configuration survives; count distinct raw configurations.
    let mut wide = JointLimits::arcmate_100ib();
    wide.min_rad = [-std::f64::consts::PI - 1e-9; 6];
    wide.max_rad = [std::f64::consts::PI + 1e-9; 6];
    let q = [0.3, -0.6, -0.2, 0.5, -0.7, 0.9];
    let target = arm.base_from_flange(&q);
    let all = arm.inverse_all(&target, &wide).unwrap();
    assert!(all.len() >= 8, "{} solutions", all.len());
    for s in &all {
        let reached = arm.base_from_flange(s);
        assert!(position_error_mm(&reached, &target) < 1e-9);
        assert!(rotation_error_rad(&reached, &target) < 1e-9);
    }
}

#[test]
fn ik_honours_limits_and_nearest_choice() {
    let (arm, limits) = nominal();
    // J6 at 300 deg: inside +-360; the -60 deg variant too. The nearest to 290 deg is 300.
    let q = [0.1, 0.2, 0.3, 0.4, 0.5, 300f64.to_radians()];
    let target = arm.base_from_flange(&q);
    let near_300 = arm
        .inverse_nearest(
            &target,
            &limits,
            &[0.1, 0.2, 0.3, 0.4, 0.5, 290f64.to_radians()],
        )
        .unwrap();
    assert!((near_300[5] - q[5]).abs() < 1e-9);
    let near_minus60 = arm
        .inverse_nearest(
            &target,
            &limits,
            &[0.1, 0.2, 0.3, 0.4, 0.5, -50f64.to_radians()],
        )
        .unwrap();
    assert!((near_minus60[5] - (-60f64).to_radians()).abs() < 1e-9);
    // Tight J1 limits exclude every solution: the error names J1.
    let mut tight = limits.clone();
    tight.min_rad[0] = 1.0;
    tight.max_rad[0] = 1.1;
    let error = arm.inverse_nearest(&target, &tight, &q).unwrap_err();
    assert!(
        matches!(error, KinematicsError::OutsideLimits { joint: 1, .. }),
        "{error}"
    );
    assert!(
        error
            .to_string()
            .contains("needs joint J1 at 5.730 deg, outside its limits 57.3..63.0 deg"),
        "{error}"
    );
}

#[test]
fn ik_reports_unreachable_with_pose_and_reach() {
    let (arm, limits) = nominal();
    let far = Isometry3::from_parts(
        Translation3::new(3000.0, 0.0, 500.0),
        UnitQuaternion::identity(),
    );
    let error = arm.inverse_nearest(&far, &limits, &[0.0; 6]).unwrap_err();
    assert!(matches!(error, KinematicsError::Unreachable { .. }));
    let text = error.to_string();
    assert!(
        text.contains("pose (X 3000.000, Y 0.000, Z 500.000 mm"),
        "{text}"
    );
    assert!(text.contains("the arm reaches"), "{text}");
    let max = 600.0 + 615.0_f64.hypot(100.0);
    assert!(text.contains(&format!("to {max:.3} mm")), "{text}");
}

#[test]
fn ik_reports_wrist_singularity() {
    let (arm, limits) = nominal();
    let target = arm.base_from_flange(&[0.2, 0.1, 0.2, 0.0, 0.0, 0.0]);
    let error = arm
        .inverse_nearest(&target, &limits, &[0.0; 6])
        .unwrap_err();
    assert!(
        matches!(error, KinematicsError::WristSingular { .. }),
        "{error}"
    );
    assert!(
        error.to_string().contains("is at a wrist singularity"),
        "{error}"
    );
}

#[test]
fn ik_reports_shoulder_singularity() {
    let (arm, limits) = nominal();
    // Wrist centre on J1's axis: faceplate pointing down at (0, 0, 900) puts the centre at 1000.
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 900.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
    );
    let error = arm.inverse_nearest(&pose, &limits, &[0.0; 6]).unwrap_err();
    assert!(
        matches!(error, KinematicsError::ShoulderSingular { .. }),
        "{error}"
    );
    assert!(
        error.to_string().contains("shoulder singularity"),
        "{error}"
    );
}

#[test]
fn ik_refuses_non_finite_and_perturbed_geometry() {
    let (arm, limits) = nominal();
    let mut pose = arm.base_from_flange(&[0.1; 6]);
    pose.translation.vector.x = f64::NAN;
    let error = arm.inverse_nearest(&pose, &limits, &[0.0; 6]).unwrap_err();
    assert!(error.to_string().contains("is not finite"), "{error}");
    let truth = arm.perturbed(7, DEFAULT_LINK_ERROR_MM, DEFAULT_ZERO_OFFSET_DEG);
    let error = truth
        .inverse_nearest(&arm.base_from_flange(&[0.1; 6]), &limits, &[0.0; 6])
        .unwrap_err();
    assert!(
        matches!(error, KinematicsError::NotOrthoParallel { .. }),
        "{error}"
    );
    assert!(error.to_string().contains("J1 origin"), "{error}");
}

#[test]
fn ik_undoes_nominal_zero_offsets() {
    let (mut arm, limits) = nominal();
    for (i, joint) in arm.joints.iter_mut().enumerate() {
        joint.zero_offset_rad = 0.01 * (i as f64 + 1.0);
    }
    let q = [0.3, -0.2, 0.5, 1.0, 0.8, -2.0];
    let target = arm.base_from_flange(&q);
    let solved = arm.inverse_nearest(&target, &limits, &q).unwrap();
    for i in 0..6 {
        assert!((solved[i] - q[i]).abs() < 1e-9);
    }
}

#[test]
fn with_errors_is_seeded_and_bounded() {
    let (arm, _) = nominal();
    let a = arm.perturbed(42, 0.5, 0.05);
    let b = arm.perturbed(42, 0.5, 0.05);
    let c = arm.perturbed(43, 0.5, 0.05);
    assert_eq!(a, b);
    assert_ne!(a, c);
    let mut largest_mm = 0.0_f64;
    let mut largest_deg = 0.0_f64;
    for (t, n) in a.joints.iter().zip(&arm.joints) {
        largest_mm = largest_mm.max((t.origin_mm - n.origin_mm).amax());
        largest_deg = largest_deg.max(t.zero_offset_rad.abs().to_degrees());
    }
    assert!(largest_mm <= 0.5 && largest_mm > 0.1, "{largest_mm}");
    assert!(
        largest_deg <= 0.05 + 1e-12 && largest_deg > 0.005,
        "{largest_deg}"
    );
    // The true arm's faceplate at zero lies within the sum of the errors of the nominal one.
    let gap = position_error_mm(
        &a.base_from_flange(&[0.0; 6]),
        &arm.base_from_flange(&[0.0; 6]),
    );
    assert!(gap > 0.01 && gap < 10.0, "{gap}");
    assert_eq!(arm.perturbed(1, 0.0, 0.0), arm);
    assert_eq!(ArmGeometry::with_errors(42, 0.5, 0.05), a);
}

#[test]
fn jacobian_matches_finite_differences() {
    let (arm, _) = nominal();
    let truth = arm.perturbed(3, 0.5, 0.05);
    let tool = Tool {
        flange_from_tcp: Isometry3::translation(10.0, -5.0, 200.0),
        markers: vec![Marker {
            id: 1,
            position_in_flange_mm: Point3::new(0.0, 30.0, 50.0),
            radius_mm: 5.0,
        }],
    };
    let q = [0.3, 0.2, -0.1, 0.7, -0.9, 1.3];
    let jac = truth.jacobian(&q, &tool.flange_from_tcp);
    let h = 1e-6;
    for i in 0..6 {
        let mut plus = q;
        let mut minus = q;
        plus[i] += h;
        minus[i] -= h;
        let tp = truth.base_from_tcp(&plus, &tool);
        let tm = truth.base_from_tcp(&minus, &tool);
        let linear = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
        let angular = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
        for k in 0..3 {
            assert!((jac[(k, i)] - linear[k]).abs() < 1e-4, "lin J{} {k}", i + 1);
            assert!(
                (jac[(k + 3, i)] - angular[k]).abs() < 1e-6,
                "ang J{} {k}",
                i + 1
            );
        }
    }
}

#[test]
fn reach_is_the_data_sheets_1373_mm_and_911_mm() {
    // Fanuc's data sheets: the M-6iB / ArcMate 100iB reaches 1373 mm, the LR Mate 200iD/7L
    // 911 mm (J1's axis to the wrist centre).
    let arcmate = ArmGeometry::arcmate_100ib().reach_mm();
    assert!((arcmate - 1373.0).abs() < 0.5, "{arcmate}");
    let lr_mate = RobotModel::builtin("lrmate200id7l")
        .unwrap()
        .geometry
        .reach_mm();
    assert!((lr_mate - 911.0).abs() < 0.5, "{lr_mate}");
    let m6ib = RobotModel::builtin("m6ib").unwrap().geometry.reach_mm();
    assert!((m6ib - arcmate).abs() < 1e-6, "{m6ib}");
}
