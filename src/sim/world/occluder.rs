//! Simple occluder meshes for the table, the arm's links and the tool: boxes, capped cylinders
//! and small spheres (markers), all in world coordinates, normals outward.

use std::f64::consts::TAU;

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::mesh::Mesh;

/// One link of the arm as a cylinder between two world points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkSegment {
    pub start_in_world: Point3<f64>,
    pub end_in_world: Point3<f64>,
    pub radius_mm: f64,
}

impl LinkSegment {
    /// Links between consecutive joint points given in the robot base frame (e.g. from the
    /// arm's forward kinematics: base, shoulder, elbow, wrist, flange), all of `radius_mm`.
    pub fn chain(
        world_from_base: &Isometry3<f64>,
        points_in_base: &[Point3<f64>],
        radius_mm: f64,
    ) -> Vec<LinkSegment> {
        points_in_base
            .windows(2)
            .map(|w| LinkSegment {
                start_in_world: world_from_base * w[0],
                end_in_world: world_from_base * w[1],
                radius_mm,
            })
            .collect()
    }
}

/// An axis-aligned box (in the frame `world_from_box`), centred on that frame's origin.
pub fn box_mesh(world_from_box: &Isometry3<f64>, size_mm: Vector3<f64>) -> Mesh {
    let h = size_mm / 2.0;
    let mut mesh = Mesh::default();
    // Each face: outward normal and two in-face axes (u x v = normal).
    let faces = [
        (Vector3::x(), Vector3::y(), Vector3::z()),
        (-Vector3::x(), Vector3::z(), Vector3::y()),
        (Vector3::y(), Vector3::z(), Vector3::x()),
        (-Vector3::y(), Vector3::x(), Vector3::z()),
        (Vector3::z(), Vector3::x(), Vector3::y()),
        (-Vector3::z(), Vector3::y(), Vector3::x()),
    ];
    for (n, u, v) in faces {
        let c = n.component_mul(&h);
        let hu = u.component_mul(&h);
        let hv = v.component_mul(&h);
        let first = mesh.vertices.len() as u32;
        for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            mesh.vertices
                .push(world_from_box * Point3::from(c + hu * su + hv * sv));
            mesh.normals.push(world_from_box * n);
        }
        mesh.triangles
            .extend([[first, first + 1, first + 2], [first, first + 2, first + 3]]);
    }
    mesh
}

/// A capped cylinder of `radius_mm` from `a` to `b` with `sides` facets; empty when a == b.
pub fn cylinder_mesh(a: &Point3<f64>, b: &Point3<f64>, radius_mm: f64, sides: usize) -> Mesh {
    let axis = b - a;
    let len = axis.norm();
    let mut mesh = Mesh::default();
    if len < 1e-9 || radius_mm <= 0.0 {
        return mesh;
    }
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_axis_angle(
            &Vector3::x_axis(),
            std::f64::consts::PI,
        ))
    });
    let world_from_cyl = Isometry3::from_parts(Translation3::from(a.coords), rot);
    let n = sides.max(3);
    // Side: two rings with radial normals.
    for ring_z in [0.0, len] {
        for j in 0..n {
            let phi = TAU * j as f64 / n as f64;
            let radial = Vector3::new(phi.cos(), phi.sin(), 0.0);
            mesh.vertices
                .push(world_from_cyl * Point3::from(radial * radius_mm + Vector3::z() * ring_z));
            mesh.normals.push(world_from_cyl * radial);
        }
    }
    for j in 0..n as u32 {
        let k = (j + 1) % n as u32;
        let (b0, b1, t0, t1) = (j, k, j + n as u32, k + n as u32);
        mesh.triangles.extend([[b0, b1, t1], [b0, t1, t0]]);
    }
    // Caps: a centre vertex and a ring each.
    for (ring_z, normal) in [(0.0, -Vector3::z()), (len, Vector3::z())] {
        let centre = mesh.vertices.len() as u32;
        mesh.vertices
            .push(world_from_cyl * Point3::new(0.0, 0.0, ring_z));
        mesh.normals.push(world_from_cyl * normal);
        for j in 0..n {
            let phi = TAU * j as f64 / n as f64;
            mesh.vertices.push(
                world_from_cyl * Point3::new(radius_mm * phi.cos(), radius_mm * phi.sin(), ring_z),
            );
            mesh.normals.push(world_from_cyl * normal);
        }
        for j in 0..n as u32 {
            let (p, q) = (centre + 1 + j, centre + 1 + (j + 1) % n as u32);
            if normal.z > 0.0 {
                mesh.triangles.push([centre, p, q]);
            } else {
                mesh.triangles.push([centre, q, p]);
            }
        }
    }
    mesh
}

/// A small sphere (UV grid, `rings` latitude bands) for markers.
pub fn ball_mesh(centre: &Point3<f64>, radius_mm: f64, rings: usize) -> Mesh {
    let rings = rings.max(3);
    let seg = 2 * rings;
    let mut mesh = Mesh::default();
    // Pole, ring vertices, pole.
    mesh.vertices.push(centre + Vector3::z() * radius_mm);
    mesh.normals.push(Vector3::z());
    for i in 1..rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..seg {
            let phi = TAU * j as f64 / seg as f64;
            let n = Vector3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            );
            mesh.vertices.push(centre + n * radius_mm);
            mesh.normals.push(n);
        }
    }
    let south = mesh.vertices.len() as u32;
    mesh.vertices.push(centre - Vector3::z() * radius_mm);
    mesh.normals.push(-Vector3::z());
    let ring = |i: usize, j: usize| (1 + (i - 1) * seg + j % seg) as u32;
    for j in 0..seg {
        mesh.triangles.push([0, ring(1, j), ring(1, j + 1)]);
        mesh.triangles
            .push([south, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..seg {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i + 1, j),
                ring(i + 1, j + 1),
                ring(i, j + 1),
            );
            mesh.triangles.extend([[a, b, c], [a, c, d]]);
        }
    }
    mesh
}

/// The arm as one mesh of cylinders, one per link segment (16 facets each).
pub fn arm_mesh(links: &[LinkSegment]) -> Mesh {
    let mut mesh = Mesh::default();
    for l in links {
        mesh.append(&cylinder_mesh(
            &l.start_in_world,
            &l.end_in_world,
            l.radius_mm,
            16,
        ));
    }
    mesh
}
