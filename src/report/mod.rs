//! `geoloop report`: the summary, plots and page of one or more sweep results files.
//! Lines are grouped by scene and strategy, whichever sweep or shard they came from.
//!
//! | file | what |
//! |---|---|
//! | `results.rs` | [`read_results`]: JSON Lines of [`crate::sweep::SweepLine`], refusals with file and line |
//! | `stats.rs` | [`Spread`]: median, p95 (linear interpolation between closest ranks), max; the CDF |
//! | `summary.rs` | [`Summary`]: one row per scene and strategy, as Markdown (`summary.md`) |
//! | `plots.rs` | [`plots`], [`write_plot`]: trace error CDF, closure gap and trace error scatters, PNG and SVG |
//! | `html.rs` | [`index_html`]: `index.html`, the table and the plots |
//! | `error.rs` | [`ReportError`] |
//!
//! [`write_report`] does it all: read, refuse a report without a single ok run, write
//! `summary.md`, `plots/*.png|svg` and `index.html` into the output folder.

mod error;
mod html;
mod plots;
mod results;
mod stats;
mod summary;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

pub use error::ReportError;
pub use html::index_html;
pub use plots::{PLOT_SIZE_PX, Plot, PlotFiles, PlotKind, Series, plots, write_plot};
pub use results::{ReadLine, read_results};
pub use stats::{Spread, cdf_steps, quantile_sorted, sorted};
pub use summary::{
    FAILURE_MESSAGE_CHARS, GroupSummary, LEGEND, Share, Summary, TRACE_TOLERANCE_MM,
    most_common_failure,
};

use crate::sweep::{RunStatus, SweepLine};

/// What [`write_report`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub summary: Summary,
    /// Result lines read.
    pub runs: usize,
    pub summary_md: PathBuf,
    pub index_html: PathBuf,
    pub plots: Vec<PlotFiles>,
}

/// Read `results` and write `summary.md`, `plots/` and `index.html` into `out_dir` (created
/// when missing; files of an earlier report there are overwritten).
pub fn write_report(results: &[PathBuf], out_dir: &Path) -> Result<Report, ReportError> {
    let runs: Vec<SweepLine> = read_results(results)?
        .into_iter()
        .map(|read| read.run)
        .collect();
    if !runs.iter().any(|r| r.status == RunStatus::Ok) {
        let (most_common, count) = most_common_failure(&runs).unwrap_or_default();
        return Err(ReportError::NoOkRuns {
            runs: runs.len(),
            most_common,
            count,
        });
    }
    let inputs: Vec<String> = results.iter().map(|p| p.display().to_string()).collect();
    let summary = Summary::of(&runs);

    let plot_dir = out_dir.join("plots");
    std::fs::create_dir_all(&plot_dir).map_err(|source| ReportError::Write {
        path: plot_dir.clone(),
        source,
    })?;

    let summary_md = out_dir.join("summary.md");
    let markdown = format!(
        "# Sweep report\n\nResults: {}.\n\n{LEGEND}\n\n{}",
        inputs.join(", "),
        summary.markdown()
    );
    write(&summary_md, &markdown)?;

    let strategies: Vec<String> = runs
        .iter()
        .map(|r| r.strategy.clone())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let plots = plots(&runs)
        .iter()
        .map(|plot| write_plot(plot, &strategies, &plot_dir))
        .collect::<Result<Vec<_>, _>>()?;

    let index = out_dir.join("index.html");
    write(&index, &index_html(&summary, &plots, &inputs, out_dir))?;

    Ok(Report {
        summary,
        runs: runs.len(),
        summary_md,
        index_html: index,
        plots,
    })
}

fn write(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })
}
