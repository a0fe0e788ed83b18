//! `geoloop table [SCENE...] [--strategies naive,paper,balanced] [--out FILE]`: the README's
//! results table. Each scene and strategy runs as its own `geoloop run --json` child process
//! (a fresh twin and renderer each time, and one failing run becomes a row that says why),
//! and the figures are printed as one Markdown table.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::Context;
use serde_json::Value;

use crate::plan::Strategy;

/// The scenes the repository ships, relative to the repository root: the ArcMate 100iB's eight,
/// the what-if on the LR Mate 200iD/7L, then the outlines drawn in CAD (DXF) on the sphere and
/// the bent plate.
pub const SHIPPED_SCENES: [&str; 15] = [
    "scenes/sphere_square30.toml",
    "scenes/sphere_square60.toml",
    "scenes/plate_cylinder.toml",
    "scenes/plate_dome.toml",
    "scenes/plate_saddle.toml",
    "scenes/wavy_plate.toml",
    "scenes/ridged_panel.toml",
    "scenes/pipe_elbow.toml",
    "scenes/lrmate_dome.toml",
    "scenes/sphere_circle50.toml",
    "scenes/sphere_slot50x20.toml",
    "scenes/sphere_rounded_rect44x30.toml",
    "scenes/plate_circle50.toml",
    "scenes/plate_slot50x20.toml",
    "scenes/plate_rounded_rect44x30.toml",
];

/// Arguments of `geoloop table`.
#[derive(Debug, clap::Args)]
pub struct TableArgs {
    /// Scene files (TOML); default: the fifteen shipped scenes (run from the repository root).
    pub scenes: Vec<PathBuf>,
    /// Strategies, comma-separated (default naive,paper,balanced).
    #[arg(long, value_delimiter = ',')]
    pub strategies: Vec<Strategy>,
    /// Also write the table to this Markdown file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Camera and light effects, comma-separated (all, none, distortion, photometry: see
    /// `geoloop run --effects`); each scene runs once per name, its rows named
    /// "scene (effects)". Default: the scenes as they are, rows named by the scene alone.
    #[arg(long, value_delimiter = ',')]
    pub effects: Vec<String>,
}

/// One cell of the table: a run's figures or why it failed.
#[derive(Debug)]
pub enum RowOutcome {
    Measured(Value),
    Failed(String),
}

/// The table's header, one line per row after it.
const HEADER: &str = "| scene | strategy | closure gap mm | trace error mm | placement error mm | heading error deg | start error mm | max orientation error deg | max height error mm | spots | view rms px | cycle s | run s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|";

pub fn run(args: &TableArgs) -> anyhow::Result<()> {
    let scenes: Vec<PathBuf> = if args.scenes.is_empty() {
        SHIPPED_SCENES.iter().map(PathBuf::from).collect()
    } else {
        args.scenes.clone()
    };
    let strategies: Vec<Strategy> = if args.strategies.is_empty() {
        Strategy::ALL.to_vec()
    } else {
        args.strategies.clone()
    };
    for name in &args.effects {
        if crate::scene::realism::Effects::parse(name).is_none() {
            anyhow::bail!(
                "--effects {name:?}: unknown; accepted: {}",
                crate::scene::realism::Effects::NAMES
            );
        }
    }
    let effects: Vec<Option<&str>> = if args.effects.is_empty() {
        vec![None]
    } else {
        args.effects.iter().map(|e| Some(e.as_str())).collect()
    };
    let exe = std::env::current_exe().context("cannot find the geoloop executable to run")?;
    let mut lines = vec![HEADER.to_string()];
    for scene in &scenes {
        for &effect in &effects {
            for &strategy in &strategies {
                eprintln!("geoloop table: {} ({strategy})", scene.display());
                let started = Instant::now();
                let outcome = run_one(&exe, scene, strategy, effect)?;
                let line = table_line(
                    &row_name(scene, effect),
                    strategy,
                    &outcome,
                    started.elapsed().as_secs_f64(),
                );
                println!("{line}");
                lines.push(line);
            }
        }
    }
    let table = lines.join("\n") + "\n";
    println!();
    println!("{table}");
    if let Some(file) = &args.out {
        std::fs::write(file, &table)
            .with_context(|| format!("cannot write the table to {}", file.display()))?;
    }
    Ok(())
}

/// A row's name: the scene file's stem, with the effects in parentheses when given.
pub fn row_name(scene: &Path, effects: Option<&str>) -> String {
    let stem = scene
        .file_stem()
        .map(|stem| stem.to_string_lossy().into_owned())
        .unwrap_or_else(|| scene.display().to_string());
    match effects {
        Some(effects) => format!("{stem} ({effects})"),
        None => stem,
    }
}

/// Run `geoloop run SCENE --strategy S --json [--effects E]` as a child; a run that fails is a
/// row, not an error (only failing to start the child is).
pub fn run_one(
    exe: &Path,
    scene: &Path,
    strategy: Strategy,
    effects: Option<&str>,
) -> anyhow::Result<RowOutcome> {
    let mut command = Command::new(exe);
    command
        .arg("run")
        .arg(scene)
        .arg("--strategy")
        .arg(strategy.name())
        .arg("--json");
    if let Some(effects) = effects {
        command.arg("--effects").arg(effects);
    }
    let output = command
        .output()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        let reason = stderr
            .lines()
            .rev()
            .find_map(|line| line.strip_prefix("error: "))
            .unwrap_or("the run failed without an error line")
            .to_string();
        return Ok(RowOutcome::Failed(reason));
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    match serde_json::from_str::<Value>(stdout.trim()) {
        Ok(object) => Ok(RowOutcome::Measured(object)),
        Err(error) => Ok(RowOutcome::Failed(format!(
            "the run printed no JSON object ({error})"
        ))),
    }
}

/// One Markdown row.
pub fn table_line(name: &str, strategy: Strategy, outcome: &RowOutcome, run_s: f64) -> String {
    match outcome {
        RowOutcome::Failed(reason) => {
            let reason = reason.replace('|', "/");
            format!("| {name} | {strategy} | failed: {reason} | | | | | | | | | | {run_s:.1} |")
        }
        RowOutcome::Measured(object) => {
            let number = |key: &str, decimals: usize| match object[key].as_f64() {
                Some(value) => format!("{value:.decimals$}"),
                None => "n/a".to_string(),
            };
            let view_rms: Vec<String> = object["view_rms_px"]
                .as_array()
                .map(|values| {
                    values
                        .iter()
                        .filter_map(Value::as_f64)
                        .map(|v| format!("{v:.3}"))
                        .collect()
                })
                .unwrap_or_default();
            let cycle_s = object["cycle_s"]["total"]
                .as_f64()
                .map_or("n/a".to_string(), |s| format!("{s:.1}"));
            format!(
                "| {name} | {strategy} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {cycle_s} | {run_s:.1} |",
                number("closure_gap_mm", 4),
                number("trace_error_mm", 3),
                number("placement_error_mm", 3),
                number("heading_error_deg", 3),
                number("start_error_mm", 3),
                number("max_orientation_error_deg", 3),
                number("max_height_error_mm", 3),
                object["spots_used"]
                    .as_u64()
                    .map_or("n/a".to_string(), |n| n.to_string()),
                view_rms.join(", "),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn a_measured_row_prints_the_figures_with_their_decimals() {
        let object = json!({
            "closure_gap_mm": 0.000012, "trace_error_mm": 0.3261, "start_error_mm": 0.2834,
            "placement_error_mm": 0.4127, "heading_error_deg": -0.1216,
            "max_orientation_error_deg": 0.1634, "max_height_error_mm": 0.2601,
            "spots_used": 49, "view_rms_px": [0.12, 0.345], "cycle_s": {"total": 19.24},
        });
        let line = table_line(
            &row_name(Path::new("scenes/sphere_square30.toml"), None),
            Strategy::Paper,
            &RowOutcome::Measured(object),
            2.04,
        );
        assert_eq!(
            line,
            "| sphere_square30 | paper | 0.0000 | 0.326 | 0.413 | -0.122 | 0.283 | 0.163 | 0.260 | 49 | 0.120, 0.345 | 19.2 | 2.0 |"
        );
    }

    #[test]
    fn a_missing_figure_reads_n_a_and_a_failure_keeps_the_table_shape() {
        let object = json!({ "closure_gap_mm": 1.5, "trace_error_mm": null });
        let line = table_line(
            &row_name(Path::new("x.toml"), Some("none")),
            Strategy::Naive,
            &RowOutcome::Measured(object),
            1.0,
        );
        assert!(
            line.starts_with("| x (none) | naive | 1.5000 | n/a |"),
            "{line}"
        );
        let failed = table_line(
            &row_name(Path::new("x.toml"), None),
            Strategy::Naive,
            &RowOutcome::Failed("a | b".into()),
            1.0,
        );
        assert_eq!(
            failed.matches('|').count(),
            HEADER.lines().next().unwrap().matches('|').count()
        );
        assert!(failed.contains("failed: a / b"), "{failed}");
    }
}
