//! Monte Carlo sweeps over the twin: many runs of the maneuver, each drawing its
//! perturbations (arm errors, camera noise, placement, camera poses, laser head, start click)
//! from its own seed, one JSON line per finished run, resumable and sliced into shards for a
//! cluster's own scheduler.
//!
//! | file | what |
//! |---|---|
//! | `line.rs` | [`SweepLine`]: one run's line in the results file |
//! | `perturb.rs` | [`VarySet`], [`Perturbation`]: what a run draws, applied to the twin's scene |
//! | `trial.rs` | [`run_trial`]: one evaluated run on the twin (also `geoloop run`) |
//! | `shard.rs` | [`Shard`]: a disjoint slice for one task of a cluster's job array |
//! | `runner.rs` | [`run_sweep`]: runs in order, resume, worker threads, one line per run |
//! | `layout.rs` | [`layout::scene_with_cameras`], [`layout::layout_grid`]: the same scene seen from other camera layouts |

pub mod layout;
mod line;
mod perturb;
mod runner;
mod shard;
mod trial;

pub use line::{PredictedBounds, RunFailure, RunMetrics, RunStatus, SweepKey, SweepLine};
pub use perturb::{
    Nudge, OperatorIntent, PerturbError, Perturbation, PerturbationRanges, REGION_MARGIN_PX, Vary,
    VarySet, redraw_regions, splitmix64,
};
pub use runner::{
    Measure, RunSpec, SweepError, SweepOutcome, SweepPlan, draw_seed, measure_on_twin,
    read_results, run_sweep, run_sweep_measured,
};
pub use shard::{Shard, ShardError};
pub use trial::{
    BothObservers, Trial, TrialError, TrialSetup, run_trial, run_trial_ideal, run_trial_with,
};
