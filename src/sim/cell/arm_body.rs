//! The arm as the cameras and the laser see it: cylinders from joint to joint (radii scaled to
//! the arm's size), each rigid in its joint's frame, posed at the arm's true pose into the
//! world as occluders (with the torch and markers at the flange).

use nalgebra::{Isometry3, Point3};

use super::SimCell;
use crate::cell::CellError;
use crate::sim::arm::ArmModel;
use crate::sim::world::occluder::LinkSegment;

/// Which frame a mesh of the arm is rigid in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum ArmFrame {
    /// The robot base (the column from the base plate to J1).
    Base,
    /// The frame of joint i (0-based): the link that joint moves.
    Link(usize),
    /// The faceplate (torch and markers).
    Flange,
}

/// One cylinder of the arm's picture and occluder, in the frame it is rigid in.
#[derive(Debug, Clone, Copy)]
pub(super) struct LinkCylinder {
    pub(super) frame: ArmFrame,
    pub(super) start_mm: Point3<f64>,
    pub(super) end_mm: Point3<f64>,
    pub(super) radius_mm: f64,
}

/// The arm as cylinders: a column from the base plate ([`ArmModel::base_above_plate_mm`]
/// below `base`) to J1, then from each joint's origin to the next one's (rigid in the first
/// joint's frame). Radii of the ArcMate 100iB's links (90 mm column to 40 mm wrist) times
/// `size_scale` ([`crate::sim::arm::size_scale`]: the arm's reach over the ArcMate's, 0.66
/// for the LR Mate 200iD/7L: a 60 mm column to a 27 mm wrist).
pub(super) fn arm_cylinders(model: &ArmModel, size_scale: f64) -> Vec<LinkCylinder> {
    const ARC_MATE_RADII_MM: [f64; 6] = [90.0, 70.0, 60.0, 55.0, 45.0, 40.0];
    let radii_mm = ARC_MATE_RADII_MM.map(|r| r * size_scale);
    let mut cylinders = vec![LinkCylinder {
        frame: ArmFrame::Base,
        start_mm: Point3::new(0.0, 0.0, -model.base_above_plate_mm),
        end_mm: Point3::from(model.joint_origins_mm[0]),
        radius_mm: radii_mm[0],
    }];
    for i in 0..5 {
        let end = model.joint_origins_mm[i + 1];
        if end.norm() > 1.0 {
            cylinders.push(LinkCylinder {
                frame: ArmFrame::Link(i),
                start_mm: Point3::origin(),
                end_mm: Point3::from(end),
                radius_mm: radii_mm[i + 1],
            });
        }
    }
    cylinders
}

/// The arm's true pose at one instant, in `base`.
#[derive(Debug, Clone, Copy)]
pub(super) struct ArmPose {
    base_from_links: [Isometry3<f64>; 6],
    base_from_flange: Isometry3<f64>,
}

impl ArmPose {
    /// `base_from_frame`: where `frame` stands in `base` at this pose.
    pub(super) fn base_from(&self, frame: ArmFrame) -> Isometry3<f64> {
        match frame {
            ArmFrame::Base => Isometry3::identity(),
            ArmFrame::Link(i) => self.base_from_links[i],
            ArmFrame::Flange => self.base_from_flange,
        }
    }
}

impl SimCell {
    /// The arm's true pose now, from the multibody's links.
    pub(super) fn arm_pose(&self) -> ArmPose {
        let arm = self.arm.lock();
        ArmPose {
            base_from_links: arm.base_from_links(),
            base_from_flange: arm.base_from_flange(),
        }
    }

    /// Puts the arm's links, the torch, the markers and a tool-mounted laser head into the
    /// world at `pose` ([`crate::sim::world::World::set_arm`]).
    pub(super) fn pose_occluders(&mut self, pose: &ArmPose) -> Result<(), CellError> {
        let world_from_base = self.scene.robot.world_from_base;
        let segments: Vec<LinkSegment> = self
            .cylinders
            .iter()
            .map(|c| {
                let world_from_frame = world_from_base * pose.base_from(c.frame);
                LinkSegment {
                    start_in_world: world_from_frame * c.start_mm,
                    end_in_world: world_from_frame * c.end_mm,
                    radius_mm: c.radius_mm,
                }
            })
            .collect();
        let world_from_flange = world_from_base * pose.base_from_flange;
        self.world
            .set_arm(&segments, Some(&world_from_flange))
            .map_err(|e| CellError::Lost {
                operation: "capture".into(),
                detail: format!("the arm's occluder meshes broke: {e}"),
            })
    }
}
