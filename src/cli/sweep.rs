//! `geoloop sweep SCENE... --runs N --out RESULTS.jsonl [--vary KEYS] [--strategies LIST]
//! [--jobs J] [--seed S] [--shard K/N | --shards N]`: Monte Carlo runs of the maneuver on the
//! twin (`src/sweep/`), one JSON line per finished run, resumable, sliced for
//! a cluster's job array (`SLURM_ARRAY_TASK_ID`, `JOB_COMPLETION_INDEX`).

use std::path::PathBuf;
use std::time::Duration;

use crate::plan::Strategy;
use crate::sweep::{
    PerturbationRanges, RunStatus, Shard, SweepLine, SweepPlan, VarySet, run_sweep,
};

/// Arguments of `geoloop sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Scene files (TOML); each gets --runs draws.
    #[arg(required = true)]
    pub scenes: Vec<PathBuf>,
    /// Draws per scene (each run with every strategy).
    #[arg(long)]
    pub runs: usize,
    /// The results file (JSON Lines); runs already in it are skipped.
    #[arg(long, value_name = "RESULTS.jsonl")]
    pub out: PathBuf,
    /// What each draw perturbs: arm, noise, placement, cameras, laser, start, lens, exposure,
    /// ambient (comma-separated), all or none.
    #[arg(long, default_value = "all", value_name = "KEYS")]
    pub vary: String,
    /// Strategies run on each draw, comma-separated.
    #[arg(long, default_value = "naive,paper,balanced", value_name = "LIST")]
    pub strategies: String,
    /// Runs at a time (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// The sweep's seed; each draw's seed derives from it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run shard K of N (0-based) of the sweep; default: the cluster array's task
    /// (SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX with --shards).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// The number of shards of a Kubernetes Indexed Job (its completions).
    #[arg(long, value_name = "N")]
    pub shards: Option<usize>,
    /// No progress bar (for batch logs).
    #[arg(long)]
    pub quiet: bool,
    /// Trace the runs the self-check refuses too (their lines say `"forced": true`), so that
    /// every run is measured: predicted against measured, for `geoloop report`'s calibration
    /// plot.
    #[arg(long)]
    pub force: bool,
}

/// Run `geoloop sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let vary = VarySet::parse(&args.vary)?;
    let strategies = args
        .strategies
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<Strategy>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow::anyhow!("--strategies {:?}: {e}", args.strategies))?;
    let shard = match &args.shard {
        Some(text) => Shard::parse(text)?,
        None => Shard::from_environment(|name| std::env::var(name).ok(), args.shards)?
            .unwrap_or_else(Shard::whole),
    };
    if args.runs == 0 {
        anyhow::bail!("--runs 0: at least 1 draw per scene is needed");
    }
    let jobs = match args.jobs {
        Some(0) => anyhow::bail!("--jobs 0: at least 1 run at a time is needed"),
        Some(jobs) => jobs,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let plan = SweepPlan {
        scene_files: args
            .scenes
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        runs: args.runs,
        seed: args.seed,
        vary,
        strategies,
        ranges: PerturbationRanges::default(),
        shard,
        force: args.force,
    };
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} runs, {msg}, {elapsed} elapsed, about {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.enable_steady_tick(Duration::from_millis(500));
    let failures = std::sync::atomic::AtomicUsize::new(0);
    bar.set_message("0 failed");
    let outcome = run_sweep(
        &plan,
        &args.out,
        jobs,
        &|todo, skipped| {
            bar.set_length(todo as u64);
            if skipped > 0 {
                bar.println(format!(
                    "{}: {skipped} run(s) already there, skipped",
                    args.out.display()
                ));
            }
        },
        &|line: &SweepLine| {
            if line.status == RunStatus::Failed {
                let n = failures.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                bar.set_message(format!("{n} failed"));
            }
            bar.inc(1);
        },
    )?;
    bar.finish_and_clear();
    eprintln!(
        "geoloop sweep: {} run(s) done ({} failed), {} already there; shard {}/{}; results in {}",
        outcome.done,
        outcome.failed,
        outcome.skipped,
        plan.shard.index,
        plan.shard.count,
        args.out.display()
    );
    Ok(())
}
