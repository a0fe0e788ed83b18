//! Running a sweep: the runs in the sweep's order (scene, then draw, then strategy), the ones
//! this shard holds and the results file does not have yet, on `jobs` worker threads; each
//! finished run appends its line (one `write` of the whole line, flushed) as soon as it ends,
//! so a sweep killed at any moment keeps every run it finished and resumes where it stopped.
//!
//! Seeds: draw d of a sweep with seed S uses run seed `splitmix64(splitmix64(S) ^ d)` for
//! every scene and strategy (common random numbers: strategies and scenes are compared on the
//! same draws). Each run builds its own twin, whose every figure follows from the scene and the
//! run seed, so neither the number of workers nor the machine's load changes a line.

use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::cad::{CadError, CadPath};
use crate::maneuver::NoObserver;
use crate::plan::Strategy;
use crate::scene::{Scene, SceneError};

use super::line::{RunFailure, RunMetrics, RunStatus, SweepKey, SweepLine};
use super::perturb::{Perturbation, PerturbationRanges, VarySet, splitmix64};
use super::shard::Shard;
use super::trial::run_trial_ideal;

/// Why a sweep could not run (a failed run is a line, never an error).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// No scene was given.
    #[error("no scene given: name at least one scene file")]
    NoScenes,
    /// No strategy was given.
    #[error("no strategy given: accepted naive, paper, balanced")]
    NoStrategies,
    /// A scene file is unreadable or invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A scene's CAD path is unreadable or invalid.
    #[error(transparent)]
    Cad(#[from] CadError),
    /// The results file could not be read or written.
    #[error("{file}: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A line of the results file is not a sweep line. Fix: remove or repair that line (every
    /// line is one JSON object written by `geoloop sweep`).
    #[error(
        "{file}:{line}: not a sweep result line ({message}); fix or delete that line to resume"
    )]
    CorruptLine {
        file: PathBuf,
        line: usize,
        message: String,
    },
    /// The results file holds runs of another sweep. Fix: give another `--out`, or the same
    /// scenes, seed, `--vary` and strategies as that sweep.
    #[error(
        "{file}:{line}: this results file belongs to another sweep (seed {}, scenes {:?}, vary {:?}, strategies {:?}); this one is seed {}, scenes {:?}, vary {:?}, strategies {:?}: use another --out or the same sweep settings",
        found.seed, found.scenes, found.vary, found.strategies,
        expected.seed, expected.scenes, expected.vary, expected.strategies
    )]
    OtherSweep {
        file: PathBuf,
        line: usize,
        found: Box<SweepKey>,
        expected: Box<SweepKey>,
    },
}

/// A sweep to run.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The scene files as given (they name the scenes in the results).
    pub scene_files: Vec<String>,
    /// Draws per scene.
    pub runs: usize,
    pub seed: u64,
    pub vary: VarySet,
    pub strategies: Vec<Strategy>,
    pub ranges: PerturbationRanges,
    pub shard: Shard,
    /// Trace the runs the self-check refuses too, so that each is measured (`--force`).
    pub force: bool,
}

impl SweepPlan {
    /// The sweep's identity, as every one of its lines carries it.
    pub fn key(&self) -> SweepKey {
        SweepKey {
            seed: self.seed,
            scenes: self.scene_files.clone(),
            vary: self.vary.names(),
            strategies: self
                .strategies
                .iter()
                .map(|s| s.name().to_string())
                .collect(),
            force: self.force,
        }
    }

    /// Every run of the sweep in its order (this shard's or not).
    pub fn all_runs(&self) -> Vec<RunSpec> {
        let mut runs = Vec::new();
        for scene in 0..self.scene_files.len() {
            for draw in 0..self.runs {
                for &strategy in &self.strategies {
                    runs.push(RunSpec {
                        index: runs.len(),
                        scene,
                        draw,
                        strategy,
                        seed: draw_seed(self.seed, draw),
                    });
                }
            }
        }
        runs
    }
}

/// One run of a sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSpec {
    pub index: usize,
    /// Index into the plan's scenes.
    pub scene: usize,
    pub draw: usize,
    pub strategy: Strategy,
    pub seed: u64,
}

/// The run seed of draw `draw` of a sweep with seed `sweep_seed`.
pub fn draw_seed(sweep_seed: u64, draw: usize) -> u64 {
    splitmix64(splitmix64(sweep_seed) ^ draw as u64)
}

/// What a sweep did.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOutcome {
    /// Runs of this shard already in the file, skipped.
    pub skipped: usize,
    /// Runs done now.
    pub done: usize,
    /// Of those, failed.
    pub failed: usize,
}

/// The lines of a results file. A last line without its line end (a write cut by a kill) is
/// dropped and its byte offset returned, so that resuming truncates it; any other line that is
/// not a sweep line is an error naming the file and line.
pub fn read_results(file: &Path) -> Result<(Vec<SweepLine>, Option<u64>), SweepError> {
    let io = |source| SweepError::Io {
        file: file.to_path_buf(),
        source,
    };
    let handle = match File::open(file) {
        Ok(handle) => handle,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), None)),
        Err(e) => return Err(io(e)),
    };
    let mut reader = BufReader::new(handle);
    let mut lines = Vec::new();
    let mut offset = 0u64;
    let mut number = 0;
    loop {
        let mut bytes = Vec::new();
        let read = reader.read_until(b'\n', &mut bytes).map_err(io)?;
        if read == 0 {
            return Ok((lines, None));
        }
        number += 1;
        if bytes.last() != Some(&b'\n') {
            return Ok((lines, Some(offset)));
        }
        offset += read as u64;
        let text = String::from_utf8_lossy(&bytes);
        if text.trim().is_empty() {
            continue;
        }
        let line: SweepLine =
            serde_json::from_str(text.trim()).map_err(|e| SweepError::CorruptLine {
                file: file.to_path_buf(),
                line: number,
                message: e.to_string(),
            })?;
        lines.push(line);
    }
}

/// Refuses lines of another sweep.
fn check_same_sweep(file: &Path, lines: &[SweepLine], key: &SweepKey) -> Result<(), SweepError> {
    match lines.iter().position(|l| &l.sweep != key) {
        None => Ok(()),
        Some(at) => Err(SweepError::OtherSweep {
            file: file.to_path_buf(),
            line: at + 1,
            found: Box::new(lines[at].sweep.clone()),
            expected: Box::new(key.clone()),
        }),
    }
}

/// A scene loaded once for all its runs.
struct LoadedScene {
    name: String,
    scene: Scene,
    cad: CadPath,
}

/// How a run is measured: the perturbed scene, its CAD path and the strategy in; the figures
/// and the robot cycle time out, or why the run failed. [`measure_on_twin`] is the real one.
pub type Measure =
    dyn Fn(&Scene, &CadPath, Strategy) -> Result<(RunMetrics, f64), RunFailure> + Sync;

/// The maneuver on the twin of `scene`, evaluated ([`super::trial::run_trial`], no observer, no recording).
pub fn measure_on_twin(
    scene: &Scene,
    cad: &CadPath,
    strategy: Strategy,
) -> Result<(RunMetrics, f64), RunFailure> {
    measure_on_twin_with(scene, cad, strategy, false)
}

/// [`measure_on_twin`], the runs the self-check refuses traced anyway when `force`.
pub fn measure_on_twin_with(
    scene: &Scene,
    cad: &CadPath,
    strategy: Strategy,
    force: bool,
) -> Result<(RunMetrics, f64), RunFailure> {
    let setup = super::trial::TrialSetup {
        force,
        ..Default::default()
    };
    run_trial_ideal(scene, cad.clone(), strategy, setup, &mut NoObserver, None)
        .map(|trial| (trial.metrics(), trial.report.cycle_total_s()))
        .map_err(|e| RunFailure {
            step: e.step().map(str::to_string),
            // The step is its own field: the message is the maneuver's error alone.
            message: match &e {
                super::trial::TrialError::Maneuver { source, .. } => error_chain(source.as_ref()),
                other => error_chain(other),
            },
        })
}

/// Runs one run of the sweep to its line: failures of any kind (a perturbation the scene cannot
/// take, a maneuver error, a panic) become a failed line.
fn run_one(
    plan: &SweepPlan,
    key: &SweepKey,
    loaded: &LoadedScene,
    run: &RunSpec,
    measure: &Measure,
) -> SweepLine {
    let perturbation = Perturbation::draw(
        run.seed,
        &plan.vary,
        loaded.scene.cameras.len(),
        &plan.ranges,
    );
    let mut line = SweepLine {
        sweep: key.clone(),
        index: run.index,
        scene: loaded.name.clone(),
        draw: run.draw,
        strategy: run.strategy.name().to_string(),
        seed: run.seed,
        perturbation: perturbation.values(),
        perturbation_sizes: perturbation.sizes(&loaded.scene),
        path_length_mm: loaded.cad.segments.iter().map(|s| s.length_mm).sum(),
        status: RunStatus::Failed,
        metrics: None,
        cycle_s: None,
        error: None,
    };
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let scene = perturbation.apply(&loaded.scene).map_err(|e| RunFailure {
            step: Some("perturb".into()),
            message: e.to_string(),
        })?;
        measure(&scene, &loaded.cad, run.strategy)
    }));
    match outcome {
        Ok(Ok((metrics, cycle_s))) => {
            line.status = RunStatus::Ok;
            line.metrics = Some(metrics);
            line.cycle_s = Some(cycle_s);
        }
        Ok(Err(failure)) => line.error = Some(failure),
        Err(panic) => {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            line.error = Some(RunFailure {
                step: None,
                message: format!("the run panicked (a defect of geoloop): {message}"),
            });
        }
    }
    line
}

/// An error and its causes on one line, each cause once.
fn error_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let message = cause.to_string();
        if !text.contains(&message) {
            text.push_str(": ");
            text.push_str(&message);
        }
        source = cause.source();
    }
    text
}

/// Runs the sweep into `out` (appending; runs already there are skipped), `jobs` runs at a
/// time; `on_line` is called with each finished run's line after it was written, and
/// `on_start` once with (runs of this shard to do now, runs skipped).
pub fn run_sweep(
    plan: &SweepPlan,
    out: &Path,
    jobs: usize,
    on_start: &dyn Fn(usize, usize),
    on_line: &(dyn Fn(&SweepLine) + Sync),
) -> Result<SweepOutcome, SweepError> {
    if plan.force {
        let forced = |scene: &Scene, cad: &CadPath, strategy: Strategy| {
            measure_on_twin_with(scene, cad, strategy, true)
        };
        run_sweep_measured(plan, out, jobs, &forced, on_start, on_line)
    } else {
        run_sweep_measured(plan, out, jobs, &measure_on_twin, on_start, on_line)
    }
}

/// Every scene of the plan loaded, with its CAD path.
fn load_scenes(plan: &SweepPlan) -> Result<Vec<LoadedScene>, SweepError> {
    plan.scene_files
        .iter()
        .map(|name| {
            let scene = Scene::load(name)?;
            let cad = scene.job.load_path()?;
            Ok(LoadedScene {
                name: name.clone(),
                scene,
                cad,
            })
        })
        .collect()
}

/// The results file opened for appending (its folder made): a last line a kill cut at
/// `cut_at` dropped (its run is redone), and a line end added where the file lacks one.
fn open_results(out: &Path, cut_at: Option<u64>) -> std::io::Result<std::fs::File> {
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let mut file = OpenOptions::new()
        .create(true)
        .read(true)
        .write(true)
        .truncate(false)
        .open(out)?;
    if let Some(offset) = cut_at {
        // The last line was cut by a kill: drop it (its run is redone).
        file.set_len(offset)?;
    }
    // A file that does not end with a line end gets one before the first new line.
    let length = file.seek(SeekFrom::End(0))?;
    if length > 0 {
        file.seek(SeekFrom::End(-1))?;
        let mut last = [0u8; 1];
        file.read_exact(&mut last)?;
        file.seek(SeekFrom::End(0))?;
        if last[0] != b'\n' {
            file.write_all(b"\n")?;
        }
    }
    Ok(file)
}

/// [`run_sweep`] with another way to measure a run (tests of the sweep's bookkeeping).
pub fn run_sweep_measured(
    plan: &SweepPlan,
    out: &Path,
    jobs: usize,
    measure: &Measure,
    on_start: &dyn Fn(usize, usize),
    on_line: &(dyn Fn(&SweepLine) + Sync),
) -> Result<SweepOutcome, SweepError> {
    if plan.scene_files.is_empty() {
        return Err(SweepError::NoScenes);
    }
    if plan.strategies.is_empty() {
        return Err(SweepError::NoStrategies);
    }
    let key = plan.key();
    let loaded = load_scenes(plan)?;
    let io = |source| SweepError::Io {
        file: out.to_path_buf(),
        source,
    };
    let (existing, cut_at) = read_results(out)?;
    check_same_sweep(out, &existing, &key)?;
    let done: BTreeSet<(String, usize, String)> = existing.iter().map(SweepLine::run_key).collect();
    let todo: Vec<RunSpec> = plan
        .all_runs()
        .into_iter()
        .filter(|run| plan.shard.holds(run.index))
        .filter(|run| {
            !done.contains(&(
                plan.scene_files[run.scene].clone(),
                run.draw,
                run.strategy.name().to_string(),
            ))
        })
        .collect();
    let skipped = plan
        .all_runs()
        .iter()
        .filter(|run| plan.shard.holds(run.index))
        .count()
        - todo.len();
    let file = open_results(out, cut_at).map_err(io)?;
    on_start(todo.len(), skipped);
    let file = Mutex::new(file);
    let next = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let write_error: Mutex<Option<std::io::Error>> = Mutex::new(None);
    let workers = jobs.clamp(1, todo.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    if write_error
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .is_some()
                    {
                        return;
                    }
                    let at = next.fetch_add(1, Ordering::SeqCst);
                    let Some(run) = todo.get(at) else {
                        return;
                    };
                    let line = run_one(plan, &key, &loaded[run.scene], run, measure);
                    if line.status == RunStatus::Failed {
                        failed.fetch_add(1, Ordering::SeqCst);
                    }
                    let mut bytes = match serde_json::to_vec(&line) {
                        Ok(bytes) => bytes,
                        Err(e) => {
                            *write_error.lock().unwrap_or_else(|p| p.into_inner()) =
                                Some(std::io::Error::other(e));
                            return;
                        }
                    };
                    bytes.push(b'\n');
                    let written = {
                        let mut file = file.lock().unwrap_or_else(|p| p.into_inner());
                        file.write_all(&bytes).and_then(|()| file.flush())
                    };
                    if let Err(e) = written {
                        *write_error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                        return;
                    }
                    on_line(&line);
                }
            });
        }
    });
    if let Some(error) = write_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(io(error));
    }
    let done_now = next.load(Ordering::SeqCst).min(todo.len());
    Ok(SweepOutcome {
        skipped,
        done: done_now,
        failed: failed.load(Ordering::SeqCst),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(runs: usize) -> SweepPlan {
        SweepPlan {
            scene_files: vec!["a.toml".into(), "b.toml".into()],
            runs,
            seed: 4,
            vary: VarySet::all(),
            strategies: vec![Strategy::Paper, Strategy::Balanced],
            ranges: PerturbationRanges::default(),
            shard: Shard::whole(),
            force: false,
        }
    }

    #[test]
    fn runs_are_in_scene_draw_strategy_order_and_share_draw_seeds() {
        let runs = plan(3).all_runs();
        assert_eq!(runs.len(), 12);
        assert!(runs.iter().enumerate().all(|(i, r)| r.index == i));
        assert_eq!(
            (runs[7].scene, runs[7].draw, runs[7].strategy),
            (1, 0, Strategy::Balanced)
        );
        assert_eq!(runs[0].seed, runs[1].seed);
        assert_eq!(runs[0].seed, runs[6].seed);
        assert_ne!(runs[0].seed, runs[2].seed);
        // More draws extend the sweep without changing the earlier draws' seeds.
        assert_eq!(plan(5).all_runs()[2].seed, runs[2].seed);
    }

    fn line(index: usize) -> SweepLine {
        SweepLine {
            sweep: plan(1).key(),
            index,
            scene: "a.toml".into(),
            draw: index,
            strategy: "paper".into(),
            seed: 1,
            perturbation: Default::default(),
            perturbation_sizes: Default::default(),
            path_length_mm: 120.0,
            status: RunStatus::Failed,
            metrics: None,
            cycle_s: None,
            error: Some(RunFailure {
                step: None,
                message: "x".into(),
            }),
        }
    }

    #[test]
    fn a_cut_last_line_is_dropped_and_a_corrupt_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("r.jsonl");
        let whole = serde_json::to_string(&line(0)).unwrap();
        let cut = &serde_json::to_string(&line(1)).unwrap()[..40];
        std::fs::write(&file, format!("{whole}\n{cut}")).unwrap();
        let (lines, cut_at) = read_results(&file).unwrap();
        assert_eq!(lines.len(), 1);
        assert_eq!(cut_at, Some(whole.len() as u64 + 1));
        std::fs::write(&file, format!("{whole}\n{cut}\n{whole}\n")).unwrap();
        let error = read_results(&file).unwrap_err().to_string();
        assert!(
            error.contains("r.jsonl:2: not a sweep result line"),
            "{error}"
        );
    }

    #[test]
    fn a_results_file_of_another_sweep_is_refused() {
        let mut other = line(0);
        other.sweep.seed = 5;
        let error = check_same_sweep(Path::new("r.jsonl"), &[line(1), other], &plan(1).key())
            .unwrap_err()
            .to_string();
        assert!(
            error.starts_with("r.jsonl:2: this results file belongs to another sweep (seed 5"),
            "{error}"
        );
    }
}
