//! Free-form curves (ELLIPSE, SPLINE) as arcs and lines within a tolerance.
//!
//! A curve is split until each piece is matched by the circular arc through its ends and its
//! middle point (a line where those three are in line) to within the tolerance at fifteen more
//! points between them; an arc has second-order contact with the curve, so a 50 mm ellipse
//! needs tens of pieces at 0.01 mm, not the hundreds that chords would. The pieces meet end to
//! end (positions exact at every split), with a small turn between neighbours where the
//! curve's tangent and the arcs' differ.

use std::f64::consts::PI;

use nalgebra::Vector2;

use super::piece::Shape;

/// A piece is checked at the points dividing its parameter range into this many parts.
const CHECKS: usize = 16;

/// Deepest split of one curve (2^20 pieces at most).
const MAX_DEPTH: usize = 20;

/// Arcs and lines through the curve `point_at` over the parameter interval [t0, t1], each
/// within `tolerance_mm` of the curve.
pub fn approximate(
    point_at: &dyn Fn(f64) -> Vector2<f64>,
    t0: f64,
    t1: f64,
    tolerance_mm: f64,
) -> Vec<Shape> {
    let mut shapes = Vec::new();
    split(point_at, t0, t1, tolerance_mm, 0, &mut shapes);
    shapes
}

fn split(
    point_at: &dyn Fn(f64) -> Vector2<f64>,
    t0: f64,
    t1: f64,
    tolerance_mm: f64,
    depth: usize,
    shapes: &mut Vec<Shape>,
) {
    let shape = through_three(point_at(t0), point_at((t0 + t1) / 2.0), point_at(t1));
    let fits = shape.is_some_and(|shape| {
        (1..CHECKS).filter(|k| 2 * k != CHECKS).all(|k| {
            deviation_mm(&shape, &point_at(t0 + (t1 - t0) * k as f64 / CHECKS as f64))
                <= tolerance_mm
        })
    });
    match shape {
        Some(shape) if fits || depth >= MAX_DEPTH => shapes.push(shape),
        _ => {
            let middle = (t0 + t1) / 2.0;
            split(point_at, t0, middle, tolerance_mm, depth + 1, shapes);
            split(point_at, middle, t1, tolerance_mm, depth + 1, shapes);
        }
    }
}

/// The arc from `a` through `m` to `b`, or the line from `a` to `b` where the three are in
/// line (within 1e-12 of the chord's square); `None` where `a` and `b` coincide.
fn through_three(a: Vector2<f64>, m: Vector2<f64>, b: Vector2<f64>) -> Option<Shape> {
    let chord = b - a;
    if chord.norm() < 1e-12 {
        return None;
    }
    let (u, v) = (m - a, b - m);
    let cross = u.perp(&v);
    if cross.abs() <= 1e-12 * chord.norm_squared() {
        return Some(Shape::Line {
            from_mm: a,
            to_mm: b,
        });
    }
    // The circumcentre of a, m, b.
    let d = 2.0 * (a.x * (m.y - b.y) + m.x * (b.y - a.y) + b.x * (a.y - m.y));
    let (a2, m2, b2) = (a.norm_squared(), m.norm_squared(), b.norm_squared());
    let centre_mm = Vector2::new(
        (a2 * (m.y - b.y) + m2 * (b.y - a.y) + b2 * (a.y - m.y)) / d,
        (a2 * (b.x - m.x) + m2 * (a.x - b.x) + b2 * (m.x - a.x)) / d,
    );
    let angle = |p: Vector2<f64>| (p.y - centre_mm.y).atan2(p.x - centre_mm.x);
    let start_rad = angle(a);
    let counter_clockwise = cross > 0.0;
    let mut sweep_rad = (angle(b) - start_rad).rem_euclid(2.0 * PI);
    if !counter_clockwise {
        sweep_rad -= 2.0 * PI;
    }
    Some(Shape::Arc {
        centre_mm,
        radius_mm: (a - centre_mm).norm(),
        start_rad,
        sweep_rad,
    })
}

/// Distance from `point` to the shape's circle or line (the pieces are short, so the nearest
/// point of the full circle or line is on the piece).
fn deviation_mm(shape: &Shape, point: &Vector2<f64>) -> f64 {
    match *shape {
        Shape::Line { from_mm, to_mm } => {
            let d = (to_mm - from_mm).normalize();
            (point - from_mm).perp(&d).abs()
        }
        Shape::Arc {
            centre_mm,
            radius_mm,
            ..
        } => ((point - centre_mm).norm() - radius_mm).abs(),
    }
}

/// A point of a rational B-spline (de Boor's algorithm on homogeneous coordinates): `degree`,
/// the clamped or unclamped `knots`, `control` points and their `weights`, at parameter `t`
/// within the knots' valid range.
pub fn nurbs_point(
    degree: usize,
    knots: &[f64],
    control: &[Vector2<f64>],
    weights: &[f64],
    t: f64,
) -> Vector2<f64> {
    let n = control.len();
    // The knot span k with knots[k] <= t < knots[k + 1], within degree .. n - 1.
    let mut k = degree;
    while k + 1 < n && t >= knots[k + 1] {
        k += 1;
    }
    let mut d: Vec<(Vector2<f64>, f64)> = (0..=degree)
        .map(|j| {
            let i = j + k - degree;
            (control[i] * weights[i], weights[i])
        })
        .collect();
    for r in 1..=degree {
        for j in (r..=degree).rev() {
            let i = j + k - degree;
            let span = knots[i + degree + 1 - r] - knots[i];
            let alpha = if span > 0.0 {
                (t - knots[i]) / span
            } else {
                0.0
            };
            d[j] = (
                d[j - 1].0 * (1.0 - alpha) + d[j].0 * alpha,
                d[j - 1].1 * (1.0 - alpha) + d[j].1 * alpha,
            );
        }
    }
    d[degree].0 / d[degree].1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_circle_given_as_a_curve_comes_back_as_arcs_of_its_radius() {
        let circle = |t: f64| Vector2::new(3.0 + 20.0 * t.cos(), -1.0 + 20.0 * t.sin());
        let shapes = approximate(&circle, 0.0, 2.0 * PI, 1e-6);
        assert!(shapes.len() <= 4, "{} pieces", shapes.len());
        for shape in &shapes {
            let Shape::Arc {
                radius_mm,
                centre_mm,
                sweep_rad,
                ..
            } = *shape
            else {
                panic!("{shape:?}");
            };
            assert!((radius_mm - 20.0).abs() < 1e-9);
            assert!((centre_mm - Vector2::new(3.0, -1.0)).norm() < 1e-9);
            assert!(sweep_rad > 0.0);
        }
    }

    #[test]
    fn an_ellipse_is_matched_within_the_tolerance_everywhere() {
        let ellipse = |t: f64| Vector2::new(30.0 * t.cos(), 12.0 * t.sin());
        let shapes = approximate(&ellipse, 0.0, 2.0 * PI, 0.01);
        // Every curve point lies within the tolerance of some piece (a dense check).
        for k in 0..2000 {
            let p = ellipse(2.0 * PI * k as f64 / 2000.0);
            // The distance to each piece: to its circle or line where the point's foot falls
            // on the piece, else to its nearer end.
            let nearest = shapes
                .iter()
                .map(|s| {
                    let ends = (s.start_mm() - p).norm().min((s.end_mm() - p).norm());
                    match *s {
                        Shape::Arc {
                            centre_mm,
                            start_rad,
                            sweep_rad,
                            ..
                        } => {
                            let d = p - centre_mm;
                            let along = (d.y.atan2(d.x) - start_rad) * sweep_rad.signum();
                            if along.rem_euclid(2.0 * PI) <= sweep_rad.abs() {
                                deviation_mm(s, &p)
                            } else {
                                ends
                            }
                        }
                        Shape::Line { .. } => deviation_mm(s, &p).max(0.0).min(ends),
                    }
                })
                .fold(f64::INFINITY, f64::min);
            assert!(nearest <= 0.01, "{nearest} at {k}");
        }
        assert!(shapes.len() < 64, "{} pieces", shapes.len());
    }

    #[test]
    fn a_quadratic_nurbs_with_the_circle_weights_is_a_quarter_circle() {
        let w = std::f64::consts::FRAC_1_SQRT_2;
        let control = [
            Vector2::new(10.0, 0.0),
            Vector2::new(10.0, 10.0),
            Vector2::new(0.0, 10.0),
        ];
        for k in 0..=10 {
            let t = k as f64 / 10.0;
            let p = nurbs_point(
                2,
                &[0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
                &control,
                &[1.0, w, 1.0],
                t,
            );
            assert!((p.norm() - 10.0).abs() < 1e-12, "{p} at {t}");
        }
    }
}
