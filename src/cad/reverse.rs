//! Reversal of a closed CAD path, eq 7: the same outline run backwards from the same start
//! point and reference direction.
//!
//! r'_i = r_{n-i+1}; z'_i = z_{n-i+1}; theta'_1 = sum(theta) - 180 deg;
//! theta'_i = 360 deg - theta_{n-i+2}. Speeds and process flags follow their segments. The
//! produced turns are normalized to (-180, 180] degrees, since eq 7 can leave (-360, 360] for
//! paths that turn more than once. Forward vertex i matches reversed vertex n - i.
//!
//! Arcs: run backwards an arc keeps its radius and bends to the other side, and the heading
//! it sweeps counts in theta'_1 with the turns (the heading the forward path arrives with at
//! the start is the reference turned by every turn and every sweep).

use std::f64::consts::PI;

use super::{Arc, CadPath, Segment, normalize_turn_rad};

impl CadPath {
    /// The reversed path of eq 7 (meaningful for a closed path).
    pub fn reversed(&self) -> CadPath {
        let n = self.segments.len();
        let total_turn_rad = self.total_heading_change_rad();
        let segments = (1..=n)
            .map(|i| {
                let source = self.segments[n - i];
                let turn_rad = if i == 1 {
                    total_turn_rad - PI
                } else {
                    2.0 * PI - self.segments[n - i + 1].turn_rad
                };
                Segment {
                    turn_rad: normalize_turn_rad(turn_rad),
                    arc: source.arc.map(|arc| Arc {
                        side: arc.side.opposite(),
                        ..arc
                    }),
                    ..source
                }
            })
            .collect();
        CadPath { segments }
    }
}
