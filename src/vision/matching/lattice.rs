//! The 7x7 lattice order: integer lattice coordinates of one camera's blobs
//! ([`lattice_coordinates`]) and the integer map between two cameras' coordinates that the
//! gated pairs support best.

use std::collections::HashMap;

use nalgebra::{DMatrix, Matrix2, Point2, Vector2};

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
    let neighbours = nearest_neighbours(blobs);
    let Some((e1, e2)) = lattice_basis(blobs, &neighbours) else {
        return coordinates;
    };
    let Some(to_lattice) = Matrix2::from_columns(&[e1, e2]).try_inverse() else {
        return coordinates;
    };
    let seed = walk_seed(blobs, &neighbours, &to_lattice, tolerance);
    let global_basis = Matrix2::from_columns(&[e1, e2]);
    walk_lattice(
        blobs,
        &neighbours,
        seed,
        global_basis,
        tolerance,
        &mut coordinates,
    );
    settle_shared_coordinates(blobs, global_basis, &mut coordinates);
    coordinates
}

/// Neighbours of each blob, nearest first (at most 8).
fn nearest_neighbours(blobs: &[Point2<f64>]) -> Vec<Vec<usize>> {
    let count = blobs.len();
    (0..count)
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
        .collect()
}

/// The lattice basis: the most common nearest-neighbour step (folded into one half-plane) and
/// the most common step among the four nearest neighbours not parallel to it, turned so that
/// the basis is right-handed in the image.
fn lattice_basis(
    blobs: &[Point2<f64>],
    neighbours: &[Vec<usize>],
) -> Option<(Vector2<f64>, Vector2<f64>)> {
    let count = blobs.len();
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
    let e1 = most_common_step(&nearest_steps)?;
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
    let e2 = most_common_step(&other_steps)?;
    Some((e1, e2))
}

/// The integer step from blob a to blob b and how far it is from integer (lattice units),
/// when it is a unit step (entries in {-1, 0, 1}, not zero) within the tolerance, under the
/// inverse basis `to_lattice`.
fn unit_step_in(
    blobs: &[Point2<f64>],
    tolerance: f64,
    to_lattice: &Matrix2<f64>,
    a: usize,
    b: usize,
) -> Option<([i32; 2], f64)> {
    let f = to_lattice * (blobs[b] - blobs[a]);
    let step = [f.x.round(), f.y.round()];
    let off = (f.x - step[0]).abs().max((f.y - step[1]).abs());
    let unit = step[0].abs() <= 1.0 && step[1].abs() <= 1.0 && step != [0.0, 0.0];
    (unit && off <= tolerance).then_some(([step[0] as i32, step[1] as i32], off))
}

/// The walk's seed: the blob with the most neighbours at clean unit steps, then nearest the
/// centroid (a spurious blob rarely sits cleanly among lattice neighbours).
fn walk_seed(
    blobs: &[Point2<f64>],
    neighbours: &[Vec<usize>],
    to_lattice: &Matrix2<f64>,
    tolerance: f64,
) -> usize {
    let count = blobs.len();
    let unit_step = |a: usize, b: usize| unit_step_in(blobs, tolerance, to_lattice, a, b);
    let centroid = blobs.iter().fold(Vector2::zeros(), |acc, p| acc + p.coords) / count as f64;
    let clean_neighbours = |i: usize| {
        neighbours[i]
            .iter()
            .filter(|&&j| unit_step(i, j).is_some_and(|(_, off)| off < 0.5 * tolerance))
            .count()
    };
    (0..count)
        .max_by(|&a, &b| {
            clean_neighbours(a).cmp(&clean_neighbours(b)).then(
                (blobs[b].coords - centroid)
                    .norm_squared()
                    .total_cmp(&(blobs[a].coords - centroid).norm_squared()),
            )
        })
        .unwrap_or(0)
}

/// The walk from `seed` that assigns the `coordinates`, each blob placed carrying its local
/// basis (`global_basis` corrected step by step, see [`corrected_basis`]).
fn walk_lattice(
    blobs: &[Point2<f64>],
    neighbours: &[Vec<usize>],
    seed: usize,
    global_basis: Matrix2<f64>,
    tolerance: f64,
    coordinates: &mut [Option<[i32; 2]>],
) {
    let count = blobs.len();
    // Best-first walk (Prim's order): each blob takes its coordinate from the cleanest step that
    // reaches it from a blob already placed. Two blobs may share a coordinate (a spurious blob
    // next to a spot): matching settles that by the eq 3 residual.
    let key = |off: f64| std::cmp::Reverse((off * 1e9) as u64);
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
            if let Some((step, off)) = unit_step_in(blobs, tolerance, &to_local, current, next) {
                heap.push((
                    key(off),
                    next,
                    [coordinate[0] + step[0], coordinate[1] + step[1]],
                    current,
                ));
            }
        }
    }
}

/// Shared coordinates: the blob nearest the position its lattice neighbours predict keeps the
/// coordinate alone when the runner-up is clearly farther; otherwise they share it.
fn settle_shared_coordinates(
    blobs: &[Point2<f64>],
    basis: Matrix2<f64>,
    coordinates: &mut [Option<[i32; 2]>],
) {
    let mut groups: HashMap<[i32; 2], Vec<usize>> = HashMap::new();
    for (blob, coordinate) in coordinates.iter().enumerate() {
        if let Some(c) = coordinate {
            groups.entry(*c).or_default().push(blob);
        }
    }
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

/// M c + offset.
pub(super) fn apply_lattice_map(m: &[[i32; 2]; 2], offset: &[i32; 2], c: &[i32; 2]) -> [i32; 2] {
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
pub(super) fn lattice_map(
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
