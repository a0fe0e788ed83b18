//! The error budget's ideal stages: a caller that knows the truth (the twin) may
//! replace one step's measurement with it, so that what remains of the trace error is what the
//! other steps contribute. The planner asks a [`StageTruth`] at each replaceable step; every
//! method answers `None` by default, and the [`NoTruth`] every ordinary run passes answers
//! nothing, so that a real cell's run measures everything. The twin's answer is
//! `crate::sim::truth::oracle::TwinTruth`.
//!
//! | stage | replaced by |
//! |---|---|
//! | `arm` | the twin's true arm has the nominal geometry: no link length or joint zero errors (the twin's setting; the planner is unchanged) |
//! | `repeatability` | each move goes where the arm's geometry says, with no fresh error of its own (the twin's setting) |
//! | `backlash` | no lost motion in the joints (the twin's setting) |
//! | `compliance` | rigid joints: no sag under the tool's weight (the twin's setting) |
//! | `drift` | no thermal drift of the tool point (the twin's setting) |
//! | `lag` | no servo lag: the joints follow the controller's set-points at once (the twin's setting) |
//! | `mounts` | the cameras stay where the calibration found them: no bump, no drift of a mount (the twin's setting) |
//! | `noise` | noise-free frames: no read or shot noise (the twin's setting) |
//! | `speckle` | the laser's spots are equal Gaussians without speckle (the twin's setting) |
//! | `views` | each identified marker's pixel, in calibration and in the correction visits, is the true projection of the true marker: the views fit the camera's true image, so only the view model's own error remains |
//! | `spots` | each located spot is the true laser hit it stands for |
//! | `surface` | the start pixels are lifted onto the true surface along the views' lines of sight, and the path is mapped on the true surface instead of the fit |
//! | `start` | the start point and heading are where the start and direction pixels' true rays meet the true surface |

use nalgebra::{Point2, Point3, Unit, Vector3};

use crate::cad::CadPath;
use crate::cell::JointsRad;
use crate::plan::{MappedPath, PlanError, PlanSettings, Strategy};
use crate::vision::StartSelection;

/// A stage of the maneuver that the error budget can make ideal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum IdealStage {
    Arm,
    Repeatability,
    Backlash,
    Compliance,
    Drift,
    Lag,
    Mounts,
    Noise,
    Speckle,
    Views,
    Spots,
    Surface,
    Start,
}

impl IdealStage {
    /// Every stage, in the order the maneuver meets them.
    pub const ALL: [IdealStage; 13] = [
        IdealStage::Arm,
        IdealStage::Repeatability,
        IdealStage::Backlash,
        IdealStage::Compliance,
        IdealStage::Drift,
        IdealStage::Lag,
        IdealStage::Mounts,
        IdealStage::Noise,
        IdealStage::Speckle,
        IdealStage::Views,
        IdealStage::Spots,
        IdealStage::Surface,
        IdealStage::Start,
    ];

    /// The stage's name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            IdealStage::Arm => "arm",
            IdealStage::Repeatability => "repeatability",
            IdealStage::Backlash => "backlash",
            IdealStage::Compliance => "compliance",
            IdealStage::Drift => "drift",
            IdealStage::Lag => "lag",
            IdealStage::Mounts => "mounts",
            IdealStage::Noise => "noise",
            IdealStage::Speckle => "speckle",
            IdealStage::Views => "views",
            IdealStage::Spots => "spots",
            IdealStage::Surface => "surface",
            IdealStage::Start => "start",
        }
    }
}

/// A set of ideal stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct IdealStages(u32);

/// A `--ideal` list that names no known stage.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "ideal stage {given:?} is unknown; accepted: {}, all or none (comma separated)",
    IdealStages::accepted()
)]
pub struct UnknownStage {
    pub given: String,
}

impl IdealStages {
    /// No stage ideal: everything measured.
    pub const NONE: IdealStages = IdealStages(0);

    /// Every stage ideal.
    pub fn all() -> Self {
        IdealStage::ALL
            .iter()
            .fold(Self::NONE, |set, &stage| set.with(stage))
    }

    /// The set with `stage` added.
    pub fn with(self, stage: IdealStage) -> Self {
        IdealStages(self.0 | 1 << stage as u32)
    }

    /// Whether `stage` is ideal.
    pub fn contains(self, stage: IdealStage) -> bool {
        self.0 & (1 << stage as u32) != 0
    }

    /// Whether no stage is ideal.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The ideal stages' names, in order.
    pub fn names(self) -> Vec<&'static str> {
        IdealStage::ALL
            .iter()
            .filter(|s| self.contains(**s))
            .map(|s| s.name())
            .collect()
    }

    /// The accepted names, for messages.
    pub fn accepted() -> String {
        IdealStage::ALL.map(IdealStage::name).join(", ")
    }

    /// `arm,views`, `all` or `none`.
    pub fn parse(list: &str) -> Result<Self, UnknownStage> {
        let mut set = Self::NONE;
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            set = match item {
                "all" => Self::all(),
                "none" => set,
                _ => match IdealStage::ALL.iter().find(|s| s.name() == item) {
                    Some(&stage) => set.with(stage),
                    None => {
                        return Err(UnknownStage {
                            given: item.to_string(),
                        });
                    }
                },
            };
        }
        Ok(set)
    }
}

impl std::fmt::Display for IdealStages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_empty() {
            f.write_str("none")
        } else {
            f.write_str(&self.names().join(","))
        }
    }
}

/// The true start: where the start and direction pixels' true rays meet the true surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueStart {
    pub start_in_base: Point3<f64>,
    /// The true outward normal at the start.
    pub normal_in_base: Unit<Vector3<f64>>,
    /// The point the direction pixel stands for.
    pub ahead_in_base: Point3<f64>,
}

/// What a caller that knows the truth answers at each replaceable step. Every method answers
/// `None` (measure as usual) unless its stage is ideal.
pub trait StageTruth {
    /// The stages this truth replaces (the report names them).
    fn stages(&self) -> IdealStages;

    /// The calibration's correction of the arm's strain (`calibrate::strain`): from here on the
    /// planner's frame is the nominal kinematics' so corrected, and the truths are handed over
    /// in it.
    fn planner_corrected(&self, _correction: Option<&crate::robot::FlangeCorrection>) {}

    /// `views`: the true pixel of the marker at `marker_in_flange` in `camera` with the arm's
    /// joint readings `joints_rad`.
    fn marker_pixel(
        &self,
        _camera: usize,
        _joints_rad: &JointsRad,
        _marker_in_flange: &Point3<f64>,
    ) -> Option<Point2<f64>> {
        None
    }

    /// `spots`: the true laser hit that the spot located at `located_in_base` stands for, base
    /// frame.
    fn laser_hit(&self, _located_in_base: &Point3<f64>) -> Option<Point3<f64>> {
        None
    }

    /// `surface`: where the line through `point_in_base` along `line_in_base` meets the true
    /// surface nearest that point, with the true normal there (base frame, pointing up from
    /// the part).
    fn surface_hit(
        &self,
        _point_in_base: &Point3<f64>,
        _line_in_base: &Unit<Vector3<f64>>,
    ) -> Option<(Point3<f64>, Unit<Vector3<f64>>)> {
        None
    }

    /// `start`: the true start, base frame.
    fn start(&self) -> Option<TrueStart> {
        None
    }

    /// `surface`: the path mapped on the true surface from `start`.
    fn map(
        &self,
        _start: &StartSelection,
        _cad: &CadPath,
        _strategy: Strategy,
        _plan: &PlanSettings,
    ) -> Option<Result<MappedPath, PlanError>> {
        None
    }
}

/// The truth of an ordinary run: nothing is known, everything is measured.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoTruth;

impl StageTruth for NoTruth {
    fn stages(&self) -> IdealStages {
        IdealStages::NONE
    }
}

/// A start selection from a point, its normal and a point ahead (base frame), with the local
/// coordinates of `base_from_local`'s frame; `None` if the point ahead lies along the normal.
pub fn start_from_points(
    start_in_base: &Point3<f64>,
    normal_in_base: &Unit<Vector3<f64>>,
    ahead_in_base: &Point3<f64>,
    base_from_local: &nalgebra::Isometry3<f64>,
) -> Option<StartSelection> {
    let chord = ahead_in_base - start_in_base;
    let tangent = chord - normal_in_base.into_inner() * chord.dot(normal_in_base);
    let direction_in_base = Unit::try_new(tangent, 1e-9)?;
    let start_in_local = base_from_local.inverse_transform_point(start_in_base);
    let direction_in_local = base_from_local.inverse_transform_vector(&direction_in_base);
    Some(StartSelection {
        start_in_base: *start_in_base,
        start_in_local: start_in_local.xy(),
        direction_in_base,
        heading_in_local_rad: direction_in_local.y.atan2(direction_in_local.x),
        normal_in_base: *normal_in_base,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_and_name_their_stages_in_order() {
        let set = IdealStages::parse("views, arm").unwrap();
        assert_eq!(set.names(), vec!["arm", "views"]);
        assert!(set.contains(IdealStage::Arm) && !set.contains(IdealStage::Spots));
        assert_eq!(IdealStages::parse("all").unwrap(), IdealStages::all());
        assert_eq!(IdealStages::parse("none").unwrap(), IdealStages::NONE);
        assert_eq!(IdealStages::all().names().len(), IdealStage::ALL.len());
        assert_eq!(IdealStages::NONE.to_string(), "none");
        let error = IdealStages::parse("arm,lens").unwrap_err();
        assert!(error.to_string().contains("\"lens\""), "{error}");
        assert!(error.to_string().contains("surface"), "{error}");
    }

    #[test]
    fn a_start_from_points_heads_along_the_tangent_chord() {
        let frame = nalgebra::Isometry3::translation(10.0, 0.0, 0.0);
        let start = start_from_points(
            &Point3::new(10.0, 0.0, 0.0),
            &Vector3::z_axis(),
            &Point3::new(10.0, 5.0, 3.0),
            &frame,
        )
        .unwrap();
        assert!((start.direction_in_base.into_inner() - Vector3::y()).norm() < 1e-12);
        assert!((start.heading_in_local_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(start.start_in_local.coords.norm() < 1e-12);
        assert!(
            start_from_points(
                &Point3::origin(),
                &Vector3::z_axis(),
                &Point3::new(0.0, 0.0, 2.0),
                &frame
            )
            .is_none()
        );
    }
}
