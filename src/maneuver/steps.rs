//! The step runner of [`advance_maneuver`](super::advance_maneuver): each [`Step`] in order,
//! skipped where the [`ManeuverRecord`] holds its result already, else run, timed and its result
//! kept there; and the steps' bodies that are more than one call.

use std::time::{Duration, Instant};

use super::scan::ScanSpec;
use super::{
    LocatedSpot, ManeuverError, ManeuverObserver, ManeuverRecord, ManeuverSettings, Prediction,
    Refusal, SpotFrames, StageTruth, Step, assess, calibrate, characterize, fit, mapping, motion,
    refine, scan, start,
};
use crate::cell::{Active, Cell, CellSession, ExecutionReport, JointsRad};
use crate::plan::MappedPath;
use crate::surface::SurfaceModel;
use crate::vision::StartSelection;

/// Times a step, tells the observer, and notes the step that failed.
pub(super) struct StepClock<'a> {
    pub(super) observer: &'a mut dyn ManeuverObserver,
    pub(super) timings: Vec<(Step, Duration)>,
    pub(super) cycle_s: Vec<(Step, f64)>,
    pub(super) failed: Option<Step>,
}

impl StepClock<'_> {
    fn run<T, B: Cell>(
        &mut self,
        step: Step,
        session: &mut CellSession<B, Active>,
        body: impl FnOnce(
            &mut CellSession<B, Active>,
            &mut dyn ManeuverObserver,
        ) -> Result<T, ManeuverError>,
    ) -> Result<T, ManeuverError> {
        self.observer.step_started(step);
        let robot_started_s = session.robot_time_s();
        let started = Instant::now();
        let out = body(session, &mut *self.observer);
        let elapsed = started.elapsed();
        let robot_s = match (robot_started_s, session.robot_time_s()) {
            (Some(from), Some(to)) => to - from,
            _ => elapsed.as_secs_f64(),
        };
        self.timings.push((step, elapsed));
        self.cycle_s.push((step, robot_s));
        self.observer.step_finished(step, elapsed);
        if out.is_err() {
            self.failed = Some(step);
        }
        out
    }
}

/// Whether `step` comes after `last` (and so is not run).
fn beyond(step: Step, last: Step) -> bool {
    let at = |s: Step| Step::ALL.iter().position(|&x| x == s);
    at(step) > at(last)
}

/// The result `slot` holds, or else the one `run` gives, kept in `slot` (`what` names it in
/// the error should the slot be empty after all).
fn held_or_run<'r, T>(
    slot: &'r mut Option<T>,
    what: &str,
    run: impl FnOnce() -> Result<T, ManeuverError>,
) -> Result<&'r T, ManeuverError> {
    if slot.is_none() {
        let value = run()?;
        *slot = Some(value);
    }
    let Some(value) = slot.as_ref() else {
        return Err(ManeuverError::Internal(what.into()));
    };
    Ok(value)
}

/// The steps up to and including `last`, each skipped where `record` holds its result.
pub(super) fn run_steps<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    last: Step,
    clock: &mut StepClock<'_>,
    record: &mut ManeuverRecord,
    truth: &dyn StageTruth,
) -> Result<(), ManeuverError> {
    check_cameras(session.describe().camera_sizes_px.len(), settings)?;
    let home_rad = home_joints(session, &mut record.home_rad)?;
    let frames = capture_spots(
        session,
        settings,
        clock,
        &mut record.frames,
        &mut record.region_blobs,
    )?;
    if beyond(Step::Calibrate, last) {
        return Ok(());
    }
    let calibration = held_or_run(&mut record.calibration, "calibration", || {
        clock.run(Step::Calibrate, session, |session, obs| {
            let calibration = calibrate::calibrate(session, settings, &home_rad, obs, truth)?;
            obs.views(&calibration);
            Ok(calibration)
        })
    })?;
    // From here on the arm is corrected by the strain the calibration's markers showed (the
    // views are in its true millimetres, `calibrate::strain`).
    truth.planner_corrected(calibration.flange_correction.as_ref());
    let corrected: ManeuverSettings;
    let settings = match &calibration.flange_correction {
        Some(correction) => {
            let mut settings = settings.clone();
            settings.arm.flange_correction = Some(*correction);
            corrected = settings;
            &corrected
        }
        None => settings,
    };
    if beyond(Step::Scan, last) {
        return Ok(());
    }
    if settings.scan.scans() {
        let context = scan::ScanContext::new(
            settings,
            &settings.scan,
            &calibration.views,
            &home_rad,
            truth,
        );
        let held = (&mut record.scan, &mut record.region_blobs);
        scan_step(session, &context, clock, held, &mut record.spots)?;
    }
    if beyond(Step::Locate, last) {
        return Ok(());
    }
    let spots = located_spots(
        session,
        (settings, calibration, truth),
        clock,
        frames,
        &record.scan,
        &mut record.spots,
    )?;
    if beyond(Step::Fit, last) {
        return Ok(());
    }
    let scanned = &record.scan;
    let fit = held_or_run(&mut record.fit, "surface fit", || {
        clock.run(Step::Fit, session, |_session, obs| {
            fit_spots(spots, scanned, settings, obs)
        })
    })?;
    if beyond(Step::Start, last) {
        return Ok(());
    }
    let start = held_or_run(&mut record.start, "start", || {
        clock.run(Step::Start, session, |_session, obs| {
            lift_start(calibration, fit, settings, truth, obs)
        })
    })?;
    if beyond(Step::Map, last) {
        return Ok(());
    }
    let mapped = held_or_run(&mut record.mapped, "mapped path", || {
        clock.run(Step::Map, session, |_session, obs| {
            map_path(fit, start, settings, truth, obs)
        })
    })?;
    if beyond(Step::Correct, last) {
        return Ok(());
    }
    if record.motion.is_none() {
        let (motion, correction) = plan_motion(
            session,
            settings,
            clock,
            calibration,
            &home_rad,
            mapped,
            truth,
        )?;
        record.motion = Some(motion);
        record.correction = correction;
    }
    let Some(motion) = &record.motion else {
        return Err(ManeuverError::Internal("motion".into()));
    };
    if beyond(Step::Check, last) {
        return Ok(());
    }
    let evidence = assess::Evidence {
        spots,
        region_blobs: &record.region_blobs,
        fit,
        views: &calibration.views,
        samples: &calibration.samples,
        mapped,
        correction: record.correction.as_ref(),
        marker_spread_mm: settings.marker_layout.spread_mm(),
    };
    let prediction = held_or_run(&mut record.prediction, "prediction", || {
        clock.run(Step::Check, session, |_session, _obs| {
            Ok(assess::predict(&evidence))
        })
    })?;
    if beyond(Step::Execute, last) || record.execution.is_some() {
        return Ok(());
    }
    let execution = gate_and_execute(session, settings, clock, prediction, motion)?;
    record.execution = Some(execution);
    Ok(())
}

/// The joints at the start of the maneuver: those `home` holds, or else read from the arm and
/// kept there.
fn home_joints<B: Cell>(
    session: &mut CellSession<B, Active>,
    home: &mut Option<JointsRad>,
) -> Result<JointsRad, ManeuverError> {
    let home_rad = match *home {
        Some(home) => home,
        None => {
            let read = session
                .read_joints()
                .map_err(ManeuverError::cell("read joints"))?;
            *home.insert(read)
        }
    };
    Ok(home_rad)
}

/// The `capture spots` step unless `frames` holds its result (the in-region blob counts kept
/// in `region_blobs`), then the regions refused where they hold too few spots. A fixed head's
/// frames are taken first, the arm at home (a region with too few spots is refused before the
/// arm moves); a carried head has none (its patches come after the views: `None`).
fn capture_spots<'r, B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    clock: &mut StepClock<'_>,
    frames: &'r mut Option<SpotFrames>,
    region_blobs: &mut Vec<usize>,
) -> Result<Option<&'r SpotFrames>, ManeuverError> {
    if settings.scan.scans() {
        return Ok(None);
    }
    if frames.is_none() {
        let captured = clock.run(Step::CaptureSpots, session, |session, obs| {
            characterize::capture_spots(session, settings, obs)
        })?;
        *region_blobs = captured.in_region.iter().map(Vec::len).collect();
        *frames = Some(captured);
    }
    let Some(frames) = frames.as_ref() else {
        return Err(ManeuverError::Internal("the laser frames".into()));
    };
    if let Err(error) = characterize::check_region_counts(frames, settings.min_spots) {
        clock.failed = Some(Step::CaptureSpots);
        return Err(error);
    }
    Ok(Some(frames))
}

/// The `correct` step where the settings ask for a local correction, then the `motion` step:
/// the planned motion of the (corrected) tool poses, and the correction.
fn plan_motion<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    clock: &mut StepClock<'_>,
    calibration: &calibrate::Calibration,
    home_rad: &JointsRad,
    mapped: &MappedPath,
    truth: &dyn StageTruth,
) -> Result<(motion::PlannedMotion, Option<refine::PathCorrection>), ManeuverError> {
    let (tool_poses, correction) = match &settings.local_correction {
        Some(correction) => clock.run(Step::Correct, session, |session, obs| {
            correct(
                session,
                settings,
                correction,
                calibration,
                home_rad,
                mapped,
                truth,
                obs,
            )
        })?,
        None => (mapped.tool_poses(), None),
    };
    let motion = clock.run(Step::Motion, session, |_session, obs| {
        let motion = motion::plan_path_motion(settings, home_rad, &tool_poses)?;
        obs.trajectory(&motion);
        Ok(motion)
    })?;
    Ok((motion, correction))
}

/// The gate, then the `execute` step: the path traced.
fn gate_and_execute<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    clock: &mut StepClock<'_>,
    prediction: &Prediction,
    motion: &motion::PlannedMotion,
) -> Result<ExecutionReport, ManeuverError> {
    // The gate: a run that cannot hold its tolerance stops here, before the torch.
    if let Err(refusal) = gate(prediction, settings) {
        clock.failed = Some(Step::Check);
        return Err(refusal);
    }
    clock.run(Step::Execute, session, |session, obs| {
        let report = session
            .execute(&motion.trajectory)
            .map_err(ManeuverError::cell("execute the path"))?;
        obs.execution(&report);
        Ok(report)
    })
}

/// Refuse a cell with fewer than two cameras, or other than the settings describe.
fn check_cameras(cameras: usize, settings: &ManeuverSettings) -> Result<(), ManeuverError> {
    if cameras < 2 {
        return Err(ManeuverError::Cameras {
            cameras,
            detail: "eq 3 needs at least 2 cameras".into(),
        });
    }
    if settings.intrinsics.len() != cameras || settings.regions.len() != cameras {
        return Err(ManeuverError::Cameras {
            cameras,
            detail: format!(
                "the settings describe {} camera(s)",
                settings.intrinsics.len()
            ),
        });
    }
    Ok(())
}

/// The `scan` step unless the record holds a whole scan: the patches taken along the outline,
/// kept in the record (as far as the scan went) with their blob counts per camera.
fn scan_step<B: Cell>(
    session: &mut CellSession<B, Active>,
    context: &scan::ScanContext<'_>,
    clock: &mut StepClock<'_>,
    (scan, region_blobs): (&mut scan::OutlineScan, &mut Vec<usize>),
    spots: &mut Option<Vec<LocatedSpot>>,
) -> Result<(), ManeuverError> {
    if scan.complete {
        return Ok(());
    }
    *spots = None;
    let scanned = clock.run(Step::Scan, session, |session, obs| {
        scan::scan_outline(session, context, scan, obs)
    });
    *region_blobs = scan.region_blobs();
    scanned
}

/// The `fit` step: eq 6 over the spots, or over a scan's patches.
fn fit_spots(
    spots: &[LocatedSpot],
    scanned: &scan::OutlineScan,
    settings: &ManeuverSettings,
    obs: &mut dyn ManeuverObserver,
) -> Result<fit::SurfaceFit, ManeuverError> {
    let fit = match settings.scan.surface() {
        Some(surface) => fit::fit_patches(&scanned.patch_points(), &settings.fit, surface)?,
        None => {
            let points: Vec<_> = spots.iter().map(|s| s.point_in_base).collect();
            fit::fit_surface(&points, &settings.fit)?
        }
    };
    obs.surface(&fit);
    Ok(fit)
}

/// The located spots: a fixed head's from its frames (the `locate` step, unless `spots` holds
/// them), a carried head's from its scan's patches.
fn located_spots<'r, B: Cell>(
    session: &mut CellSession<B, Active>,
    (settings, calibration, truth): (&ManeuverSettings, &calibrate::Calibration, &dyn StageTruth),
    clock: &mut StepClock<'_>,
    frames: Option<&SpotFrames>,
    scanned: &scan::OutlineScan,
    spots: &'r mut Option<Vec<LocatedSpot>>,
) -> Result<&'r Vec<LocatedSpot>, ManeuverError> {
    match frames {
        Some(frames) => held_or_run(spots, "located spots", || {
            clock.run(Step::Locate, session, |_session, obs| {
                locate(frames, calibration, settings, truth, obs)
            })
        }),
        None => held_or_run(spots, "located spots", || {
            let spots = scanned.spots();
            clock.observer.located_spots(&spots);
            Ok(spots)
        }),
    }
}

/// The `locate` step: the spots matched and located by eq 3 (the true hits where the error
/// budget makes the spots ideal).
fn locate(
    frames: &characterize::SpotFrames,
    calibration: &calibrate::Calibration,
    settings: &ManeuverSettings,
    truth: &dyn StageTruth,
    obs: &mut dyn ManeuverObserver,
) -> Result<Vec<LocatedSpot>, ManeuverError> {
    let mut spots = characterize::locate_spots(frames, &calibration.views, settings)?;
    for spot in &mut spots {
        if let Some(hit) = truth.laser_hit(&spot.point_in_base) {
            spot.point_in_base = hit;
        }
    }
    obs.located_spots(&spots);
    Ok(spots)
}

/// The `start` step: the clicked pixels lifted onto the fit, refused beyond the spots' hull.
fn lift_start(
    calibration: &calibrate::Calibration,
    fit: &fit::SurfaceFit,
    settings: &ManeuverSettings,
    truth: &dyn StageTruth,
    obs: &mut dyn ManeuverObserver,
) -> Result<StartSelection, ManeuverError> {
    let start = start::select_start_with_truth(
        &calibration.views[0],
        &settings.start_pixel,
        &settings.direction_pixel,
        &fit.surface,
        truth,
    )?;
    if truth.start().is_none() {
        start::check_start_on_spots(&start, &settings.start_pixel, &fit.surface)?;
    }
    obs.start(&start);
    Ok(start)
}

/// The `map` step: the CAD path mapped onto the fit by the strategy (onto the exact surface
/// where the error budget makes the surface ideal).
fn map_path(
    fit: &fit::SurfaceFit,
    start: &StartSelection,
    settings: &ManeuverSettings,
    truth: &dyn StageTruth,
    obs: &mut dyn ManeuverObserver,
) -> Result<MappedPath, ManeuverError> {
    if settings.scan == ScanSpec::Fixed {
        check_within_patch(fit, start, settings)?;
    }
    let mapped = match truth.map(start, &settings.cad, settings.strategy, &settings.plan) {
        Some(mapped) => mapped.map_err(|source| ManeuverError::Plan {
            strategy: settings.strategy,
            source,
        })?,
        None => mapping::map(&fit.surface, start, settings)?,
    };
    obs.mapped_path(&mapped);
    Ok(mapped)
}

/// Refuse an outline that reaches beyond the one patch a fixed head characterized: the
/// outline traced (naive) on the fit carried past its spots, and every point farther beyond
/// the spots' hull than the fit's support margin counted.
fn check_within_patch(
    fit: &fit::SurfaceFit,
    start: &StartSelection,
    settings: &ManeuverSettings,
) -> Result<(), ManeuverError> {
    let mut naive = settings.clone();
    naive.strategy = crate::plan::Strategy::Naive;
    let Ok(trace) = mapping::map(&fit::Unbounded(&fit.surface), start, &naive) else {
        // The carried-on fit is no surface to trace on: the mapping itself will say why.
        return Ok(());
    };
    let footprint = fit.surface.global().footprint();
    let local_from_base = fit.surface.base_from_local().inverse();
    let (mut beyond_mm, mut uncovered_mm) = (0.0f64, 0.0);
    let mut previous: Option<nalgebra::Point3<f64>> = None;
    for point in &trace.points {
        let local = local_from_base * point.in_base;
        let outside = footprint.distance_outside_mm(&nalgebra::Point2::new(local.x, local.y));
        let step = previous.map_or(0.0, |p| (point.in_base - p).norm());
        previous = Some(point.in_base);
        if outside > footprint.margin_mm {
            uncovered_mm += step;
        }
        beyond_mm = beyond_mm.max(outside);
    }
    if beyond_mm <= footprint.margin_mm {
        return Ok(());
    }
    Err(ManeuverError::BeyondPatch {
        outline_mm: settings.cad.total_length_mm(),
        beyond_mm,
        uncovered_mm,
        spots: footprint.point_count,
        patch_mm: 2.0 * footprint.radius_mm(),
    })
}

/// The `correct` step: the uncorrected path planned first (an unreachable pose is refused
/// before the arm moves for the correction), then the correction visits.
#[allow(clippy::too_many_arguments)]
fn correct<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    correction: &refine::LocalCorrection,
    calibration: &calibrate::Calibration,
    home_rad: &JointsRad,
    mapped: &MappedPath,
    truth: &dyn StageTruth,
    obs: &mut dyn ManeuverObserver,
) -> Result<(Vec<crate::plan::ToolPose>, Option<refine::PathCorrection>), ManeuverError> {
    motion::plan_path_motion(settings, home_rad, &mapped.tool_poses())?;
    refine::correct_path(
        session,
        settings,
        correction,
        refine::Sight {
            views: &calibration.views,
            marker_poses: &calibration.marker_poses,
            marker_exposure_scales: &calibration.marker_exposure_scales,
            truth,
        },
        home_rad,
        &mapped.tool_poses(),
        obs,
    )
    .map(|corrected| (corrected.tool_poses.clone(), Some(corrected)))
}

/// The refusal of a run whose prediction exceeds the tolerance (none with `--force`).
fn gate(prediction: &Prediction, settings: &ManeuverSettings) -> Result<(), ManeuverError> {
    if settings.force || prediction.within(&settings.tolerance) {
        return Ok(());
    }
    Err(ManeuverError::BeyondTolerance(Box::new(Refusal {
        prediction: prediction.clone(),
        tolerance: settings.tolerance,
    })))
}
