//! `geoloop report RESULTS.jsonl... --out DIR`: the summary table, plots and page of sweep
//! results (`geoloop sweep --out` files, shards or different sweeps alike).

use std::path::PathBuf;

use anyhow::Context;

/// Arguments of `geoloop report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Results files (JSON Lines written by `geoloop sweep`).
    #[arg(required = true, value_name = "RESULTS.jsonl")]
    pub results: Vec<PathBuf>,
    /// Folder for summary.md, plots/ and index.html (created when missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let report = crate::report::write_report(&args.results, &args.out)
        .with_context(|| format!("geoloop report into {}", args.out.display()))?;
    println!("{}", report.summary.markdown());
    println!(
        "{} runs; wrote {}, {} and {} plots (PNG and SVG) in {}",
        report.runs,
        report.summary_md.display(),
        report.index_html.display(),
        report.plots.len(),
        args.out.join("plots").display()
    );
    Ok(())
}
