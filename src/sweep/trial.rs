//! One run of the maneuver on the twin, evaluated against its ground truth: what
//! `geoloop run` prints and what each line of a sweep holds. The planner's settings come from
//! the scene's job part; the twin is built from the whole scene; the evaluation reads the true
//! motion the simulated arm went through.

use std::time::Duration;

use crate::cad::CadPath;
use crate::cell::{CellError, CellSession, ExecutionReport, Frame, JointsRad};
use crate::maneuver::ideal::{IdealStages, NoTruth, StageTruth};
use crate::maneuver::{
    Calibration, LocatedSpot, ManeuverError, ManeuverObserver, ManeuverRecord, ManeuverReport,
    ManeuverSettings, PlannedMotion, RunMode, Step, SurfaceFit, run_maneuver_with_truth,
};
use crate::plan::{MappedPath, Strategy};
use crate::record::{
    RecordError, Recorder, RecordingObserver, record_metrics, record_twin_cell,
    record_twin_execution,
};
use crate::scene::Scene;
use crate::sim::truth::evaluate::{Evaluation, EvaluationError, evaluate_on_twin};
use crate::sim::truth::oracle::{TwinTruth, ideal_scene};
use crate::sim::{SimCell, SimCellConfig, SimCellError};
use crate::vision::{Blob, Detection, StartSelection};

use super::line::{PredictedBounds, RunMetrics};

/// A run that was evaluated.
#[derive(Debug)]
pub struct Trial {
    /// The planner's settings (from the scene's job part).
    pub settings: ManeuverSettings,
    /// What the maneuver measured and planned.
    pub report: ManeuverReport,
    /// The twin's figures.
    pub evaluation: Evaluation,
    /// The render adapter the cameras were drawn on (name, driver, backend).
    pub adapter: String,
}

impl Trial {
    /// The figures of `geoloop run --json`.
    pub fn metrics(&self) -> RunMetrics {
        RunMetrics::measure(&self.report, &self.evaluation)
    }
}

impl RunMetrics {
    /// The figures of a run from its report and the twin's evaluation.
    pub fn measure(report: &ManeuverReport, evaluation: &Evaluation) -> Self {
        Self {
            closure_gap_mm: evaluation.closure_gap_mm,
            trace_error_mm: evaluation.trace_error_mm,
            trace_heading_fit_deg: evaluation.trace_heading_fit_deg,
            side_errors_mm: evaluation.side_errors_mm.clone(),
            turn_errors_deg: evaluation.turn_errors_deg.clone(),
            max_orientation_error_deg: evaluation.max_orientation_error_deg,
            max_height_error_mm: evaluation.max_height_error_mm,
            start_error_mm: evaluation.start_error_mm,
            placement_error_mm: evaluation.placement_error_mm,
            placement_rms_mm: evaluation.placement_rms_mm,
            heading_error_deg: evaluation.heading_error_deg,
            spots_used: report.spots_used(),
            exposure_scales: report.exposure_scales.clone(),
            marker_exposure_scales: report.calibration.marker_exposure_scales.clone(),
            calibration_poses: report.calibration.poses,
            calibration_replacement_poses: report.calibration.replacement_poses,
            correction_visits: report.correction.as_ref().map(|c| c.visits),
            correction_visits_dropped: report.correction.as_ref().map(|c| c.visits_dropped),
            correction_exposure_scales: report
                .correction
                .as_ref()
                .map(|c| c.marker_exposure_scales.clone()),
            view_rms_px: report.view_rms_px(),
            lens_k1: report.lens_k1(),
            arm_strain_ppm: report
                .calibration
                .flange_correction
                .map(|c| c.largest_strain_ppm()),
            fit: report.fit.surface.kind().to_string(),
            fit_rms_mm: report.fit.rms_mm,
            fit_bandwidth_mm: match &report.fit.surface {
                crate::maneuver::FittedSurface::Moving(fit) => Some(fit.bandwidth_mm()),
                crate::maneuver::FittedSurface::Quadratic(_)
                | crate::maneuver::FittedSurface::Spline(_)
                | crate::maneuver::FittedSurface::Blend(_) => None,
            },
            predicted: PredictedBounds::of(&report.prediction, &report.tolerance),
            forced: report.forced,
        }
    }
}

/// Why a run did not give figures.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The scene's job part does not make valid planner settings (the CAD path, the tool).
    #[error("settings: {0}")]
    Settings(#[source] Box<ManeuverError>),
    /// The twin could not be built.
    #[error(transparent)]
    Twin(#[from] SimCellError),
    /// The twin refused to connect or activate.
    #[error("connecting the twin: {0}")]
    Connect(#[source] CellError),
    /// The maneuver failed in a step.
    #[error("{}: {source}", step.map(Step::name).unwrap_or("maneuver"))]
    Maneuver {
        /// The step that failed (the last one started).
        step: Option<Step>,
        #[source]
        source: Box<ManeuverError>,
    },
    /// The evaluation failed (the executed path could not be measured).
    #[error("evaluation: {0}")]
    Evaluation(#[from] EvaluationError),
    /// The recording could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
}

impl TrialError {
    /// The maneuver step that failed, by name, where one did.
    pub fn step(&self) -> Option<&'static str> {
        match self {
            TrialError::Maneuver { step, .. } => step.map(Step::name),
            TrialError::Evaluation(_) => Some("evaluate"),
            _ => None,
        }
    }
}

/// Notes the step that runs (beside the caller's observer, through [`BothObservers`]).
#[derive(Default)]
struct StepTracker {
    current: Option<Step>,
}

impl ManeuverObserver for StepTracker {
    fn step_started(&mut self, step: Step) {
        self.current = Some(step);
    }
}

/// Passes every hook to two observers (a progress display and a recording).
pub struct BothObservers<'a>(
    pub &'a mut dyn ManeuverObserver,
    pub &'a mut dyn ManeuverObserver,
);

impl ManeuverObserver for BothObservers<'_> {
    fn step_started(&mut self, step: Step) {
        self.0.step_started(step);
        self.1.step_started(step);
    }
    fn step_finished(&mut self, step: Step, elapsed: Duration) {
        self.0.step_finished(step, elapsed);
        self.1.step_finished(step, elapsed);
    }
    fn progress(&mut self, step: Step, done: usize, total: usize) {
        self.0.progress(step, done, total);
        self.1.progress(step, done, total);
    }
    fn calibration_frame(
        &mut self,
        pose: usize,
        camera: usize,
        joints_rad: &JointsRad,
        frame: &Frame,
        detection: &Detection,
    ) {
        self.0
            .calibration_frame(pose, camera, joints_rad, frame, detection);
        self.1
            .calibration_frame(pose, camera, joints_rad, frame, detection);
    }
    fn views(&mut self, calibration: &Calibration) {
        self.0.views(calibration);
        self.1.views(calibration);
    }
    fn spot_frame(
        &mut self,
        camera: usize,
        frame: &Frame,
        detection: &Detection,
        in_region: &[Blob],
    ) {
        self.0.spot_frame(camera, frame, detection, in_region);
        self.1.spot_frame(camera, frame, detection, in_region);
    }
    fn located_spots(&mut self, spots: &[LocatedSpot]) {
        self.0.located_spots(spots);
        self.1.located_spots(spots);
    }
    fn surface(&mut self, fit: &SurfaceFit) {
        self.0.surface(fit);
        self.1.surface(fit);
    }
    fn start(&mut self, start: &StartSelection) {
        self.0.start(start);
        self.1.start(start);
    }
    fn mapped_path(&mut self, mapped: &MappedPath) {
        self.0.mapped_path(mapped);
        self.1.mapped_path(mapped);
    }
    fn trajectory(&mut self, motion: &PlannedMotion) {
        self.0.trajectory(motion);
        self.1.trajectory(motion);
    }
    fn execution(&mut self, report: &ExecutionReport) {
        self.0.execution(report);
        self.1.execution(report);
    }
}

/// Runs the maneuver with `strategy` on the twin of `scene` (its CAD path `cad`) and evaluates
/// it; `observer` sees every step, `recorder` (if any) gets the cell, the maneuver, the true
/// execution and the metrics. A recording is finished even when the maneuver fails, so what
/// was recorded until then is kept.
pub fn run_trial(
    scene: &Scene,
    cad: CadPath,
    strategy: Strategy,
    observer: &mut dyn ManeuverObserver,
    recorder: Option<&Recorder>,
) -> Result<Trial, TrialError> {
    run_trial_with(
        scene,
        cad,
        strategy,
        SimCellConfig::default(),
        observer,
        recorder,
    )
}

/// [`run_trial`] on a twin with other settings (a render backend, a lamp).
pub fn run_trial_with(
    scene: &Scene,
    cad: CadPath,
    strategy: Strategy,
    config: SimCellConfig,
    observer: &mut dyn ManeuverObserver,
    recorder: Option<&Recorder>,
) -> Result<Trial, TrialError> {
    run_trial_ideal(
        scene,
        cad,
        strategy,
        TrialSetup {
            config,
            ideal: IdealStages::NONE,
            force: false,
        },
        observer,
        recorder,
    )
}

/// How a trial runs beyond its scene: the twin's settings, the stages the truth replaces, and
/// whether a run beyond its tolerance is traced anyway.
#[derive(Debug, Clone, Default)]
pub struct TrialSetup {
    pub config: SimCellConfig,
    pub ideal: IdealStages,
    /// Trace even when the self-check predicts an error beyond the job's tolerance (`--force`).
    pub force: bool,
}

/// [`run_trial_with`] with the error budget's `ideal` stages replaced by the twin's truth
/// ([`crate::maneuver::ideal`]): the twin is built from [`ideal_scene`], and the maneuver
/// asks a [`TwinTruth`] at the stages it replaces (with none, nothing is asked).
pub fn run_trial_ideal(
    scene: &Scene,
    cad: CadPath,
    strategy: Strategy,
    setup: TrialSetup,
    observer: &mut dyn ManeuverObserver,
    recorder: Option<&Recorder>,
) -> Result<Trial, TrialError> {
    let TrialSetup {
        config,
        ideal,
        force,
    } = setup;
    let ideal_twin = ideal_scene(scene, ideal);
    let scene = &ideal_twin;
    let mut settings = ManeuverSettings::from_scene_with_cad(scene, cad, strategy)
        .map_err(|e| TrialError::Settings(Box::new(e)))?;
    settings.force = force;
    let twin_truth = if ideal.is_empty() {
        None
    } else {
        Some(TwinTruth::new(scene, &settings, ideal)?)
    };
    let truth: &dyn StageTruth = match &twin_truth {
        Some(truth) => truth,
        None => &NoTruth,
    };
    let cell = SimCell::new(scene.clone(), config)?;
    let adapter = cell.adapter();
    let mut session = CellSession::connect(cell)
        .map_err(TrialError::Connect)?
        .activate()
        .map_err(|(_, error)| TrialError::Connect(error))?;
    let mut tracker = StepTracker::default();
    let mut observed = BothObservers(&mut tracker, observer);
    let mut recording = match recorder {
        Some(recorder) => {
            record_twin_cell(recorder, &session.backend().truth())?;
            Some(RecordingObserver::new(recorder))
        }
        None => None,
    };
    let mut run = |observer: &mut dyn ManeuverObserver| {
        run_maneuver_with_truth(
            &mut session,
            &settings,
            RunMode::Execute,
            observer,
            &mut ManeuverRecord::default(),
            truth,
        )
        .map_err(Box::new)
    };
    let result = match &mut recording {
        Some(recording) => run(&mut BothObservers(&mut observed, recording)),
        None => run(&mut observed),
    };
    if let Some(recording) = recording {
        recording.finish()?;
    }
    let report = result.map_err(|source| TrialError::Maneuver {
        step: tracker.current,
        source,
    })?;
    let truth = session.backend().truth();
    let executed = truth.executed_path(&report.motion);
    let evaluation = evaluate_on_twin(scene, &settings, &report, &executed)?;
    if let Some(recorder) = recorder {
        record_twin_execution(recorder, &truth, &executed)?;
        record_metrics(recorder, &report, &evaluation)?;
    }
    Ok(Trial {
        settings,
        report,
        evaluation,
        adapter,
    })
}
