//! Closed-form inverse kinematics for the ortho-parallel arms with a spherical wrist (the
//! ArcMate 100iB / M-6iB, LR Mate 200iD, M-10iA, M-20iA family): every solution, the one nearest
//! the current joints, limits honoured.
//!
//! The family (`family_structure` checks it, for the URDF reader too): at zero joints J1 is
//! vertical through the base origin, J2, J3 and J5 lie along the base y axis, J4 and J6 along x
//! (each axis of either sign: the solver's angle `t` is `sign * (q + zero offset)`), no origin
//! leaves the x-z plane (no lateral offset), and J4, J5, J6 meet at one point (J5's origin may
//! slide along J5's axis if J6's slides back). Any J1-J2 offset (`shoulder_x`), upper arm
//! `u` and J3-J4 offset (`f`) fit.
//!
//! Derivation (our joint table, ROS-Industrial joints `q`, angles `t = sign * (q + zero offset)`;
//! the numbers in parentheses are the M-6iB's):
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

/// How far (mm, or unit-vector components) the joint table may stray from the family's
/// structure; closed forms are exact only on the structure itself.
pub(crate) const FAMILY_TOLERANCE: f64 = 1e-12;

/// The family's joint axes at zero joints (table frames unrotated), up to sign: J1 vertical,
/// J2, J3 and J5 along the base y axis, J4 and J6 along its x axis (the forearm along x).
fn family_axes() -> [Vector3<f64>; 6] {
    let x = Vector3::x();
    let y = Vector3::y();
    let z = Vector3::z();
    [z, y, y, x, y, x]
}

/// The axes our closed form is written for; an axis of the opposite sign turns its joint the
/// other way, which the solver undoes (`q = sign * t`).
fn solver_axes() -> [Vector3<f64>; 6] {
    [
        Vector3::z(),
        Vector3::y(),
        -Vector3::y(),
        -Vector3::x(),
        -Vector3::y(),
        -Vector3::x(),
    ]
}

/// What kind of rule of the family a joint table breaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum MismatchKind {
    /// An axis direction (perpendicular, parallel, or along the base axes at zero).
    Axis,
    /// An origin off the arm's plane (a lateral offset) or J1's axis off the base origin.
    Offset,
    /// J4, J5 and J6 axes do not meet at one point.
    Wrist,
}

/// Why a joint table is not an arm of the family: the 0-based joint and the rule it breaks,
/// with the value found and what is accepted.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FamilyMismatch {
    /// 0-based joint index (J1 = 0).
    pub joint: usize,
    /// Which rule.
    pub kind: MismatchKind,
    /// What was found and what is accepted.
    pub detail: String,
}

impl From<FamilyMismatch> for KinematicsError {
    fn from(mismatch: FamilyMismatch) -> Self {
        KinematicsError::NotOrthoParallel {
            reason: format!("J{} {}", mismatch.joint + 1, mismatch.detail),
        }
    }
}

/// The ortho-parallel parameters read from a geometry that has the nominal structure.
#[derive(Debug, Clone, Copy)]
pub(crate) struct OrthoParallel {
    /// J1's origin height plus J2's, mm.
    shoulder_z_mm: f64,
    /// J2's radial offset, mm.
    shoulder_x_mm: f64,
    /// Upper arm (J3's origin) in link 2's x-z plane, mm.
    upper: Vector2<f64>,
    /// Forearm (J4's origin plus J5's along J4's axis) in link 3's x-z plane, mm.
    fore: Vector2<f64>,
    /// J6's offset along x from the wrist centre, mm.
    wrist_mm: f64,
    /// +1 where a joint's axis is the solver's, -1 where it is the opposite one.
    sign: Joints,
    zero_offset_rad: Joints,
    link6_from_flange: Isometry3<f64>,
}

/// `v` to 1e-9, trailing zeros dropped: `(615, 0, 20)`.
fn format_vector(v: &Vector3<f64>) -> String {
    let short = |x: f64| {
        let text = format!("{:.9}", x + 0.0);
        let text = text.trim_end_matches('0').trim_end_matches('.');
        if text == "-0" {
            "0".to_owned()
        } else {
            text.to_owned()
        }
    };
    format!("({}, {}, {})", short(v.x), short(v.y), short(v.z))
}

fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b)).to_degrees()
}

/// The first axis rule joint `i` breaks, if any; otherwise its sign against the solver's axis.
fn check_axis(i: usize, axes: &[Vector3<f64>; 6]) -> Result<f64, FamilyMismatch> {
    let axis = axes[i];
    let solver = solver_axes()[i];
    let sign = if axis.dot(&solver) >= 0.0 { 1.0 } else { -1.0 };
    if axis.iter().all(|v| v.is_finite()) && (axis - sign * solver).amax() <= FAMILY_TOLERANCE {
        return Ok(sign);
    }
    let mismatch = |detail: String| FamilyMismatch {
        joint: i,
        kind: MismatchKind::Axis,
        detail,
    };
    let found = format_vector(&axis);
    if i == 0 {
        return Err(mismatch(format!(
            "axis {found} is not vertical: accepted is the base frame's z axis, (0, 0, +-1)"
        )));
    }
    // J3 is parallel to J2; every other joint is perpendicular to the one before it.
    let previous = axes[i - 1];
    let between_deg = angle_deg(&axis, &previous);
    let (relation, relation_ok) = if i == 2 {
        (
            "parallel",
            between_deg.min(180.0 - between_deg).abs() < 1e-9,
        )
    } else {
        ("perpendicular", (between_deg - 90.0).abs() < 1e-9)
    };
    if !relation_ok {
        return Err(mismatch(format!(
            "axis {found} is not {relation} to J{}'s axis {} (they make {between_deg:.6} deg): the family needs J{} {relation} to J{}",
            i,
            format_vector(&previous),
            i + 1,
            i
        )));
    }
    let (name, accepted, why) = if family_axes()[i].x > 0.5 {
        ("x", "(+-1, 0, 0)", "the forearm along the base x axis")
    } else {
        ("y", "(0, +-1, 0)", "the arm in the base x-z plane")
    };
    Err(mismatch(format!(
        "axis {found} is not along the base {name} axis at zero joints: accepted {accepted}, which puts {why} at zero joints"
    )))
}

/// Reads the family's parameters from a joint table, or says which joint breaks which rule:
/// the axes (J1 vertical, J2 perpendicular to it along y, J3 parallel to J2, J4 perpendicular
/// along x, J5 along y, J6 along x, each of either sign), J1's axis through the base origin,
/// no lateral offset (J2, J3, J4 origins at y = 0), and a spherical wrist (J5's axis meets
/// J4's, J6's passes through that point). The URDF reader and the solver both use it.
pub(crate) fn family_structure(geometry: &ArmGeometry) -> Result<OrthoParallel, FamilyMismatch> {
    let j = &geometry.joints;
    let axes = [0, 1, 2, 3, 4, 5].map(|i| j[i].axis.into_inner());
    let mut sign = [1.0; 6];
    for (i, sign) in sign.iter_mut().enumerate() {
        *sign = check_axis(i, &axes)?;
    }
    for (i, joint) in j.iter().enumerate() {
        if !joint.origin_mm.iter().all(|v| v.is_finite()) || !joint.zero_offset_rad.is_finite() {
            return Err(FamilyMismatch {
                joint: i,
                kind: MismatchKind::Offset,
                detail: format!(
                    "origin {} mm or zero offset {} rad is not finite",
                    format_vector(&joint.origin_mm),
                    joint.zero_offset_rad
                ),
            });
        }
    }
    let o = |i: usize| j[i].origin_mm;
    if o(0).x.abs() > FAMILY_TOLERANCE || o(0).y.abs() > FAMILY_TOLERANCE {
        return Err(FamilyMismatch {
            joint: 0,
            kind: MismatchKind::Offset,
            detail: format!(
                "origin {} mm is off the base z axis: accepted x = y = 0 (the base frame on J1's axis)",
                format_vector(&o(0))
            ),
        });
    }
    for i in 1..4 {
        if o(i).y.abs() > FAMILY_TOLERANCE {
            return Err(FamilyMismatch {
                joint: i,
                kind: MismatchKind::Offset,
                detail: format!(
                    "origin {} mm has a lateral offset y = {:.6} mm: the family accepts y = 0 only",
                    format_vector(&o(i)),
                    o(i).y
                ),
            });
        }
    }
    // J5's axis (along y through o(4), in link 4's frame) meets J4's (along x through link 4's
    // origin) iff o(4).z = 0, at o(4) - (0, o(4).y, 0); J6's axis (along x through o(5) in
    // link 5's frame) passes through that point iff o(4).y + o(5).y = 0 and o(5).z = 0.
    let j4_to_j5_mm = o(4).z.abs();
    if j4_to_j5_mm > FAMILY_TOLERANCE {
        return Err(FamilyMismatch {
            joint: 4,
            kind: MismatchKind::Wrist,
            detail: format!(
                "axis passes {j4_to_j5_mm:.6} mm from J4's axis (origin {} mm, accepted z = 0): J4, J5 and J6 axes must meet at one point (a spherical wrist)",
                format_vector(&o(4))
            ),
        });
    }
    let j6_off_mm = (o(4).y + o(5).y).hypot(o(5).z);
    if j6_off_mm > FAMILY_TOLERANCE {
        return Err(FamilyMismatch {
            joint: 5,
            kind: MismatchKind::Wrist,
            detail: format!(
                "axis passes {j6_off_mm:.6} mm from the point where J4's and J5's axes meet (origin {} mm, accepted z = 0 and y = minus J5's y): J4, J5 and J6 axes must meet at one point (a spherical wrist)",
                format_vector(&o(5))
            ),
        });
    }
    Ok(OrthoParallel {
        shoulder_z_mm: o(0).z + o(1).z,
        shoulder_x_mm: o(1).x,
        upper: Vector2::new(o(2).x, o(2).z),
        fore: Vector2::new(o(3).x + o(4).x, o(3).z),
        wrist_mm: o(5).x,
        sign,
        zero_offset_rad: [0, 1, 2, 3, 4, 5].map(|i| j[i].zero_offset_rad),
        link6_from_flange: geometry.link6_from_flange,
    })
}

/// Where a joint solution puts the arm in J1's plane (x along J1's heading, z up, origin on
/// J2's axis): the wrist centre's distance in front of J1's axis along the heading (negative
/// behind it), and the cross product of shoulder-to-wrist with shoulder-to-elbow (positive
/// with the elbow above that line, as at zero joints): the two choices of the closed form's
/// steps 2 and 3, for [`super::ArmConfiguration`].
pub(crate) fn arm_plane(
    geometry: &ArmGeometry,
    joints: &Joints,
) -> Result<(f64, f64), KinematicsError> {
    let arm = family_structure(geometry)?;
    let t = [0, 1, 2, 3, 4, 5].map(|i| arm.sign[i] * (joints[i] + arm.zero_offset_rad[i]));
    let wrist = rotate_y(t[1], arm.upper + rotate_y(-t[2], arm.fore));
    let elbow = rotate_y(t[1], arm.upper);
    let radial_mm = wrist.x + arm.shoulder_x_mm;
    let cross = wrist.x * elbow.y - wrist.y * elbow.x;
    Ok((radial_mm, cross))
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
    // A corrected arm's pose is in true millimetres: the joints are the nominal pose's.
    let nominal = geometry
        .flange_correction
        .map(|correction| correction.nominal(base_from_flange));
    let base_from_flange = nominal.as_ref().unwrap_or(base_from_flange);
    let pose = XyzWpr::from_isometry(base_from_flange);
    if !pose.is_finite() {
        return Err(KinematicsError::NonFinite { pose });
    }
    let arm = family_structure(geometry)?;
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
                    q[i] = wrap_pi(arm.sign[i] * t[i] - arm.zero_offset_rad[i]);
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
