//! [`ReportError`]: why `geoloop report` wrote nothing (or stopped part-way); each variant names
//! the file and says how to fix it.

use std::path::PathBuf;

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// No results file was given. Fix: name one or more `geoloop sweep --out` files.
    #[error("no results files given: name one or more JSON Lines files written by `geoloop sweep`")]
    NoInput,
    /// A results file could not be read (missing, unreadable, not UTF-8). Fix: check the path.
    #[error("cannot read results file {}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A line is not a sweep result: `reason` says what was wrong (serde's message with its
    /// column, or a line whose status and fields disagree). Fix: remove or rewrite the line; a
    /// sweep killed mid-write leaves a partial last line, which `geoloop sweep` rewrites on resume.
    #[error("{}:{line}: not a sweep result line: {reason}", path.display())]
    CorruptLine {
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        reason: String,
    },
    /// The same run (sweep, scene, draw, strategy) appears twice, so it would count twice. Fix:
    /// give each results file (or shard) once.
    #[error(
        "{}:{line}: run (scene {scene}, draw {draw}, strategy {strategy}) was already read at {}:{first_line}: give each results file once",
        path.display(), first_path.display()
    )]
    DuplicateRun {
        path: PathBuf,
        line: usize,
        first_path: PathBuf,
        first_line: usize,
        scene: String,
        draw: usize,
        strategy: String,
    },
    /// The files hold no result lines. Fix: let the sweep finish at least one run.
    #[error(
        "no sweep result lines in {}: let `geoloop sweep` finish at least one run",
        list(paths)
    )]
    Empty { paths: Vec<PathBuf> },
    /// Every run failed, so there are no figures to summarise or plot. Fix: look at the
    /// failures (`most_common`) and rerun the sweep.
    #[error(
        "none of the {runs} runs succeeded (most common failure, {count} times: {most_common})"
    )]
    NoOkRuns {
        runs: usize,
        most_common: String,
        count: usize,
    },
    /// The embedded plot font was refused by the text renderer (a broken build).
    #[error("the embedded font assets/fonts/{name} cannot be loaded")]
    Font { name: &'static str },
    /// The output folder or a file in it could not be written. Fix: check `--out` and the disk.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A plot failed to draw.
    #[error("cannot draw plot {}: {message}", path.display())]
    Plot { path: PathBuf, message: String },
    /// A plot's PNG could not be encoded or written.
    #[error("cannot write plot {}: {source}", path.display())]
    Png {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
}

fn list(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
