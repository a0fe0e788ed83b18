//! Tessellation of the analytic workpieces into [`Mesh`]es whose vertices lie exactly on the
//! surface (normals exact too), and the measured tessellation error.
//!
//! The error of a flat triangle inscribed in a surface of radius R is its sag: an edge of
//! length e sags e^2 / (8 R); a triangle whose circumcircle has radius rho sags
//! R - sqrt(R^2 - rho^2) ~ rho^2 / (2 R). For the 2 micrometre budget on the sphere R = 120 mm
//! that means edges of about 1 mm, so only the cap the cameras and the laser see (polar angle
//! up to `fine_cap_deg` about the workpiece's +z) is fine; the rest of the sphere is coarse.
//!
//! - Sphere: rings of constant polar angle, each ring with as many vertices as its length
//!   needs, neighbouring rings zipped together (no cracks where the spacing changes).
//! - Plates: a grid over the arc-length coordinates (s, t) of the top surface, the bottom
//!   offset by the thickness along the exact normal, and side walls.

use std::f64::consts::{PI, TAU};

use nalgebra::{Point3, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Triangle;

use super::mesh::{Mesh, to_dvec, to_point};
use super::shape::AnalyticSurface;

/// Target edge length giving a triangle sag of about `sag_mm` on radius `radius_mm`: a right
/// triangle with legs e has circumradius e / sqrt(2), so sag ~ e^2 / (4 R); the zipped ring
/// triangles are a little more skewed (measured: sag ~ e^2 / (3.35 R)), hence e^2 = 3.2 R sag.
pub fn edge_for_sag_mm(radius_mm: f64, sag_mm: f64) -> f64 {
    (3.2 * radius_mm.abs() * sag_mm).sqrt()
}

/// How finely the sphere is cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereTessellation {
    /// Edge length inside the fine cap, mm.
    pub fine_edge_mm: f64,
    /// Polar angle of the fine cap about the workpiece +z, degrees.
    pub fine_cap_deg: f64,
    /// Edge length elsewhere, mm.
    pub coarse_edge_mm: f64,
}

impl SphereTessellation {
    /// The twin's default for a sphere: fine edges for a 1.8 micrometre sag over a 45 degree
    /// cap (radius 120: 94 mm of arc from the top), 6 mm edges elsewhere.
    pub fn for_radius(radius_mm: f64) -> SphereTessellation {
        SphereTessellation::for_radius_and_sag(radius_mm, super::TESSELLATION_SAG_MM)
    }

    /// Fine edges for a sag of `sag_mm` over the same 45 degree cap, coarse edges of 5% of the
    /// radius (or the fine edge if longer) elsewhere.
    pub fn for_radius_and_sag(radius_mm: f64, sag_mm: f64) -> SphereTessellation {
        let fine_edge_mm = edge_for_sag_mm(radius_mm, sag_mm);
        SphereTessellation {
            fine_edge_mm,
            fine_cap_deg: 45.0,
            coarse_edge_mm: (radius_mm * 0.05).max(fine_edge_mm),
        }
    }
}

/// A closed sphere of `radius_mm` about the origin, fine over the cap about +z.
pub fn sphere_mesh(radius_mm: f64, cut: &SphereTessellation) -> Mesh {
    let r = radius_mm;
    let cap = cut.fine_cap_deg.to_radians().clamp(0.0, PI);
    // Polar angles of the rings: fine steps up to the cap, coarse steps after. The top is a
    // small triangle centred on the pole (ring 0: three vertices at half a step), not a
    // vertex: a ray through the pole then meets a triangle's interior rather than the point
    // where many triangles meet, which ray-triangle tests may miss.
    let n_fine = (cap * r / cut.fine_edge_mm).ceil() as usize;
    let rest = PI - cap;
    let n_coarse = ((rest * r / cut.coarse_edge_mm).ceil() as usize).max(2);
    let first_step = if n_fine > 0 {
        cap / n_fine as f64
    } else {
        rest / n_coarse as f64
    };
    let mut thetas = vec![0.5 * first_step];
    for k in 1..=n_fine {
        thetas.push(cap * k as f64 / n_fine as f64);
    }
    let start = if n_fine > 0 { 1 } else { 2 };
    for k in start..=n_coarse {
        thetas.push(cap + rest * k as f64 / n_coarse as f64);
    }
    let last = thetas.len() - 1;
    thetas[last] = PI;
    let mut mesh = Mesh::default();
    let mut rings: Vec<(u32, usize, f64)> = Vec::new(); // (first vertex, count, azimuth offset)
    for (k, &theta) in thetas.iter().enumerate() {
        let edge = if theta <= cap + 1e-12 {
            cut.fine_edge_mm
        } else {
            cut.coarse_edge_mm
        };
        let count = if k == 0 {
            3
        } else if k == thetas.len() - 1 {
            1
        } else {
            ((TAU * r * theta.sin() / edge).ceil() as usize).max(3)
        };
        let offset = if k % 2 == 1 { 0.5 } else { 0.0 };
        let first = mesh.vertices.len() as u32;
        for j in 0..count {
            let phi = TAU * (j as f64 + offset) / count as f64;
            let n = Vector3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            );
            let n = if count == 1 {
                Vector3::new(0.0, 0.0, theta.cos().signum())
            } else {
                n
            };
            mesh.vertices.push(Point3::from(n * r));
            mesh.normals.push(n);
        }
        rings.push((first, count, offset));
    }
    mesh.triangles.push([0, 1, 2]);
    for w in rings.windows(2) {
        zip_rings(&mut mesh.triangles, w[0], w[1]);
    }
    mesh
}

/// Triangles between ring `a` (nearer the +z pole) and ring `b`, counter-clockwise seen from
/// outside, merging the two rings' azimuths in order.
fn zip_rings(out: &mut Vec<[u32; 3]>, a: (u32, usize, f64), b: (u32, usize, f64)) {
    let (a0, na, oa) = a;
    let (b0, nb, ob) = b;
    let az = |i: usize, n: usize, o: f64| (i as f64 + o) / n as f64;
    let va = |i: usize| a0 + (i % na) as u32;
    let vb = |j: usize| b0 + (j % nb) as u32;
    let (mut i, mut j) = (0usize, 0usize);
    while i < na || j < nb {
        let advance_a = if i == na {
            false
        } else if j == nb {
            true
        } else {
            az(i + 1, na, oa) <= az(j + 1, nb, ob)
        };
        if advance_a {
            if na > 1 {
                out.push([va(i), vb(j), va(i + 1)]);
            }
            i += 1;
        } else {
            if nb > 1 {
                out.push([va(i), vb(j), vb(j + 1)]);
            }
            j += 1;
        }
    }
}

/// Grid steps (along s, along t) for a plate surface with curvatures 1/rx, 1/ry, so that a
/// grid triangle sags at most about `sag_mm`; `max_step_mm` bounds flat directions.
pub fn plate_steps_mm(
    rx: Option<f64>,
    ry: Option<f64>,
    sag_mm: f64,
    max_step_mm: f64,
) -> (f64, f64) {
    let kx = rx.map(|r| 1.0 / r.abs()).unwrap_or(0.0);
    let ky = ry.map(|r| 1.0 / r.abs()).unwrap_or(0.0);
    // A grid triangle with legs a, b sags at most (kx a^2 + ky b^2) / 8 (at its hypotenuse).
    if ky == 0.0 {
        return (
            (8.0 * sag_mm / kx.max(1e-12)).sqrt().min(max_step_mm),
            max_step_mm,
        );
    }
    let step = (8.0 * sag_mm / (kx + ky)).sqrt().min(max_step_mm);
    (step, step)
}

/// A closed plate: the top surface sampled on an (s, t) grid over length x width, the
/// bottom `thickness_mm` below it along the normal, and four side walls.
pub fn plate_mesh(
    surface: &AnalyticSurface,
    length_mm: f64,
    width_mm: f64,
    thickness_mm: f64,
    steps_mm: (f64, f64),
) -> Mesh {
    let ns = ((length_mm / steps_mm.0).ceil() as usize).max(1);
    let nt = ((width_mm / steps_mm.1).ceil() as usize).max(1);
    let s_of = |i: usize| -length_mm / 2.0 + length_mm * i as f64 / ns as f64;
    let t_of = |j: usize| -width_mm / 2.0 + width_mm * j as f64 / nt as f64;
    let id = |i: usize, j: usize| (j * (ns + 1) + i) as u32;
    let mut top = Mesh::default();
    let mut bottom = Mesh::default();
    for j in 0..=nt {
        for i in 0..=ns {
            let (p, n) = surface.point_at(s_of(i), t_of(j));
            top.vertices.push(p);
            top.normals.push(n);
            bottom.vertices.push(p - n * thickness_mm);
            bottom.normals.push(-n);
        }
    }
    for j in 0..nt {
        for i in 0..ns {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            // Alternate the diagonal (a symmetric pattern on doubly curved surfaces).
            if (i + j) % 2 == 0 {
                top.triangles.extend([[a, b, c], [a, c, d]]);
                bottom.triangles.extend([[a, c, b], [a, d, c]]);
            } else {
                top.triangles.extend([[a, b, d], [b, c, d]]);
                bottom.triangles.extend([[a, d, b], [b, d, c]]);
            }
        }
    }
    // The boundary loop, counter-clockwise seen from above.
    let mut loop_ids: Vec<usize> = Vec::new();
    loop_ids.extend((0..ns).map(|i| id(i, 0) as usize));
    loop_ids.extend((0..nt).map(|j| id(ns, j) as usize));
    loop_ids.extend((1..=ns).rev().map(|i| id(i, nt) as usize));
    loop_ids.extend((1..=nt).rev().map(|j| id(0, j) as usize));
    let mut sides = Mesh::default();
    let m = loop_ids.len();
    for &k in &loop_ids {
        sides.vertices.push(top.vertices[k]);
        sides.vertices.push(bottom.vertices[k]);
    }
    for k in 0..m {
        let (t0, b0) = (2 * k as u32, 2 * k as u32 + 1);
        let (t1, b1) = (2 * ((k + 1) % m) as u32, 2 * ((k + 1) % m) as u32 + 1);
        sides.triangles.extend([[t0, b0, b1], [t0, b1, t1]]);
    }
    sides.normals = sides.vertex_normals();
    let mut mesh = top;
    mesh.append(&bottom);
    mesh.append(&sides);
    mesh
}

/// Tessellation error of the sphere's triangles whose three vertices lie within polar angle
/// `cap_deg` of +z: the largest distance from the analytic sphere to any point of those
/// triangles, computed exactly as R minus the distance from the centre to each triangle
/// (parry's point-triangle projection). Returns (max error mm, triangles counted).
pub fn sphere_cap_error_mm(mesh: &Mesh, radius_mm: f64, cap_deg: f64) -> (f64, usize) {
    let cos_cap = cap_deg.to_radians().cos();
    let mut worst = 0.0f64;
    let mut count = 0;
    for tri in &mesh.triangles {
        let p = tri.map(|i| mesh.vertices[i as usize]);
        if p.iter().any(|v| v.z / radius_mm < cos_cap - 1e-12) {
            continue;
        }
        count += 1;
        let t = Triangle::new(to_dvec(&p[0]), to_dvec(&p[1]), to_dvec(&p[2]));
        let proj = t.project_local_point(to_dvec(&Point3::origin()), false);
        let d = to_point(proj.point).coords.norm();
        worst = worst.max(radius_mm - d);
    }
    (worst, count)
}

/// Tessellation error of a mesh against an analytic surface, sampled: the largest |height| of
/// points on a barycentric grid (`per_edge` steps per edge) of each triangle accepted by
/// `keep` (given the triangle's vertices). Returns (max error mm, triangles counted).
pub fn sampled_error_mm(
    mesh: &Mesh,
    surface: &AnalyticSurface,
    per_edge: usize,
    keep: impl Fn(&[Point3<f64>; 3]) -> bool,
) -> (f64, usize) {
    let mut worst = 0.0f64;
    let mut count = 0;
    let n = per_edge.max(1);
    for tri in &mesh.triangles {
        let p = tri.map(|i| mesh.vertices[i as usize]);
        if !keep(&p) {
            continue;
        }
        count += 1;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                let q = p[0] + (p[1] - p[0]) * u + (p[2] - p[0]) * v;
                worst = worst.max(surface.project(&q).height_mm.abs());
            }
        }
    }
    (worst, count)
}
