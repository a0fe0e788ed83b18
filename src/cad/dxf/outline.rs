//! Pieces chained end to end into outlines, and a closed outline as a [`CadPath`].
//!
//! Chaining: from the first piece not yet used (in the file's order), the piece whose start or
//! end lies within the join tolerance of the chain's end is appended (turned round where its
//! end matched), until the chain returns to its start (closed) or nothing continues it (open).
//! Two candidates at one end are a branch and refused.
//!
//! Conversion: the joints are made to coincide (each at the mean of the two ends it joins;
//! a line becomes the chord, an arc keeps its sweep, `Shape::between`); then segment i is the
//! line's length or the arc's radius, sweep and side, with the turn from the previous piece's
//! end heading to its start heading (theta_1: the first piece's heading from the drawing's +X,
//! which the job's reference direction stands for; the outline may start at another vertex,
//! [`DxfOptions::start_vertex`]). The planar path then closes to rounding.

use nalgebra::Vector2;

use super::piece::{EntityRef, Piece, Shape};
use super::{DxfError, DxfOptions};
use crate::cad::{Arc, ArcSide, CadPath, Segment, normalize_turn_rad};

/// A chain of pieces, each running from the previous one's end.
#[derive(Debug, Clone)]
pub struct Outline {
    pub pieces: Vec<Piece>,
    /// Distance from the last piece's end to the first's start, mm.
    pub gap_mm: f64,
    pub closed: bool,
}

impl Outline {
    pub fn layer(&self) -> &str {
        &self.pieces[0].entity.layer
    }

    pub fn length_mm(&self) -> f64 {
        self.pieces.iter().map(|p| p.shape.length_mm()).sum()
    }

    /// The extent (width, height) of the pieces' points, mm.
    pub fn extent_mm(&self) -> [f64; 2] {
        let (mut low, mut high) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        for piece in &self.pieces {
            for k in 0..=32 {
                let p = piece.shape.point_at(k as f64 / 32.0);
                low = low.inf(&p);
                high = high.sup(&p);
            }
        }
        [high.x - low.x, high.y - low.y]
    }
}

/// Every chain of `pieces` (module doc), in the order of their first pieces in the file.
pub fn chain(
    file: &str,
    pieces: Vec<Piece>,
    options: &DxfOptions,
) -> Result<Vec<Outline>, DxfError> {
    let tolerance = options.join_tolerance_mm;
    let mut free: Vec<Option<Piece>> = pieces.into_iter().map(Some).collect();
    let mut outlines = Vec::new();
    while let Some(first) = free.iter().position(Option::is_some) {
        let piece = free[first].take().expect("position found it");
        let start = piece.shape.start_mm();
        let mut chain = vec![piece];
        loop {
            let last = chain.last().expect("never empty");
            if last.shape.is_closed() && chain.len() == 1 {
                break;
            }
            let end = last.shape.end_mm();
            if chain.len() > 1 && (end - start).norm() <= tolerance {
                break;
            }
            let candidates: Vec<(usize, bool)> = free
                .iter()
                .enumerate()
                .filter_map(|(i, p)| {
                    let p = p.as_ref()?;
                    if (p.shape.start_mm() - end).norm() <= tolerance {
                        Some((i, false))
                    } else if (p.shape.end_mm() - end).norm() <= tolerance {
                        Some((i, true))
                    } else {
                        None
                    }
                })
                .collect();
            match candidates[..] {
                [] => break,
                [(i, reverse)] => {
                    let mut next = free[i].take().expect("candidate is free");
                    if reverse {
                        next.shape = next.shape.reversed();
                    }
                    chain.push(next);
                }
                [(a, _), (b, _), ..] => {
                    return Err(DxfError::Branch {
                        file: file.into(),
                        at_mm: [end.x, end.y],
                        entities: vec![
                            last.entity.clone(),
                            free[a].as_ref().expect("free").entity.clone(),
                            free[b].as_ref().expect("free").entity.clone(),
                        ],
                    });
                }
            }
        }
        let end = chain.last().expect("never empty").shape.end_mm();
        let gap_mm = (end - start).norm();
        outlines.push(Outline {
            closed: gap_mm <= tolerance,
            gap_mm,
            pieces: chain,
        });
    }
    Ok(outlines)
}

/// The [`CadPath`] of a closed outline (module doc), each segment with the options' height,
/// speed and process flag; and the entity each segment came from.
pub fn to_cad_path(
    file: &str,
    outline: &Outline,
    options: &DxfOptions,
) -> Result<(CadPath, Vec<EntityRef>), DxfError> {
    if !outline.closed {
        let last = outline.pieces.last().expect("never empty");
        let end = last.shape.end_mm();
        return Err(DxfError::Open {
            file: file.into(),
            gap_mm: outline.gap_mm,
            end_mm: [end.x, end.y],
            entity: last.entity.clone(),
            tolerance_mm: options.join_tolerance_mm,
        });
    }
    let n = outline.pieces.len();
    // The outline from its start vertex: vertex k (from 1) is where piece k starts.
    let first = match options.start_vertex {
        None => 0,
        Some(k) if (1..=n).contains(&k) => k - 1,
        Some(k) => {
            return Err(DxfError::InvalidOption {
                name: "start_vertex".into(),
                value: k.to_string(),
                accepted: format!("1 ..= {n}, the outline's vertices"),
            });
        }
    };
    let pieces: Vec<&Piece> = (0..n).map(|i| &outline.pieces[(first + i) % n]).collect();
    // The joints: joint i is where piece i - 1 ends and piece i starts (joint 0: the start).
    let joints: Vec<Vector2<f64>> = (0..n)
        .map(|i| {
            let before = pieces[(i + n - 1) % n].shape.end_mm();
            (before + pieces[i].shape.start_mm()) / 2.0
        })
        .collect();
    let shapes: Vec<Shape> = (0..n)
        .map(|i| pieces[i].shape.between(joints[i], joints[(i + 1) % n]))
        .collect();
    let mut segments = Vec::with_capacity(n);
    let mut heading = 0.0;
    for shape in &shapes {
        let turn_rad = normalize_turn_rad(shape.heading_at(0.0) - heading);
        let arc = match *shape {
            Shape::Line { .. } => None,
            Shape::Arc {
                radius_mm,
                sweep_rad,
                ..
            } => Some(Arc {
                radius_mm,
                side: if sweep_rad > 0.0 {
                    ArcSide::Left
                } else {
                    ArcSide::Right
                },
            }),
        };
        segments.push(Segment {
            length_mm: shape.length_mm(),
            turn_rad,
            height_mm: options.height_mm,
            speed_mm_s: options.speed_mm_s,
            process: options.process,
            arc,
        });
        heading = shape.heading_at(1.0);
    }
    let entities = pieces.iter().map(|p| p.entity.clone()).collect();
    let pieces: Vec<Piece> = pieces.into_iter().cloned().collect();
    check_simple(file, &shapes, &pieces)?;
    let path = CadPath { segments };
    path.validate(file).map_err(|e| DxfError::Path {
        file: file.into(),
        detail: e.to_string(),
    })?;
    Ok((path, entities))
}

/// Refuses an outline that crosses itself: its pieces sampled at most 0.5 mm (and a tenth of
/// the shortest piece) apart, every pair of sample chords that are not neighbours tested.
fn check_simple(file: &str, shapes: &[Shape], pieces: &[Piece]) -> Result<(), DxfError> {
    let shortest = shapes
        .iter()
        .map(Shape::length_mm)
        .fold(f64::INFINITY, f64::min);
    let spacing = 0.5_f64.min(shortest / 10.0);
    let mut points: Vec<(Vector2<f64>, usize)> = Vec::new();
    for (index, shape) in shapes.iter().enumerate() {
        let steps = (shape.length_mm() / spacing).ceil().max(2.0) as usize;
        for k in 0..steps {
            points.push((shape.point_at(k as f64 / steps as f64), index));
        }
    }
    let m = points.len();
    let chords: Vec<(Vector2<f64>, Vector2<f64>, usize)> = (0..m)
        .map(|i| (points[i].0, points[(i + 1) % m].0, points[i].1))
        .collect();
    // Sorted by the chords' lowest x, so that a sweep meets only overlapping candidates.
    let mut order: Vec<usize> = (0..m).collect();
    let low_x = |i: usize| chords[i].0.x.min(chords[i].1.x);
    let high_x = |i: usize| chords[i].0.x.max(chords[i].1.x);
    order.sort_by(|&a, &b| low_x(a).total_cmp(&low_x(b)));
    for (rank, &i) in order.iter().enumerate() {
        for &j in &order[rank + 1..] {
            if low_x(j) > high_x(i) {
                break;
            }
            let neighbours = i.abs_diff(j) <= 1 || i.abs_diff(j) == m - 1;
            if neighbours {
                continue;
            }
            if let Some(at) = crossing(&chords[i], &chords[j]) {
                return Err(DxfError::SelfIntersection {
                    file: file.into(),
                    at_mm: [at.x, at.y],
                    entities: Box::new((
                        pieces[chords[i].2.min(chords[j].2)].entity.clone(),
                        pieces[chords[i].2.max(chords[j].2)].entity.clone(),
                    )),
                });
            }
        }
    }
    Ok(())
}

/// Where two chords cross (touching counts), if they do.
fn crossing(
    a: &(Vector2<f64>, Vector2<f64>, usize),
    b: &(Vector2<f64>, Vector2<f64>, usize),
) -> Option<Vector2<f64>> {
    let (p, r) = (a.0, a.1 - a.0);
    let (q, s) = (b.0, b.1 - b.0);
    let denominator = r.perp(&s);
    if denominator.abs() < 1e-300 {
        return None;
    }
    let t = (q - p).perp(&s) / denominator;
    let u = (q - p).perp(&r) / denominator;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then(|| p + r * t)
}

/// The heading the outline starts with, degrees from the drawing's +X in (-180, 180].
pub fn start_heading_deg(outline: &Outline) -> f64 {
    normalize_turn_rad(outline.pieces[0].shape.heading_at(0.0)).to_degrees()
}
