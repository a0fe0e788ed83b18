//! Camera 0 matched against one other camera: the eq 3 residual of every pairing, the
//! assignment on it, and the lattice map that settles the pairs eq 3 cannot tell apart.

use nalgebra::{DMatrix, Point2};

use super::assignment::assign;
use super::lattice::{apply_lattice_map, lattice_coordinates, lattice_map};
use super::{MatchOptions, MatchingError};

/// Result of matching camera 0 against one other camera.
pub(super) struct PairMatch {
    /// For each blob of camera 0: its partner in the other camera.
    pub(super) partner: Vec<Option<usize>>,
    pub(super) ambiguous_dropped: usize,
    pub(super) resolved_by_lattice: usize,
    pub(super) lattice_a: Vec<Option<[i32; 2]>>,
}

/// Matches camera 0's blobs `blobs_a` against another camera's `blobs_b`, with
/// `pair_residual` the eq 3 residual of a pairing (px).
pub(super) fn match_pair(
    pair_residual: impl Fn(&Point2<f64>, &Point2<f64>) -> f64,
    blobs_a: &[Point2<f64>],
    blobs_b: &[Point2<f64>],
    options: &MatchOptions,
) -> Result<PairMatch, MatchingError> {
    let (n_a, n_b) = (blobs_a.len(), blobs_b.len());
    // Eq 3 residual of every pairing, px (infinite where the pair cannot be located).
    let mut residual = DMatrix::zeros(n_a, n_b);
    for i in 0..n_a {
        for j in 0..n_b {
            let r = pair_residual(&blobs_a[i], &blobs_b[j]);
            residual[(i, j)] = if r.is_nan() { f64::INFINITY } else { r };
        }
    }
    let gate = options.max_residual_px;
    let margin = options.ambiguity_margin_px;
    let (plain_assigned, plain_confident) = assign(&residual, gate, margin, |_, _| true)?;
    let (lattice_a, lattice_b) = if options.use_lattice {
        (
            lattice_coordinates(blobs_a, options.lattice_tolerance),
            lattice_coordinates(blobs_b, options.lattice_tolerance),
        )
    } else {
        (vec![None; n_a], vec![None; n_b])
    };
    let (assigned, confident) = match lattice_map(&lattice_a, &lattice_b, &residual, gate) {
        // The lattice restricts the candidates to pairs whose coordinates agree under the map
        // (blobs off the lattice may pair only with each other); eq 3 decides among them.
        Some((m, offset)) => assign(&residual, gate, margin, |i, j| {
            match (lattice_a[i], lattice_b[j]) {
                (Some(ca), Some(cb)) => apply_lattice_map(&m, &offset, &ca) == cb,
                (None, None) => true,
                _ => false,
            }
        })?,
        None => (plain_assigned.clone(), plain_confident.clone()),
    };
    let mut partner = vec![None; n_a];
    let mut ambiguous_dropped = 0;
    let mut resolved_by_lattice = 0;
    for i in 0..n_a {
        match assigned[i] {
            Some(j) if confident[i] => {
                partner[i] = Some(j);
                if !(plain_confident[i] && plain_assigned[i] == Some(j)) {
                    resolved_by_lattice += 1;
                }
            }
            Some(_) => ambiguous_dropped += 1,
            // Eq 3 found a partner but the lattice offered none: off-lattice or contested.
            None if plain_assigned[i].is_some() => ambiguous_dropped += 1,
            None => {}
        }
    }
    Ok(PairMatch {
        partner,
        ambiguous_dropped,
        resolved_by_lattice,
        lattice_a,
    })
}
