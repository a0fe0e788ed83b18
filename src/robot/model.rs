//! Arm models by name or by file, in one call: [`RobotModel`] holds what a job's `arm` names
//! (the nominal joint table, the joint limits, the mounting plate and the URDF joint names).
//! Built-in names: `arcmate_100ib` (the hand-written table of [`ArmGeometry::arcmate_100ib`] and
//! the data-sheet limits) and the four ROS-Industrial URDFs in `robots/` at the repository's
//! root (`m6ib`, `lrmate200id7l`, `m10ia`, `m20ia`), embedded in the binary so that it works
//! from any folder. Any other plain URDF of the family is read from its file (`urdf.rs`).

use std::path::Path;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::error::RobotDescriptionError;
use super::geometry::{ArmGeometry, BASE_ABOVE_PLATE_MM, JointLimits};
use super::urdf::read_urdf;

/// The built-in arms' names, in the order error messages list them.
pub const BUILTIN_ROBOTS: [&str; 5] = ["arcmate_100ib", "m6ib", "lrmate200id7l", "m10ia", "m20ia"];

/// The URDFs of `robots/` (BSD-3-Clause, ROS-Industrial; see `robots/README.md`), by name.
const BUILTIN_URDFS: [(&str, &str); 4] = [
    ("m6ib", include_str!("../../robots/m6ib.urdf")),
    (
        "lrmate200id7l",
        include_str!("../../robots/lrmate200id7l.urdf"),
    ),
    ("m10ia", include_str!("../../robots/m10ia.urdf")),
    ("m20ia", include_str!("../../robots/m20ia.urdf")),
];

/// An arm: its name, nominal kinematics and joint limits, and where its base frame sits on the
/// mounting plate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotModel {
    /// The built-in name, or the URDF's `<robot name>`.
    pub name: String,
    /// The nominal joint table: base (Fanuc's World frame) to faceplate (`tool0`), mm.
    pub geometry: ArmGeometry,
    /// Position limits and rated speeds (from the URDF), accelerations (by the rule of
    /// [`JointLimits::from_positions_and_speeds`] unless the URDF gives them).
    pub limits: JointLimits,
    /// The base frame in the mounting plate's frame (URDF `base_link`), mm: 450 mm up on the
    /// M-6iB, 330 on the LR Mate 200iD/7L, 525 on the M-20iA.
    pub plate_from_base: Isometry3<f64>,
    /// The URDF names of J1..J6 (`joint_1`..`joint_6` in the ROS-Industrial files).
    pub joint_names: [String; 6],
}

impl RobotModel {
    /// The built-in ArcMate 100iB: [`ArmGeometry::arcmate_100ib`],
    /// [`JointLimits::arcmate_100ib`], the base [`BASE_ABOVE_PLATE_MM`] above the plate.
    pub fn arcmate_100ib() -> Self {
        Self {
            name: BUILTIN_ROBOTS[0].to_owned(),
            geometry: ArmGeometry::arcmate_100ib(),
            limits: JointLimits::arcmate_100ib(),
            plate_from_base: Isometry3::translation(0.0, 0.0, BASE_ABOVE_PLATE_MM),
            joint_names: [1, 2, 3, 4, 5, 6].map(|i| format!("joint_{i}")),
        }
    }

    /// A built-in arm by name (one of [`BUILTIN_ROBOTS`], case ignored).
    pub fn builtin(name: &str) -> Result<Self, RobotDescriptionError> {
        let key = name.trim().to_ascii_lowercase();
        if key == BUILTIN_ROBOTS[0] {
            return Ok(Self::arcmate_100ib());
        }
        let text =
            Self::builtin_urdf(&key).ok_or_else(|| RobotDescriptionError::UnknownBuiltin {
                name: name.to_owned(),
                accepted: BUILTIN_ROBOTS.join(", "),
            })?;
        let mut model = Self::from_urdf_labelled(text, &format!("built-in {key}"))?;
        model.name = key;
        Ok(model)
    }

    /// The embedded URDF text of a built-in arm, if it has one (`arcmate_100ib` has none).
    pub fn builtin_urdf(name: &str) -> Option<&'static str> {
        let key = name.trim().to_ascii_lowercase();
        BUILTIN_URDFS
            .iter()
            .find(|(builtin, _)| *builtin == key)
            .map(|(_, text)| *text)
    }

    /// The arm of a URDF text (errors say `URDF text`; see [`Self::from_urdf_file`]).
    pub fn from_urdf_str(text: &str) -> Result<Self, RobotDescriptionError> {
        Self::from_urdf_labelled(text, "URDF text")
    }

    /// The arm of a URDF file (errors name the path).
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self, RobotDescriptionError> {
        let path = path.as_ref();
        let label = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| RobotDescriptionError::Io {
            path: label.clone(),
            message: error.to_string(),
        })?;
        Self::from_urdf_labelled(&text, &label)
    }

    /// What a job's `arm` names: a built-in name ([`Self::builtin`]) or else a path to a URDF
    /// file (one ending in `.urdf`, or any file that exists). Anything else is refused with the
    /// list of built-in names.
    pub fn load(name_or_path: &str) -> Result<Self, RobotDescriptionError> {
        let builtin = Self::builtin(name_or_path);
        if builtin.is_ok() {
            return builtin;
        }
        let path = Path::new(name_or_path);
        let urdf_extension = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("urdf"));
        if urdf_extension || path.is_file() {
            return Self::from_urdf_file(path);
        }
        builtin
    }

    /// Height of the base frame above the mounting plate, mm.
    pub fn base_above_plate_mm(&self) -> f64 {
        self.plate_from_base.translation.vector.z
    }

    fn from_urdf_labelled(text: &str, file: &str) -> Result<Self, RobotDescriptionError> {
        let arm = read_urdf(text, file)?;
        Ok(Self {
            name: arm.robot_name,
            geometry: arm.geometry,
            limits: arm.limits,
            plate_from_base: arm.plate_from_base,
            joint_names: arm.joint_names,
        })
    }
}

impl ArmGeometry {
    /// The nominal joint table of a URDF text (see [`RobotModel::from_urdf_str`] for the limits
    /// too).
    pub fn from_urdf_str(text: &str) -> Result<Self, RobotDescriptionError> {
        read_urdf(text, "URDF text").map(|arm| arm.geometry)
    }
}

impl JointLimits {
    /// The joint limits of a URDF text (positions, rated speeds; accelerations by the rule).
    pub fn from_urdf_str(text: &str) -> Result<Self, RobotDescriptionError> {
        read_urdf(text, "URDF text").map(|arm| arm.limits)
    }
}
