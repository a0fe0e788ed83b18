//! Each imperfection against an independent figure: ISO 9283's repeatability over 100 moves,
//! the play on reversal times the lever, the torsion spring's sag m g L^2 / k, the drift's
//! rate times the time in motion, and the first-order system's delay and corner rounding.

use nalgebra::{Point3, Vector3};

use super::super::{SETTLED_TOLERANCE_RAD, SimArm, SimArmConfig, Timing};
use super::*;

/// Torch down beside the ArcMate's front.
const POSE: [f64; 6] = [0.0, 0.2, -0.1, 0.0, -1.4, 0.0];

fn arm(motion: ArmMotionSpec, joints_rad: [f64; 6]) -> SimArm {
    SimArm::new(SimArmConfig {
        initial_joints_rad: joints_rad,
        tcp_in_flange_mm: Point3::new(0.0, 0.0, 200.0),
        record_every_steps: 0,
        motion,
        ..SimArmConfig::arc_mate_100ib()
    })
    .unwrap()
}

/// Moves to `target` at half speed and steps until settled (at most 5 s).
fn move_and_settle(arm: &mut SimArm, target: [f64; 6]) {
    arm.set_target(target, 0.5);
    for _ in 0..500 {
        arm.step(0.01);
        if arm.is_settled_within(SETTLED_TOLERANCE_RAD) {
            return;
        }
    }
    panic!("not settled on {target:?}");
}

fn offset(pose: [f64; 6], joint: usize, by_rad: f64) -> [f64; 6] {
    let mut out = pose;
    out[joint] += by_rad;
    out
}

#[test]
fn repeatability_over_100_moves_is_the_rated_value() {
    let rated_mm = 0.08;
    let mut arm = arm(
        ArmMotionSpec {
            repeatability_mm: rated_mm,
            seed: 7,
            ..ArmMotionSpec::IDEAL
        },
        POSE,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut visits = Vec::new();
    for _ in 0..100 {
        let away: [f64; 6] = std::array::from_fn(|j| POSE[j] + rng.random_range(-0.05..0.05));
        move_and_settle(&mut arm, away);
        move_and_settle(&mut arm, POSE);
        visits.push(arm.tcp_in_base_mm());
    }
    // ISO 9283: RP = mean + 3 S of the distances from the barycentre.
    let n = visits.len() as f64;
    let centre = visits.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let l: Vec<f64> = visits.iter().map(|p| (p.coords - centre).norm()).collect();
    let mean = l.iter().sum::<f64>() / n;
    let s = (l.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let rp = mean + 3.0 * s;
    println!("ISO 9283 RP over 100 moves: {rp:.4} mm (rated {rated_mm} mm)");
    assert!((rp - rated_mm).abs() < 0.1 * rated_mm, "{rp}");
    assert!(l.iter().all(|d| *d <= 2.0 * rated_mm));
}

#[test]
fn backlash_offsets_the_tool_by_the_play_times_the_lever_on_reversal() {
    let play_rad = 0.01f64.to_radians();
    let mut backlash_rad = [0.0; 6];
    backlash_rad[0] = play_rad;
    let spec = ArmMotionSpec {
        backlash_rad,
        ..ArmMotionSpec::IDEAL
    };
    let mut arm = arm(spec, offset(POSE, 0, -0.05));
    move_and_settle(&mut arm, POSE);
    let from_below = (arm.tcp_in_base_mm(), arm.joints_rad());
    move_and_settle(&mut arm, offset(POSE, 0, 0.05));
    move_and_settle(&mut arm, POSE);
    let from_above = (arm.tcp_in_base_mm(), arm.joints_rad());
    // J1 turns about the base z axis: the tool moves by the play times its distance from it.
    let lever_mm = from_below.0.coords.xy().norm();
    let moved_mm = (from_above.0 - from_below.0).norm();
    println!(
        "reversal: tool moved {moved_mm:.5} mm, play x lever {:.5} mm",
        play_rad * lever_mm
    );
    assert!((moved_mm - play_rad * lever_mm).abs() < 0.02 * play_rad * lever_mm);
    // The encoders read the same both ways.
    for j in 0..6 {
        assert!((from_above.1[j] - from_below.1[j]).abs() < 1e-5);
    }
}

/// The tool point's height at `pose` with `tool_mass_kg` on a J2 of stiffness `k`, the other
/// joints rigid.
fn height_under_load_mm(pose: [f64; 6], tool_mass_kg: f64, k: f64) -> (f64, f64) {
    let mut stiffness = [1e12; 6];
    stiffness[1] = k;
    let mut arm = arm(
        ArmMotionSpec {
            joint_stiffness_nm_per_rad: Some(stiffness),
            tool_mass_kg,
            ..ArmMotionSpec::IDEAL
        },
        pose,
    );
    arm.step(0.5);
    let tcp = arm.tcp_in_base_mm();
    // J2's axis is horizontal (the base's y): the weight's lever is the horizontal distance
    // from it across the axis.
    let j2 = arm.model().base_from_joints(&pose)[1].translation.vector;
    (tcp.z, tcp.x - j2.x)
}

#[test]
fn the_tool_sags_as_a_torsion_spring_says() {
    let (mass_kg, k) = (10.0, 2.0e5);
    for pose in [POSE, offset(POSE, 1, 0.4)] {
        let (unloaded_mm, lever_mm) = height_under_load_mm(pose, 0.0, k);
        let (loaded_mm, _) = height_under_load_mm(pose, mass_kg, k);
        let lever_m = lever_mm * 1e-3;
        let formula_mm = mass_kg * 9.81 * lever_m * lever_m / k * 1e3;
        let sag_mm = unloaded_mm - loaded_mm;
        println!("lever {lever_mm:.1} mm: sag {sag_mm:.5} mm, m g L^2 / k {formula_mm:.5} mm");
        assert!((sag_mm - formula_mm).abs() < 0.01 * formula_mm);
    }
}

#[test]
fn thermal_drift_moves_the_tool_at_its_rate_per_minute_of_motion() {
    let rate_mm_per_min = 0.05;
    let spec = ArmMotionSpec {
        thermal_drift_mm_per_min: rate_mm_per_min,
        seed: 3,
        ..ArmMotionSpec::IDEAL
    };
    let mut arm = arm(spec, POSE);
    arm.step(0.2);
    let before = arm.tcp_in_base_mm();
    // 30 s of streamed motion back and forth, then a rest of 5 s (no drift at rest).
    let (legs, leg_s) = (30, 1.0);
    for leg in 0..legs {
        let target = offset(POSE, 0, if leg % 2 == 0 { 0.1 } else { 0.0 });
        arm.push_waypoint(target, Timing::Duration(leg_s)).unwrap();
    }
    arm.push_waypoint(POSE, Timing::SpeedFraction(0.5)).unwrap();
    arm.step(f64::from(legs) * leg_s + 5.0);
    let drifted_mm = (arm.tcp_in_base_mm() - before).norm();
    let expected_mm = rate_mm_per_min * f64::from(legs) * leg_s / 60.0;
    println!("drift after 30 s of motion: {drifted_mm:.5} mm (rate x time {expected_mm:.5} mm)");
    assert!((drifted_mm - expected_mm).abs() < 0.02 * expected_mm);
}

/// The first-order lag's closest approach to a square corner, over its speed times T: the
/// response to a ramp along x that turns onto y at t = 0 is (-v T e^(-t/T), v (t - T + T
/// e^(-t/T))), so the distance to the corner is v T sqrt(e^(-2s) + (s - 1 + e^(-s))^2).
fn corner_rounding_per_v_t() -> f64 {
    (0..=100_000)
        .map(|i| {
            let s = f64::from(i) * 1e-4;
            ((-2.0 * s).exp() + (s - 1.0 + (-s).exp()).powi(2)).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn servo_lag_delays_and_rounds_corners_as_a_first_order_system() {
    let bandwidth_hz = 5.0;
    let time_constant_s = 1.0 / (2.0 * std::f64::consts::PI * bandwidth_hz);
    let spec = ArmMotionSpec {
        servo_bandwidth_hz: Some(bandwidth_hz),
        ..ArmMotionSpec::IDEAL
    };
    let mut arm = arm(spec, POSE);
    // J1 at 0.2 rad/s for 0.5 s, then J2 at 0.2 rad/s for 0.5 s: a square corner in (J1, J2).
    let (speed_rad_s, leg_s) = (0.2, 0.5);
    let corner = offset(POSE, 0, speed_rad_s * leg_s);
    arm.push_waypoint(corner, Timing::Duration(leg_s)).unwrap();
    let end = offset(corner, 1, speed_rad_s * leg_s);
    arm.push_waypoint(end, Timing::Duration(leg_s)).unwrap();
    let mut lag_rad = 0.0;
    let mut closest_rad = f64::INFINITY;
    let h = arm.physics_step_s();
    while arm.time_s() < 2.0 * leg_s + 0.5 {
        arm.step(h);
        let (q, t) = (arm.joints_rad(), arm.time_s());
        if (t - 0.45).abs() < 0.5 * h {
            lag_rad = arm.commanded().q_rad[0] - q[0];
        }
        let to_corner = ((q[0] - corner[0]).powi(2) + (q[1] - corner[1]).powi(2)).sqrt();
        closest_rad = closest_rad.min(to_corner);
    }
    let delay_rad = speed_rad_s * time_constant_s;
    let rounding_rad = corner_rounding_per_v_t() * delay_rad;
    // The filter reads the command at the end of each step: sampled, it trails by half a
    // step less than the continuous system's v T.
    let sampled_delay_rad = speed_rad_s * (time_constant_s - 0.5 * h);
    println!(
        "lag {lag_rad:.6} rad (v T {delay_rad:.6}), corner missed by {closest_rad:.6} rad \
         (first-order system {rounding_rad:.6})"
    );
    assert!((lag_rad - sampled_delay_rad).abs() < 0.01 * delay_rad);
    assert!((closest_rad - rounding_rad).abs() < 0.03 * rounding_rad);
}

#[test]
fn the_same_spec_and_seed_move_the_same_way() {
    let spec = ArmMotionSpec::rated_for("arcmate_100ib", 9);
    let run = |spec: ArmMotionSpec| {
        let mut arm = arm(spec, POSE);
        move_and_settle(&mut arm, offset(POSE, 0, 0.05));
        move_and_settle(&mut arm, POSE);
        arm.tcp_in_base_mm()
    };
    assert_eq!(run(spec), run(spec));
    assert_ne!(run(spec), run(ArmMotionSpec { seed: 10, ..spec }));
}

#[test]
fn bad_specs_are_refused_by_name() {
    let bad = ArmMotionSpec {
        servo_bandwidth_hz: Some(-1.0),
        ..ArmMotionSpec::IDEAL
    };
    let error = Imperfection::new(bad, [0.0; 6], 0.002).unwrap_err();
    assert!(error.to_string().contains("servo_bandwidth_hz"), "{error}");
    let mut stiffness = [1e5; 6];
    stiffness[2] = 0.0;
    let bad = ArmMotionSpec {
        joint_stiffness_nm_per_rad: Some(stiffness),
        ..ArmMotionSpec::IDEAL
    };
    let error = Imperfection::new(bad, [0.0; 6], 0.002).unwrap_err();
    assert!(
        error.to_string().contains("joint_stiffness_nm_per_rad[2]"),
        "{error}"
    );
}
