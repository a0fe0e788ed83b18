//! Monte Carlo sweeps over the twin (issue 11): many runs of the maneuver, each drawing its
//! perturbations (arm errors, camera noise, placement, camera poses, laser head, start click)
//! from its own seed, one JSON line per finished run, resumable and sliced into shards for a
//! cluster's own scheduler.
//!
//! | file | what |
//! |---|---|
//! | `line.rs` | [`SweepLine`]: one run's line in the results file |

mod line;

pub use line::{RunFailure, RunMetrics, RunStatus, SweepKey, SweepLine};
