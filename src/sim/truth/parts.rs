//! Generated mesh workpieces unlike the analytic ones, shipped as `scenes/meshes/*.stl` for
//! what-if runs on mesh scenes:
//!
//! - [`RidgedPanel`]: a plate whose top carries parallel ridges along y of height growing
//!   along y: z = A(y) (r(x) - 1), r(x) = ((1 + cos(2 pi x / L)) / 2)^2,
//!   A(y) = A0 (1 + y / (2 W)); the crest through the origin. Not developable (A varies).
//! - [`PipeElbow`]: a 90 degree pipe elbow (a torus section with a wall) lying with its bend in
//!   the horizontal plane: the outer surface P(a, b) = C + (Rb + r cos b) e_r(a) + r sin b z,
//!   e_r(a) = (cos a, sin a, 0), C = (-Rb, 0, -r), a in [-45, 45] degrees; the crown (b = 90
//!   degrees, a = 0) at the origin, the pipe axis there along y. Positive Gaussian curvature on
//!   the outside of the bend, negative inside, zero along the crown.
//! - [`PanelLarge`]: a 500 x 350 mm freeform sheet for outlines far larger than one laser
//!   patch: a tensor-product bicubic Bezier height field z = sum_ij B_i(u) B_j(v) P_ij,
//!   u = x / L + 1/2, v = y / W + 1/2, B_i the cubic Bernstein polynomials, on a 4 x 4 net of
//!   heights [`PANEL_LARGE_NET_MM`] (45 mm of relief, slopes under 17 degrees): a dome on its
//!   -x half that turns into a saddle towards +x, so its Gaussian curvature takes both signs
//!   (neither a sphere nor a cylinder, and not developable).
//!
//! Regenerate the files with `cargo run --example gen_truth_parts` (a test checks that the
//! shipped files match these generators byte for byte).

use std::f64::consts::{FRAC_PI_4, TAU};

use nalgebra::{Point3, Vector3};

use crate::sim::world::mesh::Mesh;

/// The ridged panel (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RidgedPanel {
    pub length_mm: f64,
    pub width_mm: f64,
    pub thickness_mm: f64,
    /// A0: ridge height at y = 0.
    pub ridge_height_mm: f64,
    /// L: ridge spacing along x.
    pub ridge_spacing_mm: f64,
    /// Grid step of the top surface.
    pub step_mm: f64,
}

impl Default for RidgedPanel {
    /// The shipped panel: 240 x 180 x 4 mm, 6 mm ridges 120 mm apart, 1.5 mm grid.
    fn default() -> RidgedPanel {
        RidgedPanel {
            length_mm: 240.0,
            width_mm: 180.0,
            thickness_mm: 4.0,
            ridge_height_mm: 6.0,
            ridge_spacing_mm: 120.0,
            step_mm: 1.5,
        }
    }
}

/// The 80-byte header text of the shipped ridged panel STL.
pub const RIDGED_PANEL_STL_HEADER: &str =
    "geoloop ridged panel 240x180x4 mm, ridges 6 mm (1 + y/360), 120 mm apart, step 1.5 mm";

impl RidgedPanel {
    /// Height of the top surface at (x, y), panel frame.
    pub fn height_mm(&self, x: f64, y: f64) -> f64 {
        let c = (1.0 + (TAU * x / self.ridge_spacing_mm).cos()) / 2.0;
        self.ridge_amplitude_mm(y) * (c * c - 1.0)
    }

    fn ridge_amplitude_mm(&self, y: f64) -> f64 {
        self.ridge_height_mm * (1.0 + y / (2.0 * self.width_mm))
    }

    /// The closed panel mesh: top grid, side walls, flat bottom.
    pub fn mesh(&self) -> Mesh {
        let z_bottom = -1.25 * self.ridge_height_mm - self.thickness_mm;
        heightfield_plate(
            self.length_mm,
            self.width_mm,
            self.step_mm,
            z_bottom,
            |x, y| self.height_mm(x, y),
        )
    }
}

/// A closed plate: the top z = h(x, y) on a grid over length x width centred on the origin
/// (alternating diagonals), vertical side walls down to `z_bottom`, and a flat bottom (a fan
/// from its centre). Counter-clockwise seen from outside.
pub fn heightfield_plate(
    length_mm: f64,
    width_mm: f64,
    step_mm: f64,
    z_bottom: f64,
    height_mm: impl Fn(f64, f64) -> f64,
) -> Mesh {
    let ns = ((length_mm / step_mm).ceil() as usize).max(1);
    let nt = ((width_mm / step_mm).ceil() as usize).max(1);
    let x_of = |i: usize| -length_mm / 2.0 + length_mm * i as f64 / ns as f64;
    let y_of = |j: usize| -width_mm / 2.0 + width_mm * j as f64 / nt as f64;
    let id = |i: usize, j: usize| (j * (ns + 1) + i) as u32;
    let mut top = Mesh::default();
    for j in 0..=nt {
        for i in 0..=ns {
            let (x, y) = (x_of(i), y_of(j));
            top.vertices.push(Point3::new(x, y, height_mm(x, y)));
        }
    }
    for j in 0..nt {
        for i in 0..ns {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                top.triangles.extend([[a, b, c], [a, c, d]]);
            } else {
                top.triangles.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    let mut boundary: Vec<usize> = Vec::new();
    boundary.extend((0..ns).map(|i| id(i, 0) as usize));
    boundary.extend((0..nt).map(|j| id(ns, j) as usize));
    boundary.extend((1..=ns).rev().map(|i| id(i, nt) as usize));
    boundary.extend((1..=nt).rev().map(|j| id(0, j) as usize));
    let m = boundary.len() as u32;
    // Bottom ring after the top grid, then the bottom centre.
    let ring0 = top.vertices.len() as u32;
    for &k in &boundary {
        let p = top.vertices[k];
        top.vertices.push(Point3::new(p.x, p.y, z_bottom));
    }
    let centre = top.vertices.len() as u32;
    top.vertices.push(Point3::new(0.0, 0.0, z_bottom));
    for k in 0..m {
        let (t0, t1) = (
            boundary[k as usize] as u32,
            boundary[((k + 1) % m) as usize] as u32,
        );
        let (b0, b1) = (ring0 + k, ring0 + (k + 1) % m);
        top.triangles.extend([[t0, b0, b1], [t0, b1, t1]]);
        top.triangles.push([centre, b1, b0]);
    }
    top.normals = top.vertex_normals();
    top
}

/// The pipe elbow (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipeElbow {
    /// Rb: radius of the pipe axis about the bend centre.
    pub bend_radius_mm: f64,
    /// r: outer radius of the pipe.
    pub pipe_radius_mm: f64,
    pub wall_mm: f64,
    /// Steps along the 90 degree sweep (outer surface).
    pub sweep_steps: usize,
    /// Steps around the pipe.
    pub around_steps: usize,
}

impl Default for PipeElbow {
    /// The shipped elbow: bend radius 160 mm, pipe radius 50 mm, 4 mm wall; 120 x 160 steps
    /// (about 2 mm on the crown).
    fn default() -> PipeElbow {
        PipeElbow {
            bend_radius_mm: 160.0,
            pipe_radius_mm: 50.0,
            wall_mm: 4.0,
            sweep_steps: 120,
            around_steps: 160,
        }
    }
}

/// The 80-byte header text of the shipped pipe elbow STL.
pub const PIPE_ELBOW_STL_HEADER: &str =
    "geoloop pipe elbow 90 deg, bend radius 160 mm, pipe radius 50 mm, wall 4 mm, 120x160";

impl PipeElbow {
    /// The point and outward normal of the pipe surface of radius `radius_mm` at sweep angle
    /// `a` and angle `b` around the pipe (b = 90 degrees at the top).
    pub fn point_at(&self, radius_mm: f64, a: f64, b: f64) -> (Point3<f64>, Vector3<f64>) {
        let e_r = Vector3::new(a.cos(), a.sin(), 0.0);
        let c = Point3::new(-self.bend_radius_mm, 0.0, -self.pipe_radius_mm);
        let p = c
            + e_r * (self.bend_radius_mm + radius_mm * b.cos())
            + Vector3::z() * (radius_mm * b.sin());
        (p, e_r * b.cos() + Vector3::z() * b.sin())
    }

    /// The closed elbow: outer surface, inner surface (coarser along the sweep), end rings.
    pub fn mesh(&self) -> Mesh {
        let nb = self.around_steps.max(3);
        let na_out = self.sweep_steps.max(1);
        let na_in = (na_out / 10).max(1);
        let r_in = self.pipe_radius_mm - self.wall_mm;
        let a_of = |i: usize, n: usize| -FRAC_PI_4 + 2.0 * FRAC_PI_4 * i as f64 / n as f64;
        let b_of = |j: usize| TAU * j as f64 / nb as f64;
        let mut mesh = Mesh::default();
        let surface = |radius: f64, na: usize, outward: bool, mesh: &mut Mesh| -> u32 {
            let first = mesh.vertices.len() as u32;
            for i in 0..=na {
                for j in 0..nb {
                    mesh.vertices
                        .push(self.point_at(radius, a_of(i, na), b_of(j)).0);
                }
            }
            let id = |i: usize, j: usize| first + (i * nb + j % nb) as u32;
            for i in 0..na {
                for j in 0..nb {
                    let (p, q, r, s) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                    if outward {
                        mesh.triangles.extend([[p, q, r], [p, r, s]]);
                    } else {
                        mesh.triangles.extend([[p, r, q], [p, s, r]]);
                    }
                }
            }
            first
        };
        let outer = surface(self.pipe_radius_mm, na_out, true, &mut mesh);
        let inner = surface(r_in, na_in, false, &mut mesh);
        // End rings: at a = -45 degrees facing -e_a, at +45 degrees facing +e_a.
        for j in 0..nb {
            let j1 = (j + 1) % nb;
            let (o0, o1) = (outer + j as u32, outer + j1 as u32);
            let (n0, n1) = (inner + j as u32, inner + j1 as u32);
            mesh.triangles.extend([[o0, n1, n0], [o0, o1, n1]]);
            let (o0, o1) = (o0 + (na_out * nb) as u32, o1 + (na_out * nb) as u32);
            let (n0, n1) = (n0 + (na_in * nb) as u32, n1 + (na_in * nb) as u32);
            mesh.triangles.extend([[o0, n0, n1], [o0, n1, o1]]);
        }
        mesh.normals = mesh.vertex_normals();
        mesh
    }
}

/// The control net of the shipped large panel's top, mm: `PANEL_LARGE_NET_MM[i][j]` is P_ij,
/// i along x (u), j along y (v). The corners are the sheet's corners (a Bezier patch
/// interpolates them); the inner four lift the middle, the lower row i = 3 (the +x edge)
/// dips in its middle so that the top bends up across y there: a saddle beside the dome.
pub const PANEL_LARGE_NET_MM: [[f64; 4]; 4] = [
    [0.0, 27.5, 32.5, 7.5],
    [27.5, 70.0, 72.5, 32.5],
    [45.0, 42.5, 50.0, 47.5],
    [25.0, -5.0, 0.0, 30.0],
];

/// The large freeform panel (mm): a bicubic Bezier top over length x width, a flat bottom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanelLarge {
    /// L, along x.
    pub length_mm: f64,
    /// W, along y.
    pub width_mm: f64,
    /// How far the flat bottom lies below the top's lowest point (the corner (-L/2, -W/2) at
    /// z 0).
    pub thickness_mm: f64,
    /// The heights P_ij of the top's control net.
    pub net_mm: [[f64; 4]; 4],
    /// Grid step of the top surface.
    pub step_mm: f64,
}

impl Default for PanelLarge {
    /// The shipped panel: 500 x 350 mm, 3 mm under its lowest point, the net
    /// [`PANEL_LARGE_NET_MM`], a 3 mm grid (40782 triangles, 2.0 MB; the facets lie within
    /// 0.0045 mm of the Bezier top).
    fn default() -> PanelLarge {
        PanelLarge {
            length_mm: 500.0,
            width_mm: 350.0,
            thickness_mm: 3.0,
            net_mm: PANEL_LARGE_NET_MM,
            step_mm: 3.0,
        }
    }
}

/// The 80-byte header text of the shipped large panel STL.
pub const PANEL_LARGE_STL_HEADER: &str =
    "geoloop large panel 500x350 mm, bicubic Bezier top, 45 mm relief, step 3 mm";

/// The four cubic Bernstein polynomials at t.
fn bernstein3(t: f64) -> [f64; 4] {
    let s = 1.0 - t;
    [s * s * s, 3.0 * t * s * s, 3.0 * t * t * s, t * t * t]
}

impl PanelLarge {
    /// Height of the top surface at (x, y), panel frame (the panel spans x in [-L/2, L/2],
    /// y in [-W/2, W/2]; the polynomial goes on outside it).
    pub fn height_mm(&self, x: f64, y: f64) -> f64 {
        let bu = bernstein3(x / self.length_mm + 0.5);
        let bv = bernstein3(y / self.width_mm + 0.5);
        (0..4)
            .flat_map(|i| (0..4).map(move |j| (i, j)))
            .map(|(i, j)| bu[i] * bv[j] * self.net_mm[i][j])
            .sum()
    }

    /// The closed panel mesh: top grid, side walls, flat bottom [`Self::thickness_mm`] below
    /// the top's lowest grid point.
    pub fn mesh(&self) -> Mesh {
        // The top's lowest point among the grid's (the vertices heightfield_plate makes).
        let ns = ((self.length_mm / self.step_mm).ceil() as usize).max(1);
        let nt = ((self.width_mm / self.step_mm).ceil() as usize).max(1);
        let lowest_mm = (0..=ns)
            .flat_map(|i| (0..=nt).map(move |j| (i, j)))
            .map(|(i, j)| {
                self.height_mm(
                    self.length_mm * (i as f64 / ns as f64 - 0.5),
                    self.width_mm * (j as f64 / nt as f64 - 0.5),
                )
            })
            .fold(f64::MAX, f64::min);
        heightfield_plate(
            self.length_mm,
            self.width_mm,
            self.step_mm,
            lowest_mm - self.thickness_mm,
            |x, y| self.height_mm(x, y),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gaussian curvature of a height field z = h(x, y) from central differences of h:
    /// K = (h_xx h_yy - h_xy^2) / (1 + h_x^2 + h_y^2)^2.
    fn gaussian_curvature_per_mm2(h: impl Fn(f64, f64) -> f64, x: f64, y: f64) -> f64 {
        let d = 1.0;
        let hx = (h(x + d, y) - h(x - d, y)) / (2.0 * d);
        let hy = (h(x, y + d) - h(x, y - d)) / (2.0 * d);
        let hxx = (h(x + d, y) - 2.0 * h(x, y) + h(x - d, y)) / (d * d);
        let hyy = (h(x, y + d) - 2.0 * h(x, y) + h(x, y - d)) / (d * d);
        let hxy =
            (h(x + d, y + d) - h(x + d, y - d) - h(x - d, y + d) + h(x - d, y - d)) / (4.0 * d * d);
        (hxx * hyy - hxy * hxy) / (1.0 + hx * hx + hy * hy).powi(2)
    }

    #[test]
    fn the_large_panel_is_its_bezier_net() {
        let panel = PanelLarge::default();
        let (l, w) = (panel.length_mm, panel.width_mm);
        // A Bezier patch passes through its corner heights, and its centre is the net
        // weighted by (1, 3, 3, 1) / 8 along each direction.
        for (i, x) in [(0, -l / 2.0), (3, l / 2.0)] {
            for (j, y) in [(0, -w / 2.0), (3, w / 2.0)] {
                assert!((panel.height_mm(x, y) - PANEL_LARGE_NET_MM[i][j]).abs() < 1e-12);
            }
        }
        let weights = [1.0, 3.0, 3.0, 1.0];
        let centre: f64 = (0..4)
            .flat_map(|i| (0..4).map(move |j| (i, j)))
            .map(|(i, j)| weights[i] * weights[j] * PANEL_LARGE_NET_MM[i][j] / 64.0)
            .sum();
        assert!((panel.height_mm(0.0, 0.0) - centre).abs() < 1e-12);
    }

    #[test]
    fn the_large_panel_mesh_lies_on_its_height_field_within_five_micrometres() {
        let panel = PanelLarge::default();
        let mesh = panel.mesh();
        let bottom_z = mesh.vertices.iter().map(|v| v.z).fold(f64::MAX, f64::min);
        let top: Vec<bool> = mesh.vertices.iter().map(|v| v.z > bottom_z).collect();
        let mut top_vertices = 0;
        for (v, on_top) in mesh.vertices.iter().zip(&top) {
            if *on_top {
                assert!((v.z - panel.height_mm(v.x, v.y)).abs() < 1e-9, "{v}");
                top_vertices += 1;
            }
        }
        assert_eq!(top_vertices, 168 * 118);
        // The bottom lies 3 mm under the top's lowest point.
        let lowest_top = mesh
            .vertices
            .iter()
            .zip(&top)
            .filter(|(_, t)| **t)
            .map(|(v, _)| v.z)
            .fold(f64::MAX, f64::min);
        assert!((lowest_top - bottom_z - 3.0).abs() < 1e-9);
        // The facets' sag: the top at 28 barycentric points (a sixth apart) of every top facet
        // against the plane of the facet.
        let mut sag_mm: f64 = 0.0;
        for t in &mesh.triangles {
            if !t.iter().all(|&k| top[k as usize]) {
                continue;
            }
            let [a, b, c] = t.map(|k| mesh.vertices[k as usize]);
            for (i, j) in (0..=6).flat_map(|i| (0..=6 - i).map(move |j| (i, j))) {
                let (wa, wb) = (f64::from(i) / 6.0, f64::from(j) / 6.0);
                let p = a.coords * wa + b.coords * wb + c.coords * (1.0 - wa - wb);
                sag_mm = sag_mm.max((panel.height_mm(p.x, p.y) - p.z).abs());
            }
        }
        println!(
            "large panel: {} triangles, facet sag {sag_mm:.4} mm",
            mesh.triangles.len()
        );
        assert!(sag_mm < 0.005, "{sag_mm}");
        assert!(sag_mm > 0.001, "{sag_mm}: the test should see the facets");
    }

    #[test]
    fn the_large_panel_is_doubly_curved_with_curvature_of_both_signs_and_gentle_slopes() {
        let panel = PanelLarge::default();
        let h = |x: f64, y: f64| panel.height_mm(x, y);
        let (mut k_min, mut k_max) = (f64::MAX, f64::MIN);
        let (mut z_min, mut z_max, mut slope_max_deg) = (f64::MAX, f64::MIN, 0.0f64);
        for i in 0..=50 {
            for j in 0..=35 {
                let x = -249.0 + 498.0 * f64::from(i) / 50.0;
                let y = -174.0 + 348.0 * f64::from(j) / 35.0;
                let k = gaussian_curvature_per_mm2(h, x, y);
                (k_min, k_max) = (k_min.min(k), k_max.max(k));
                (z_min, z_max) = (z_min.min(h(x, y)), z_max.max(h(x, y)));
                let gradient =
                    ((h(x + 0.5, y) - h(x - 0.5, y)).hypot(h(x, y + 0.5) - h(x, y - 0.5))) / 1.0;
                slope_max_deg = slope_max_deg.max(gradient.atan().to_degrees());
            }
        }
        println!(
            "large panel: K {k_min:.3e} .. {k_max:.3e} /mm^2, relief {:.1} mm, slope up to {slope_max_deg:.1} deg",
            z_max - z_min
        );
        // A dome somewhere (K > 0, radii under 1 m) and a saddle elsewhere (K < 0).
        assert!(k_max > 1e-6 && k_min < -1e-6, "{k_min} {k_max}");
        assert!((30.0..=60.0).contains(&(z_max - z_min)), "{z_min} {z_max}");
        assert!(slope_max_deg < 25.0, "{slope_max_deg}");
    }

    #[test]
    fn the_shipped_large_panel_matches_its_generator() {
        let file =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/panel_large.stl");
        let shipped = std::fs::read(&file).unwrap();
        let generated = crate::sim::world::mesh_file::stl_binary_bytes(
            &PanelLarge::default().mesh(),
            PANEL_LARGE_STL_HEADER,
        );
        assert!(
            shipped == generated,
            "{} differs from its generator: run `cargo run --example gen_truth_parts`",
            file.display()
        );
    }
}
