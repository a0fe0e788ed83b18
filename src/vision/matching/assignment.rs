//! The assignment behind matching: [`hungarian`], the minimum-cost assignment, and the gated
//! assignment of two cameras' blobs with the confidence of each pair.

use nalgebra::DMatrix;

use super::MatchingError;

/// Minimum-cost assignment (Hungarian method, O(n² m)): for each row, the column assigned to it.
/// With more rows than columns some rows get `None`; otherwise every row gets a distinct column.
pub fn hungarian(cost: &DMatrix<f64>) -> Result<Vec<Option<usize>>, MatchingError> {
    if let Some(index) = cost.iter().position(|c| !c.is_finite()) {
        let (row, col) = (index % cost.nrows(), index / cost.nrows());
        return Err(MatchingError::NonFiniteCost { row, col });
    }
    let (rows, cols) = cost.shape();
    if rows > cols {
        let by_col = hungarian_rows_le_cols(&cost.transpose());
        let mut by_row = vec![None; rows];
        for (col, row) in by_col.into_iter().enumerate() {
            by_row[row] = Some(col);
        }
        return Ok(by_row);
    }
    Ok(hungarian_rows_le_cols(cost).into_iter().map(Some).collect())
}

/// The Hungarian method with potentials for rows <= cols and finite costs.
fn hungarian_rows_le_cols(cost: &DMatrix<f64>) -> Vec<usize> {
    let (rows, cols) = cost.shape();
    let mut u = vec![0.0; rows + 1];
    let mut v = vec![0.0; cols + 1];
    let mut owner = vec![0usize; cols + 1]; // owner[j]: row (1-based) holding column j, 0 none
    let mut way = vec![0usize; cols + 1];
    for row in 1..=rows {
        owner[0] = row;
        let mut j0 = 0;
        let mut min_reduced = vec![f64::INFINITY; cols + 1];
        let mut used = vec![false; cols + 1];
        loop {
            used[j0] = true;
            let i0 = owner[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=cols {
                if used[j] {
                    continue;
                }
                let reduced = cost[(i0 - 1, j - 1)] - u[i0] - v[j];
                if reduced < min_reduced[j] {
                    min_reduced[j] = reduced;
                    way[j] = j0;
                }
                if min_reduced[j] < delta {
                    delta = min_reduced[j];
                    j1 = j;
                }
            }
            for j in 0..=cols {
                if used[j] {
                    u[owner[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_reduced[j] -= delta;
                }
            }
            j0 = j1;
            if owner[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            owner[j0] = owner[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut assignment = vec![0; rows];
    for j in 1..=cols {
        if owner[j] != 0 {
            assignment[owner[j] - 1] = j - 1;
        }
    }
    assignment
}

/// The minimum-cost assignment over the allowed pairs within the gate, padded so that any blob
/// may stay unmatched, and whether each assigned pair is confident. Returns, per blob of A,
/// its assigned partner and the confidence.
pub(super) fn assign(
    residual: &DMatrix<f64>,
    gate: f64,
    margin_px: f64,
    allowed: impl Fn(usize, usize) -> bool,
) -> Result<(Vec<Option<usize>>, Vec<bool>), MatchingError> {
    let (n_a, n_b) = residual.shape();
    let pair_cost = |i: usize, j: usize| {
        let r = residual[(i, j)];
        if r <= gate && allowed(i, j) {
            r * r
        } else {
            f64::INFINITY
        }
    };
    let gate_cost = gate * gate;
    // Padded square problem: a pair costs its residual², leaving a blob unmatched costs half
    // the gate², a pair that is not allowed costs more than leaving everything unmatched.
    let size = n_a + n_b;
    let forbidden = (size as f64 + 1.0) * gate_cost * 10.0;
    let mut cost = DMatrix::from_element(size, size, forbidden);
    for i in 0..n_a {
        for j in 0..n_b {
            let c = pair_cost(i, j);
            if c.is_finite() {
                cost[(i, j)] = c;
            }
        }
        cost[(i, n_b + i)] = 0.5 * gate_cost;
    }
    for j in 0..n_b {
        cost[(n_a + j, j)] = 0.5 * gate_cost;
        for k in 0..n_a {
            cost[(n_a + j, n_b + k)] = 0.0;
        }
    }
    let assignment = hungarian(&cost)?;
    let mut assigned: Vec<Option<usize>> = vec![None; n_a];
    let mut owner_of_b: Vec<Option<usize>> = vec![None; n_b];
    for i in 0..n_a {
        if let Some(j) = assignment[i]
            && j < n_b
            && pair_cost(i, j).is_finite()
        {
            assigned[i] = Some(j);
            owner_of_b[j] = Some(i);
        }
    }
    // Confidence: no change of the assignment that moves either blob (to a free blob, or a
    // swap of partners with another pair) costs less than margin² more.
    let margin_cost = margin_px * margin_px;
    let confident = (0..n_a)
        .map(|i| {
            let Some(j) = assigned[i] else {
                return false;
            };
            let own = pair_cost(i, j);
            let mut cheapest_change = f64::INFINITY;
            for other_b in (0..n_b).filter(|&k| k != j) {
                let change = match owner_of_b[other_b] {
                    None => pair_cost(i, other_b) - own,
                    Some(other_a) => {
                        pair_cost(i, other_b) + pair_cost(other_a, j)
                            - own
                            - pair_cost(other_a, other_b)
                    }
                };
                cheapest_change = cheapest_change.min(change);
            }
            for other_a in (0..n_a).filter(|&k| k != i && assigned[k].is_none()) {
                cheapest_change = cheapest_change.min(pair_cost(other_a, j) - own);
            }
            cheapest_change >= margin_cost
        })
        .collect();
    Ok((assigned, confident))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute_force(cost: &DMatrix<f64>) -> f64 {
        fn go(cost: &DMatrix<f64>, row: usize, used: &mut Vec<bool>) -> f64 {
            if row == cost.nrows() {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for col in 0..cost.ncols() {
                if !used[col] {
                    used[col] = true;
                    best = best.min(cost[(row, col)] + go(cost, row + 1, used));
                    used[col] = false;
                }
            }
            best
        }
        go(cost, 0, &mut vec![false; cost.ncols()])
    }

    #[test]
    fn hungarian_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (rows, cols) in [(5, 5), (4, 6), (6, 6), (3, 7)] {
            for _ in 0..20 {
                let cost = DMatrix::from_fn(rows, cols, |_, _| rng.random_range(0.0..10.0));
                let assignment = hungarian(&cost).unwrap();
                let total: f64 = assignment
                    .iter()
                    .enumerate()
                    .map(|(r, c)| cost[(r, c.unwrap())])
                    .sum();
                assert!((total - brute_force(&cost)).abs() < 1e-9);
            }
        }
        // More rows than columns: two rows stay unassigned.
        let cost = DMatrix::from_fn(5, 3, |r, c| ((r * 7 + c * 3) % 5) as f64);
        let assignment = hungarian(&cost).unwrap();
        assert_eq!(assignment.iter().filter(|a| a.is_none()).count(), 2);
        let mut cost = DMatrix::zeros(2, 2);
        cost[(1, 0)] = f64::NAN;
        assert_eq!(
            hungarian(&cost).unwrap_err().to_string(),
            "assignment: cost (1, 0) is not finite"
        );
    }
}
