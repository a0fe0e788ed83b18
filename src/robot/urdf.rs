//! Reading a URDF robot description (plain URDF, ROS-Industrial conventions) into the nominal
//! joint table ([`ArmGeometry`]) and [`JointLimits`].
//!
//! **Chain.** It runs from the link `base` (Fanuc's World frame, our base frame) to `tool0` (the
//! faceplate with Fanuc's tool axes, z out: our faceplate frame) or, where a file has no `tool0`,
//! to `flange` (ROS axes, x out) turned by the ROS-Industrial flange-to-tool0 rotation
//! (rpy pi, -pi/2, 0). Joints between `base` and the chain must be fixed; in the chain, its six
//! revolute joints are J1..J6 and fixed joints fold into the next origin (or into
//! `link6_from_flange` after J6). Metres become millimetres.
//!
//! **Frames.** URDF origins may rotate the child's frame; our table's origins do not rotate. A
//! rotation `R` is carried down the chain, `R T(o) Rot(a, q) = T(R o) Rot(R a, q) R`, so each
//! origin and axis is expressed in frames parallel to `base` at zero joints and the last
//! rotation lands in `link6_from_flange`: the same motion exactly, with the same joint angles.
//! The result must fit the family the closed-form IK solves (`inverse::family_structure`, one
//! check for both); a misfit names the URDF joint.
//!
//! **Limits.** Positions from `limit lower, upper` (rad), speeds from `limit velocity` (rad/s,
//! the rated axis speeds). URDF 1.0 has no accelerations: they follow
//! [`JointLimits::from_positions_and_speeds`] (full speed in 0.25 s, stop in 0.08 s, the
//! ArcMate 100iB's rule). A URDF 1.2 `acceleration`, where given, replaces the normal one; the
//! stop deceleration stays the rule's (or the acceleration, if that is higher).

use std::collections::{HashMap, HashSet};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use urdf_rs::{Joint, JointType, Robot};

use super::error::RobotDescriptionError;
use super::geometry::{ArmGeometry, JointLimits, JointOrigin, Joints};
use super::inverse::{MismatchKind, family_structure};

const MM_PER_M: f64 = 1000.0;

/// The link whose frame is our base frame (Fanuc's World frame).
pub(crate) const BASE_LINK: &str = "base";
/// The faceplate with Fanuc's tool axes (z out): our faceplate frame.
pub(crate) const TOOL0_LINK: &str = "tool0";
/// The faceplate with ROS axes (x out), used where there is no `tool0`.
pub(crate) const FLANGE_LINK: &str = "flange";

/// An arm read from a URDF.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct UrdfArm {
    /// The `<robot name>`.
    pub robot_name: String,
    /// The nominal joint table, base to `tool0`, mm.
    pub geometry: ArmGeometry,
    /// Position limits and speeds from the URDF, accelerations by the rule.
    pub limits: JointLimits,
    /// URDF names of J1..J6.
    pub joint_names: [String; 6],
    /// `base` in the frame of the link the chain hangs from (`base_link`, the mounting plate), mm.
    pub plate_from_base: Isometry3<f64>,
}

/// The ROS-Industrial `flange` to `tool0` rotation: rpy (pi, -pi/2, 0).
fn flange_from_tool0() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, -std::f64::consts::FRAC_PI_2, 0.0),
    )
}

fn joint_type_name(joint_type: &JointType) -> &'static str {
    match joint_type {
        JointType::Revolute => "revolute",
        JointType::Continuous => "continuous",
        JointType::Prismatic => "prismatic",
        JointType::Fixed => "fixed",
        JointType::Floating => "floating",
        JointType::Planar => "planar",
        JointType::Spherical => "spherical",
    }
}

fn format_triple(v: &[f64; 3]) -> String {
    format!("\"{} {} {}\"", v[0], v[1], v[2])
}

/// The URDF description being read: the file's label and the robot.
struct Reader<'a> {
    file: &'a str,
    /// Each link's parent joint, by the link's name.
    parent_joint: HashMap<&'a str, &'a Joint>,
    /// Every link named by a `<link>` or a joint.
    links: HashSet<&'a str>,
}

impl<'a> Reader<'a> {
    fn new(robot: &'a Robot, file: &'a str) -> Result<Self, RobotDescriptionError> {
        let mut parent_joint: HashMap<&str, &Joint> = HashMap::new();
        let mut links: HashSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        for joint in &robot.joints {
            links.insert(joint.parent.link.as_str());
            links.insert(joint.child.link.as_str());
            if let Some(earlier) = parent_joint.insert(joint.child.link.as_str(), joint) {
                return Err(RobotDescriptionError::NotATree {
                    file: file.to_owned(),
                    reason: format!(
                        "link `{}` is the child of joints `{}` and `{}`: accepted is one parent joint per link",
                        joint.child.link, earlier.name, joint.name
                    ),
                });
            }
        }
        Ok(Self {
            file,
            parent_joint,
            links,
        })
    }

    /// The joints from `link` up to the tree's root, nearest first, and the root link.
    fn path_to_root(
        &self,
        link: &'a str,
    ) -> Result<(Vec<&'a Joint>, &'a str), RobotDescriptionError> {
        let mut path = Vec::new();
        let mut current = link;
        while let Some(joint) = self.parent_joint.get(current) {
            if path.len() >= self.parent_joint.len() {
                return Err(RobotDescriptionError::NotATree {
                    file: self.file.to_owned(),
                    reason: format!("the joints loop through link `{current}`: accepted is a tree"),
                });
            }
            path.push(*joint);
            current = joint.parent.link.as_str();
        }
        Ok((path, current))
    }

    fn bad_value(
        &self,
        joint: &Joint,
        field: &str,
        value: String,
        accepted: &str,
    ) -> RobotDescriptionError {
        RobotDescriptionError::BadValue {
            file: self.file.to_owned(),
            joint: joint.name.clone(),
            field: field.to_owned(),
            value,
            accepted: accepted.to_owned(),
        }
    }

    /// A joint's origin as an isometry in mm.
    fn origin_mm(&self, joint: &Joint) -> Result<Isometry3<f64>, RobotDescriptionError> {
        let xyz = joint.origin.xyz.0;
        let rpy = joint.origin.rpy.0;
        if !xyz.iter().all(|v| v.is_finite()) {
            return Err(self.bad_value(joint, "origin xyz", format_triple(&xyz), "finite metres"));
        }
        if !rpy.iter().all(|v| v.is_finite()) {
            return Err(self.bad_value(joint, "origin rpy", format_triple(&rpy), "finite radians"));
        }
        Ok(Isometry3::from_parts(
            Translation3::new(xyz[0] * MM_PER_M, xyz[1] * MM_PER_M, xyz[2] * MM_PER_M),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        ))
    }

    /// A revolute joint's unit axis in its own frame.
    fn axis(&self, joint: &Joint) -> Result<Vector3<f64>, RobotDescriptionError> {
        let xyz = joint.axis.xyz.0;
        let axis = Vector3::from(xyz);
        let norm = axis.norm();
        if !(norm.is_finite() && norm > 1e-9) {
            return Err(self.bad_value(
                joint,
                "axis xyz",
                format_triple(&xyz),
                "a finite, non-zero direction",
            ));
        }
        Ok(Unit::new_normalize(axis).into_inner())
    }

    /// A revolute joint's (min, max, speed, acceleration if the URDF gives one).
    fn limits(&self, joint: &Joint) -> Result<(f64, f64, f64, Option<f64>), RobotDescriptionError> {
        let limit = &joint.limit;
        let (lower, upper) = (limit.lower, limit.upper);
        if !(lower.is_finite() && upper.is_finite() && lower < upper) {
            return Err(self.bad_value(
                joint,
                "limit lower, upper",
                format!("{lower}, {upper}"),
                "finite radians with lower < upper (a revolute joint needs <limit lower=\"..\" upper=\"..\">)",
            ));
        }
        let speed = limit.velocity;
        if !(speed.is_finite() && speed > 0.0) {
            return Err(self.bad_value(
                joint,
                "limit velocity",
                format!("{speed}"),
                "the rated axis speed, finite and positive, rad/s",
            ));
        }
        let accel = (limit.acceleration.is_finite() && limit.acceleration > 0.0)
            .then_some(limit.acceleration);
        Ok((lower, upper, speed, accel))
    }
}

/// Reads the arm from URDF text; `file` labels the errors (a path, `built-in NAME`, ...).
pub(crate) fn read_urdf(text: &str, file: &str) -> Result<UrdfArm, RobotDescriptionError> {
    let robot = urdf_rs::read_from_string(text).map_err(|error| RobotDescriptionError::Parse {
        file: file.to_owned(),
        message: error.to_string(),
    })?;
    arm_from_robot(&robot, file)
}

fn arm_from_robot<'a>(robot: &'a Robot, file: &'a str) -> Result<UrdfArm, RobotDescriptionError> {
    let reader = Reader::new(robot, file)?;
    let (end, end_from_faceplate) = reader.chain_end(robot)?;
    let (base_up, end_up) = reader.paths_to_common_link(end)?;
    let common_from_base = reader.mount(&base_up)?;
    let (revolute, pending) = reader.revolute_chain(end, &end_up, common_from_base.inverse())?;
    let link6_from_end = pending * end_from_faceplate;
    let (geometry, urdf_limits) = reader.joint_table(&revolute, link6_from_end)?;
    let joint_names = [0, 1, 2, 3, 4, 5].map(|i| revolute[i].2.name.clone());
    check_family(file, &geometry, &joint_names)?;
    Ok(UrdfArm {
        robot_name: robot.name.clone(),
        geometry,
        limits: urdf_limits.joint_limits(),
        joint_names,
        plate_from_base: common_from_base,
    })
}

/// A revolute joint of the chain: its origin (with the fixed joints before it folded in), its
/// axis in its own frame, and the URDF joint.
type ChainJoint<'a> = (Isometry3<f64>, Vector3<f64>, &'a Joint);

/// J1..J6's limits as the URDF gives them.
struct UrdfLimits {
    min_rad: Joints,
    max_rad: Joints,
    speed_rad_s: Joints,
    /// A URDF 1.2 acceleration, where given.
    accel_rad_s2: [Option<f64>; 6],
}

impl UrdfLimits {
    /// The limits with accelerations by the rule, each URDF acceleration replacing the normal
    /// one (and raising the stop deceleration to it, if that is lower).
    fn joint_limits(&self) -> JointLimits {
        let mut limits =
            JointLimits::from_positions_and_speeds(self.min_rad, self.max_rad, self.speed_rad_s);
        for (i, accel) in self.accel_rad_s2.iter().enumerate() {
            if let Some(accel) = *accel {
                limits.accel_rad_s2[i] = accel;
                limits.stop_decel_rad_s2[i] = limits.stop_decel_rad_s2[i].max(accel);
            }
        }
        limits
    }
}

impl<'a> Reader<'a> {
    /// The end of the chain: `tool0`, or `flange` turned by the flange-to-tool0 rotation, and
    /// the faceplate in its frame; a missing `base` or faceplate is refused.
    fn chain_end(
        &self,
        robot: &Robot,
    ) -> Result<(&'static str, Isometry3<f64>), RobotDescriptionError> {
        let missing_link = |link: &str, accepted: &str| RobotDescriptionError::MissingLink {
            file: self.file.to_owned(),
            robot: robot.name.clone(),
            link: link.to_owned(),
            accepted: accepted.to_owned(),
        };
        if !self.links.contains(BASE_LINK) {
            return Err(missing_link(
                BASE_LINK,
                "the arm's base frame is the ROS-Industrial `base` (Fanuc's World frame, a fixed joint from `base_link`)",
            ));
        }
        if self.links.contains(TOOL0_LINK) {
            Ok((TOOL0_LINK, Isometry3::identity()))
        } else if self.links.contains(FLANGE_LINK) {
            Ok((FLANGE_LINK, flange_from_tool0()))
        } else {
            Err(missing_link(
                TOOL0_LINK,
                "the faceplate is `tool0` (Fanuc's tool axes, z out of the faceplate) or `flange` (ROS axes, x out)",
            ))
        }
    }

    /// The joints from `base` up to the link that `base` and `end` share, and those from `end`
    /// up to it, nearest first.
    fn paths_to_common_link(
        &self,
        end: &'a str,
    ) -> Result<(Vec<&'a Joint>, Vec<&'a Joint>), RobotDescriptionError> {
        let (mut base_up, base_root) = self.path_to_root(BASE_LINK)?;
        let (mut end_up, end_root) = self.path_to_root(end)?;
        if base_root != end_root {
            return Err(RobotDescriptionError::Disconnected {
                file: self.file.to_owned(),
                end: end.to_owned(),
                base_root: base_root.to_owned(),
                end_root: end_root.to_owned(),
            });
        }
        // Ancestors, the link itself first: `ancestors[k]` is reached after the joints `up[..k]`.
        let ancestors = |start: &'a str, up: &[&'a Joint]| -> Vec<&'a str> {
            std::iter::once(start)
                .chain(up.iter().map(|j| j.parent.link.as_str()))
                .collect()
        };
        let base_ancestors = ancestors(BASE_LINK, &base_up);
        let end_ancestors = ancestors(end, &end_up);
        // Both paths end at the same root, so a common link exists; the root is the fallback.
        let (end_index, common) = end_ancestors
            .iter()
            .enumerate()
            .find(|(_, link)| base_ancestors.contains(link))
            .map_or((end_up.len(), end_root), |(k, link)| (k, *link));
        let base_index = base_ancestors
            .iter()
            .position(|link| *link == common)
            .unwrap_or(base_up.len());
        base_up.truncate(base_index);
        end_up.truncate(end_index);
        Ok((base_up, end_up))
    }

    /// `base` in the frame of the common link (`base_up` its joints up to it), which it must
    /// hang from through fixed joints only.
    fn mount(&self, base_up: &[&'a Joint]) -> Result<Isometry3<f64>, RobotDescriptionError> {
        let mut common_from_base = Isometry3::identity();
        for joint in base_up.iter().rev() {
            if joint.joint_type != JointType::Fixed {
                return Err(RobotDescriptionError::MovingBase {
                    file: self.file.to_owned(),
                    joint: joint.name.clone(),
                    joint_type: joint_type_name(&joint.joint_type).to_owned(),
                });
            }
            common_from_base *= self.origin_mm(joint)?;
        }
        Ok(common_from_base)
    }

    /// The six revolute joints down the chain from the common link to `end` (`end_up` the
    /// joints from `end` up to it), fixed joints folded into the next origin starting from
    /// `pending`, and the fixed joints left after J6.
    fn revolute_chain(
        &self,
        end: &str,
        end_up: &[&'a Joint],
        mut pending: Isometry3<f64>,
    ) -> Result<(Vec<ChainJoint<'a>>, Isometry3<f64>), RobotDescriptionError> {
        // Down the chain from `common` to the end frame: six revolute joints, fixed ones between.
        let mut revolute: Vec<ChainJoint<'a>> = Vec::with_capacity(6);
        for joint in end_up.iter().rev() {
            let origin = self.origin_mm(joint)?;
            match joint.joint_type {
                JointType::Fixed => pending *= origin,
                JointType::Revolute => {
                    if revolute.len() == 6 {
                        return Err(RobotDescriptionError::ExtraJoint {
                            file: self.file.to_owned(),
                            end: end.to_owned(),
                            joint: joint.name.clone(),
                        });
                    }
                    let axis = self.axis(joint)?;
                    revolute.push((pending * origin, axis, *joint));
                    pending = Isometry3::identity();
                }
                JointType::Continuous => {
                    return Err(RobotDescriptionError::UnsupportedJoint {
                        file: self.file.to_owned(),
                        joint: joint.name.clone(),
                        joint_type: "continuous".to_owned(),
                        accepted: "a continuous joint has no position limits; accepted are revolute joints with <limit lower=\"..\" upper=\"..\"> (J1 to J6) and fixed joints".to_owned(),
                    });
                }
                _ => {
                    return Err(RobotDescriptionError::UnsupportedJoint {
                        file: self.file.to_owned(),
                        joint: joint.name.clone(),
                        joint_type: joint_type_name(&joint.joint_type).to_owned(),
                        accepted: format!(
                            "accepted in the chain from `base` to `{end}` are revolute joints (J1 to J6) and fixed joints"
                        ),
                    });
                }
            }
        }
        if revolute.len() < 6 {
            return Err(RobotDescriptionError::MissingJoint {
                file: self.file.to_owned(),
                end: end.to_owned(),
                found: revolute.len(),
                joints: if revolute.is_empty() {
                    "none".to_owned()
                } else {
                    revolute
                        .iter()
                        .map(|(_, _, j)| j.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                },
                missing: revolute.len() + 1,
            });
        }
        Ok((revolute, pending))
    }

    /// The nominal joint table from the chain (each origin's rotation carried down it) and the
    /// joints' limits.
    fn joint_table(
        &self,
        revolute: &[ChainJoint<'a>],
        link6_from_end: Isometry3<f64>,
    ) -> Result<(ArmGeometry, UrdfLimits), RobotDescriptionError> {
        // Carry each origin's rotation down the chain (module doc): frames parallel to `base` at zero.
        let mut carried = UnitQuaternion::identity();
        let mut joints: [JointOrigin; 6] = std::array::from_fn(|_| JointOrigin {
            origin_mm: Vector3::zeros(),
            axis: Vector3::z_axis(),
            zero_offset_rad: 0.0,
        });
        let mut min_rad: Joints = [0.0; 6];
        let mut max_rad: Joints = [0.0; 6];
        let mut speed_rad_s: Joints = [0.0; 6];
        let mut accel_rad_s2: [Option<f64>; 6] = [None; 6];
        for (i, (pre, axis, joint)) in revolute.iter().enumerate() {
            let origin_mm = carried * pre.translation.vector;
            carried *= pre.rotation;
            joints[i] = JointOrigin {
                origin_mm,
                axis: Unit::new_normalize(carried * axis),
                zero_offset_rad: 0.0,
            };
            (min_rad[i], max_rad[i], speed_rad_s[i], accel_rad_s2[i]) = self.limits(joint)?;
        }
        let link6_from_flange = Isometry3::from_parts(
            Translation3::from(carried * link6_from_end.translation.vector),
            carried * link6_from_end.rotation,
        );
        let geometry = ArmGeometry {
            joints,
            link6_from_flange,
            flange_correction: None,
        };
        let limits = UrdfLimits {
            min_rad,
            max_rad,
            speed_rad_s,
            accel_rad_s2,
        };
        Ok((geometry, limits))
    }
}

/// Refuses a joint table that the closed-form IK's family does not fit, naming the URDF joint.
fn check_family(
    file: &str,
    geometry: &ArmGeometry,
    joint_names: &[String; 6],
) -> Result<(), RobotDescriptionError> {
    if let Err(mismatch) = family_structure(geometry) {
        let joint = joint_names[mismatch.joint].clone();
        let index = mismatch.joint + 1;
        return Err(match mismatch.kind {
            MismatchKind::Wrist => RobotDescriptionError::WristNotSpherical {
                file: file.to_owned(),
                joint,
                index,
                detail: mismatch.detail,
            },
            MismatchKind::Axis | MismatchKind::Offset => RobotDescriptionError::NotInFamily {
                file: file.to_owned(),
                joint,
                index,
                detail: mismatch.detail,
            },
        });
    }
    Ok(())
}
