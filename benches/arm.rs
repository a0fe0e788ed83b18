//! Benchmark of the twin's arm dynamics (`sim::arm`): simulated seconds per wall-clock second
//! of the rapier multibody at 500 Hz, moving back and forth between two poses with the tool
//! path recorded every step.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::sim::arm::{SimArm, SimArmConfig};

const POSE_A: [f64; 6] = [-0.5, 0.2, -0.3, 0.5, -1.0, 1.0];
const POSE_B: [f64; 6] = [0.5, 0.6, 0.1, -0.5, -0.6, -1.0];

/// Advances the arm by `dt_s`, turning it round whenever it has settled.
fn simulate(arm: &mut SimArm, dt_s: f64) {
    if arm.is_settled_within(1e-4) {
        let next = if arm.final_target_rad() == POSE_A {
            POSE_B
        } else {
            POSE_A
        };
        arm.set_target(next, 0.8);
    }
    arm.step(dt_s);
    black_box(arm.take_samples());
}

fn bench_arm(c: &mut Criterion) {
    let mut arm = SimArm::new(SimArmConfig::arc_mate_100ib()).expect("arm builds");
    arm.set_target(POSE_A, 0.8);

    // The headline figure, measured once over 20 simulated seconds.
    let simulated_s = 20.0;
    let start = Instant::now();
    for _ in 0..200 {
        simulate(&mut arm, simulated_s / 200.0);
    }
    let wall_s = start.elapsed().as_secs_f64();
    eprintln!(
        "sim::arm: {:.1} simulated s per wall s ({simulated_s} s simulated in {wall_s:.3} s, 500 Hz)",
        simulated_s / wall_s
    );

    c.bench_function("arm_simulate_0.1s_at_500hz", |b| {
        b.iter(|| simulate(&mut arm, 0.1))
    });
}

criterion_group!(benches, bench_arm);
criterion_main!(benches);
