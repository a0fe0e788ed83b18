//! The CAD path file format (TOML) and its validation errors.
//!
//! A path file holds `[[segment]]` tables with `length_mm`, `turn_deg`, `height_mm`,
//! `speed_mm_s` and `process`; an optional `[defaults]` table gives `height_mm`, `speed_mm_s`
//! and `process` to the segments that omit them. An arc segment has
//! `arc = { radius_mm = R, sweep_deg = A, side = "left" | "right" }` in place of `length_mm`
//! (its length is R times the sweep). Segments are numbered from 1 in messages, as in the
//! paper (Fig. 2).

use std::path::Path;

use super::dxf::{DxfOptions, load_dxf};
use super::{Arc, ArcSide, CadPath, Segment};

impl From<super::dxf::DxfError> for CadError {
    fn from(error: super::dxf::DxfError) -> CadError {
        CadError::Dxf(Box::new(error))
    }
}

/// Whether a path file is a DXF drawing: its name ends in `.dxf`, in any case.
pub fn is_dxf(path: &Path) -> bool {
    path.extension()
        .is_some_and(|extension| extension.eq_ignore_ascii_case("dxf"))
}

/// Tolerance of the closedness check in the plane, mm.
pub const CLOSED_TOLERANCE_MM: f64 = 1e-6;

const SEGMENT_FIELDS: &str = "length_mm, turn_deg, height_mm, speed_mm_s, process, arc";
const ARC_FIELDS: &str = "radius_mm, sweep_deg, side";
const DEFAULT_FIELDS: &str = "height_mm, speed_mm_s, process";

/// What can be wrong with a CAD path. `file` names the file (or "in-memory path"); `index`
/// counts segments from 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CadError {
    /// The file could not be read. Check the path (relative paths are relative to the file
    /// that names them, or to the working directory on the command line).
    #[error("{file}: cannot read the CAD path file: {message}")]
    Io { file: String, message: String },
    /// The file is not valid TOML. Fix the syntax at the position the message gives.
    #[error("{file}: not a valid TOML CAD path: {message}")]
    Parse { file: String, message: String },
    /// A key the format does not know (often a typo). Use only the accepted keys.
    #[error("{file}: unknown key `{key}` in {table}; accepted: {accepted}")]
    UnknownKey {
        file: String,
        table: String,
        key: String,
        accepted: String,
    },
    /// The path has no segment. Add at least one `[[segment]]` table.
    #[error("{file}: the CAD path is empty: add at least one [[segment]] table")]
    Empty { file: String },
    /// A segment lacks a field and `[defaults]` does not give it. Add the field.
    #[error("{file}: segment {index} has no `{field}` (and [defaults] gives none)")]
    MissingField {
        file: String,
        index: usize,
        field: String,
    },
    /// A field has the wrong TOML type. Write it as the accepted type.
    #[error(
        "{file}: segment {index}: `{field}` = {found} has the wrong type; accepted: {accepted}"
    )]
    WrongType {
        file: String,
        index: usize,
        field: String,
        found: String,
        accepted: String,
    },
    /// A number is NaN or infinite. Write a finite number.
    #[error(
        "{file}: segment {index}: `{field}` = {value} is not finite; accepted: a finite number"
    )]
    NonFinite {
        file: String,
        index: usize,
        field: String,
        value: f64,
    },
    /// A segment length is zero or negative. Give a length > 0 mm.
    #[error("{file}: segment {index}: `length_mm` = {value} mm; accepted: length_mm > 0")]
    NonPositiveLength {
        file: String,
        index: usize,
        value: f64,
    },
    /// A turn lies outside (-360, 360] degrees. Give the heading change in that range.
    #[error("{file}: segment {index}: `turn_deg` = {value} deg; accepted: -360 < turn_deg <= 360")]
    TurnOutOfRange {
        file: String,
        index: usize,
        value: f64,
    },
    /// A speed is zero or negative. Give a speed > 0 mm/s.
    #[error("{file}: segment {index}: `speed_mm_s` = {value} mm/s; accepted: speed_mm_s > 0")]
    NonPositiveSpeed {
        file: String,
        index: usize,
        value: f64,
    },
    /// An arc is malformed: its radius or sweep is out of range, its side unknown, a field
    /// missing, or `length_mm` given beside it. Write `arc = { radius_mm, sweep_deg, side }`.
    #[error("{file}: segment {index}: arc {detail}; accepted: {accepted}")]
    InvalidArc {
        file: String,
        index: usize,
        detail: String,
        accepted: String,
    },
    /// A DXF drawing that is not one closed outline of supported entities (the message names
    /// the entity and the place).
    #[error(transparent)]
    Dxf(Box<super::dxf::DxfError>),
    /// The path does not close in the plane, so no strategy can be asked to close it. Fix the
    /// lengths and turns so that the planar path ends on its start.
    #[error(
        "the CAD path does not close in the plane: its end lies {gap_mm:.3e} mm from its start; accepted: at most {tolerance_mm:.0e} mm"
    )]
    NotClosed { gap_mm: f64, tolerance_mm: f64 },
}

impl CadPath {
    /// A validated path from segments built in code (errors name the "in-memory path").
    pub fn new(segments: Vec<Segment>) -> Result<CadPath, CadError> {
        let path = CadPath { segments };
        path.validate("in-memory path")?;
        Ok(path)
    }

    /// Check every rule of the format: at least one segment, finite numbers, length > 0,
    /// turn in (-360, 360] degrees, speed > 0, an arc's radius > 0 and sweep in (0, 360]
    /// degrees. `file` names the source in errors.
    pub fn validate(&self, file: &str) -> Result<(), CadError> {
        if self.segments.is_empty() {
            return Err(CadError::Empty { file: file.into() });
        }
        for (offset, segment) in self.segments.iter().enumerate() {
            let index = offset + 1;
            let turn_deg = segment.turn_rad.to_degrees();
            for (field, value) in [
                ("length_mm", segment.length_mm),
                ("turn_deg", turn_deg),
                ("height_mm", segment.height_mm),
                ("speed_mm_s", segment.speed_mm_s),
            ] {
                if !value.is_finite() {
                    return Err(CadError::NonFinite {
                        file: file.into(),
                        index,
                        field: field.into(),
                        value,
                    });
                }
            }
            if segment.length_mm <= 0.0 {
                return Err(CadError::NonPositiveLength {
                    file: file.into(),
                    index,
                    value: segment.length_mm,
                });
            }
            if turn_deg <= -360.0 || turn_deg > 360.0 + 1e-9 {
                return Err(CadError::TurnOutOfRange {
                    file: file.into(),
                    index,
                    value: turn_deg,
                });
            }
            if segment.speed_mm_s <= 0.0 {
                return Err(CadError::NonPositiveSpeed {
                    file: file.into(),
                    index,
                    value: segment.speed_mm_s,
                });
            }
            if let Some(arc) = segment.arc {
                validate_arc(
                    file,
                    index,
                    arc.radius_mm,
                    segment.length_mm / arc.radius_mm,
                )?;
            }
        }
        Ok(())
    }

    /// Load and validate a path file: TOML, or a DXF drawing (a name ending in `.dxf`, any
    /// case) with the default [`DxfOptions`].
    pub fn load(path: &Path) -> Result<CadPath, CadError> {
        CadPath::load_with(path, &DxfOptions::default())
    }

    /// [`Self::load`] with the options a DXF drawing is read with.
    pub fn load_with(path: &Path, dxf_options: &DxfOptions) -> Result<CadPath, CadError> {
        if is_dxf(path) {
            return load_dxf(path, dxf_options).map_err(CadError::from);
        }
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| CadError::Io {
            file: file.clone(),
            message: error.to_string(),
        })?;
        CadPath::from_toml_str(&text, &file)
    }

    /// Parse and validate the text of a path file; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<CadPath, CadError> {
        let table: toml::Table =
            text.parse()
                .map_err(|error: toml::de::Error| CadError::Parse {
                    file: file.into(),
                    message: error.to_string(),
                })?;
        if let Some(key) = table
            .keys()
            .find(|key| key.as_str() != "segment" && key.as_str() != "defaults")
        {
            return Err(CadError::UnknownKey {
                file: file.into(),
                table: "the top level".into(),
                key: key.clone(),
                accepted: "[[segment]], [defaults]".into(),
            });
        }
        CadPath::from_toml_table(&table, file)
    }

    /// Read the `segment` array and the optional `defaults` table of a TOML table (a path file,
    /// or a plan file with inline segments; other keys are left to the caller), then validate.
    pub fn from_toml_table(table: &toml::Table, file: &str) -> Result<CadPath, CadError> {
        let defaults = match table.get("defaults") {
            None => None,
            Some(toml::Value::Table(defaults)) => {
                if let Some(key) = defaults.keys().find(|key| {
                    !DEFAULT_FIELDS
                        .split(", ")
                        .any(|field| field == key.as_str())
                }) {
                    return Err(CadError::UnknownKey {
                        file: file.into(),
                        table: "[defaults]".into(),
                        key: key.clone(),
                        accepted: DEFAULT_FIELDS.into(),
                    });
                }
                Some(defaults)
            }
            Some(other) => {
                return Err(CadError::Parse {
                    file: file.into(),
                    message: format!("`defaults` must be a table, found {other}"),
                });
            }
        };
        let segment_tables = match table.get("segment") {
            None => return Err(CadError::Empty { file: file.into() }),
            Some(toml::Value::Array(array)) => array,
            Some(other) => {
                return Err(CadError::Parse {
                    file: file.into(),
                    message: format!(
                        "`segment` must be an array of tables ([[segment]]), found {other}"
                    ),
                });
            }
        };
        let mut segments = Vec::with_capacity(segment_tables.len());
        for (offset, value) in segment_tables.iter().enumerate() {
            let reader = SegmentReader {
                file,
                index: offset + 1,
                defaults,
            };
            let toml::Value::Table(segment) = value else {
                return Err(CadError::Parse {
                    file: file.into(),
                    message: format!("segment {} must be a table, found {value}", offset + 1),
                });
            };
            segments.push(reader.read(segment)?);
        }
        let path = CadPath { segments };
        path.validate(file)?;
        Ok(path)
    }
}

/// An arc's radius must be finite and > 0, its sweep (radians) in (0, 2 pi].
fn validate_arc(file: &str, index: usize, radius_mm: f64, sweep_rad: f64) -> Result<(), CadError> {
    let invalid = |detail: String| CadError::InvalidArc {
        file: file.into(),
        index,
        detail,
        accepted: "radius_mm > 0 and 0 < sweep_deg <= 360".into(),
    };
    if !(radius_mm.is_finite() && radius_mm > 0.0) {
        return Err(invalid(format!("radius_mm = {radius_mm}")));
    }
    let sweep_deg = sweep_rad.to_degrees();
    if !(sweep_deg.is_finite() && sweep_deg > 0.0 && sweep_deg <= 360.0 + 1e-9) {
        return Err(invalid(format!("sweep_deg = {sweep_deg}")));
    }
    Ok(())
}

struct SegmentReader<'a> {
    file: &'a str,
    index: usize,
    defaults: Option<&'a toml::Table>,
}

impl SegmentReader<'_> {
    fn read(&self, segment: &toml::Table) -> Result<Segment, CadError> {
        if let Some(key) = segment.keys().find(|key| {
            !SEGMENT_FIELDS
                .split(", ")
                .any(|field| field == key.as_str())
        }) {
            return Err(CadError::UnknownKey {
                file: self.file.into(),
                table: format!("segment {}", self.index),
                key: key.clone(),
                accepted: SEGMENT_FIELDS.into(),
            });
        }
        let (length_mm, arc) = match segment.get("arc") {
            None => (self.number(segment, "length_mm", false)?, None),
            Some(value) => self.arc(segment, value)?,
        };
        Ok(Segment {
            length_mm,
            turn_rad: self.number(segment, "turn_deg", false)?.to_radians(),
            height_mm: self.number(segment, "height_mm", true)?,
            speed_mm_s: self.number(segment, "speed_mm_s", true)?,
            process: self.flag(segment, "process")?,
            arc,
        })
    }

    /// `arc = { radius_mm, sweep_deg, side }`: the arc length and the bend.
    fn arc(
        &self,
        segment: &toml::Table,
        value: &toml::Value,
    ) -> Result<(f64, Option<Arc>), CadError> {
        let invalid = |detail: String| CadError::InvalidArc {
            file: self.file.into(),
            index: self.index,
            detail,
            accepted: format!(
                "arc = {{ {ARC_FIELDS} }} with radius_mm > 0, 0 < sweep_deg <= 360, side = \"left\" or \"right\", and no length_mm"
            ),
        };
        if segment.contains_key("length_mm") {
            return Err(invalid(
                "given with length_mm (an arc's length is radius times sweep)".into(),
            ));
        }
        let toml::Value::Table(table) = value else {
            return Err(invalid(format!("= {value} is not a table")));
        };
        if let Some(key) = table
            .keys()
            .find(|key| !ARC_FIELDS.split(", ").any(|field| field == key.as_str()))
        {
            return Err(invalid(format!("has an unknown key `{key}`")));
        }
        let number = |field: &str| match table.get(field) {
            None => Err(invalid(format!("has no `{field}`"))),
            Some(toml::Value::Float(value)) => Ok(*value),
            Some(toml::Value::Integer(value)) => Ok(*value as f64),
            Some(other) => Err(invalid(format!("`{field}` = {other} is not a number"))),
        };
        let radius_mm = number("radius_mm")?;
        let sweep_deg = number("sweep_deg")?;
        let side = match table.get("side") {
            None => return Err(invalid("has no `side`".into())),
            Some(toml::Value::String(side)) if side == "left" => ArcSide::Left,
            Some(toml::Value::String(side)) if side == "right" => ArcSide::Right,
            Some(other) => return Err(invalid(format!("side = {other}"))),
        };
        validate_arc(self.file, self.index, radius_mm, sweep_deg.to_radians())?;
        Ok((
            radius_mm * sweep_deg.to_radians(),
            Some(Arc { radius_mm, side }),
        ))
    }

    fn lookup<'t>(
        &self,
        segment: &'t toml::Table,
        field: &str,
        defaultable: bool,
    ) -> Result<&'t toml::Value, CadError>
    where
        Self: 't,
    {
        let from_defaults = if defaultable {
            self.defaults.and_then(|defaults| defaults.get(field))
        } else {
            None
        };
        segment
            .get(field)
            .or(from_defaults)
            .ok_or_else(|| CadError::MissingField {
                file: self.file.into(),
                index: self.index,
                field: field.into(),
            })
    }

    fn number(
        &self,
        segment: &toml::Table,
        field: &str,
        defaultable: bool,
    ) -> Result<f64, CadError> {
        match self.lookup(segment, field, defaultable)? {
            toml::Value::Float(value) => Ok(*value),
            toml::Value::Integer(value) => Ok(*value as f64),
            other => Err(self.wrong_type(field, other, "a number")),
        }
    }

    fn flag(&self, segment: &toml::Table, field: &str) -> Result<bool, CadError> {
        match self.lookup(segment, field, true)? {
            toml::Value::Boolean(value) => Ok(*value),
            other => Err(self.wrong_type(field, other, "true or false")),
        }
    }

    fn wrong_type(&self, field: &str, found: &toml::Value, accepted: &str) -> CadError {
        CadError::WrongType {
            file: self.file.into(),
            index: self.index,
            field: field.into(),
            found: found.to_string(),
            accepted: accepted.into(),
        }
    }
}
