//! The wavy plate shipped as `scenes/meshes/wavy_plate.stl` (a mesh-file workpiece): top
//! surface z = A (cos(2 pi x / Lx) cos(2 pi y / Ly) - 1), so its centre lies at the origin,
//! a flat bottom `thickness_mm` below the lowest point of the top, and side walls.
//!
//! Regenerate the file with `cargo run --example gen_wavy_plate` (a test checks that the
//! shipped file matches this generator byte for byte).

use std::f64::consts::TAU;

use nalgebra::{Point3, Vector3};

use super::mesh::Mesh;

/// Parameters of the wavy plate (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WavyPlate {
    pub length_mm: f64,
    pub width_mm: f64,
    pub thickness_mm: f64,
    pub amplitude_mm: f64,
    pub wavelength_x_mm: f64,
    pub wavelength_y_mm: f64,
    /// Grid step of the top surface.
    pub step_mm: f64,
}

impl Default for WavyPlate {
    /// The shipped plate: 200 x 160 x 4 mm, 3 mm waves of 200 mm x 240 mm, 1.2 mm grid.
    fn default() -> WavyPlate {
        WavyPlate {
            length_mm: 200.0,
            width_mm: 160.0,
            thickness_mm: 4.0,
            amplitude_mm: 3.0,
            wavelength_x_mm: 200.0,
            wavelength_y_mm: 240.0,
            step_mm: 1.2,
        }
    }
}

impl WavyPlate {
    /// Height of the top surface at (x, y) in the plate frame.
    pub fn height_mm(&self, x: f64, y: f64) -> f64 {
        let (kx, ky) = (TAU / self.wavelength_x_mm, TAU / self.wavelength_y_mm);
        self.amplitude_mm * ((kx * x).cos() * (ky * y).cos() - 1.0)
    }

    /// Upward unit normal of the top surface at (x, y).
    pub fn normal(&self, x: f64, y: f64) -> Vector3<f64> {
        let (kx, ky) = (TAU / self.wavelength_x_mm, TAU / self.wavelength_y_mm);
        let p = -self.amplitude_mm * kx * (kx * x).sin() * (ky * y).cos();
        let q = -self.amplitude_mm * ky * (kx * x).cos() * (ky * y).sin();
        Vector3::new(-p, -q, 1.0).normalize()
    }

    /// The closed plate mesh: fine top grid, flat bottom (a fan from its centre), side walls.
    pub fn mesh(&self) -> Mesh {
        let ns = ((self.length_mm / self.step_mm).ceil() as usize).max(1);
        let nt = ((self.width_mm / self.step_mm).ceil() as usize).max(1);
        let x_of = |i: usize| -self.length_mm / 2.0 + self.length_mm * i as f64 / ns as f64;
        let y_of = |j: usize| -self.width_mm / 2.0 + self.width_mm * j as f64 / nt as f64;
        let id = |i: usize, j: usize| (j * (ns + 1) + i) as u32;
        let mut top = Mesh::default();
        for j in 0..=nt {
            for i in 0..=ns {
                let (x, y) = (x_of(i), y_of(j));
                top.vertices.push(Point3::new(x, y, self.height_mm(x, y)));
                top.normals.push(self.normal(x, y));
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
        let z_bottom = -2.0 * self.amplitude_mm - self.thickness_mm;
        let mut boundary: Vec<usize> = Vec::new();
        boundary.extend((0..ns).map(|i| id(i, 0) as usize));
        boundary.extend((0..nt).map(|j| id(ns, j) as usize));
        boundary.extend((1..=ns).rev().map(|i| id(i, nt) as usize));
        boundary.extend((1..=nt).rev().map(|j| id(0, j) as usize));
        let m = boundary.len();
        // Side walls: each top boundary vertex and the point below it on the bottom plane.
        let mut sides = Mesh::default();
        for &k in &boundary {
            let p = top.vertices[k];
            sides.vertices.push(p);
            sides.vertices.push(Point3::new(p.x, p.y, z_bottom));
        }
        for k in 0..m {
            let (t0, b0) = (2 * k as u32, 2 * k as u32 + 1);
            let (t1, b1) = (2 * ((k + 1) % m) as u32, 2 * ((k + 1) % m) as u32 + 1);
            sides.triangles.extend([[t0, b0, b1], [t0, b1, t1]]);
        }
        sides.normals = sides.vertex_normals();
        // Bottom: a fan from the centre, facing down.
        let mut bottom = Mesh::default();
        bottom.vertices.push(Point3::new(0.0, 0.0, z_bottom));
        for &k in &boundary {
            let p = top.vertices[k];
            bottom.vertices.push(Point3::new(p.x, p.y, z_bottom));
        }
        bottom.normals = vec![-Vector3::z(); bottom.vertices.len()];
        for k in 0..m as u32 {
            bottom.triangles.push([0, 1 + (k + 1) % m as u32, 1 + k]);
        }
        let mut mesh = top;
        mesh.append(&sides);
        mesh.append(&bottom);
        mesh
    }
}

/// The 80-byte header text of the shipped STL.
pub const WAVY_PLATE_STL_HEADER: &str =
    "geoloop wavy plate 200x160x4 mm, A 3 mm, L 200 x 240 mm, step 1.2 mm";
