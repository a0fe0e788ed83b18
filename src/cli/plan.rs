//! `geoloop plan FILE [--strategy naive|paper|balanced] [--json]`: map a CAD path onto an
//! analytic surface and report vertices, side lengths, turns and the closure gap.
//!
//! FILE is a plan file (below), or a CAD path file itself (TOML or DXF), then mapped onto the
//! surface `--sphere R`, `--cylinder R` or (default) a plane, from the origin with the
//! reference direction +x (a drawing's +X). `--list` lists a drawing's outlines; `--outline N`,
//! `--layer NAME`, `--units U`, `--join-tolerance-mm` and `--curve-tolerance-mm` say how a
//! drawing is read, also one a plan file names.
//!
//! FILE (TOML) holds, top-level keys first (TOML puts a bare key after a table into that table):
//!
//! ```toml
//! path = "../paths/square30.toml"   # relative to FILE; or inline [[segment]] tables
//! [surface]                         # exactly one of:
//! sphere_radius_mm = 120.0          #   cap, apex at the origin, normal +z
//! # cylinder_radius_mm = 120.0      #   axis along y, top line through the origin
//! # quadratic = [a0, a1, a2, a3, a4, a5]   # eq 6, z up
//! [start]
//! x_mm = 0.0
//! y_mm = 0.0
//! heading_deg = 0.0                 # reference direction in the x-y plane, 0 = +x
//! ```
//!
//! The surface's local frame is the base frame here. The reference direction is lifted onto the
//! tangent plane keeping its x-y direction: (cos h, sin h, p cos h + q sin h).

use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow, bail};
use nalgebra::Vector3;
use serde::Serialize;

use crate::cad::dxf::{
    CURVE_TOLERANCE_MM, DxfOptions, DxfUnits, JOIN_TOLERANCE_MM, OutlineChoice, list_outlines,
};
use crate::cad::{CadPath, is_dxf};
use crate::plan::{MappedPath, PlanSettings, Strategy, map_path};
use crate::surface::{AnalyticQuadratic, Cylinder, SphereCap, SurfaceModel};

/// Arguments of `geoloop plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Plan file (TOML): `[surface]`, `[start]`, and `path = "..."` or inline `[[segment]]` tables.
    pub file: PathBuf,
    /// Mapping strategy: naive, paper or balanced.
    #[arg(long, default_value = "paper")]
    pub strategy: Strategy,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// List the outlines of the DXF drawing (FILE, or the one a plan file names) and stop.
    #[arg(long)]
    pub list: bool,
    #[command(flatten)]
    pub dxf: DxfArgs,
    /// With a path file: map onto a sphere cap of this radius, mm (default a plane).
    #[arg(long, conflicts_with = "cylinder")]
    pub sphere: Option<f64>,
    /// With a path file: map onto a cylinder of this radius (axis along y), mm.
    #[arg(long)]
    pub cylinder: Option<f64>,
}

/// How `geoloop plan` reads a DXF drawing (a job says the same in its `[drawing]` table).
#[derive(Debug, Clone, clap::Args)]
pub struct DxfArgs {
    /// The drawing's outline to use, by its number in `--list` (default: its only one).
    #[arg(long, conflicts_with = "layer")]
    pub outline: Option<usize>,
    /// The drawing's layer whose outline to use (only that layer is read).
    #[arg(long)]
    pub layer: Option<String>,
    /// The drawing's unit, overriding its $INSUNITS: mm, cm, m or inch.
    #[arg(long)]
    pub units: Option<DxfUnits>,
    /// Entity ends closer than this are joined, mm.
    #[arg(long, default_value_t = JOIN_TOLERANCE_MM)]
    pub join_tolerance_mm: f64,
    /// Ellipses and splines become arcs and lines within this, mm.
    #[arg(long, default_value_t = CURVE_TOLERANCE_MM)]
    pub curve_tolerance_mm: f64,
    /// Start the path at this vertex of the outline, from 1 (vertex K: where its piece K starts).
    #[arg(long, value_name = "K")]
    pub start_vertex: Option<usize>,
}

impl DxfArgs {
    /// The reading options these arguments give.
    pub fn options(&self) -> DxfOptions {
        DxfOptions {
            units: self.units,
            outline: match (&self.outline, &self.layer) {
                (Some(number), _) => OutlineChoice::Number(*number),
                (None, Some(layer)) => OutlineChoice::Layer(layer.clone()),
                (None, None) => OutlineChoice::Only,
            },
            join_tolerance_mm: self.join_tolerance_mm,
            curve_tolerance_mm: self.curve_tolerance_mm,
            start_vertex: self.start_vertex,
            ..DxfOptions::default()
        }
    }
}

/// The analytic surface a plan file names.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanSurface {
    Quadratic(AnalyticQuadratic),
    Sphere(SphereCap),
    Cylinder(Cylinder),
}

impl PlanSurface {
    fn model(&self) -> &dyn SurfaceModel {
        match self {
            PlanSurface::Quadratic(model) => model,
            PlanSurface::Sphere(model) => model,
            PlanSurface::Cylinder(model) => model,
        }
    }

    fn describe(&self) -> String {
        match self {
            PlanSurface::Quadratic(model) => format!("quadratic {:?}", model.coefficients()),
            PlanSurface::Sphere(model) => format!("sphere cap, R = {} mm", model.radius_mm()),
            PlanSurface::Cylinder(model) => format!("cylinder, R = {} mm", model.radius_mm()),
        }
    }
}

/// A validated plan file.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanFile {
    pub surface: PlanSurface,
    pub start_xy_mm: [f64; 2],
    pub heading_deg: f64,
    pub cad: CadPath,
}

const TOP_KEYS: [&str; 5] = ["surface", "start", "path", "segment", "defaults"];
const SURFACE_KEYS: [&str; 3] = ["quadratic", "sphere_radius_mm", "cylinder_radius_mm"];
const START_KEYS: [&str; 3] = ["x_mm", "y_mm", "heading_deg"];

fn number(value: &toml::Value, what: &str) -> anyhow::Result<f64> {
    match value {
        toml::Value::Float(number) => Ok(*number),
        toml::Value::Integer(number) => Ok(*number as f64),
        other => bail!("{what} = {other}: accepted: a number"),
    }
}

fn table<'a>(top: &'a toml::Table, key: &str, file: &str) -> anyhow::Result<&'a toml::Table> {
    match top.get(key) {
        Some(toml::Value::Table(table)) => Ok(table),
        Some(other) => bail!("{file}: `{key}` = {other} must be a table ([{key}])"),
        None => bail!("{file}: missing [{key}] table"),
    }
}

fn check_keys(
    table: &toml::Table,
    accepted: &[&str],
    where_: &str,
    file: &str,
) -> anyhow::Result<()> {
    if let Some(key) = table.keys().find(|key| !accepted.contains(&key.as_str())) {
        bail!(
            "{file}: unknown key `{key}` in {where_}; accepted: {}",
            accepted.join(", ")
        );
    }
    Ok(())
}

impl PlanFile {
    /// Read and validate a plan file.
    pub fn load(path: &Path) -> anyhow::Result<PlanFile> {
        PlanFile::load_with(path, &DxfOptions::default())
    }

    /// A CAD path file itself (TOML or DXF) on `surface`, from the origin heading +x.
    pub fn of_path(
        path: &Path,
        surface: PlanSurface,
        dxf: &DxfOptions,
    ) -> anyhow::Result<PlanFile> {
        Ok(PlanFile {
            surface,
            start_xy_mm: [0.0, 0.0],
            heading_deg: 0.0,
            cad: CadPath::load_with(path, dxf)?,
        })
    }

    /// [`Self::load`], a DXF drawing it names read with `dxf`.
    pub fn load_with(path: &Path, dxf: &DxfOptions) -> anyhow::Result<PlanFile> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{file}: cannot read the plan file"))?;
        let top: toml::Table = text.parse().map_err(|error: toml::de::Error| {
            anyhow!("{file}: not a valid TOML plan file: {error}")
        })?;
        check_keys(&top, &TOP_KEYS, "the top level", &file)?;

        let surface_table = table(&top, "surface", &file)?;
        check_keys(surface_table, &SURFACE_KEYS, "[surface]", &file)?;
        if surface_table.len() != 1 {
            bail!(
                "{file}: [surface] must hold exactly one of {}; found {}",
                SURFACE_KEYS.join(", "),
                surface_table.len()
            );
        }
        let surface = if let Some(value) = surface_table.get("quadratic") {
            let coefficients: Vec<f64> = match value {
                toml::Value::Array(items) => items
                    .iter()
                    .enumerate()
                    .map(|(index, item)| {
                        number(item, &format!("{file}: [surface] quadratic[{index}]"))
                    })
                    .collect::<anyhow::Result<_>>()?,
                other => bail!(
                    "{file}: [surface] quadratic = {other}: accepted: [a0, a1, a2, a3, a4, a5]"
                ),
            };
            let coefficients: [f64; 6] = coefficients.try_into().map_err(|given: Vec<f64>| {
                anyhow!(
                    "{file}: [surface] quadratic has {} coefficients; accepted: 6 ([a0, a1, a2, a3, a4, a5], eq 6)",
                    given.len()
                )
            })?;
            PlanSurface::Quadratic(
                AnalyticQuadratic::new(coefficients)
                    .with_context(|| format!("{file}: [surface]"))?,
            )
        } else if let Some(value) = surface_table.get("sphere_radius_mm") {
            let radius = number(value, &format!("{file}: [surface] sphere_radius_mm"))?;
            PlanSurface::Sphere(
                SphereCap::new(radius).with_context(|| format!("{file}: [surface]"))?,
            )
        } else {
            let value = &surface_table["cylinder_radius_mm"];
            let radius = number(value, &format!("{file}: [surface] cylinder_radius_mm"))?;
            PlanSurface::Cylinder(
                Cylinder::new(radius).with_context(|| format!("{file}: [surface]"))?,
            )
        };

        let start = table(&top, "start", &file)?;
        check_keys(start, &START_KEYS, "[start]", &file)?;
        let mut start_values = [0.0; 3];
        for (slot, key) in start_values.iter_mut().zip(START_KEYS) {
            let value = start.get(key).ok_or_else(|| {
                anyhow!(
                    "{file}: [start] has no `{key}`; accepted keys: {}",
                    START_KEYS.join(", ")
                )
            })?;
            *slot = number(value, &format!("{file}: [start] {key}"))?;
            if !slot.is_finite() {
                bail!("{file}: [start] {key} = {slot}: accepted: a finite number");
            }
        }

        let cad = match (top.get("path"), top.contains_key("segment")) {
            (Some(_), true) => bail!("{file}: give either `path` or [[segment]] tables, not both"),
            (None, false) => bail!(
                "{file}: no path: give `path = \"...\"` (before the first table) or [[segment]] tables"
            ),
            (Some(toml::Value::String(relative)), false) => {
                let path_file = path.parent().unwrap_or(Path::new(".")).join(relative);
                CadPath::load_with(&path_file, dxf)?
            }
            (Some(other), false) => bail!("{file}: path = {other}: accepted: a file name string"),
            (None, true) => CadPath::from_toml_table(&top, &file)?,
        };
        Ok(PlanFile {
            surface,
            start_xy_mm: [start_values[0], start_values[1]],
            heading_deg: start_values[2],
            cad,
        })
    }

    /// Map the path with `strategy` and default settings.
    pub fn map(&self, strategy: Strategy) -> anyhow::Result<MappedPath> {
        let surface = self.surface.model();
        let [x, y] = self.start_xy_mm;
        let jet = surface
            .jet(x, y)
            .with_context(|| "the start point lies outside the surface model")?;
        let heading = self.heading_deg.to_radians();
        let reference = Vector3::new(
            heading.cos(),
            heading.sin(),
            jet.p * heading.cos() + jet.q * heading.sin(),
        );
        Ok(map_path(
            surface,
            self.start_xy_mm,
            &reference,
            &self.cad,
            strategy,
            &PlanSettings::default(),
        )?)
    }
}

/// The JSON report.
#[derive(Debug, Serialize)]
struct PlanReport {
    strategy: String,
    vertices_mm: Vec<[f64; 3]>,
    side_lengths_mm: Vec<f64>,
    turns_deg: Vec<f64>,
    closure_gap_mm: f64,
    max_side_error_mm: f64,
    max_turn_error_deg: f64,
}

fn report(mapped: &MappedPath) -> PlanReport {
    PlanReport {
        strategy: mapped.strategy.name().into(),
        vertices_mm: mapped
            .vertices
            .iter()
            .map(|vertex| [vertex.in_base.x, vertex.in_base.y, vertex.in_base.z])
            .collect(),
        side_lengths_mm: mapped.side_lengths_mm.clone(),
        turns_deg: mapped
            .turns_rad
            .iter()
            .map(|turn| turn.to_degrees())
            .collect(),
        closure_gap_mm: mapped.closure_gap_mm,
        max_side_error_mm: mapped.max_side_error_mm(),
        max_turn_error_deg: mapped.max_turn_error_deg(),
    }
}

fn table_text(plan: &PlanFile, mapped: &MappedPath, file: &Path) -> String {
    let mut out = String::new();
    out += &format!(
        "plan {}: {} segments on {}, strategy {}\n\n",
        file.display(),
        mapped.cad.len(),
        plan.surface.describe(),
        mapped.strategy
    );
    out += "side   cad_mm      mapped_mm   error_mm\n";
    for (index, (length, segment)) in mapped
        .side_lengths_mm
        .iter()
        .zip(&mapped.cad.segments)
        .enumerate()
    {
        out += &format!(
            "{:>4}   {:>9.4}   {:>9.4}   {:>+9.4}\n",
            index + 1,
            segment.length_mm,
            length,
            length - segment.length_mm
        );
    }
    out += "\ncorner  cad_deg     mapped_deg  error_deg\n";
    let errors = mapped.turn_errors_rad();
    let n = mapped.turns_rad.len();
    for (index, (turn, cad)) in mapped
        .turns_rad
        .iter()
        .zip(&mapped.cad_turns_rad)
        .enumerate()
    {
        let label = if index + 1 == n {
            "0*".to_string()
        } else {
            (index + 1).to_string()
        };
        out += &format!(
            "{label:>6}  {:>9.4}   {:>9.4}   {:>+9.4}\n",
            cad.to_degrees(),
            turn.to_degrees(),
            errors[index].to_degrees()
        );
    }
    out +=
        "  (* the closing corner, at the start vertex)\n\nvertex  x_mm        y_mm        z_mm\n";
    for (index, vertex) in mapped.vertices.iter().enumerate() {
        let p = vertex.in_base;
        out += &format!("{index:>6}  {:>10.4}  {:>10.4}  {:>10.4}\n", p.x, p.y, p.z);
    }
    out += &format!(
        "\nclosure gap {:.3e} mm, max side error {:.4} mm, max turn error {:.4} deg\n",
        mapped.closure_gap_mm,
        mapped.max_side_error_mm(),
        mapped.max_turn_error_deg()
    );
    out
}

/// Whether `file` is a CAD path file itself rather than a plan file: a drawing, or TOML with
/// `[[segment]]` tables and no `[surface]`.
fn is_path_file(file: &Path) -> bool {
    is_dxf(file)
        || std::fs::read_to_string(file)
            .ok()
            .and_then(|text| text.parse::<toml::Table>().ok())
            .is_some_and(|top| top.contains_key("segment") && !top.contains_key("surface"))
}

/// The outlines of a drawing, one line each.
fn outline_list(file: &Path, dxf: &DxfOptions) -> anyhow::Result<String> {
    let mut out = format!(
        "{}: outlines (pick one with --outline N or --layer NAME)\n",
        file.display()
    );
    for o in list_outlines(file, dxf)? {
        out += &format!(
            "{:>3}  layer \"{}\"  {} pieces  {}  length {:.3} mm  extent {:.3} x {:.3} mm  starts at ({:.3}, {:.3}) mm heading {:.2} deg with {}\n",
            o.number,
            o.layer,
            o.entities,
            if o.closed {
                "closed".to_string()
            } else {
                format!("open (gap {:.4} mm)", o.gap_mm)
            },
            o.length_mm,
            o.extent_mm[0],
            o.extent_mm[1],
            o.start_mm[0],
            o.start_mm[1],
            o.start_heading_deg,
            o.first_entity
        );
    }
    Ok(out)
}

/// Run `geoloop plan`.
pub fn run(args: &PlanArgs) -> anyhow::Result<()> {
    let dxf = args.dxf.options();
    let path_file = is_path_file(&args.file);
    if args.list {
        let drawing = if path_file {
            args.file.clone()
        } else {
            let top: toml::Table = std::fs::read_to_string(&args.file)?.parse()?;
            match top.get("path") {
                Some(toml::Value::String(relative)) => {
                    args.file.parent().unwrap_or(Path::new(".")).join(relative)
                }
                _ => bail!(
                    "{}: --list lists a DXF drawing's outlines; this plan file names none",
                    args.file.display()
                ),
            }
        };
        if !is_dxf(&drawing) {
            bail!(
                "{}: --list lists a DXF drawing's outlines; accepted: a .dxf file",
                drawing.display()
            );
        }
        print!("{}", outline_list(&drawing, &dxf)?);
        return Ok(());
    }
    let plan = if path_file {
        let surface = match (args.sphere, args.cylinder) {
            (Some(radius), _) => PlanSurface::Sphere(SphereCap::new(radius)?),
            (None, Some(radius)) => PlanSurface::Cylinder(Cylinder::new(radius)?),
            (None, None) => PlanSurface::Quadratic(AnalyticQuadratic::new([0.0; 6])?),
        };
        PlanFile::of_path(&args.file, surface, &dxf)?
    } else {
        if args.sphere.is_some() || args.cylinder.is_some() {
            bail!(
                "{}: a plan file names its surface; --sphere and --cylinder go with a path file",
                args.file.display()
            );
        }
        PlanFile::load_with(&args.file, &dxf)?
    };
    let mapped = plan
        .map(args.strategy)
        .with_context(|| format!("{}: strategy {}", args.file.display(), args.strategy))?;
    if args.json {
        println!("{}", serde_json::to_string(&report(&mapped))?);
    } else {
        print!("{}", table_text(&plan, &mapped, &args.file));
    }
    Ok(())
}
