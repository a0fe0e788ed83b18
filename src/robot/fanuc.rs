//! Fanuc conventions on the wire: joint angles in degrees with the J2/J3 coupling, and poses as
//! X, Y, Z (mm), W, P, R (degrees).
//!
//! **Coupling.** Our joints are ROS-Industrial's: J3 turns the forearm relative to the upper arm.
//! With the axes of the joint table (J2 about +y, J3 about -y), positive J2 tips the upper arm
//! forward and pitches the forearm *down* by J2, positive J3 pitches it *up*, so the forearm's
//! elevation above the horizon is `J3 - J2`. The Fanuc controller measures J3 against the
//! horizon, hence
//!
//! `fanuc_J3 = J3 - J2` and `J3 = fanuc_J3 + fanuc_J2`; all other joints are equal.
//!
//! (This is the ROS-Industrial fanuc_driver's "J23 linkage" with factor 1.) The test
//! `fanuc_j3_zero_keeps_the_forearm_level` checks it against the geometry.
//!
//! **W, P, R.** `base_from_x.rotation = Rz(R) * Ry(P) * Rx(W)` (fixed axes x, y, z in turn).

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use super::geometry::Joints;

/// Joint angles as a Fanuc controller shows them: degrees, J3 against the horizon.
pub fn fanuc_deg_from_joints(joints: &Joints) -> [f64; 6] {
    let mut deg = joints.map(f64::to_degrees);
    deg[2] = (joints[2] - joints[1]).to_degrees();
    deg
}

/// Our joints (radians, ROS-Industrial) from the angles a Fanuc controller shows.
pub fn joints_from_fanuc_deg(fanuc_deg: &[f64; 6]) -> Joints {
    let mut joints = fanuc_deg.map(f64::to_radians);
    joints[2] = (fanuc_deg[2] + fanuc_deg[1]).to_radians();
    joints
}

/// A pose as a Fanuc controller shows it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct XyzWpr {
    /// Position, mm.
    pub x_mm: f64,
    /// Position, mm.
    pub y_mm: f64,
    /// Position, mm.
    pub z_mm: f64,
    /// Rotation about the fixed x axis, applied first, degrees.
    pub w_deg: f64,
    /// Rotation about the fixed y axis, applied second, degrees.
    pub p_deg: f64,
    /// Rotation about the fixed z axis, applied last, degrees.
    pub r_deg: f64,
}

impl XyzWpr {
    /// The Fanuc reading of an isometry (mm).
    pub fn from_isometry(pose: &Isometry3<f64>) -> Self {
        let (w, p, r) = pose.rotation.euler_angles();
        let t = pose.translation.vector;
        Self {
            x_mm: t.x,
            y_mm: t.y,
            z_mm: t.z,
            w_deg: w.to_degrees(),
            p_deg: p.to_degrees(),
            r_deg: r.to_degrees(),
        }
    }

    /// The isometry (mm) this reading stands for.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.x_mm, self.y_mm, self.z_mm),
            UnitQuaternion::from_euler_angles(
                self.w_deg.to_radians(),
                self.p_deg.to_radians(),
                self.r_deg.to_radians(),
            ),
        )
    }

    /// Whether all six numbers are finite.
    pub fn is_finite(&self) -> bool {
        [
            self.x_mm, self.y_mm, self.z_mm, self.w_deg, self.p_deg, self.r_deg,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

impl std::fmt::Display for XyzWpr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "(X {:.3}, Y {:.3}, Z {:.3} mm; W {:.3}, P {:.3}, R {:.3} deg)",
            self.x_mm, self.y_mm, self.z_mm, self.w_deg, self.p_deg, self.r_deg
        )
    }
}
