//! Rerun recordings of a maneuver.
