//! Closed-form inverse kinematics for the ortho-parallel arm with a spherical wrist
//! (ArcMate 100iB / M-6iB): every solution, the one nearest the current joints, limits honoured.
//!
//! Derivation (our joint table, ROS-Industrial joints `q`, angles `t = q + zero offset`):
//!
//! 1. Wrist centre `C = p6 - c4 * R06 * x`, with `p6, R06` link 6's frame (the faceplate frame
//!    times `flange_from_link6`) and `c4` J6's offset along x (100 mm).
//! 2. No lateral offset, so `C` lies in the plane of J1: `t1 = atan2(Cy, Cx)` (shoulder front)
//!    or `t1 + pi` (shoulder back, radial coordinate negated).
//! 3. In that plane (x radial, z up, origin on J2's axis) `d = Ry(t2) (u + Ry(-t3) f)`, where
//!    `u` = J3's origin (0, 600), `f` = J4's + J5's origins (615, 100) and
//!    `Ry(a) (x, z) = (x cos a + z sin a, -x sin a + z cos a)`. Then
//!    `|d|^2 = |u|^2 + |f|^2 + 2 (A cos t3 + B sin t3)` with `A = u.f`, `B = uz fx - ux fz`, so
//!    `t3 = delta +- acos(K)` with `delta = atan2(B, A)`, `K = (|d|^2 - |u|^2 - |f|^2) / (2 hypot(A, B))`
//!    (elbow up / down), and `t2 = angle(v) - angle(d)` with `v = u + Ry(-t3) f`.
//! 4. Wrist: `R36 = R03^T R06 = Rx(-t4) Ry(-t5) Rx(-t6)`; with `a = -t4, b = -t5, c = -t6`:
//!    `M00 = cos b`, `M01 = sin b sin c`, `M02 = sin b cos c`, `M10 = sin a sin b`,
//!    `M20 = -cos a sin b`, so `b = atan2(+-hypot(M01, M02), M00)` and `a`, `c` follow (flip).
//! 5. Each of the 8 solutions, zero offsets taken off, also yields its `+-2 pi` variants where a
//!    joint's range allows (J4, J6); those inside the limits are kept.

use nalgebra::{Isometry3, Matrix3, Rotation3, Vector2, Vector3};

use super::error::KinematicsError;
use super::fanuc::XyzWpr;
use super::geometry::{ArmGeometry, JointLimits, Joints};
use super::tool::Tool;

/// Below this |sin J5| the wrist counts as singular.
pub const WRIST_SINGULAR_SIN: f64 = 1e-6;

/// Below this distance of the wrist centre from J1's axis (mm) the shoulder counts as singular.
pub const SHOULDER_SINGULAR_MM: f64 = 1e-6;

const TOLERANCE_STRUCTURE: f64 = 1e-12;

/// The ortho-parallel parameters read from a geometry that has the nominal structure.
#[derive(Debug, Clone, Copy)]
struct OrthoParallel {
    /// J1's origin height plus J2's, mm.
    shoulder_z_mm: f64,
    /// J2's radial offset, mm.
    shoulder_x_mm: f64,
    /// Upper arm (J3's origin) in link 2's x-z plane, mm.
    upper: Vector2<f64>,
    /// Forearm (J4's plus J5's origin) in link 3's x-z plane, mm.
    fore: Vector2<f64>,
    /// J6's offset along x, mm.
    wrist_mm: f64,
    zero_offset_rad: Joints,
    link6_from_flange: Isometry3<f64>,
}

fn structure(geometry: &ArmGeometry) -> Result<OrthoParallel, KinematicsError> {
    let expected_axes = [
        Vector3::z(),
        Vector3::y(),
        -Vector3::y(),
        -Vector3::x(),
        -Vector3::y(),
        -Vector3::x(),
    ];
    for (i, (joint, axis)) in geometry.joints.iter().zip(expected_axes).enumerate() {
        if (joint.axis.into_inner() - axis).norm() > TOLERANCE_STRUCTURE {
            return Err(KinematicsError::NotOrthoParallel {
                reason: format!("J{} axis is {:?}, expected {:?}", i + 1, joint.axis, axis),
            });
        }
        let o = joint.origin_mm;
        let lateral_ok = o.y.abs() <= TOLERANCE_STRUCTURE;
        let along_ok = match i {
            0 => o.x.abs() <= TOLERANCE_STRUCTURE,
            4 | 5 => o.z.abs() <= TOLERANCE_STRUCTURE,
            _ => true,
        };
        if !(lateral_ok && along_ok && o.iter().all(|v| v.is_finite())) {
            return Err(KinematicsError::NotOrthoParallel {
                reason: format!(
                    "J{} origin ({:.6}, {:.6}, {:.6}) mm leaves the arm's plane or the spherical wrist",
                    i + 1,
                    o.x,
                    o.y,
                    o.z
                ),
            });
        }
    }
    let j = &geometry.joints;
    Ok(OrthoParallel {
        shoulder_z_mm: j[0].origin_mm.z + j[1].origin_mm.z,
        shoulder_x_mm: j[1].origin_mm.x,
        upper: Vector2::new(j[2].origin_mm.x, j[2].origin_mm.z),
        fore: Vector2::new(j[3].origin_mm.x + j[4].origin_mm.x, j[3].origin_mm.z),
        wrist_mm: j[5].origin_mm.x,
        zero_offset_rad: [0, 1, 2, 3, 4, 5].map(|i| j[i].zero_offset_rad),
        link6_from_flange: geometry.link6_from_flange,
    })
}

/// `Ry(a)` acting on an (x, z) pair.
fn rotate_y(angle: f64, v: Vector2<f64>) -> Vector2<f64> {
    let (s, c) = angle.sin_cos();
    Vector2::new(v.x * c + v.y * s, -v.x * s + v.y * c)
}

fn wrap_pi(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(std::f64::consts::TAU);
    if wrapped > std::f64::consts::PI {
        wrapped - std::f64::consts::TAU
    } else {
        wrapped
    }
}

/// The result of solving without limits: up to 8 solutions, angles in (-pi, pi].
fn solve_raw(
    geometry: &ArmGeometry,
    base_from_flange: &Isometry3<f64>,
) -> Result<Vec<Joints>, KinematicsError> {
    let pose = XyzWpr::from_isometry(base_from_flange);
    if !pose.is_finite() {
        return Err(KinematicsError::NonFinite { pose });
    }
    let arm = structure(geometry)?;
    let base_from_link6 = base_from_flange * arm.link6_from_flange.inverse();
    let r06 = base_from_link6.rotation.to_rotation_matrix();
    let centre = base_from_link6.translation.vector - arm.wrist_mm * (r06 * Vector3::x());
    let radius_mm = centre.x.hypot(centre.y);
    if radius_mm < SHOULDER_SINGULAR_MM {
        return Err(KinematicsError::ShoulderSingular { pose, radius_mm });
    }
    let u = arm.upper;
    let f = arm.fore;
    let a = u.dot(&f);
    let b = u.y * f.x - u.x * f.y;
    let r_ab = a.hypot(b);
    let delta = b.atan2(a);
    let base_t1 = centre.y.atan2(centre.x);
    let mut solutions = Vec::with_capacity(8);
    let mut nearest_distance = f64::INFINITY;
    let mut reach = (f64::INFINITY, 0.0_f64);
    for (t1, radial) in [
        (base_t1, radius_mm),
        (base_t1 + std::f64::consts::PI, -radius_mm),
    ] {
        let d = Vector2::new(radial - arm.shoulder_x_mm, centre.z - arm.shoulder_z_mm);
        let k = (d.norm_squared() - u.norm_squared() - f.norm_squared()) / (2.0 * r_ab);
        let max_mm = (u.norm_squared() + f.norm_squared() + 2.0 * r_ab).sqrt();
        let min_mm = (u.norm_squared() + f.norm_squared() - 2.0 * r_ab)
            .max(0.0)
            .sqrt();
        reach = (min_mm, max_mm);
        if !(-1.0..=1.0).contains(&k) {
            nearest_distance = nearest_distance.min(d.norm());
            continue;
        }
        let half = (1.0 - k * k).sqrt().atan2(k);
        for t3 in [delta + half, delta - half] {
            let v = u + rotate_y(-t3, f);
            let t2 = v.y.atan2(v.x) - d.y.atan2(d.x);
            let r03 = Rotation3::from_axis_angle(&Vector3::z_axis(), t1)
                * Rotation3::from_axis_angle(&Vector3::y_axis(), t2 - t3);
            let m: Matrix3<f64> = (r03.transpose() * r06).into_inner();
            let sin_b = m[(0, 1)].hypot(m[(0, 2)]);
            if sin_b < WRIST_SINGULAR_SIN {
                return Err(KinematicsError::WristSingular {
                    pose,
                    sin_j5: sin_b,
                    threshold: WRIST_SINGULAR_SIN,
                });
            }
            let b5 = sin_b.atan2(m[(0, 0)]);
            let c6 = m[(0, 1)].atan2(m[(0, 2)]);
            let a4 = m[(1, 0)].atan2(-m[(2, 0)]);
            let pi = std::f64::consts::PI;
            for (a4, b5, c6) in [(a4, b5, c6), (a4 + pi, -b5, c6 + pi)] {
                let t = [t1, t2, t3, -a4, -b5, -c6];
                let mut q = [0.0; 6];
                for i in 0..6 {
                    q[i] = wrap_pi(t[i] - arm.zero_offset_rad[i]);
                }
                solutions.push(q);
            }
        }
    }
    if solutions.is_empty() {
        return Err(KinematicsError::Unreachable {
            pose,
            distance_mm: nearest_distance,
            min_mm: reach.0,
            max_mm: reach.1,
        });
    }
    Ok(solutions)
}

/// Every variant of `q` shifted by multiples of 2 pi that stays inside the limits.
fn variants_within(q: &Joints, limits: &JointLimits, out: &mut Vec<Joints>) {
    let tau = std::f64::consts::TAU;
    let mut options: [Vec<f64>; 6] = Default::default();
    for i in 0..6 {
        for k in -2..=2 {
            let v = q[i] + f64::from(k) * tau;
            if v >= limits.min_rad[i] && v <= limits.max_rad[i] {
                options[i].push(v);
            }
        }
        if options[i].is_empty() {
            return;
        }
    }
    let mut index = [0usize; 6];
    loop {
        out.push([0, 1, 2, 3, 4, 5].map(|i| options[i][index[i]]));
        let mut i = 0;
        loop {
            if i == 6 {
                return;
            }
            index[i] += 1;
            if index[i] < options[i].len() {
                break;
            }
            index[i] = 0;
            i += 1;
        }
    }
}

fn distance_sq(a: &Joints, b: &Joints) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

impl ArmGeometry {
    /// Every joint solution inside `limits` that puts the faceplate at `base_from_flange`
    /// (up to 8 configurations, plus their +-2 pi variants on J4 and J6). Needs the nominal
    /// structure; an empty list means all solutions break a limit (see [`Self::inverse_nearest`]
    /// for the error that names the joint).
    pub fn inverse_all(
        &self,
        base_from_flange: &Isometry3<f64>,
        limits: &JointLimits,
    ) -> Result<Vec<Joints>, KinematicsError> {
        let raw = solve_raw(self, base_from_flange)?;
        let mut out = Vec::with_capacity(raw.len() * 2);
        for q in &raw {
            variants_within(q, limits, &mut out);
        }
        Ok(out)
    }

    /// The solution inside `limits` nearest `current` (Euclidean in joint space) that puts the
    /// faceplate at `base_from_flange`.
    pub fn inverse_nearest(
        &self,
        base_from_flange: &Isometry3<f64>,
        limits: &JointLimits,
        current: &Joints,
    ) -> Result<Joints, KinematicsError> {
        let raw = solve_raw(self, base_from_flange)?;
        let mut within = Vec::with_capacity(raw.len() * 2);
        for q in &raw {
            variants_within(q, limits, &mut within);
        }
        if let Some(best) = within
            .iter()
            .min_by(|a, b| distance_sq(a, current).total_cmp(&distance_sq(b, current)))
        {
            return Ok(*best);
        }
        let nearest_raw = raw
            .iter()
            .min_by(|a, b| distance_sq(a, current).total_cmp(&distance_sq(b, current)))
            .copied()
            .unwrap_or_default();
        let joint = limits.first_violation(&nearest_raw).unwrap_or(0);
        Err(KinematicsError::OutsideLimits {
            pose: XyzWpr::from_isometry(base_from_flange),
            solutions: raw.len(),
            joint: joint + 1,
            value_deg: nearest_raw[joint].to_degrees(),
            min_deg: limits.min_rad[joint].to_degrees(),
            max_deg: limits.max_rad[joint].to_degrees(),
        })
    }

    /// [`Self::inverse_nearest`] for a tool point pose: `base_from_tcp` of `tool`.
    pub fn inverse_tcp_nearest(
        &self,
        base_from_tcp: &Isometry3<f64>,
        tool: &Tool,
        limits: &JointLimits,
        current: &Joints,
    ) -> Result<Joints, KinematicsError> {
        let base_from_flange = base_from_tcp * tool.flange_from_tcp.inverse();
        self.inverse_nearest(&base_from_flange, limits, current)
    }
}
