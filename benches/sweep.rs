//! Sweep throughput: a 4-run sweep of `sphere_square30` (`paper`, every perturbation
//! drawn) with one worker and with two, into a fresh results file each time, so criterion's
//! median gives the seconds per 4 runs (runs per minute = 240 / median s) and the ratio of the
//! two is the speed-up of `--jobs 2`. Run: `cargo bench --bench sweep -- --warm-up-time 1`
//! (the release bench profile), or with `--profile dev` for the test build.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use geoloop::plan::Strategy;
use geoloop::sweep::{PerturbationRanges, Shard, SweepPlan, VarySet, run_sweep};

/// Results files made so far.
static FILES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

fn bench_sweep(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let plan = SweepPlan {
        scene_files: vec![
            root.join("scenes/sphere_square30.toml")
                .display()
                .to_string(),
        ],
        runs: 4,
        seed: 1,
        vary: VarySet::all(),
        strategies: vec![Strategy::Paper],
        ranges: PerturbationRanges::default(),
        shard: Shard::whole(),
        force: false,
    };
    let dir = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("sweep");
    group.sample_size(10);
    for jobs in [1, 2] {
        group.bench_function(format!("sphere_square30_4_runs_jobs_{jobs}"), |b| {
            b.iter(|| {
                // A fresh file each time (criterion calls this closure for warm-up and
                // measurement alike): a file that holds the runs already would skip them.
                let n = FILES.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let out = dir.path().join(format!("jobs{jobs}_{n}.jsonl"));
                run_sweep(&plan, &out, jobs, &|_, _| {}, &|_| {}).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_sweep);
criterion_main!(benches);
