//! Watertight ray casts against triangle meshes: parry's BVH picks candidate triangles, and
//! each triangle is tested with the watertight algorithm of Woop, Benthin and Wald ("Watertight
//! Ray/Triangle Intersection", JCGT 2013). Its edge functions are computed identically for the
//! two triangles sharing an edge, so a ray through an edge or a vertex (the laser's central
//! beam on a sphere pole or a plate's grid vertex) always meets one of them instead of leaking
//! through to the far side, as a per-triangle test with independent rounding can.

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Vector as DVec3;
use parry3d_f64::shape::TriMesh;

/// Relative margin by which BVH boxes are grown before the slab test, so that rounding in the
/// slab test never culls a ray grazing a box face.
const BOX_MARGIN: f64 = 1e-9;

/// Distance along the ray (unit or not: in units of `dir`) to triangle (a, b, c), both faces,
/// or `None`; only hits with 0 <= t <= t_max count.
pub fn ray_triangle(
    origin: DVec3,
    dir: DVec3,
    a: DVec3,
    b: DVec3,
    c: DVec3,
    t_max: f64,
) -> Option<f64> {
    // The dominant axis of the direction becomes z; x, y follow in a right-handed order.
    let abs = dir.abs();
    let kz = if abs.x >= abs.y && abs.x >= abs.z {
        0
    } else if abs.y >= abs.z {
        1
    } else {
        2
    };
    let mut kx = (kz + 1) % 3;
    let mut ky = (kx + 1) % 3;
    if dir[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    let sz = 1.0 / dir[kz];
    let sx = dir[kx] * sz;
    let sy = dir[ky] * sz;
    let (pa, pb, pc) = (a - origin, b - origin, c - origin);
    let (ax, ay) = (pa[kx] - sx * pa[kz], pa[ky] - sy * pa[kz]);
    let (bx, by) = (pb[kx] - sx * pb[kz], pb[ky] - sy * pb[kz]);
    let (cx, cy) = (pc[kx] - sx * pc[kz], pc[ky] - sy * pc[kz]);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let (az, bz, cz) = (sz * pa[kz], sz * pb[kz], sz * pc[kz]);
    let t_scaled = u * az + v * bz + w * cz;
    let (t_scaled, det) = if det < 0.0 {
        (-t_scaled, -det)
    } else {
        (t_scaled, det)
    };
    if t_scaled < 0.0 || t_scaled > t_max * det {
        return None;
    }
    Some(t_scaled / det)
}

/// Slab test of a ray against a box grown by [`BOX_MARGIN`]; the entry distance or `f64::MAX`.
fn ray_box(origin: DVec3, inv_dir: DVec3, aabb: &Aabb, t_max: f64) -> f64 {
    let pad = (aabb.maxs - aabb.mins).max_element().max(1.0) * BOX_MARGIN;
    let (lo, hi) = (aabb.mins - DVec3::splat(pad), aabb.maxs + DVec3::splat(pad));
    let mut t0: f64 = 0.0;
    let mut t1 = t_max;
    for k in 0..3 {
        let (mut ta, mut tb) = (
            (lo[k] - origin[k]) * inv_dir[k],
            (hi[k] - origin[k]) * inv_dir[k],
        );
        if ta.is_nan() || tb.is_nan() {
            // The ray runs parallel to this slab, exactly on its plane: inside the slab.
            if origin[k] < lo[k] || origin[k] > hi[k] {
                return f64::MAX;
            }
            continue;
        }
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return f64::MAX;
        }
    }
    t0
}

/// First hit of a ray on a mesh within `t_max`: (triangle index, distance in units of `dir`).
pub fn cast_ray_watertight(
    mesh: &TriMesh,
    origin: DVec3,
    dir: DVec3,
    t_max: f64,
) -> Option<(u32, f64)> {
    let inv_dir = DVec3::ONE / dir;
    let vertices = mesh.vertices();
    let indices = mesh.indices();
    mesh.bvh().find_best(
        t_max,
        |node, best| ray_box(origin, inv_dir, &node.aabb(), best),
        |tri, best| {
            let [i, j, k] = indices[tri as usize];
            ray_triangle(
                origin,
                dir,
                vertices[i as usize],
                vertices[j as usize],
                vertices[k as usize],
                best,
            )
        },
    )
}
