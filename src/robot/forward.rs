//! Forward kinematics (joints to faceplate and tool point) and the geometric Jacobian, for any
//! [`ArmGeometry`], nominal or perturbed: the product of the joint table's translations and
//! axis rotations.

use nalgebra::{Isometry3, Matrix6, Point3, Translation3, UnitQuaternion, Vector3};

use super::geometry::{ArmGeometry, Joints};
use super::tool::Tool;

/// Joint `i`'s frame in the base frame after its rotation, and its axis and origin in base.
#[derive(Debug, Clone, Copy)]
struct JointInBase {
    base_from_link: Isometry3<f64>,
    axis_in_base: Vector3<f64>,
    origin_in_base: Point3<f64>,
}

fn chain(geometry: &ArmGeometry, joints: &Joints) -> [JointInBase; 6] {
    let mut base_from_link = Isometry3::identity();
    let mut out = [JointInBase {
        base_from_link,
        axis_in_base: Vector3::zeros(),
        origin_in_base: Point3::origin(),
    }; 6];
    for (i, joint) in geometry.joints.iter().enumerate() {
        let base_from_joint = base_from_link * Translation3::from(joint.origin_mm);
        let angle = joints[i] + joint.zero_offset_rad;
        let rotation = UnitQuaternion::from_axis_angle(&joint.axis, angle);
        base_from_link = base_from_joint * rotation;
        out[i] = JointInBase {
            base_from_link,
            axis_in_base: base_from_joint.rotation * joint.axis.into_inner(),
            origin_in_base: Point3::from(base_from_joint.translation.vector),
        };
    }
    out
}

impl ArmGeometry {
    /// The faceplate frame in the base frame, mm, for joint angles in radians.
    /// With a [`super::FlangeCorrection`], its position in true millimetres.
    pub fn base_from_flange(&self, joints: &Joints) -> Isometry3<f64> {
        let nominal = chain(self, joints)[5].base_from_link * self.link6_from_flange;
        match &self.flange_correction {
            Some(correction) => correction.corrected(&nominal),
            None => nominal,
        }
    }

    /// The tool point frame in the base frame, mm.
    pub fn base_from_tcp(&self, joints: &Joints, tool: &Tool) -> Isometry3<f64> {
        self.base_from_flange(joints) * tool.flange_from_tcp
    }

    /// Each joint axis's origin in the base frame, mm (J1..J6).
    pub fn joint_origins_in_base(&self, joints: &Joints) -> [Point3<f64>; 6] {
        chain(self, joints).map(|j| j.origin_in_base)
    }

    /// The geometric Jacobian of the frame `flange_from_point` (identity for the faceplate,
    /// `tool.flange_from_tcp` for the tool point), in the base frame: rows 0..3 the linear
    /// velocity (mm/s per rad/s), rows 3..6 the angular velocity (rad/s per rad/s); column i is
    /// `[a_i x (p - o_i); a_i]` with a_i the unit axis of joint i and o_i its origin, both in base.
    pub fn jacobian(&self, joints: &Joints, flange_from_point: &Isometry3<f64>) -> Matrix6<f64> {
        let frames = chain(self, joints);
        let base_from_point = frames[5].base_from_link * self.link6_from_flange * flange_from_point;
        let point = Point3::from(base_from_point.translation.vector);
        let mut jacobian = Matrix6::zeros();
        for (i, frame) in frames.iter().enumerate() {
            let linear = frame.axis_in_base.cross(&(point - frame.origin_in_base));
            jacobian.fixed_view_mut::<3, 1>(0, i).copy_from(&linear);
            jacobian
                .fixed_view_mut::<3, 1>(3, i)
                .copy_from(&frame.axis_in_base);
        }
        jacobian
    }
}
