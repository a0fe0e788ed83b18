//! Ground truth of the twin: the evaluation of an executed maneuver (DESIGN section 8).
//!
//! - [`evaluate`]: the executed tool path (true arm) against the true surface: closure gap,
//!   side lengths, turns, orientation and height errors, trace error and start error;
//! - [`exact_surface`]: the analytic workpieces as exact surface models z = f(x, y) in the base
//!   frame (sphere cap, bent plates: cylinder and torus patches), for the ideal path.

pub mod evaluate;
pub mod exact_surface;
