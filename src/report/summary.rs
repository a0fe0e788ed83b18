//! The summary table: per scene and strategy, the runs, the failures and their most common
//! error, the median, p95 and maximum (see [`super::stats`] for the percentile) of closure gap,
//! trace error, orientation error and height error, and the share of runs within the paper's
//! +-0.5 mm trace error. [`Summary::markdown`] writes it as `summary.md`; [`super::html`] shows
//! the same [`Summary`] as an HTML table.

use std::collections::BTreeMap;

use super::stats::Spread;
use crate::sweep::{RunStatus, SweepLine};

/// The paper's accuracy claim: the traced path stays within +-0.5 mm of the ideal one, so a
/// run's trace error (its largest deviation, >= 0) is within it when it is at most this.
pub const TRACE_TOLERANCE_MM: f64 = 0.5;

/// Longest failure message shown in the table, in characters (the whole message stays in the
/// results file).
pub const FAILURE_MESSAGE_CHARS: usize = 80;

/// How many of a set of runs met a condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Share {
    pub count: usize,
    pub of: usize,
}

impl Share {
    /// The share in percent (`None` of zero runs).
    pub fn percent(&self) -> Option<f64> {
        (self.of > 0).then(|| 100.0 * self.count as f64 / self.of as f64)
    }
}

/// One row: the runs of one scene with one strategy.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSummary {
    pub scene: String,
    pub strategy: String,
    /// Runs read (ok and failed).
    pub runs: usize,
    /// Runs that failed.
    pub failures: usize,
    /// The most frequent failure (`step: message`, whole) and how often it occurred; ties go to
    /// the message that sorts first.
    pub most_common_failure: Option<(String, usize)>,
    /// Over the ok runs.
    pub closure_gap_mm: Option<Spread>,
    /// Over the ok runs that have a trace error (workpieces with an exact model).
    pub trace_error_mm: Option<Spread>,
    /// Over the ok runs that have a placement error (an exact model and the clicks' true rays
    /// on the part).
    pub placement_error_mm: Option<Spread>,
    /// Over the ok runs that have a heading error, of its magnitude.
    pub heading_error_deg: Option<Spread>,
    pub orientation_error_deg: Option<Spread>,
    pub height_error_mm: Option<Spread>,
    /// Ok runs with a trace error of at most [`TRACE_TOLERANCE_MM`], of the ok runs with a
    /// trace error.
    pub within_tolerance: Share,
}

/// Every row, sorted by scene then strategy.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub groups: Vec<GroupSummary>,
}

/// A failed run's error as one line: `step: message`, or the message alone.
pub fn failure_text(run: &SweepLine) -> Option<String> {
    let error = run.error.as_ref()?;
    let message = error.message.replace(['\n', '\r'], " ");
    Some(match &error.step {
        Some(step) => format!("{step}: {message}"),
        None => message,
    })
}

/// A failure text with its numbers masked as `#`, so that the same failure with other figures
/// (pixels, counts, millimetres) counts as one kind.
pub fn failure_kind(text: &str) -> String {
    let mut kind = String::with_capacity(text.len());
    let mut in_number = false;
    for c in text.chars() {
        let numeric = c.is_ascii_digit() || (in_number && c == '.');
        if numeric {
            if !in_number {
                // A minus sign right before a number belongs to it.
                if kind.ends_with('-') {
                    kind.pop();
                }
                kind.push('#');
            }
        } else {
            kind.push(c);
        }
        in_number = numeric;
    }
    kind
}

/// The most frequent kind of failure among `runs` (its text with the numbers masked,
/// `failure_kind`) and its count (ties: the text that sorts first).
pub fn most_common_failure<'a>(
    runs: impl IntoIterator<Item = &'a SweepLine>,
) -> Option<(String, usize)> {
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for run in runs {
        if run.status == RunStatus::Failed
            && let Some(text) = failure_text(run)
        {
            *counts.entry(failure_kind(&text)).or_default() += 1;
        }
    }
    // max_by_key keeps the last maximum; iterate in reverse so ties go to the first text.
    counts.into_iter().rev().max_by_key(|(_, count)| *count)
}

impl Summary {
    /// Group `runs` by scene and strategy and compute each row.
    pub fn of(runs: &[SweepLine]) -> Self {
        let mut by_group: BTreeMap<(&str, &str), Vec<&SweepLine>> = BTreeMap::new();
        for run in runs {
            by_group
                .entry((run.scene.as_str(), run.strategy.as_str()))
                .or_default()
                .push(run);
        }
        let groups = by_group
            .into_iter()
            .map(|((scene, strategy), runs)| group_summary(scene, strategy, &runs))
            .collect();
        Self { groups }
    }

    /// The table as Markdown, with a line that defines its columns.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        out.push_str(&markdown_row(&HEADER.map(String::from)));
        out.push_str(&markdown_row(&HEADER.map(|_| "---".to_string())));
        for group in &self.groups {
            out.push_str(&markdown_row(&group.cells().map(|c| escape_markdown(&c))));
        }
        out
    }
}

/// The table's column headers.
pub const HEADER: [&str; 12] = [
    "scene",
    "strategy",
    "runs",
    "failed",
    "most common failure",
    "closure gap mm (median / p95 / max)",
    "trace error mm (median / p95 / max)",
    "placement error mm (median / p95 / max)",
    "heading error magnitude deg (median / p95 / max)",
    "orientation error deg (median / p95 / max)",
    "height error mm (median / p95 / max)",
    "trace error <= 0.5 mm (of ok runs with a trace error)",
];

/// What the table's figures mean, for the text above it.
pub const LEGEND: &str = "Median and p95 interpolate linearly between closest ranks (type 7: \
    for n sorted values x_0..x_(n-1), Q(p) is read at rank (n - 1) p). Closure gap, orientation \
    and height error are over the ok runs; trace error and its share within the paper's \
    +-0.5 mm over the ok runs that have a trace error (workpieces with an exact model); \
    placement error (the executed path against the intended one from the true lift of the \
    clicks, no heading refit) and the heading error's magnitude over the ok runs that have \
    them.";

impl GroupSummary {
    /// The row's cells, in `HEADER` order, unescaped.
    pub fn cells(&self) -> [String; 12] {
        let failure = match &self.most_common_failure {
            Some((text, count)) => format!("{} ({count} of {})", truncate(text), self.failures),
            None => "-".to_string(),
        };
        let share = match self.within_tolerance.percent() {
            Some(percent) => format!(
                "{}/{} ({percent:.1}%)",
                self.within_tolerance.count, self.within_tolerance.of
            ),
            None => "-".to_string(),
        };
        [
            self.scene.clone(),
            self.strategy.clone(),
            self.runs.to_string(),
            self.failures.to_string(),
            failure,
            spread_cell(self.closure_gap_mm),
            spread_cell(self.trace_error_mm),
            spread_cell(self.placement_error_mm),
            spread_cell(self.heading_error_deg),
            spread_cell(self.orientation_error_deg),
            spread_cell(self.height_error_mm),
            share,
        ]
    }
}

fn group_summary(scene: &str, strategy: &str, runs: &[&SweepLine]) -> GroupSummary {
    let ok: Vec<_> = runs.iter().filter_map(|run| run.metrics.as_ref()).collect();
    let figure = |get: fn(&crate::sweep::RunMetrics) -> f64| {
        Spread::of(&ok.iter().map(|m| get(m)).collect::<Vec<_>>())
    };
    let traces: Vec<f64> = ok.iter().filter_map(|m| m.trace_error_mm).collect();
    GroupSummary {
        scene: scene.to_string(),
        strategy: strategy.to_string(),
        runs: runs.len(),
        failures: runs
            .iter()
            .filter(|run| run.status == RunStatus::Failed)
            .count(),
        most_common_failure: most_common_failure(runs.iter().copied()),
        closure_gap_mm: figure(|m| m.closure_gap_mm),
        trace_error_mm: Spread::of(&traces),
        placement_error_mm: Spread::of(
            &ok.iter()
                .filter_map(|m| m.placement_error_mm)
                .collect::<Vec<_>>(),
        ),
        heading_error_deg: Spread::of(
            &ok.iter()
                .filter_map(|m| m.heading_error_deg.map(f64::abs))
                .collect::<Vec<_>>(),
        ),
        orientation_error_deg: figure(|m| m.max_orientation_error_deg),
        height_error_mm: figure(|m| m.max_height_error_mm),
        within_tolerance: Share {
            count: traces.iter().filter(|&&t| t <= TRACE_TOLERANCE_MM).count(),
            of: traces.len(),
        },
    }
}

fn spread_cell(spread: Option<Spread>) -> String {
    match spread {
        Some(s) => format!("{:.4} / {:.4} / {:.4}", s.median, s.p95, s.max),
        None => "-".to_string(),
    }
}

/// At most [`FAILURE_MESSAGE_CHARS`] characters, cut at a character boundary, "..." appended
/// when cut.
pub fn truncate(text: &str) -> String {
    match text.char_indices().nth(FAILURE_MESSAGE_CHARS) {
        Some((cut, _)) => format!("{}...", text[..cut].trim_end()),
        None => text.to_string(),
    }
}

/// A cell safe in a Markdown table row: pipes escaped, and angle brackets as entities (GitHub
/// would take `<seen>` for a tag and hide it).
fn escape_markdown(cell: &str) -> String {
    cell.replace('|', "\\|")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn markdown_row(cells: &[String]) -> String {
    format!("| {} |\n", cells.join(" | "))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::RunFailure;

    fn failed(message: &str) -> SweepLine {
        let mut run: SweepLine = serde_json::from_value(serde_json::json!({
            "sweep": {"seed": 1, "scenes": ["a.toml"], "vary": [], "strategies": ["paper"]},
            "index": 0, "scene": "a.toml", "draw": 0, "strategy": "paper", "seed": 7,
            "perturbation": {}, "perturbation_sizes": {}, "path_length_mm": 120.0,
            "status": "failed", "error": {"message": "x"}
        }))
        .unwrap();
        run.error = Some(RunFailure {
            step: Some("calibrate".into()),
            message: message.into(),
        });
        run
    }

    #[test]
    fn most_common_failure_counts_and_breaks_ties_by_text() {
        let runs = [
            failed("b"),
            failed("a"),
            failed("b"),
            failed("a"),
            failed("c"),
        ];
        assert_eq!(
            most_common_failure(&runs),
            Some(("calibrate: a".to_string(), 2))
        );
        let runs = [failed("b"), failed("a"), failed("b")];
        assert_eq!(
            most_common_failure(&runs),
            Some(("calibrate: b".to_string(), 2))
        );
    }

    #[test]
    fn failures_that_differ_only_in_their_numbers_are_one_kind() {
        assert_eq!(
            failure_kind("pixel (282.80, -254.8) lies 5 mm out"),
            "pixel (#, #) lies # mm out"
        );
        let runs = [
            failed("camera 0 saw 3 of 12"),
            failed("camera 1 saw 0 of 12"),
            failed("b"),
        ];
        assert_eq!(
            most_common_failure(&runs),
            Some(("calibrate: camera # saw # of #".to_string(), 2))
        );
    }

    #[test]
    fn long_messages_are_cut_at_a_character_boundary() {
        let long = "é".repeat(100);
        let cut = truncate(&long);
        assert_eq!(cut.chars().count(), FAILURE_MESSAGE_CHARS + 3);
        assert!(cut.ends_with("..."));
        assert_eq!(truncate("short"), "short");
    }

    #[test]
    fn a_pipe_in_a_message_does_not_split_the_markdown_row() {
        let summary = Summary::of(&[failed("a | b\nc")]);
        let table = summary.markdown();
        let row = table.lines().nth(2).unwrap();
        assert!(row.contains("calibrate: a \\| b c (1 of 1)"), "{row}");
        assert_eq!(summary.groups[0].within_tolerance.percent(), None);
    }
}
