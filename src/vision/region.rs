//! The camera-space region of the paper's Fig. 5: a user-defined pixel polygon per camera;
//! only the laser spots detected inside it characterize the surface of interest.
//!
//! A region is a simple polygon (convex or not, either orientation) in pixel coordinates (u
//! right, v down, pixel centres at integers). Membership is the even-odd crossing test with
//! half-open edges, so a point exactly on an edge or vertex gets one answer; points on the
//! boundary (within 1e-9 px) are counted inside (the region is closed).

use nalgebra::Point2;

use super::blob::Blob;

/// Distance below which a point counts as lying on the boundary, pixels.
const ON_BOUNDARY_PX: f64 = 1e-9;

/// Smallest accepted polygon area, square pixels.
pub const MIN_REGION_AREA_PX2: f64 = 1.0;

/// A validated pixel polygon of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraRegion {
    vertices_px: Vec<Point2<f64>>,
}

/// What can be wrong with a region polygon.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegionError {
    /// Give at least three vertices.
    #[error("a camera-space region needs at least 3 vertices, got {count}")]
    TooFewVertices {
        /// Number of vertices given.
        count: usize,
    },
    /// Every vertex coordinate must be a finite number of pixels.
    #[error("region vertex {index} = ({u_px}, {v_px}) px is not finite")]
    NonFiniteVertex {
        /// Index of the vertex.
        index: usize,
        /// Its u.
        u_px: f64,
        /// Its v.
        v_px: f64,
    },
    /// Remove the repeated vertex (the polygon is closed implicitly: do not repeat the first).
    #[error(
        "region vertex {index} = ({u_px}, {v_px}) px repeats the vertex before it (the polygon closes by itself: do not repeat the first vertex)"
    )]
    RepeatedVertex {
        /// Index of the vertex.
        index: usize,
        /// Its u.
        u_px: f64,
        /// Its v.
        v_px: f64,
    },
    /// The vertices are (nearly) collinear: spread them out.
    #[error(
        "region polygon area {area_px2:.3e} px^2 is degenerate: it must be at least {MIN_REGION_AREA_PX2} px^2 (are the vertices collinear?)"
    )]
    DegenerateArea {
        /// Absolute area of the polygon.
        area_px2: f64,
    },
    /// Reorder the vertices so that the outline does not cross itself.
    #[error(
        "region polygon crosses itself: edge {edge_a} and edge {edge_b} intersect (edge i runs from vertex i to vertex i+1)"
    )]
    SelfIntersecting {
        /// The first edge.
        edge_a: usize,
        /// The second edge.
        edge_b: usize,
    },
}

impl CameraRegion {
    /// Checks and stores a polygon: at least 3 finite vertices, no repeated consecutive vertex,
    /// an area of at least [`MIN_REGION_AREA_PX2`], and no self-intersection.
    pub fn new(vertices_px: Vec<Point2<f64>>) -> Result<Self, RegionError> {
        let n = vertices_px.len();
        if n < 3 {
            return Err(RegionError::TooFewVertices { count: n });
        }
        for (index, p) in vertices_px.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(RegionError::NonFiniteVertex {
                    index,
                    u_px: p.x,
                    v_px: p.y,
                });
            }
        }
        for index in 0..n {
            let p = vertices_px[index];
            if p == vertices_px[(index + n - 1) % n] {
                return Err(RegionError::RepeatedVertex {
                    index,
                    u_px: p.x,
                    v_px: p.y,
                });
            }
        }
        let region = Self { vertices_px };
        let area_px2 = region.area_px2();
        if area_px2 < MIN_REGION_AREA_PX2 {
            return Err(RegionError::DegenerateArea { area_px2 });
        }
        region.check_simple()?;
        Ok(region)
    }

    /// Builds a region from `[u, v]` pairs (as a scene file gives them).
    pub fn from_pixels(vertices_px: &[[f64; 2]]) -> Result<Self, RegionError> {
        Self::new(
            vertices_px
                .iter()
                .map(|&[u, v]| Point2::new(u, v))
                .collect(),
        )
    }

    /// The vertices, in the order given.
    pub fn vertices_px(&self) -> &[Point2<f64>] {
        &self.vertices_px
    }

    /// Absolute area (shoelace formula), square pixels.
    pub fn area_px2(&self) -> f64 {
        let n = self.vertices_px.len();
        let twice: f64 = (0..n)
            .map(|i| {
                let (a, b) = (self.vertices_px[i], self.vertices_px[(i + 1) % n]);
                a.x * b.y - b.x * a.y
            })
            .sum();
        0.5 * twice.abs()
    }

    /// Whether a pixel point lies inside the region or on its boundary.
    pub fn contains(&self, point_px: &Point2<f64>) -> bool {
        let n = self.vertices_px.len();
        let mut inside = false;
        for i in 0..n {
            let a = self.vertices_px[i];
            let b = self.vertices_px[(i + 1) % n];
            if distance_to_segment(point_px, &a, &b) <= ON_BOUNDARY_PX {
                return true;
            }
            // Half-open in v: an edge counts when the horizontal ray from the point crosses it
            // with a.y <= v < b.y or b.y <= v < a.y.
            if (a.y > point_px.y) != (b.y > point_px.y) {
                let u_cross = a.x + (point_px.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if point_px.x < u_cross {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// The blobs whose centroid lies in the region, in their input order, and how many were
    /// outside.
    pub fn filter_blobs(&self, blobs: &[Blob]) -> (Vec<Blob>, usize) {
        let inside: Vec<Blob> = blobs
            .iter()
            .filter(|b| self.contains(&b.centroid_px))
            .copied()
            .collect();
        let outside = blobs.len() - inside.len();
        (inside, outside)
    }

    /// Fails on the first pair of non-adjacent edges that intersect (or touch).
    fn check_simple(&self) -> Result<(), RegionError> {
        let n = self.vertices_px.len();
        let edge = |i: usize| (self.vertices_px[i], self.vertices_px[(i + 1) % n]);
        for i in 0..n {
            for j in (i + 1)..n {
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                let (a, b) = edge(i);
                let (c, d) = edge(j);
                let crossing = if adjacent {
                    // Adjacent edges share one vertex; they are bad only if they fold back
                    // onto each other (collinear and overlapping).
                    folds_back(&a, &b, &c, &d)
                } else {
                    segments_intersect(&a, &b, &c, &d)
                };
                if crossing {
                    return Err(RegionError::SelfIntersecting {
                        edge_a: i,
                        edge_b: j,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Twice the signed area of triangle (a, b, c): > 0 when c lies left of a -> b.
fn orient(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

fn on_segment(a: &Point2<f64>, b: &Point2<f64>, p: &Point2<f64>) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// Whether closed segments ab and cd share a point.
fn segments_intersect(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>, d: &Point2<f64>) -> bool {
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(c, d, a))
        || (d2 == 0.0 && on_segment(c, d, b))
        || (d3 == 0.0 && on_segment(a, b, c))
        || (d4 == 0.0 && on_segment(a, b, d))
}

/// For two edges sharing a vertex: whether they are collinear and overlap beyond it.
fn folds_back(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>, d: &Point2<f64>) -> bool {
    // Find the shared vertex s and the two far ends p (of ab) and q (of cd).
    let (s, p, q) = if b == c {
        (b, a, d)
    } else if d == a {
        (a, b, c)
    } else {
        return segments_intersect(a, b, c, d);
    };
    let (ps, qs) = (p - s, q - s);
    orient(s, p, q) == 0.0 && ps.dot(&qs) > 0.0
}

fn distance_to_segment(p: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    let ab = b - a;
    let length2 = ab.norm_squared();
    let t = if length2 > 0.0 {
        ((p - a).dot(&ab) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn region(vertices: &[[f64; 2]]) -> CameraRegion {
        CameraRegion::from_pixels(vertices).unwrap()
    }

    fn error(vertices: &[[f64; 2]]) -> String {
        CameraRegion::from_pixels(vertices).unwrap_err().to_string()
    }

    #[test]
    fn concave_l_shape_agrees_with_its_two_rectangles() {
        // L = [100, 300] x [100, 200]  union  [100, 180] x [200, 400], in both orientations.
        let l = [
            [100.0, 100.0],
            [300.0, 100.0],
            [300.0, 200.0],
            [180.0, 200.0],
            [180.0, 400.0],
            [100.0, 400.0],
        ];
        let mut reversed = l;
        reversed.reverse();
        let inside = |u: f64, v: f64| {
            ((100.0..=300.0).contains(&u) && (100.0..=200.0).contains(&v))
                || ((100.0..=180.0).contains(&u) && (200.0..=400.0).contains(&v))
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for r in [region(&l), region(&reversed)] {
            assert!((r.area_px2() - (200.0 * 100.0 + 80.0 * 200.0)).abs() < 1e-9);
            for _ in 0..5000 {
                let (u, v) = (rng.random_range(50.0..350.0), rng.random_range(50.0..450.0));
                assert_eq!(r.contains(&Point2::new(u, v)), inside(u, v), "({u}, {v})");
            }
        }
    }

    #[test]
    fn star_polygon_agrees_with_its_polar_outline() {
        // A 5-pointed star centred at (200, 200): radius alternating 100 and 40. A point is
        // inside iff its radius is below the outline's radius along its ray (star-shaped).
        let (c, spikes) = (Point2::new(200.0, 200.0), 5);
        let vertices: Vec<Point2<f64>> = (0..2 * spikes)
            .map(|k| {
                let a = std::f64::consts::PI * k as f64 / spikes as f64;
                let r = if k % 2 == 0 { 100.0 } else { 40.0 };
                c + nalgebra::Vector2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let star = CameraRegion::new(vertices.clone()).unwrap();
        let outline_radius = |angle: f64| {
            // Intersect the ray with each edge.
            let dir = nalgebra::Vector2::new(angle.cos(), angle.sin());
            let n = vertices.len();
            (0..n)
                .filter_map(|i| {
                    let (a, b) = (vertices[i] - c, vertices[(i + 1) % n] - c);
                    let e = b - a;
                    let det = dir.x * (-e.y) - dir.y * (-e.x);
                    if det.abs() < 1e-12 {
                        return None;
                    }
                    let t = (a.x * (-e.y) - a.y * (-e.x)) / det;
                    let s = (dir.x * a.y - dir.y * a.x) / det;
                    (t > 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
                })
                .fold(f64::INFINITY, f64::min)
        };
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for _ in 0..3000 {
            let angle = rng.random_range(0.0..std::f64::consts::TAU);
            let r = rng.random_range(0.0..120.0);
            let edge = outline_radius(angle);
            if (r - edge).abs() < 1e-6 {
                continue;
            }
            let p = c + nalgebra::Vector2::new(r * angle.cos(), r * angle.sin());
            assert_eq!(star.contains(&p), r < edge, "r {r} edge {edge}");
        }
    }

    #[test]
    fn boundary_points_are_inside_and_vertex_rays_count_once() {
        let square = region(&[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]);
        for p in [
            [0.0, 0.0],
            [5.0, 0.0],
            [10.0, 5.0],
            [10.0, 10.0],
            [0.0, 7.0],
        ] {
            assert!(square.contains(&Point2::new(p[0], p[1])), "{p:?}");
        }
        // A ray from the left passing exactly through vertices of a diamond.
        let diamond = region(&[[5.0, 0.0], [10.0, 5.0], [5.0, 10.0], [0.0, 5.0]]);
        assert!(diamond.contains(&Point2::new(5.0, 5.0)));
        assert!(!diamond.contains(&Point2::new(-1.0, 5.0)));
        assert!(!diamond.contains(&Point2::new(11.0, 5.0)));
        assert!(!diamond.contains(&Point2::new(-1.0, 0.0)));
        assert!(!diamond.contains(&Point2::new(0.5, 0.5)));
    }

    #[test]
    fn filter_keeps_blobs_inside_and_counts_the_rest() {
        let r = region(&[[0.0, 0.0], [100.0, 0.0], [100.0, 50.0], [0.0, 50.0]]);
        let blob = |u: f64, v: f64| Blob {
            centroid_px: Point2::new(u, v),
            area_px: 20,
            peak: 200,
            peak_above_background_gray: 160.0,
            signal_gray: 1000.0,
            elongation: 1.0,
            fitted: false,
            bounding_box: crate::vision::blob::PixelBox {
                u_min: 0,
                v_min: 0,
                u_max: 1,
                v_max: 1,
            },
        };
        let blobs = [
            blob(10.0, 10.0),
            blob(150.0, 10.0),
            blob(99.0, 49.0),
            blob(50.0, 51.0),
        ];
        let (inside, outside) = r.filter_blobs(&blobs);
        assert_eq!(outside, 2);
        assert_eq!(inside, vec![blobs[0], blobs[2]]);
    }

    #[test]
    fn each_region_error_names_what_was_wrong() {
        assert_eq!(
            error(&[[0.0, 0.0], [1.0, 1.0]]),
            "a camera-space region needs at least 3 vertices, got 2"
        );
        assert_eq!(
            error(&[[0.0, 0.0], [f64::NAN, 1.0], [1.0, 0.0]]),
            "region vertex 1 = (NaN, 1) px is not finite"
        );
        assert_eq!(
            error(&[[0.0, 0.0], [10.0, 0.0], [10.0, 0.0], [0.0, 10.0]]),
            "region vertex 2 = (10, 0) px repeats the vertex before it (the polygon closes by itself: do not repeat the first vertex)"
        );
        assert_eq!(
            error(&[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 0.0]]),
            "region vertex 0 = (0, 0) px repeats the vertex before it (the polygon closes by itself: do not repeat the first vertex)"
        );
        assert_eq!(
            error(&[[0.0, 0.0], [10.0, 10.0], [20.0, 20.0]]),
            "region polygon area 0.000e0 px^2 is degenerate: it must be at least 1 px^2 (are the vertices collinear?)"
        );
        // A bow tie: edges 0 (0,0)-(10,10) and 2 (10,0)-(0,20) cross at u = v = 20/3.
        assert_eq!(
            error(&[[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 20.0]]),
            "region polygon crosses itself: edge 0 and edge 2 intersect (edge i runs from vertex i to vertex i+1)"
        );
        // A spike folding back along its own edge.
        assert_eq!(
            error(&[[0.0, 0.0], [20.0, 0.0], [10.0, 0.0], [10.0, 10.0]]),
            "region polygon crosses itself: edge 0 and edge 1 intersect (edge i runs from vertex i to vertex i+1)"
        );
    }

    #[test]
    fn detected_spots_filtered_by_a_concave_region() {
        // Fig. 5 in small: 49 spots detected in a frame, kept only inside an L-shaped region;
        // the kept ones are exactly the true spots inside the L (by its two rectangles).
        use crate::vision::blob::{BlobDetector, DetectorSettings};
        use crate::vision::synthetic::{Shading, grid_spots, render};
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let spots = grid_spots(640, 480, 7, 7, 1.5, 100.0..160.0, &mut rng);
        let frame = render(640, 480, Shading::Shaded, &spots, &[], 2.0, &mut rng);
        let blobs = BlobDetector::new(DetectorSettings::default())
            .unwrap()
            .detect(&frame)
            .unwrap()
            .blobs;
        assert_eq!(blobs.len(), 49);
        let l = region(&[
            [50.0, 40.0],
            [600.0, 40.0],
            [600.0, 200.0],
            [250.0, 200.0],
            [250.0, 440.0],
            [50.0, 440.0],
        ]);
        let in_l = |u: f64, v: f64| {
            ((50.0..=600.0).contains(&u) && (40.0..=200.0).contains(&v))
                || ((50.0..=250.0).contains(&u) && (200.0..=440.0).contains(&v))
        };
        let (inside, outside) = l.filter_blobs(&blobs);
        let expected = spots.iter().filter(|s| in_l(s.u_px, s.v_px)).count();
        assert!(expected > 10 && expected < 40, "{expected}");
        assert_eq!(inside.len(), expected);
        assert_eq!(outside, 49 - expected);
        for b in &inside {
            assert!(in_l(b.centroid_px.x, b.centroid_px.y));
        }
    }
}
