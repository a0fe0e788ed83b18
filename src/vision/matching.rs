//! Matching laser spots across cameras: which blob in each camera is the same spot.
//!
//! Two cues, both from the paper's setting:
//! 1. **Eq 3 residual.** Two blobs seen by two cameras belong to one spot only if eq 3 locates
//!    them with a small residual (for orthographic cameras the residual measures the distance
//!    from the epipolar constraint). The pairing of smallest total residual is an assignment
//!    problem, solved exactly by the Hungarian method ([`hungarian`]), padded so that a blob
//!    may stay unmatched at the cost of the residual gate (missing and spurious blobs).
//!    A pair is *confident* when no change that moves either of its blobs (to a free blob, or a
//!    swap of partners with another pair) raises the summed squared residuals by less than
//!    `ambiguity_margin_px`².
//! 2. **The 7x7 lattice order.** Spots that differ by a displacement in the cameras' epipolar
//!    plane have the same residual in every pairing, which eq 3 cannot tell apart. The laser's
//!    grid is a lattice in every camera: integer lattice coordinates are assigned to the blobs
//!    of each camera ([`lattice_coordinates`]: basis from nearest-neighbour steps, then a walk
//!    from the central blob), and the integer map between the two cameras' coordinates
//!    (a matrix of determinant +1 with entries in {-1, 0, 1} plus an offset) is chosen as the one under
//!    which most blobs find a partner within the residual gate. The grid's finite extent makes
//!    the true map the unique best one even when whole rows are epipolar-ambiguous.
//!
//! The decision per blob of the reference camera (camera 0): the lattice partner when the map is
//! unique and the partner passes the gate; otherwise the confident assignment; a confident
//! assignment that contradicts the lattice, or an ambiguous one the lattice cannot settle, is
//! dropped and counted. With more than two cameras every other camera is matched against
//! camera 0 and each spot is located from all cameras that matched it, with outlier rejection;
//! spots that camera 0 does not see are not reported.

use std::collections::HashMap;

use nalgebra::{DMatrix, Matrix2, Point2, Point3, Vector2};

use super::camera_model::ViewParams;
use super::flattening::{
    FlattenedView, FlatteningError, FlatteningOptions, locate_flattened, locate_flattened_with,
};
use super::location::{
    Location, LocationError, LocationOptions, Triangulator, locate_rejecting_outliers,
};

/// Settings of [`match_spots`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchOptions {
    /// Largest eq 3 residual (`residual_px` of [`super::Location`]) of a matched pair.
    pub max_residual_px: f64,
    /// A pair is ambiguous when moving either of its blobs to another partner (a free blob, or
    /// swapping partners with another pair) raises the summed squared residuals by less than
    /// this squared, px.
    pub ambiguity_margin_px: f64,
    /// Use the 7x7 lattice order.
    pub use_lattice: bool,
    /// Largest distance of a neighbour step from an integer lattice step, in lattice units.
    pub lattice_tolerance: f64,
}

impl Default for MatchOptions {
    fn default() -> Self {
        Self {
            max_residual_px: 1.0,
            ambiguity_margin_px: 0.5,
            use_lattice: true,
            lattice_tolerance: 0.35,
        }
    }
}

/// One laser spot seen in two or more cameras.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchedSpot {
    /// Located by eq 3, base frame, mm.
    pub point_in_base: Point3<f64>,
    /// Eq 3 residual, px (see [`super::Location`]).
    pub residual_px: f64,
    /// For each camera, the index of this spot's blob in that camera's list (`None`: not seen).
    pub blob_in_camera: Vec<Option<usize>>,
    /// Lattice coordinate in the reference camera, where one was assigned.
    pub lattice: Option<[i32; 2]>,
}

/// Matched spots and what was left over.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchReport {
    /// Spots, in the order of their blob in camera 0.
    pub spots: Vec<MatchedSpot>,
    /// Blobs of camera 0 that had candidate partners but no unambiguous one: dropped.
    pub ambiguous_dropped: usize,
    /// Matches decided by the lattice where eq 3 alone was ambiguous.
    pub resolved_by_lattice: usize,
    /// Spots dropped because eq 3 rejected their location (more than two cameras).
    pub rejected_by_location: usize,
    /// For each camera, the blobs that are in no spot (spurious, or their spot is unmatched).
    pub unmatched_blobs: Vec<Vec<usize>>,
}

/// What can go wrong in matching.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MatchingError {
    /// Matching needs at least two cameras.
    #[error("matching: {got} camera(s) given, at least 2 are needed")]
    TooFewCameras { got: usize },
    /// One view model per camera's blob list is needed.
    #[error("matching: {views} view models for {cameras} blob lists (one per camera)")]
    CountMismatch { views: usize, cameras: usize },
    /// A blob centroid is NaN or infinite. Drop it.
    #[error("matching: blob {blob} of camera {camera} has a non-finite centroid")]
    NonFiniteBlob { camera: usize, blob: usize },
    /// An option is out of range.
    #[error("matching: option {name} = {value} is invalid, it must be finite and > 0")]
    InvalidOption { name: &'static str, value: f64 },
    /// An assignment cost is NaN or infinite.
    #[error("assignment: cost ({row}, {col}) is not finite")]
    NonFiniteCost { row: usize, col: usize },
    /// The cameras cannot locate points together (see [`LocationError`]).
    #[error("matching: {0}")]
    Location(#[from] LocationError),
}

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

/// Integer lattice coordinates of blobs that form (part of) a distorted lattice, or `None` for
/// blobs off the lattice or unreachable from the seed. Where the walk gives two blobs one
/// coordinate, the blob nearest the position its lattice neighbours predict keeps it alone when
/// the other is clearly farther (see `CONTEST_FLOOR_PX`); otherwise they share it.
///
/// The basis is the most common nearest-neighbour step and the most common step not parallel to
/// it (so it is right-handed in the image); coordinates are assigned by a best-first walk over
/// neighbour steps within `tolerance` (lattice units) of an integer step with entries in
/// {-1, 0, 1}, from the blob with the most clean lattice neighbours. The walk carries a local
/// basis: each blob placed takes its parent's, corrected by the step that reached it (the
/// least change that maps the integer step onto the observed one), so a grid foreshortened
/// across a curved part (rows twice as far apart on the slope facing a camera as on the one
/// turning away) keeps its rows: a single global basis rounds a stretched row step to two.
pub fn lattice_coordinates(blobs: &[Point2<f64>], tolerance: f64) -> Vec<Option<[i32; 2]>> {
    let count = blobs.len();
    let mut coordinates = vec![None; count];
    if count < 4 {
        return coordinates;
    }
    // Neighbours of each blob, nearest first (at most 8).
    let neighbours: Vec<Vec<usize>> = (0..count)
        .map(|i| {
            let mut others: Vec<usize> = (0..count).filter(|&j| j != i).collect();
            others.sort_by(|&a, &b| {
                (blobs[a] - blobs[i])
                    .norm_squared()
                    .total_cmp(&(blobs[b] - blobs[i]).norm_squared())
            });
            others.truncate(8);
            others
        })
        .collect();
    let fold = |v: Vector2<f64>| {
        if v.x > 0.0 || (v.x == 0.0 && v.y > 0.0) {
            v
        } else {
            -v
        }
    };
    let nearest_steps: Vec<Vector2<f64>> = (0..count)
        .map(|i| fold(blobs[neighbours[i][0]] - blobs[i]))
        .collect();
    let Some(e1) = most_common_step(&nearest_steps) else {
        return coordinates;
    };
    let cross = |a: &Vector2<f64>, b: &Vector2<f64>| a.x * b.y - a.y * b.x;
    let mut other_steps = Vec::new();
    for i in 0..count {
        for &j in neighbours[i].iter().take(4) {
            let step = blobs[j] - blobs[i];
            let c = cross(&e1, &step);
            if c.abs() > 0.5 * e1.norm() * step.norm() {
                other_steps.push(if c > 0.0 { step } else { -step });
            }
        }
    }
    let Some(e2) = most_common_step(&other_steps) else {
        return coordinates;
    };
    let Some(to_lattice) = Matrix2::from_columns(&[e1, e2]).try_inverse() else {
        return coordinates;
    };
    // The integer step from blob a to blob b and how far it is from integer (lattice units),
    // when it is a unit step (entries in {-1, 0, 1}, not zero) within the tolerance, under the
    // inverse basis `to_lattice`.
    let unit_step_in = |to_lattice: &Matrix2<f64>, a: usize, b: usize| -> Option<([i32; 2], f64)> {
        let f = to_lattice * (blobs[b] - blobs[a]);
        let step = [f.x.round(), f.y.round()];
        let off = (f.x - step[0]).abs().max((f.y - step[1]).abs());
        let unit = step[0].abs() <= 1.0 && step[1].abs() <= 1.0 && step != [0.0, 0.0];
        (unit && off <= tolerance).then_some(([step[0] as i32, step[1] as i32], off))
    };
    let unit_step = |a: usize, b: usize| unit_step_in(&to_lattice, a, b);
    // Seed: the blob with the most neighbours at clean unit steps, then nearest the centroid
    // (a spurious blob rarely sits cleanly among lattice neighbours).
    let centroid = blobs.iter().fold(Vector2::zeros(), |acc, p| acc + p.coords) / count as f64;
    let clean_neighbours = |i: usize| {
        neighbours[i]
            .iter()
            .filter(|&&j| unit_step(i, j).is_some_and(|(_, off)| off < 0.5 * tolerance))
            .count()
    };
    let seed = (0..count)
        .max_by(|&a, &b| {
            clean_neighbours(a).cmp(&clean_neighbours(b)).then(
                (blobs[b].coords - centroid)
                    .norm_squared()
                    .total_cmp(&(blobs[a].coords - centroid).norm_squared()),
            )
        })
        .unwrap_or(0);
    // Best-first walk (Prim's order): each blob takes its coordinate from the cleanest step that
    // reaches it from a blob already placed. Two blobs may share a coordinate (a spurious blob
    // next to a spot): matching settles that by the eq 3 residual.
    let key = |off: f64| std::cmp::Reverse((off * 1e9) as u64);
    let global_basis = Matrix2::from_columns(&[e1, e2]);
    let mut local_basis = vec![global_basis; count];
    let mut heap = std::collections::BinaryHeap::new();
    heap.push((key(0.0), seed, [0i32, 0i32], seed));
    while let Some((_, current, coordinate, parent)) = heap.pop() {
        if coordinates[current].is_some() {
            continue;
        }
        coordinates[current] = Some(coordinate);
        if parent != current {
            local_basis[current] = corrected_basis(
                &local_basis[parent],
                blobs[current] - blobs[parent],
                coordinate,
                coordinates[parent].unwrap_or(coordinate),
            );
        }
        let Some(to_local) = local_basis[current].try_inverse() else {
            continue;
        };
        for &next in &neighbours[current] {
            if coordinates[next].is_some() {
                continue;
            }
            if let Some((step, off)) = unit_step_in(&to_local, current, next) {
                heap.push((
                    key(off),
                    next,
                    [coordinate[0] + step[0], coordinate[1] + step[1]],
                    current,
                ));
            }
        }
    }
    // Shared coordinates: keep the blob nearest the position its lattice neighbours predict.
    let mut groups: HashMap<[i32; 2], Vec<usize>> = HashMap::new();
    for (blob, coordinate) in coordinates.iter().enumerate() {
        if let Some(c) = coordinate {
            groups.entry(*c).or_default().push(blob);
        }
    }
    let basis = global_basis;
    let mut losers = Vec::new();
    for (coordinate, members) in &groups {
        if members.len() < 2 {
            continue;
        }
        let unique_at = |c: [i32; 2]| match groups.get(&c) {
            Some(m) if m.len() == 1 => Some(blobs[m[0]]),
            _ => None,
        };
        // Midpoints of opposite neighbours where both exist, else linear extrapolation from two
        // neighbours in a line, else a neighbour minus the global step.
        let mut symmetric = Vec::new();
        let mut extrapolated = Vec::new();
        let mut one_sided = Vec::new();
        let at =
            |k: i32, d: [i32; 2]| unique_at([coordinate[0] + k * d[0], coordinate[1] + k * d[1]]);
        for d in [[1, 0], [0, 1], [1, 1], [1, -1]] {
            if let (Some(p), Some(m)) = (at(1, d), at(-1, d)) {
                symmetric.push(Point2::from((p.coords + m.coords) / 2.0));
            }
            for sign in [1, -1] {
                let d = [sign * d[0], sign * d[1]];
                if let Some(near) = at(1, d) {
                    match at(2, d) {
                        Some(far) => {
                            extrapolated.push(Point2::from(2.0 * near.coords - far.coords))
                        }
                        None => {
                            one_sided.push(near - basis * Vector2::new(d[0] as f64, d[1] as f64))
                        }
                    }
                }
            }
        }
        let predictions = [symmetric, extrapolated, one_sided]
            .into_iter()
            .find(|p| !p.is_empty())
            .unwrap_or_default();
        if predictions.is_empty() {
            losers.extend(members.iter().copied());
            continue;
        }
        let predicted = predictions
            .iter()
            .fold(Vector2::zeros(), |acc, p| acc + p.coords)
            / predictions.len() as f64;
        let error = |blob: usize| (blobs[blob].coords - predicted).norm();
        let mut ranked: Vec<(f64, usize)> = members.iter().map(|&m| (error(m), m)).collect();
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Decisive only when the runner-up is clearly farther: otherwise they share it and
        // matching settles it by the eq 3 residual (or drops it as ambiguous).
        if ranked[1].0 > 2.0 * ranked[0].0 + CONTEST_FLOOR_PX {
            losers.extend(ranked[1..].iter().map(|r| r.1));
        }
    }
    for blob in losers {
        coordinates[blob] = None;
    }
    coordinates
}

/// `basis` corrected by the least change (in the Frobenius norm) that maps the integer step
/// from `from` to `to` onto the observed pixel step.
fn corrected_basis(
    basis: &Matrix2<f64>,
    observed_px: Vector2<f64>,
    to: [i32; 2],
    from: [i32; 2],
) -> Matrix2<f64> {
    let step = Vector2::new((to[0] - from[0]) as f64, (to[1] - from[1]) as f64);
    let length_squared = step.norm_squared();
    if length_squared == 0.0 {
        return *basis;
    }
    basis + (observed_px - basis * step) * step.transpose() / length_squared
}

/// A shared lattice coordinate goes to the blob nearest its predicted position alone if the next
/// one is more than twice as far plus this, px; otherwise they keep sharing it.
const CONTEST_FLOOR_PX: f64 = 1.0;

/// The mean of the largest cluster of steps (steps within 25 % of a step's length of it).
fn most_common_step(steps: &[Vector2<f64>]) -> Option<Vector2<f64>> {
    let mut best: Option<(usize, f64, Vector2<f64>)> = None;
    for candidate in steps {
        let radius = 0.25 * candidate.norm();
        if radius <= 0.0 {
            continue;
        }
        let members: Vec<&Vector2<f64>> = steps
            .iter()
            .filter(|s| (*s - candidate).norm() < radius)
            .collect();
        let mean = members.iter().fold(Vector2::zeros(), |acc, s| acc + **s) / members.len() as f64;
        let better = match &best {
            None => true,
            Some((count, length, _)) => {
                members.len() > *count || (members.len() == *count && mean.norm() < *length)
            }
        };
        if better {
            best = Some((members.len(), mean.norm(), mean));
        }
    }
    best.map(|(_, _, mean)| mean)
}

/// The 2x2 integer matrices with entries in {-1, 0, 1} and determinant +1. Both cameras see
/// the lit side of the surface and both bases are right-handed in the image, so the map between
/// their lattice coordinates keeps orientation (which excludes the mirror images of a symmetric
/// grid).
fn unimodular_maps() -> Vec<[[i32; 2]; 2]> {
    let mut maps = Vec::new();
    for a in -1i32..=1 {
        for b in -1..=1 {
            for c in -1..=1 {
                for d in -1..=1 {
                    if a * d - b * c == 1 {
                        maps.push([[a, b], [c, d]]);
                    }
                }
            }
        }
    }
    maps
}

/// Result of matching camera 0 against one other camera.
struct PairMatch {
    /// For each blob of camera 0: its partner in the other camera.
    partner: Vec<Option<usize>>,
    ambiguous_dropped: usize,
    resolved_by_lattice: usize,
    lattice_a: Vec<Option<[i32; 2]>>,
}

/// The minimum-cost assignment over the allowed pairs within the gate, padded so that any blob
/// may stay unmatched, and whether each assigned pair is confident. Returns, per blob of A,
/// its assigned partner and the confidence.
fn assign(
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

fn match_pair(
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

/// M c + offset.
fn apply_lattice_map(m: &[[i32; 2]; 2], offset: &[i32; 2], c: &[i32; 2]) -> [i32; 2] {
    [
        m[0][0] * c[0] + m[0][1] * c[1] + offset[0],
        m[1][0] * c[0] + m[1][1] * c[1] + offset[1],
    ]
}

/// A lattice map hypothesis: (weighted score, pairs within the gate, matrix M, offset).
type Hypothesis = (f64, usize, [[i32; 2]; 2], [i32; 2]);

/// Residual scale of the lattice map's vote weights, as a fraction of the gate: a true pair's
/// eq 3 residual is the centroids' noise (hundredths of a pixel), an epipolar-ambiguous wrong
/// pair's is spread over the whole gate.
const VOTE_SCALE_OF_GATE: f64 = 0.15;

/// The best map must outvote the runner-up by this many clean pairs' weight to be trusted.
const VOTE_MARGIN: f64 = 2.0;

/// The integer map (M, offset) between the two cameras' lattice coordinates that the gated
/// pairs support best; `None` unless it clearly outvotes every other map and covers at least
/// half the blobs that carry coordinates in both cameras (and at least four).
///
/// For a fixed matrix M every gated pair (i, j) votes for the offset LB_j - M LA_i with the
/// weight exp(-r^2 / 2 s^2) of its eq 3 residual r (s = [`VOTE_SCALE_OF_GATE`] of the gate):
/// a true pair counts about 1, a pair that only passes the gate because it lies on the same
/// epipolar line counts little. With counts alone (every pair 1), a map shifted by one lattice
/// row along the epipolar direction ties with the true one whenever a camera misses a row of
/// the grid, and matching fell back to eq 3 alone and dropped almost every spot as ambiguous
/// (1 of 45 spots located under another noise seed of `sphere_square30`).
fn lattice_map(
    lattice_a: &[Option<[i32; 2]>],
    lattice_b: &[Option<[i32; 2]>],
    residual: &DMatrix<f64>,
    gate: f64,
) -> Option<([[i32; 2]; 2], [i32; 2])> {
    let with_a: Vec<(usize, [i32; 2])> = lattice_a
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.map(|c| (i, c)))
        .collect();
    let with_b: Vec<(usize, [i32; 2])> = lattice_b
        .iter()
        .enumerate()
        .filter_map(|(j, c)| c.map(|c| (j, c)))
        .collect();
    if with_a.len() < 4 || with_b.len() < 4 {
        return None;
    }
    let scale = VOTE_SCALE_OF_GATE * gate;
    let gated: Vec<([i32; 2], [i32; 2], f64)> = with_a
        .iter()
        .flat_map(|&(i, ca)| {
            with_b
                .iter()
                .filter(move |&&(j, _)| residual[(i, j)] <= gate)
                .map(move |&(j, cb)| {
                    let r = residual[(i, j)] / scale;
                    (ca, cb, (-0.5 * r * r).exp())
                })
        })
        .collect();
    let apply = |m: &[[i32; 2]; 2], c: &[i32; 2]| {
        [
            m[0][0] * c[0] + m[0][1] * c[1],
            m[1][0] * c[0] + m[1][1] * c[1],
        ]
    };
    // The best hypothesis and the runner-up's weighted score.
    let mut best: Option<Hypothesis> = None;
    let mut runner_up = 0.0f64;
    let mut votes: HashMap<[i32; 2], (f64, usize)> = HashMap::new();
    for m in unimodular_maps() {
        votes.clear();
        for (ca, cb, weight) in &gated {
            let mapped = apply(&m, ca);
            let entry = votes
                .entry([cb[0] - mapped[0], cb[1] - mapped[1]])
                .or_insert((0.0, 0));
            entry.0 += weight;
            entry.1 += 1;
        }
        // Deterministic order of the candidates of this matrix.
        let mut candidates: Vec<([i32; 2], (f64, usize))> =
            votes.iter().map(|(o, v)| (*o, *v)).collect();
        candidates.sort_by_key(|candidate| candidate.0);
        for (offset, (weighted, count)) in candidates {
            match &best {
                Some((w, _, _, _)) if weighted <= *w => runner_up = runner_up.max(weighted),
                _ => {
                    if let Some((w, _, _, _)) = &best {
                        runner_up = runner_up.max(*w);
                    }
                    best = Some((weighted, count, m, offset));
                }
            }
        }
    }
    let (weighted, count, m, offset) = best?;
    let needed = (with_a.len().min(with_b.len()) / 2).max(4);
    if count < needed || weighted < runner_up + VOTE_MARGIN {
        return None;
    }
    Some((m, offset))
}

/// Check the shared inputs of the matching entry points.
fn check_inputs(
    blobs_px: &[&[Point2<f64>]],
    views: usize,
    options: &MatchOptions,
) -> Result<(), MatchingError> {
    if blobs_px.len() < 2 {
        return Err(MatchingError::TooFewCameras {
            got: blobs_px.len(),
        });
    }
    if views != blobs_px.len() {
        return Err(MatchingError::CountMismatch {
            views,
            cameras: blobs_px.len(),
        });
    }
    for (name, value) in [
        ("max_residual_px", options.max_residual_px),
        ("ambiguity_margin_px", options.ambiguity_margin_px),
        ("lattice_tolerance", options.lattice_tolerance),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(MatchingError::InvalidOption { name, value });
        }
    }
    for (camera, blobs) in blobs_px.iter().enumerate() {
        if let Some(blob) = blobs
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(MatchingError::NonFiniteBlob { camera, blob });
        }
    }
    Ok(())
}

/// Match blobs across cameras and locate each matched spot by eq 3.
///
/// `blobs_px[j]` holds camera j's blob centroids in pixels, `views[j]` its view model. Camera 0
/// is the reference.
pub fn match_spots(
    blobs_px: &[&[Point2<f64>]],
    views: &[ViewParams],
    options: &MatchOptions,
) -> Result<MatchReport, MatchingError> {
    check_inputs(blobs_px, views.len(), options)?;
    let triangulators = (1..views.len())
        .map(|k| Triangulator::new(&[views[0], views[k]]))
        .collect::<Result<Vec<_>, _>>()?;
    let location_options = LocationOptions {
        max_residual_px: options.max_residual_px,
    };
    match_with(
        blobs_px,
        options,
        |k, a, b| {
            let (_, phi) = triangulators[k - 1].solve(&[*a, *b]);
            (phi / 2.0).sqrt()
        },
        |cameras, pixels| {
            let located = if cameras.len() == 2 {
                triangulators[cameras[1] - 1].locate(pixels)
            } else {
                let used: Vec<ViewParams> = cameras.iter().map(|&k| views[k]).collect();
                locate_rejecting_outliers(&used, pixels, &location_options)
            };
            match located {
                Ok(location) if location.residual_px <= options.max_residual_px => {
                    Ok(Some(location))
                }
                Ok(_) | Err(LocationError::ResidualTooLarge { .. }) => Ok(None),
                Err(other) => Err(other.into()),
            }
        },
    )
}

/// [`match_spots`] for perspective cameras through flattening: every pairing is located by
/// [`locate_flattened`] (eq 3 on pixels flattened at the located point's depth), so the
/// residual gate applies to the flattened model. Pairings that flattening cannot locate (a
/// depth at or behind the camera) are no candidates.
pub fn match_spots_flattened(
    blobs_px: &[&[Point2<f64>]],
    views: &[FlattenedView],
    options: &MatchOptions,
    flattening: &FlatteningOptions,
) -> Result<MatchReport, MatchingError> {
    check_inputs(blobs_px, views.len(), options)?;
    let models: Vec<ViewParams> = views.iter().map(|v| *v.view()).collect();
    let triangulators = (1..views.len())
        .map(|k| Triangulator::new(&[models[0], models[k]]))
        .collect::<Result<Vec<_>, _>>()?;
    match_with(
        blobs_px,
        options,
        |k, a, b| {
            locate_flattened_with(
                &triangulators[k - 1],
                &[views[0], views[k]],
                &[*a, *b],
                flattening,
            )
            .map_or(f64::INFINITY, |l| l.residual_px)
        },
        |cameras, pixels| {
            let used: Vec<FlattenedView> = cameras.iter().map(|&k| views[k]).collect();
            match locate_flattened(&used, pixels, flattening) {
                Ok(location) if location.residual_px <= options.max_residual_px => {
                    Ok(Some(location))
                }
                Ok(_) => Ok(None),
                Err(FlatteningError::Location(LocationError::Singular { ratio, min })) => {
                    Err(LocationError::Singular { ratio, min }.into())
                }
                Err(_) => Ok(None),
            }
        },
    )
}

/// The matching pipeline over any camera model: `pair_residual(k, a, b)` is the eq 3 residual
/// (px) of blob pixel `a` of camera 0 with `b` of camera k; `locate(cameras, pixels)` locates a
/// spot from the listed cameras (`Ok(None)`: rejected).
fn match_with(
    blobs_px: &[&[Point2<f64>]],
    options: &MatchOptions,
    pair_residual: impl Fn(usize, &Point2<f64>, &Point2<f64>) -> f64,
    locate: impl Fn(&[usize], &[Point2<f64>]) -> Result<Option<Location>, MatchingError>,
) -> Result<MatchReport, MatchingError> {
    let cameras = blobs_px.len();
    let reference = blobs_px[0];
    let mut partners: Vec<Vec<Option<usize>>> = Vec::with_capacity(cameras - 1);
    let mut ambiguous_dropped = 0;
    let mut resolved_by_lattice = 0;
    let mut lattice_reference = vec![None; reference.len()];
    for (k, blobs) in blobs_px.iter().enumerate().skip(1) {
        let pair = match_pair(|a, b| pair_residual(k, a, b), reference, blobs, options)?;
        ambiguous_dropped += pair.ambiguous_dropped;
        resolved_by_lattice += pair.resolved_by_lattice;
        if k == 1 {
            lattice_reference = pair.lattice_a;
        }
        partners.push(pair.partner);
    }
    let mut spots = Vec::new();
    let mut rejected_by_location = 0;
    for i in 0..reference.len() {
        let mut blob_in_camera = vec![None; cameras];
        blob_in_camera[0] = Some(i);
        for k in 1..cameras {
            blob_in_camera[k] = partners[k - 1][i];
        }
        let seen: Vec<usize> = (0..cameras)
            .filter(|&k| blob_in_camera[k].is_some())
            .collect();
        if seen.len() < 2 {
            continue;
        }
        let pixels: Vec<Point2<f64>> = seen
            .iter()
            .map(|&k| blobs_px[k][blob_in_camera[k].unwrap_or(0)])
            .collect();
        match locate(&seen, &pixels)? {
            Some(location) => {
                for &rejected in &location.cameras_rejected {
                    if let Some(&camera) = seen.get(rejected) {
                        blob_in_camera[camera] = None;
                    }
                }
                spots.push(MatchedSpot {
                    point_in_base: location.point_in_base,
                    residual_px: location.residual_px,
                    blob_in_camera,
                    lattice: lattice_reference[i],
                });
            }
            None => rejected_by_location += 1,
        }
    }
    let unmatched_blobs = (0..cameras)
        .map(|k| {
            let mut used = vec![false; blobs_px[k].len()];
            for spot in &spots {
                if let Some(b) = spot.blob_in_camera[k] {
                    used[b] = true;
                }
            }
            (0..used.len()).filter(|&b| !used[b]).collect()
        })
        .collect();
    Ok(MatchReport {
        spots,
        ambiguous_dropped,
        resolved_by_lattice,
        rejected_by_location,
        unmatched_blobs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation2, Vector3};
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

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

    #[test]
    fn lattice_coordinates_of_a_sheared_grid_are_consistent() {
        let e1 = Vector2::new(21.0, 4.0);
        let e2 = Vector2::new(-6.0, 25.0);
        let mut blobs = Vec::new();
        let mut truth = Vec::new();
        for a in 0..7 {
            for b in 0..7 {
                if (a, b) == (2, 3) {
                    continue; // a missing spot
                }
                blobs.push(Point2::new(300.0, 200.0) + e1 * a as f64 + e2 * b as f64);
                truth.push([a, b]);
            }
        }
        let coordinates = lattice_coordinates(&blobs, 0.35);
        // Coordinates equal the truth up to one unimodular map and offset: check differences.
        let reference = coordinates[0].unwrap();
        let first = truth[0];
        let mut seen_map: Option<[[i32; 2]; 2]> = None;
        for m in unimodular_maps() {
            let ok = coordinates.iter().zip(&truth).all(|(c, t)| {
                let d = [t[0] - first[0], t[1] - first[1]];
                let c = c.unwrap();
                [c[0] - reference[0], c[1] - reference[1]]
                    == [
                        m[0][0] * d[0] + m[0][1] * d[1],
                        m[1][0] * d[0] + m[1][1] * d[1],
                    ]
            });
            if ok {
                seen_map = Some(m);
            }
        }
        assert!(seen_map.is_some(), "{coordinates:?}");
    }

    /// A 7x7 spot grid on a sphere of radius 120 mm (top at z = 50), rotated by `turn_rad`.
    fn sphere_grid(turn_rad: f64, spacing_mm: f64) -> Vec<Point3<f64>> {
        let centre = Point3::new(900.0, 0.0, 50.0 - 120.0);
        let rotation = Rotation2::new(turn_rad);
        let mut spots = Vec::new();
        for a in -3..=3 {
            for b in -3..=3 {
                let xy = rotation * Vector2::new(a as f64, b as f64) * spacing_mm;
                let z = (120.0f64.powi(2) - xy.norm_squared()).sqrt();
                spots.push(centre + Vector3::new(xy.x, xy.y, z));
            }
        }
        spots
    }

    struct Scene {
        blobs: [Vec<Point2<f64>>; 2],
        /// For each camera and blob: the spot it shows (None: spurious).
        identity: [Vec<Option<usize>>; 2],
    }

    fn observe(
        spots: &[Point3<f64>],
        views: &[ViewParams; 2],
        missing_in_b: Option<usize>,
        spurious_in_a: bool,
        rng: &mut ChaCha8Rng,
    ) -> Scene {
        let a = |p: &Point3<f64>| views[0].project(p);
        let b = |p: &Point3<f64>| views[1].project(p);
        observe_with(spots, [&a, &b], missing_in_b, spurious_in_a, rng)
    }

    type Projection<'a> = &'a dyn Fn(&Point3<f64>) -> Point2<f64>;

    fn observe_with(
        spots: &[Point3<f64>],
        views: [Projection<'_>; 2],
        missing_in_b: Option<usize>,
        spurious_in_a: bool,
        rng: &mut ChaCha8Rng,
    ) -> Scene {
        let noise = Normal::new(0.0, 0.2).unwrap();
        let mut blobs: [Vec<Point2<f64>>; 2] = [Vec::new(), Vec::new()];
        let mut identity: [Vec<Option<usize>>; 2] = [Vec::new(), Vec::new()];
        for camera in 0..2 {
            let mut entries: Vec<(Point2<f64>, Option<usize>)> = spots
                .iter()
                .enumerate()
                .filter(|(s, _)| !(camera == 1 && Some(*s) == missing_in_b))
                .map(|(s, p)| {
                    let pixel =
                        views[camera](p) + Vector2::new(noise.sample(rng), noise.sample(rng));
                    (pixel, Some(s))
                })
                .collect();
            if camera == 0 && spurious_in_a {
                let (min, max) = entries.iter().fold(
                    (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN)),
                    |(lo, hi), (p, _)| (lo.inf(&p.coords), hi.sup(&p.coords)),
                );
                let spurious = Point2::new(
                    rng.random_range(min.x..max.x),
                    rng.random_range(min.y..max.y),
                );
                entries.push((spurious, None));
            }
            entries.shuffle(rng);
            blobs[camera] = entries.iter().map(|e| e.0).collect();
            identity[camera] = entries.iter().map(|e| e.1).collect();
        }
        Scene { blobs, identity }
    }

    fn count_matches(report: &MatchReport, scene: &Scene) -> (usize, usize) {
        let mut right = 0;
        let mut wrong = 0;
        for spot in &report.spots {
            let a = scene.identity[0][spot.blob_in_camera[0].unwrap()];
            let b = scene.identity[1][spot.blob_in_camera[1].unwrap()];
            if a.is_some() && a == b {
                right += 1;
            } else {
                wrong += 1;
            }
        }
        (right, wrong)
    }

    #[test]
    fn missing_and_spurious_blobs_leave_every_other_spot_matched() {
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        let mut total_ambiguous = 0;
        let mut total_resolved = 0;
        let mut plain_matched = 0;
        let mut sum_squares = 0.0;
        let mut located = 0;
        for trial in 0..12 {
            let turn = rng.random_range(0.0..1.5);
            let spots = sphere_grid(turn, 9.0);
            let target = Point3::new(900.0, 0.0, 40.0);
            let azimuth = rng.random_range(-1.0..1.0);
            let views = [
                crate::vision::location::camera_looking_at(target, azimuth, 2.9),
                crate::vision::location::camera_looking_at(
                    target,
                    azimuth + rng.random_range(0.6..1.6),
                    2.7,
                ),
            ];
            let missing = rng.random_range(0..49);
            let scene = observe(&spots, &views, Some(missing), true, &mut rng);
            let blobs: [&[Point2<f64>]; 2] = [&scene.blobs[0], &scene.blobs[1]];
            let report = match_spots(&blobs, &views, &MatchOptions::default()).unwrap();
            let (right, wrong) = count_matches(&report, &scene);
            let without = MatchOptions {
                use_lattice: false,
                ..Default::default()
            };
            let plain = match_spots(&blobs, &views, &without).unwrap();
            let (plain_right, plain_wrong) = count_matches(&plain, &scene);
            assert_eq!(
                plain_wrong, 0,
                "trial {trial}: eq 3 alone made wrong matches"
            );
            plain_matched += plain_right;
            assert_eq!(wrong, 0, "trial {trial}: {wrong} wrong matches");
            assert_eq!(
                right, 48,
                "trial {trial}: {right} of 48 matched, report {report:?}"
            );
            total_ambiguous += report.ambiguous_dropped;
            total_resolved += report.resolved_by_lattice;
            for spot in &report.spots {
                let s = scene.identity[0][spot.blob_in_camera[0].unwrap()].unwrap();
                sum_squares += (spot.point_in_base - spots[s]).norm_squared();
                located += 1;
            }
        }
        println!(
            "12 trials, 49 spots, one missing in camera 1 and one spurious in camera 0: all 48 matched, 0 wrong; eq 3 ambiguities settled by the lattice {total_resolved}, dropped {total_ambiguous}; eq 3 alone (no lattice) matched {plain_matched} of {} with 0 wrong; location RMS {:.4} mm at sigma 0.2 px",
            12 * 48,
            (sum_squares / located as f64).sqrt()
        );
    }

    #[test]
    fn robustness_over_1000_random_scenes() {
        // Same scenes as above, 1000 seeds: a spurious blob within a few pixels of a real spot
        // (and within the ambiguity margin of eq 3) makes that spot ambiguous: it is dropped,
        // never mismatched.
        let mut rng = ChaCha8Rng::seed_from_u64(12345);
        let (mut complete, mut dropped_spots, mut wrong_total) = (0, 0, 0);
        let trials = 1000;
        for _ in 0..trials {
            let turn = rng.random_range(0.0..1.5);
            let spots = sphere_grid(turn, 9.0);
            let target = Point3::new(900.0, 0.0, 40.0);
            let azimuth = rng.random_range(-1.0..1.0);
            let views = [
                crate::vision::location::camera_looking_at(target, azimuth, 2.9),
                crate::vision::location::camera_looking_at(
                    target,
                    azimuth + rng.random_range(0.6..1.6),
                    2.7,
                ),
            ];
            let missing = rng.random_range(0..49);
            let scene = observe(&spots, &views, Some(missing), true, &mut rng);
            let blobs: [&[Point2<f64>]; 2] = [&scene.blobs[0], &scene.blobs[1]];
            let report = match_spots(&blobs, &views, &MatchOptions::default()).unwrap();
            let (right, wrong) = count_matches(&report, &scene);
            wrong_total += wrong;
            dropped_spots += 48 - right;
            if right == 48 {
                complete += 1;
            }
        }
        println!(
            "{trials} random scenes (one missing, one spurious): {complete} with all 48 spots matched, {dropped_spots} spots dropped as ambiguous in total, {wrong_total} wrong matches"
        );
        assert_eq!(wrong_total, 0);
        assert!(complete >= 970, "{complete}");
    }

    #[test]
    fn the_lattice_settles_rows_that_eq3_cannot_tell_apart() {
        // Flat grid whose rows lie in the cameras' epipolar plane: every spot of a row has the
        // same eq 3 residual with every other spot of the row.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let target = Point3::new(900.0, 0.0, 50.0);
        let views = [
            crate::vision::location::camera_looking_at(target, 0.2, 2.9),
            crate::vision::location::camera_looking_at(target, 1.3, 2.9),
        ];
        let (ka, kb) = (
            views[0].view_direction_in_base().unwrap(),
            views[1].view_direction_in_base().unwrap(),
        );
        let row = (ka.into_inner() - kb.into_inner()).normalize();
        let column = Vector3::z().cross(&row);
        let spots: Vec<Point3<f64>> = (0..49)
            .map(|k| {
                target + row * ((k % 7) as f64 - 3.0) * 9.0 + column * ((k / 7) as f64 - 3.0) * 9.0
            })
            .collect();
        let scene = observe(&spots, &views, Some(10), false, &mut rng);
        let blobs: [&[Point2<f64>]; 2] = [&scene.blobs[0], &scene.blobs[1]];
        let without = MatchOptions {
            use_lattice: false,
            ..Default::default()
        };
        let plain = match_spots(&blobs, &views, &without).unwrap();
        let (plain_right, plain_wrong) = count_matches(&plain, &scene);
        let report = match_spots(&blobs, &views, &MatchOptions::default()).unwrap();
        let (right, wrong) = count_matches(&report, &scene);
        println!(
            "epipolar-aligned rows: eq 3 alone {plain_right} right, {plain_wrong} wrong, {} dropped; with the lattice {right} right, {wrong} wrong",
            plain.ambiguous_dropped
        );
        assert_eq!(plain_wrong, 0);
        assert!(plain.ambiguous_dropped > 20);
        assert_eq!((right, wrong), (48, 0));
    }

    #[test]
    fn three_cameras_match_every_spot_in_every_camera() {
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let spots = sphere_grid(0.4, 9.0);
        let target = Point3::new(900.0, 0.0, 40.0);
        let views = [
            crate::vision::location::camera_looking_at(target, 0.1, 2.9),
            crate::vision::location::camera_looking_at(target, 1.2, 2.8),
            crate::vision::location::camera_looking_at(target, 2.3, 3.0),
        ];
        let noise = Normal::new(0.0, 0.2).unwrap();
        let mut blobs: Vec<Vec<Point2<f64>>> = Vec::new();
        let mut identity: Vec<Vec<usize>> = Vec::new();
        for view in &views {
            let mut order: Vec<usize> = (0..spots.len()).collect();
            order.shuffle(&mut rng);
            blobs.push(
                order
                    .iter()
                    .map(|&s| {
                        view.project(&spots[s])
                            + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng))
                    })
                    .collect(),
            );
            identity.push(order);
        }
        let lists: Vec<&[Point2<f64>]> = blobs.iter().map(|b| b.as_slice()).collect();
        let report = match_spots(&lists, &views, &MatchOptions::default()).unwrap();
        assert_eq!(report.spots.len(), 49);
        for spot in &report.spots {
            let truth = identity[0][spot.blob_in_camera[0].unwrap()];
            for camera in 1..3 {
                assert_eq!(
                    identity[camera][spot.blob_in_camera[camera].unwrap()],
                    truth
                );
            }
            assert!((spot.point_in_base - spots[truth]).norm() < 0.5);
        }
        assert!(report.unmatched_blobs.iter().all(|u| u.is_empty()));
    }

    #[test]
    fn perspective_cameras_match_through_flattening() {
        use crate::vision::flattening::tests::{Pinhole, cube};
        use crate::vision::{ViewSample, estimate_view, estimate_view_flattened};
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let target = Point3::new(900.0, 0.0, 40.0);
        let cameras = [
            Pinhole::looking_at(&target, 0.3, 1000.0),
            Pinhole::looking_at(&target, 1.3, 1000.0),
        ];
        let noise = Normal::new(0.0, 0.2).unwrap();
        let sample_points = cube(&mut rng, &target, 150.0, 40);
        let mut flattened = Vec::new();
        let mut orthographic = Vec::new();
        for camera in &cameras {
            let samples: Vec<ViewSample> = sample_points
                .iter()
                .map(|p| ViewSample {
                    point_in_base: *p,
                    pixel: camera.project(p)
                        + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
                })
                .collect();
            orthographic.push(
                estimate_view(&samples, None, &Default::default())
                    .unwrap()
                    .params,
            );
            flattened.push(
                estimate_view_flattened(&samples, None, &camera.intrinsics, &Default::default())
                    .unwrap(),
            );
        }
        let spots = sphere_grid(0.5, 9.0);
        let a = |p: &Point3<f64>| cameras[0].project(p);
        let b = |p: &Point3<f64>| cameras[1].project(p);
        let scene = observe_with(&spots, [&a, &b], Some(20), true, &mut rng);
        let blobs: [&[Point2<f64>]; 2] = [&scene.blobs[0], &scene.blobs[1]];
        let report =
            match_spots_flattened(&blobs, &flattened, &Default::default(), &Default::default())
                .unwrap();
        let (right, wrong) = count_matches(&report, &scene);
        let orthographic_views = [orthographic[0], orthographic[1]];
        let plain = match_spots(&blobs, &orthographic_views, &Default::default()).unwrap();
        let (plain_right, plain_wrong) = count_matches(&plain, &scene);
        let rms = |report: &MatchReport| {
            (report
                .spots
                .iter()
                .map(|spot| {
                    let s = scene.identity[0][spot.blob_in_camera[0].unwrap()].unwrap();
                    (spot.point_in_base - spots[s]).norm_squared()
                })
                .sum::<f64>()
                / report.spots.len() as f64)
                .sqrt()
        };
        let rms_mm = rms(&report);
        println!(
            "pinhole cameras at 1 m: flattened matching {right} right, {wrong} wrong (location RMS {rms_mm:.3} mm); orthographic matching {plain_right} right, {plain_wrong} wrong (location RMS {:.3} mm)",
            rms(&plain)
        );
        assert_eq!((right, wrong), (48, 0));
        assert!(rms_mm < 0.3);
    }

    #[test]
    fn empty_and_tiny_blob_lists_match_nothing_without_failing() {
        let target = Point3::new(900.0, 0.0, 50.0);
        let views = [
            crate::vision::location::camera_looking_at(target, 0.2, 2.9),
            crate::vision::location::camera_looking_at(target, 1.3, 2.9),
        ];
        let empty: [Point2<f64>; 0] = [];
        let one = [Point2::new(640.0, 480.0)];
        for lists in [
            [&empty[..], &empty[..]],
            [&one[..], &empty[..]],
            [&empty[..], &one[..]],
        ] {
            let report = match_spots(&lists, &views, &Default::default()).unwrap();
            assert!(report.spots.is_empty());
        }
        assert!(lattice_coordinates(&one, 0.35).iter().all(|c| c.is_none()));
    }

    #[test]
    fn matching_errors_name_the_problem() {
        let target = Point3::new(900.0, 0.0, 50.0);
        let view = crate::vision::location::camera_looking_at(target, 0.2, 2.9);
        let blobs = [Point2::new(1.0, 2.0)];
        let one: [&[Point2<f64>]; 1] = [&blobs];
        assert_eq!(
            match_spots(&one, &[view], &Default::default())
                .unwrap_err()
                .to_string(),
            "matching: 1 camera(s) given, at least 2 are needed"
        );
        let two: [&[Point2<f64>]; 2] = [&blobs, &blobs];
        assert_eq!(
            match_spots(&two, &[view], &Default::default())
                .unwrap_err()
                .to_string(),
            "matching: 1 view models for 2 blob lists (one per camera)"
        );
        let bad = [Point2::new(1.0, 2.0), Point2::new(f64::INFINITY, 0.0)];
        let two_bad: [&[Point2<f64>]; 2] = [&blobs, &bad];
        assert_eq!(
            match_spots(&two_bad, &[view, view], &Default::default())
                .unwrap_err()
                .to_string(),
            "matching: blob 1 of camera 1 has a non-finite centroid"
        );
        let options = MatchOptions {
            max_residual_px: -1.0,
            ..Default::default()
        };
        assert_eq!(
            match_spots(&two, &[view, view], &options)
                .unwrap_err()
                .to_string(),
            "matching: option max_residual_px = -1 is invalid, it must be finite and > 0"
        );
        let message = match_spots(&two, &[view, view], &Default::default())
            .unwrap_err()
            .to_string();
        assert!(
            message
                .starts_with("matching: location (eq 3): the cameras do not determine the point"),
            "{message}"
        );
    }
}
