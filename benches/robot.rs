//! Benchmarks of the arm and its link: closed-form IK per solve (nearest solution and all
//! solutions), and RMI instructions per second over loopback against the twin's controller.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use geoloop::rmi::{ClientConfig, RmiClient, Term};
use geoloop::robot::{ArmGeometry, JointLimits, Joints};
use geoloop::sim::controller::{KinematicArm, RmiServer, ServerConfig};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn poses(arm: &ArmGeometry, limits: &JointLimits, n: usize) -> Vec<(Isometry3<f64>, Joints)> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..n)
        .map(|_| {
            let mut q: Joints =
                [0, 1, 2, 3, 4, 5].map(|i| rng.random_range(limits.min_rad[i]..limits.max_rad[i]));
            if q[4].abs() < 0.05 {
                q[4] = 0.3;
            }
            (arm.base_from_flange(&q), q)
        })
        .collect()
}

fn ik(c: &mut Criterion) {
    let arm = ArmGeometry::arcmate_100ib();
    let limits = JointLimits::arcmate_100ib();
    let set = poses(&arm, &limits, 256);
    let mut group = c.benchmark_group("ik");
    group.throughput(Throughput::Elements(set.len() as u64));
    group.bench_function("inverse_nearest_x256", |b| {
        b.iter(|| {
            for (pose, q) in &set {
                black_box(arm.inverse_nearest(black_box(pose), &limits, q).ok());
            }
        })
    });
    group.bench_function("inverse_all_x256", |b| {
        b.iter(|| {
            for (pose, _) in &set {
                black_box(arm.inverse_all(black_box(pose), &limits).ok());
            }
        })
    });
    group.finish();
}

fn rmi(c: &mut Criterion) {
    let drive = KinematicArm::new(JointLimits::arcmate_100ib(), [0.0; 6]);
    let server =
        RmiServer::start(ServerConfig::ephemeral(f64::INFINITY), Box::new(drive)).expect("server");
    let mut client =
        RmiClient::connect(server.startup_addr(), ClientConfig::default()).expect("client");
    client.initialize().expect("initialize");
    let a = [0.0; 6];
    let b = [1e-4, -1e-4, 1e-4, 1e-4, 1e-4, 1e-4];
    let mut group = c.benchmark_group("rmi");
    group.throughput(Throughput::Elements(200));
    group.bench_function("jrep_fine_x200_loopback", |bench| {
        bench.iter(|| {
            for k in 0..200 {
                let target = if k % 2 == 0 { &b } else { &a };
                client
                    .joint_motion(target, 100.0, Term::Fine)
                    .expect("send");
            }
            client.wait_all().expect("complete");
        })
    });
    group.throughput(Throughput::Elements(1));
    group.bench_function("read_joints_loopback", |bench| {
        bench.iter(|| black_box(client.read_joints().expect("read")))
    });
    group.finish();
}

criterion_group!(benches, ik, rmi);
criterion_main!(benches);
