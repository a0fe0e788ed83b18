//! Reading results files: JSON Lines of [`SweepLine`], from one or more files (shards, or
//! different sweeps: a report groups by scene and strategy, whatever sweep a line came from).
//! Blank lines are skipped; anything else that is not a consistent [`SweepLine`] is refused
//! with its file and line number.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::ReportError;
use crate::sweep::{RunStatus, SweepLine};

/// One line read, with where it came from.
#[derive(Debug, Clone)]
pub struct ReadLine {
    pub path: PathBuf,
    /// 1-based line number.
    pub line: usize,
    pub run: SweepLine,
}

/// Every result line of `paths`, in file order then line order.
pub fn read_results(paths: &[PathBuf]) -> Result<Vec<ReadLine>, ReportError> {
    if paths.is_empty() {
        return Err(ReportError::NoInput);
    }
    let mut lines = Vec::new();
    // Run identity (the sweep as JSON, since SweepKey is not Hash; scene, draw, strategy) to
    // where it was first read.
    let mut seen: HashMap<(String, String, usize, String), (PathBuf, usize)> = HashMap::new();
    for path in paths {
        let text = std::fs::read_to_string(path).map_err(|source| ReportError::Read {
            path: path.clone(),
            source,
        })?;
        for (number, text) in text.lines().enumerate() {
            if text.trim().is_empty() {
                continue;
            }
            let line = number + 1;
            let run = parse_line(path, line, text)?;
            let sweep = serde_json::to_string(&run.sweep).unwrap_or_default();
            let key = (sweep, run.scene.clone(), run.draw, run.strategy.clone());
            if let Some((first_path, first_line)) = seen.get(&key) {
                return Err(ReportError::DuplicateRun {
                    path: path.clone(),
                    line,
                    first_path: first_path.clone(),
                    first_line: *first_line,
                    scene: run.scene,
                    draw: run.draw,
                    strategy: run.strategy,
                });
            }
            seen.insert(key, (path.clone(), line));
            lines.push(ReadLine {
                path: path.clone(),
                line,
                run,
            });
        }
    }
    if lines.is_empty() {
        return Err(ReportError::Empty {
            paths: paths.to_vec(),
        });
    }
    Ok(lines)
}

/// One line as a [`SweepLine`] whose status agrees with its fields.
fn parse_line(path: &Path, line: usize, text: &str) -> Result<SweepLine, ReportError> {
    let corrupt = |reason: String| ReportError::CorruptLine {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let run: SweepLine = serde_json::from_str(text).map_err(|e| corrupt(e.to_string()))?;
    match run.status {
        RunStatus::Ok if run.metrics.is_none() => Err(corrupt(
            "status is \"ok\" but the line has no \"metrics\"".into(),
        )),
        RunStatus::Failed if run.error.is_none() => Err(corrupt(
            "status is \"failed\" but the line has no \"error\"".into(),
        )),
        _ => Ok(run),
    }
}
