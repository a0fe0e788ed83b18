//! CAD paths from DXF drawings: one closed outline of lines and arcs in the drawing's XY plane.
//!
//! - `entities`: LINE, ARC, CIRCLE, LWPOLYLINE and 2D POLYLINE (bulges are arcs), ELLIPSE and
//!   SPLINE as planar pieces in mm. Free-form curves become arcs and lines within
//!   [`DxfOptions::curve_tolerance_mm`] (`curves`): the planner's arcs are exact curves of
//!   constant geodesic curvature, so an outline of arcs keeps the drawing's shape without a
//!   curve type of varying curvature, and a 50 mm ellipse needs tens of arcs at 0.01 mm.
//!   Text (TEXT, MTEXT), blocks (INSERT: refused, not expanded; explode the block in CAD) and
//!   every other type on the layers read are refused, named by handle, layer and type.
//! - `outline`: the pieces chained end to end within [`DxfOptions::join_tolerance_mm`],
//!   and a closed outline turned into a [`CadPath`]: lines and arcs with the turns between
//!   them, theta_1 the first piece's heading from the drawing's +X axis (the job's reference
//!   direction stands for that axis). Its start is where its first entity in the file starts
//!   (a circle: its point at 0 degrees, run counter-clockwise).
//!
//! Units from `$INSUNITS` (inches, millimetres, centimetres, metres; a unitless drawing is
//! read as millimetres) unless [`DxfOptions::units`] says otherwise. Several outlines: one is
//! picked by number or layer ([`OutlineChoice`]); [`list_outlines`] lists them.

mod curves;
mod entities;
mod outline;
mod piece;

use std::fmt;
use std::path::Path;
use std::str::FromStr;

pub use piece::EntityRef;

use super::CadPath;
use outline::{Outline, chain, start_heading_deg, to_cad_path};

/// Default chaining tolerance: ends closer than this are one joint, mm.
pub const JOIN_TOLERANCE_MM: f64 = 0.01;

/// Default tolerance of ELLIPSE and SPLINE as arcs and lines, mm.
pub const CURVE_TOLERANCE_MM: f64 = 0.01;

/// A drawing's length unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DxfUnits {
    Millimetres,
    Centimetres,
    Metres,
    Inches,
}

impl DxfUnits {
    /// Millimetres per drawing unit.
    pub fn mm_per_unit(self) -> f64 {
        match self {
            DxfUnits::Millimetres => 1.0,
            DxfUnits::Centimetres => 10.0,
            DxfUnits::Metres => 1000.0,
            DxfUnits::Inches => 25.4,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            DxfUnits::Millimetres => "mm",
            DxfUnits::Centimetres => "cm",
            DxfUnits::Metres => "m",
            DxfUnits::Inches => "inch",
        }
    }
}

impl FromStr for DxfUnits {
    type Err = String;
    fn from_str(text: &str) -> Result<DxfUnits, String> {
        match text {
            "mm" => Ok(DxfUnits::Millimetres),
            "cm" => Ok(DxfUnits::Centimetres),
            "m" => Ok(DxfUnits::Metres),
            "inch" | "in" => Ok(DxfUnits::Inches),
            other => Err(format!(
                "unknown DXF unit `{other}`; accepted: mm, cm, m, inch"
            )),
        }
    }
}

/// Which outline of a drawing to use.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum OutlineChoice {
    /// The drawing's only outline (refused when there are several).
    #[default]
    Only,
    /// The outline of that number in [`list_outlines`], from 1.
    Number(usize),
    /// The only outline on that layer (only that layer's entities are read).
    Layer(String),
}

impl fmt::Display for OutlineChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutlineChoice::Only => f.write_str("the only outline"),
            OutlineChoice::Number(n) => write!(f, "outline {n}"),
            OutlineChoice::Layer(layer) => write!(f, "layer \"{layer}\""),
        }
    }
}

/// How a drawing is read.
#[derive(Debug, Clone, PartialEq)]
pub struct DxfOptions {
    /// The drawing's unit, overriding `$INSUNITS`.
    pub units: Option<DxfUnits>,
    pub outline: OutlineChoice,
    /// Ends closer than this are joined, mm (default [`JOIN_TOLERANCE_MM`]).
    pub join_tolerance_mm: f64,
    /// ELLIPSE and SPLINE as arcs and lines within this, mm (default [`CURVE_TOLERANCE_MM`]).
    pub curve_tolerance_mm: f64,
    /// Every segment's tool height, speed and process flag (a drawing has none): the shipped
    /// paths' 3 mm, 10 mm/s, on.
    pub height_mm: f64,
    pub speed_mm_s: f64,
    pub process: bool,
    /// The vertex the path starts at, from 1 (vertex k: where the outline's piece k starts, in
    /// `--list`'s order from its first entity); default the first.
    pub start_vertex: Option<usize>,
}

impl Default for DxfOptions {
    fn default() -> Self {
        DxfOptions {
            units: None,
            outline: OutlineChoice::Only,
            join_tolerance_mm: JOIN_TOLERANCE_MM,
            curve_tolerance_mm: CURVE_TOLERANCE_MM,
            height_mm: 3.0,
            speed_mm_s: 10.0,
            process: true,
            start_vertex: None,
        }
    }
}

/// What can be wrong with a DXF drawing as a CAD path. Each names the file, and the entity
/// (type, handle, layer) and the place where one is to blame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DxfError {
    /// The file cannot be read as DXF.
    #[error("{file}: not a readable DXF drawing: {message}")]
    Read { file: String, message: String },
    /// `$INSUNITS` names a unit geoloop does not read. Give the unit (`--units`).
    #[error(
        "{file}: the drawing's unit ($INSUNITS) is {found}; accepted: mm, cm, m, inch, or unitless (read as mm); or give --units"
    )]
    Units { file: String, found: String },
    /// An option is out of range.
    #[error("invalid DXF option {name} = {value}; accepted: {accepted}")]
    InvalidOption {
        name: String,
        value: String,
        accepted: String,
    },
    /// An entity type that cannot be part of an outline.
    #[error(
        "{file}: {entity} is not supported in an outline; accepted: {}",
        entities::SUPPORTED
    )]
    Unsupported { file: String, entity: EntityRef },
    /// A block reference: blocks are not expanded.
    #[error(
        "{file}: {entity} is a block reference; blocks are not expanded: explode it in CAD, or move it to another layer and pick the outline's layer"
    )]
    Block { file: String, entity: EntityRef },
    /// Text in the layers read.
    #[error(
        "{file}: {entity} is text, which is not part of an outline: move it to another layer and pick the outline's layer"
    )]
    Text { file: String, entity: EntityRef },
    /// An entity off the drawing's XY plane.
    #[error(
        "{file}: {entity}: {detail}; accepted: entities in the drawing's XY plane (z = 0, normal +-Z)"
    )]
    NotPlanar {
        file: String,
        entity: EntityRef,
        detail: String,
    },
    /// A line, arc or polyline span of (nearly) no length.
    #[error("{file}: {entity}, piece {piece} at ({:.4}, {:.4}) mm has length {length_mm:.3e} mm; accepted: at least {tolerance_mm} mm", at_mm[0], at_mm[1])]
    ZeroLength {
        file: String,
        entity: EntityRef,
        piece: usize,
        at_mm: [f64; 2],
        length_mm: f64,
        tolerance_mm: f64,
    },
    /// An ELLIPSE or SPLINE that cannot be evaluated.
    #[error("{file}: {entity}: {detail}")]
    BadCurve {
        file: String,
        entity: EntityRef,
        detail: String,
    },
    /// More than one entity continues the outline from one point.
    #[error("{file}: the outline branches at ({:.4}, {:.4}) mm: {} meet there; accepted: each end shared by exactly two entities", at_mm[0], at_mm[1], list(entities))]
    Branch {
        file: String,
        at_mm: [f64; 2],
        entities: Vec<EntityRef>,
    },
    /// The chosen outline does not close.
    #[error("{file}: the outline is open: it ends at ({:.4}, {:.4}) mm, after {entity}, {gap_mm:.4} mm from where it starts; accepted: ends within {tolerance_mm} mm", end_mm[0], end_mm[1])]
    Open {
        file: String,
        gap_mm: f64,
        end_mm: [f64; 2],
        entity: EntityRef,
        tolerance_mm: f64,
    },
    /// The outline crosses itself.
    #[error("{file}: the outline crosses itself at ({:.4}, {:.4}) mm, where {} meets {}; accepted: a simple closed outline", at_mm[0], at_mm[1], entities.0, entities.1)]
    SelfIntersection {
        file: String,
        at_mm: [f64; 2],
        entities: Box<(EntityRef, EntityRef)>,
    },
    /// No outline in the entities read.
    #[error(
        "{file}: no outline in {where_}; accepted: at least one LINE, ARC, CIRCLE, polyline, ELLIPSE or SPLINE"
    )]
    NoOutline { file: String, where_: String },
    /// Several outlines and none chosen.
    #[error(
        "{file}: {count} outlines in {where_}; pick one with --outline N or --layer NAME (`geoloop plan {file} --list` lists them)"
    )]
    SeveralOutlines {
        file: String,
        count: usize,
        where_: String,
    },
    /// An outline number beyond the drawing's.
    #[error("{file}: outline {number} asked for; accepted: 1 ..= {count}")]
    NoSuchOutline {
        file: String,
        number: usize,
        count: usize,
    },
    /// The outline makes an invalid CAD path (a rule of [`CadPath::validate`]).
    #[error("{file}: {detail}")]
    Path { file: String, detail: String },
}

fn list(entities: &[EntityRef]) -> String {
    entities
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// One outline of a drawing, as [`list_outlines`] gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct OutlineSummary {
    /// From 1, in the order of the outlines' first entities in the file.
    pub number: usize,
    pub layer: String,
    /// Its lines and arcs (a polyline gives one per span).
    pub entities: usize,
    pub closed: bool,
    /// Distance between its end and its start, mm (0 for a closed one).
    pub gap_mm: f64,
    pub length_mm: f64,
    /// Width and height, mm.
    pub extent_mm: [f64; 2],
    /// Where it starts, mm, and its heading there from +X, degrees.
    pub start_mm: [f64; 2],
    pub start_heading_deg: f64,
    /// The entity it starts with.
    pub first_entity: EntityRef,
}

/// Every outline of the drawing (closed or open), with the options' units and layer.
pub fn list_outlines(path: &Path, options: &DxfOptions) -> Result<Vec<OutlineSummary>, DxfError> {
    let (_, outlines) = read_outlines(path, options)?;
    Ok(outlines
        .iter()
        .enumerate()
        .map(|(index, outline)| {
            let start = outline.pieces[0].shape.start_mm();
            OutlineSummary {
                number: index + 1,
                layer: outline.layer().into(),
                entities: outline.pieces.len(),
                closed: outline.closed,
                gap_mm: if outline.closed { 0.0 } else { outline.gap_mm },
                length_mm: outline.length_mm(),
                extent_mm: outline.extent_mm(),
                start_mm: [start.x, start.y],
                start_heading_deg: start_heading_deg(outline),
                first_entity: outline.pieces[0].entity.clone(),
            }
        })
        .collect())
}

/// The chosen closed outline of the drawing as a CAD path (module doc).
pub fn load_dxf(path: &Path, options: &DxfOptions) -> Result<CadPath, DxfError> {
    let (file, outlines) = read_outlines(path, options)?;
    let where_ = match &options.outline {
        OutlineChoice::Layer(layer) => format!("layer \"{layer}\""),
        _ => "the drawing".into(),
    };
    let outline = match (&options.outline, outlines.len()) {
        (_, 0) => return Err(DxfError::NoOutline { file, where_ }),
        (OutlineChoice::Number(number), count) => {
            outlines
                .get(number.wrapping_sub(1))
                .ok_or(DxfError::NoSuchOutline {
                    file: file.clone(),
                    number: *number,
                    count,
                })?
        }
        (_, 1) => &outlines[0],
        (_, count) => {
            return Err(DxfError::SeveralOutlines {
                file,
                count,
                where_,
            });
        }
    };
    to_cad_path(&file, outline, options).map(|(path, _)| path)
}

fn read_outlines(path: &Path, options: &DxfOptions) -> Result<(String, Vec<Outline>), DxfError> {
    let file = path.display().to_string();
    for (name, value) in [
        ("join_tolerance_mm", options.join_tolerance_mm),
        ("curve_tolerance_mm", options.curve_tolerance_mm),
    ] {
        if !(value.is_finite() && value > 0.0 && value <= 1.0) {
            return Err(DxfError::InvalidOption {
                name: name.into(),
                value: value.to_string(),
                accepted: "0 < tolerance <= 1 mm".into(),
            });
        }
    }
    let drawing = dxf::Drawing::load_file(path).map_err(|error| DxfError::Read {
        file: file.clone(),
        message: error.to_string(),
    })?;
    let units = match options.units {
        Some(units) => units,
        None => match drawing.header.default_drawing_units {
            dxf::enums::Units::Unitless | dxf::enums::Units::Millimeters => DxfUnits::Millimetres,
            dxf::enums::Units::Centimeters => DxfUnits::Centimetres,
            dxf::enums::Units::Meters => DxfUnits::Metres,
            dxf::enums::Units::Inches => DxfUnits::Inches,
            other => {
                return Err(DxfError::Units {
                    file,
                    found: format!("{other:?}"),
                });
            }
        },
    };
    let reader = entities::EntityReader {
        file: &file,
        scale_mm: units.mm_per_unit(),
        options,
    };
    let mut pieces = Vec::new();
    for entity in drawing.entities() {
        if let OutlineChoice::Layer(layer) = &options.outline
            && entity.common.layer != *layer
        {
            continue;
        }
        if entity.common.is_in_paper_space {
            continue;
        }
        pieces.extend(reader.pieces(entity)?);
    }
    let outlines = chain(&file, pieces, options)?;
    Ok((file, outlines))
}
