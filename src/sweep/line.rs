//! One line of a sweep's results file (JSON Lines): what one run drew, what it measured, or
//! why it failed. `geoloop sweep` appends one per finished run; `geoloop report` reads them.
//!
//! A line names its sweep ([`SweepKey`]: seed, scenes, varied perturbations, strategies), so a
//! results file of another sweep is refused on resume, and its place in the sweep
//! ([`SweepLine::index`]), so shards concatenate to the unsharded sweep when sorted by it.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The identity of a sweep: runs with the same key belong to the same sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepKey {
    /// The sweep's seed (`--seed`); each draw's own seed derives from it.
    pub seed: u64,
    /// The scene files, as given on the command line, in order.
    pub scenes: Vec<String>,
    /// The perturbations varied (`--vary`), in canonical order.
    pub vary: Vec<String>,
    /// The strategies run on each draw, in order.
    pub strategies: Vec<String>,
    /// Whether runs the self-check refuses were traced anyway (`--force`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub force: bool,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// The maneuver ran and was evaluated: `metrics` holds the figures.
    Ok,
    /// The run failed: `error` says where and why.
    Failed,
}

/// Why a run failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunFailure {
    /// The maneuver step that failed (`calibrate`, `capture_spots`, ...), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<String>,
    /// The error and its causes, one line.
    pub message: String,
}

/// The figures of one evaluated run: the same keys as `geoloop run --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunMetrics {
    /// Distance between where the executed path starts and ends, mm.
    pub closure_gap_mm: f64,
    /// Largest distance between the executed path and the ideal one on the exact surface, mm
    /// (`None` where the workpiece has no exact model).
    pub trace_error_mm: Option<f64>,
    /// Executed side length minus the CAD length, per side, mm.
    pub side_errors_mm: Vec<f64>,
    /// How far the ideal path's heading was turned from the executed path's first 3 mm to fit
    /// the whole executed path, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace_heading_fit_deg: Option<f64>,
    /// Executed turn minus the CAD turn, per vertex, degrees.
    pub turn_errors_deg: Vec<f64>,
    /// Largest angle between the tool axis and the true surface normal, degrees.
    pub max_orientation_error_deg: f64,
    /// Largest tool height error above the true surface, mm.
    pub max_height_error_mm: f64,
    /// Executed start against the start pixel's true point, mm.
    pub start_error_mm: Option<f64>,
    /// Largest distance between the executed path and the intended one (the same strategy on
    /// the exact surface from the true lift of the clicked start and direction, no heading
    /// refit), both ways, mm: what a user measures on the part.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement_error_mm: Option<f64>,
    /// RMS distance of the executed path from the intended one, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement_rms_mm: Option<f64>,
    /// The executed outline's rotation about its start against the intended one, degrees
    /// (counter-clockwise seen from outside).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading_error_deg: Option<f64>,
    /// Spots the surface fit used.
    pub spots_used: usize,
    /// Per camera, the exposure the laser frames were taken at, relative to the cell's own
    /// (below 1 where the laser-off frame saturated over the camera's region).
    #[serde(default)]
    pub exposure_scales: Vec<f64>,
    /// Per camera, the exposure the marker frames (calibration, correction visits) were taken
    /// at, relative to the cell's own (below 1 where the part saturated them).
    #[serde(default)]
    pub marker_exposure_scales: Vec<f64>,
    /// The calibration's poses, and those of them that replaced a pose a camera did not see.
    #[serde(default)]
    pub calibration_poses: usize,
    #[serde(default)]
    pub calibration_replacement_poses: usize,
    /// The correction's visits, and those dropped for fewer than two markers located (`None`:
    /// no local correction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction_visits: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction_visits_dropped: Option<usize>,
    /// Per camera, the exposure the correction's last marker frames were taken at.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction_exposure_scales: Option<Vec<f64>>,
    /// View-estimation RMS residual per camera, px.
    pub view_rms_px: Vec<f64>,
    /// The lens's radial term each camera's view estimated (0: none estimated).
    #[serde(default)]
    pub lens_k1: Vec<f64>,
    /// The largest strain of the nominal kinematics the calibration's markers showed, parts
    /// per million (`None`: not determined; the arm was not corrected).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_strain_ppm: Option<f64>,
    /// The surface model's kind.
    pub fit: String,
    /// RMS residual of the surface fit, mm.
    pub fit_rms_mm: f64,
    /// The moving fit's Gaussian bandwidth, mm (`None` for the single quadratic and the spline).
    #[serde(default)]
    pub fit_bandwidth_mm: Option<f64>,
    /// The self-check's prediction before the trace (what the planner alone knew).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub predicted: Option<PredictedBounds>,
    /// Whether the run was traced although the prediction exceeded its tolerance (`--force`).
    #[serde(default)]
    pub forced: bool,
}

/// The self-check's bounds and what they were made of ([`crate::maneuver::assess`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictedBounds {
    /// Bound on the height error, mm.
    pub height_mm: f64,
    /// Bound on the orientation error, degrees.
    pub orientation_deg: f64,
    /// Bound on the trace and start error, mm.
    pub trace_mm: f64,
    /// The fit's largest jackknife height and tilt error along the path (one standard error).
    pub fit_height_mm: f64,
    pub fit_tilt_deg: f64,
    /// The fit's leave-one-out RMS, mm.
    pub fit_loo_mm: f64,
    /// The chosen spline against the least smoothed one along the path: mm and degrees.
    #[serde(default)]
    pub fit_bias_mm: f64,
    #[serde(default)]
    pub fit_bias_deg: f64,
    /// The farthest mapped point beyond the located spots' hull, mm.
    pub outside_support_mm: f64,
    /// The views' location error, mm.
    pub view_error_mm: f64,
    /// The correction visits' scatter and closed-path mismatch, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction_scatter_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction_closure_mm: Option<f64>,
    /// The steepest slope along the path (tan of its tilt in the fit's frame).
    pub max_slope: f64,
    /// Calibration samples near the path, per camera.
    pub marker_samples_near_path: Vec<usize>,
    /// The most spots a camera saw in its region.
    pub spots_seen: usize,
    /// The tolerance the bounds were held against: position mm, orientation degrees.
    pub tolerance_position_mm: f64,
    pub tolerance_orientation_deg: f64,
    /// Whether every bound lies within the tolerance (else the run stops before the torch,
    /// unless forced).
    pub within_tolerance: bool,
    /// What weighs most against the tolerance ([`crate::maneuver::Cause::name`]).
    pub cause: String,
}

impl PredictedBounds {
    /// The bounds of a prediction held against `tolerance`.
    pub fn of(
        prediction: &crate::maneuver::Prediction,
        tolerance: &crate::maneuver::Tolerance,
    ) -> Option<Self> {
        let t = &prediction.terms;
        Some(Self {
            height_mm: prediction.height_mm,
            orientation_deg: prediction.orientation_deg,
            trace_mm: prediction.trace_mm,
            fit_height_mm: t.fit_height_mm,
            fit_tilt_deg: t.fit_tilt_deg,
            fit_loo_mm: t.fit_loo_mm,
            fit_bias_mm: t.fit_bias_mm,
            fit_bias_deg: t.fit_bias_deg,
            outside_support_mm: t.outside_support_mm,
            view_error_mm: t.view_error_mm,
            correction_scatter_mm: t.correction_scatter_mm,
            correction_closure_mm: t.correction_closure_mm,
            max_slope: t.max_slope,
            marker_samples_near_path: t.marker_samples_near_path.clone(),
            spots_seen: t.spots_seen,
            tolerance_position_mm: tolerance.position_mm,
            tolerance_orientation_deg: tolerance.orientation_deg,
            within_tolerance: prediction.within(tolerance),
            cause: prediction.cause(tolerance).name().to_string(),
        })
    }
}

/// One finished run of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepLine {
    /// The sweep this run belongs to.
    pub sweep: SweepKey,
    /// The run's place in the sweep's order (scene-major, then draw, then strategy): shards
    /// sorted by it give the unsharded sweep.
    pub index: usize,
    /// The scene file.
    pub scene: String,
    /// The draw (0 .. `--runs`): runs of one draw share its perturbations across strategies.
    pub draw: usize,
    /// The strategy.
    pub strategy: String,
    /// The run's own seed: `geoloop run SCENE --seed SEED --vary ...` reproduces this line.
    pub seed: u64,
    /// What was drawn: every value applied to the twin, by perturbation.
    pub perturbation: BTreeMap<String, serde_json::Value>,
    /// One size per drawn quantity, for plots against it (keys carry their unit:
    /// `placement_mm`, `cameras_deg`, `start_px`, ...).
    pub perturbation_sizes: BTreeMap<String, f64>,
    /// Total length of the CAD path, mm.
    pub path_length_mm: f64,
    /// How the run ended.
    pub status: RunStatus,
    /// The figures (when `status` is ok).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<RunMetrics>,
    /// Simulated robot time of the whole maneuver, s (when it ran to the end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycle_s: Option<f64>,
    /// Why it failed (when `status` is failed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<RunFailure>,
}

impl SweepLine {
    /// The run's identity within its sweep: (scene, draw, strategy).
    pub fn run_key(&self) -> (String, usize, String) {
        (self.scene.clone(), self.draw, self.strategy.clone())
    }
}
