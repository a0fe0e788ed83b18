//! The planar pieces an outline is drawn with: straight lines and circular arcs in the
//! drawing's XY plane, millimetres, with the entity each came from.

use std::f64::consts::PI;

use nalgebra::{Rotation2, Vector2};

/// The DXF entity a piece came from, for messages: its handle (hexadecimal, as CAD shows it),
/// layer and type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EntityRef {
    pub handle: u64,
    pub layer: String,
    pub kind: &'static str,
}

impl std::fmt::Display for EntityRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} (handle {:X}, layer \"{}\")",
            self.kind, self.handle, self.layer
        )
    }
}

/// A line or a circular arc of the drawing, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Line {
        from_mm: Vector2<f64>,
        to_mm: Vector2<f64>,
    },
    /// From the point at `start_rad` about `centre_mm` (counter-clockwise from +x), sweeping
    /// `sweep_rad` (positive counter-clockwise, |sweep| <= 2 pi).
    Arc {
        centre_mm: Vector2<f64>,
        radius_mm: f64,
        start_rad: f64,
        sweep_rad: f64,
    },
}

/// A shape and the entity it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub shape: Shape,
    pub entity: EntityRef,
}

fn unit_at(angle_rad: f64) -> Vector2<f64> {
    Vector2::new(angle_rad.cos(), angle_rad.sin())
}

impl Shape {
    /// The point at arc length fraction `t` in [0, 1].
    pub fn point_at(&self, t: f64) -> Vector2<f64> {
        match *self {
            Shape::Line { from_mm, to_mm } => from_mm + (to_mm - from_mm) * t,
            Shape::Arc {
                centre_mm,
                radius_mm,
                start_rad,
                sweep_rad,
            } => centre_mm + unit_at(start_rad + sweep_rad * t) * radius_mm,
        }
    }

    pub fn start_mm(&self) -> Vector2<f64> {
        self.point_at(0.0)
    }

    pub fn end_mm(&self) -> Vector2<f64> {
        self.point_at(1.0)
    }

    pub fn length_mm(&self) -> f64 {
        match *self {
            Shape::Line { from_mm, to_mm } => (to_mm - from_mm).norm(),
            Shape::Arc {
                radius_mm,
                sweep_rad,
                ..
            } => radius_mm * sweep_rad.abs(),
        }
    }

    /// Whether it starts where it ends (a full circle).
    pub fn is_closed(&self) -> bool {
        matches!(*self, Shape::Arc { sweep_rad, .. } if sweep_rad.abs() >= 2.0 * PI - 1e-12)
    }

    /// The heading of travel at fraction `t`, radians from +x.
    pub fn heading_at(&self, t: f64) -> f64 {
        match *self {
            Shape::Line { from_mm, to_mm } => {
                let d = to_mm - from_mm;
                d.y.atan2(d.x)
            }
            Shape::Arc {
                start_rad,
                sweep_rad,
                ..
            } => start_rad + sweep_rad * t + PI / 2.0 * sweep_rad.signum(),
        }
    }

    /// The same shape run the other way.
    pub fn reversed(&self) -> Shape {
        match *self {
            Shape::Line { from_mm, to_mm } => Shape::Line {
                from_mm: to_mm,
                to_mm: from_mm,
            },
            Shape::Arc {
                centre_mm,
                radius_mm,
                start_rad,
                sweep_rad,
            } => Shape::Arc {
                centre_mm,
                radius_mm,
                start_rad: start_rad + sweep_rad,
                sweep_rad: -sweep_rad,
            },
        }
    }

    /// The same kind of shape between new ends `from_mm` and `to_mm` (the joints of a chained
    /// outline, made to coincide): a line is the chord; an arc keeps its sweep, its radius
    /// taken from the new chord (well conditioned for every sweep short of a full circle).
    pub fn between(&self, from_mm: Vector2<f64>, to_mm: Vector2<f64>) -> Shape {
        match *self {
            Shape::Line { .. } => Shape::Line { from_mm, to_mm },
            Shape::Arc {
                centre_mm,
                radius_mm,
                start_rad,
                sweep_rad,
            } if self.is_closed() => {
                // A full circle has one end: it moves there whole.
                let shift = from_mm - (centre_mm + unit_at(start_rad) * radius_mm);
                Shape::Arc {
                    centre_mm: centre_mm + shift,
                    radius_mm,
                    start_rad,
                    sweep_rad,
                }
            }
            Shape::Arc { sweep_rad, .. } => {
                let chord = to_mm - from_mm;
                let radius_mm = chord.norm() / (2.0 * (sweep_rad.abs() / 2.0).sin());
                // The centre seen from the start: the chord turned towards the arc's inside
                // by (pi - sweep) / 2, at the radius.
                let inside = sweep_rad.signum() * (PI - sweep_rad.abs()) / 2.0;
                let centre_mm = from_mm + Rotation2::new(inside) * chord.normalize() * radius_mm;
                let to_start = from_mm - centre_mm;
                Shape::Arc {
                    centre_mm,
                    radius_mm,
                    start_rad: to_start.y.atan2(to_start.x),
                    sweep_rad,
                }
            }
        }
    }
}
