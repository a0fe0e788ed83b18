//! The drawing's entities as planar pieces in millimetres: LINE, ARC, CIRCLE, LWPOLYLINE and
//! POLYLINE (bulges as arcs), ELLIPSE and SPLINE (as arcs and lines within the curve
//! tolerance, `super::curves`). Everything else on the layers read is refused by name.

use std::f64::consts::PI;

use dxf::entities::{Entity, EntityType};
use nalgebra::{Point3, Vector2, Vector3};

use super::curves::{approximate, nurbs_point};
use super::piece::{EntityRef, Piece, Shape};
use super::{DxfError, DxfOptions};

/// How far a point may lie off the drawing's XY plane, drawing units times the scale: mm.
const PLANE_TOLERANCE_MM: f64 = 1e-6;

/// The entity types read, for messages.
pub const SUPPORTED: &str = "LINE, ARC, CIRCLE, LWPOLYLINE, POLYLINE (2D), ELLIPSE, SPLINE";

/// The entity's name for messages.
pub fn entity_ref(entity: &Entity) -> EntityRef {
    EntityRef {
        handle: entity.common.handle.0,
        layer: entity.common.layer.clone(),
        kind: kind_name(&entity.specific),
    }
}

fn kind_name(specific: &EntityType) -> &'static str {
    match specific {
        EntityType::Line(_) => "LINE",
        EntityType::Arc(_) => "ARC",
        EntityType::Circle(_) => "CIRCLE",
        EntityType::LwPolyline(_) => "LWPOLYLINE",
        EntityType::Polyline(_) => "POLYLINE",
        EntityType::Ellipse(_) => "ELLIPSE",
        EntityType::Spline(_) => "SPLINE",
        EntityType::Insert(_) => "INSERT",
        EntityType::Text(_) => "TEXT",
        EntityType::MText(_) => "MTEXT",
        EntityType::ModelPoint(_) => "POINT",
        EntityType::Solid(_) => "SOLID",
        EntityType::Face3D(_) => "3DFACE",
        EntityType::Leader(_) => "LEADER",
        EntityType::Ray(_) => "RAY",
        EntityType::XLine(_) => "XLINE",
        EntityType::Helix(_) => "HELIX",
        EntityType::MLine(_) => "MLINE",
        EntityType::Image(_) => "IMAGE",
        EntityType::Attribute(_) | EntityType::AttributeDefinition(_) => "ATTRIB",
        EntityType::RotatedDimension(_)
        | EntityType::RadialDimension(_)
        | EntityType::DiameterDimension(_)
        | EntityType::AngularThreePointDimension(_)
        | EntityType::OrdinateDimension(_) => "DIMENSION",
        _ => "an entity of another type",
    }
}

/// Reads one entity: its pieces scaled by `scale_mm` (mm per drawing unit).
pub struct EntityReader<'a> {
    pub file: &'a str,
    pub scale_mm: f64,
    pub options: &'a DxfOptions,
}

/// The mirror of an entity's object coordinate system about the drawing's XY plane: +1 for
/// the normal +Z, -1 for -Z (the arbitrary-axis rule then puts the OCS x axis along -X).
fn ocs_mirror(normal: &dxf::Vector) -> Option<f64> {
    let n = Vector3::new(normal.x, normal.y, normal.z);
    let n = n.try_normalize(0.0)?;
    if n.x.abs() > 1e-9 || n.y.abs() > 1e-9 {
        None
    } else {
        Some(n.z.signum())
    }
}

impl EntityReader<'_> {
    /// The entity's pieces, in the order it is drawn.
    pub fn pieces(&self, entity: &Entity) -> Result<Vec<Piece>, DxfError> {
        let source = entity_ref(entity);
        let shapes = match &entity.specific {
            EntityType::Line(line) => vec![Shape::Line {
                from_mm: self.world(&source, &line.p1, 1.0)?,
                to_mm: self.world(&source, &line.p2, 1.0)?,
            }],
            EntityType::Arc(arc) => {
                let mirror = self.mirror(&source, &arc.normal)?;
                let sweep_deg = (arc.end_angle - arc.start_angle).rem_euclid(360.0);
                let sweep_deg = if sweep_deg == 0.0 { 360.0 } else { sweep_deg };
                vec![self.circular(
                    &source,
                    &arc.center,
                    arc.radius,
                    arc.start_angle.to_radians(),
                    sweep_deg.to_radians(),
                    mirror,
                )?]
            }
            EntityType::Circle(circle) => {
                let mirror = self.mirror(&source, &circle.normal)?;
                // A circle has no direction: counter-clockwise seen from +Z, from its point
                // at 0 degrees.
                let start = if mirror < 0.0 { PI } else { 0.0 };
                vec![self.circular(
                    &source,
                    &circle.center,
                    circle.radius,
                    start,
                    2.0 * PI * mirror,
                    mirror,
                )?]
            }
            EntityType::LwPolyline(polyline) => {
                let mirror = self.mirror(&source, &polyline.extrusion_direction)?;
                let vertices: Vec<(dxf::Point, f64)> = polyline
                    .vertices
                    .iter()
                    .map(|v| (dxf::Point::new(v.x, v.y, 0.0), v.bulge))
                    .collect();
                self.bulged(&source, &vertices, polyline.is_closed(), mirror)?
            }
            EntityType::Polyline(polyline) => {
                // Flags 8, 16, 64: a 3D polyline, a polygon mesh, a polyface mesh.
                if polyline.flags & (8 | 16 | 64) != 0 {
                    return Err(DxfError::NotPlanar {
                        file: self.file.into(),
                        entity: source,
                        detail: "a 3D polyline or mesh".into(),
                    });
                }
                let mirror = self.mirror(&source, &polyline.normal)?;
                let vertices: Vec<(dxf::Point, f64)> = polyline
                    .vertices()
                    .map(|v| (v.location.clone(), v.bulge))
                    .collect();
                self.bulged(&source, &vertices, polyline.is_closed(), mirror)?
            }
            EntityType::Ellipse(ellipse) => self.ellipse(&source, ellipse)?,
            EntityType::Spline(spline) => self.spline(&source, spline)?,
            EntityType::Insert(_) => {
                return Err(DxfError::Block {
                    file: self.file.into(),
                    entity: source,
                });
            }
            EntityType::Text(_) | EntityType::MText(_) => {
                return Err(DxfError::Text {
                    file: self.file.into(),
                    entity: source,
                });
            }
            _ => {
                return Err(DxfError::Unsupported {
                    file: self.file.into(),
                    entity: source,
                });
            }
        };
        shapes
            .into_iter()
            .enumerate()
            .map(|(index, shape)| {
                if shape.length_mm() < self.options.join_tolerance_mm {
                    Err(DxfError::ZeroLength {
                        file: self.file.into(),
                        entity: source.clone(),
                        piece: index + 1,
                        at_mm: [shape.start_mm().x, shape.start_mm().y],
                        length_mm: shape.length_mm(),
                        tolerance_mm: self.options.join_tolerance_mm,
                    })
                } else {
                    Ok(Piece {
                        shape,
                        entity: source.clone(),
                    })
                }
            })
            .collect()
    }

    fn mirror(&self, source: &EntityRef, normal: &dxf::Vector) -> Result<f64, DxfError> {
        ocs_mirror(normal).ok_or_else(|| DxfError::NotPlanar {
            file: self.file.into(),
            entity: source.clone(),
            detail: format!(
                "its plane's normal is ({:.3}, {:.3}, {:.3}), not the drawing's Z axis",
                normal.x, normal.y, normal.z
            ),
        })
    }

    /// A point of the entity (object coordinates mirrored by `mirror`) in the drawing's XY
    /// plane, mm.
    fn world(
        &self,
        source: &EntityRef,
        point: &dxf::Point,
        mirror: f64,
    ) -> Result<Vector2<f64>, DxfError> {
        let p = Point3::new(point.x * mirror, point.y, point.z * mirror) * self.scale_mm;
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(DxfError::NotPlanar {
                file: self.file.into(),
                entity: source.clone(),
                detail: "a coordinate is not a finite number".into(),
            });
        }
        if p.z.abs() > PLANE_TOLERANCE_MM {
            return Err(DxfError::NotPlanar {
                file: self.file.into(),
                entity: source.clone(),
                detail: format!("it lies at z = {:.6} mm, off the drawing's XY plane", p.z),
            });
        }
        Ok(Vector2::new(p.x, p.y))
    }

    /// A circular arc in object coordinates (angles from the OCS x axis, sweep positive
    /// counter-clockwise about the OCS normal), in the drawing's plane.
    fn circular(
        &self,
        source: &EntityRef,
        centre: &dxf::Point,
        radius: f64,
        start_rad: f64,
        sweep_rad: f64,
        mirror: f64,
    ) -> Result<Shape, DxfError> {
        let centre_mm = self.world(source, centre, mirror)?;
        if !(start_rad.is_finite() && sweep_rad.is_finite()) {
            return Err(DxfError::BadCurve {
                file: self.file.into(),
                entity: source.clone(),
                detail: "its angles are not finite numbers".into(),
            });
        }
        let radius_mm = radius * self.scale_mm;
        if !(radius_mm.is_finite() && radius_mm > 0.0) {
            return Err(DxfError::ZeroLength {
                file: self.file.into(),
                entity: source.clone(),
                piece: 1,
                at_mm: [centre_mm.x, centre_mm.y],
                length_mm: 0.0,
                tolerance_mm: self.options.join_tolerance_mm,
            });
        }
        // Mirrored about the YZ plane: the angle a becomes pi - a, and the sense reverses.
        let (start_rad, sweep_rad) = if mirror < 0.0 {
            (PI - start_rad, -sweep_rad)
        } else {
            (start_rad, sweep_rad)
        };
        Ok(Shape::Arc {
            centre_mm,
            radius_mm,
            start_rad,
            sweep_rad,
        })
    }

    /// A polyline's vertices joined by lines, or arcs where a bulge (tan of a quarter of the
    /// sweep, positive counter-clockwise) is given.
    fn bulged(
        &self,
        source: &EntityRef,
        vertices: &[(dxf::Point, f64)],
        closed: bool,
        mirror: f64,
    ) -> Result<Vec<Shape>, DxfError> {
        let points = vertices
            .iter()
            .map(|(p, _)| self.world(source, p, mirror))
            .collect::<Result<Vec<_>, _>>()?;
        let count = points.len();
        let spans = if closed {
            count
        } else {
            count.saturating_sub(1)
        };
        let mut shapes = Vec::with_capacity(spans);
        for i in 0..spans {
            let (from_mm, to_mm) = (points[i], points[(i + 1) % count]);
            let bulge = vertices[i].1 * mirror;
            if bulge.abs() < 1e-12 {
                shapes.push(Shape::Line { from_mm, to_mm });
            } else {
                let arc = Shape::Arc {
                    centre_mm: from_mm,
                    radius_mm: 1.0,
                    start_rad: 0.0,
                    sweep_rad: 4.0 * bulge.atan(),
                };
                shapes.push(arc.between(from_mm, to_mm));
            }
        }
        Ok(shapes)
    }

    fn ellipse(
        &self,
        source: &EntityRef,
        ellipse: &dxf::entities::Ellipse,
    ) -> Result<Vec<Shape>, DxfError> {
        let mirror = self.mirror(source, &ellipse.normal)?;
        let centre = self.world(source, &ellipse.center, 1.0)?;
        let major = Vector2::new(ellipse.major_axis.x, ellipse.major_axis.y) * self.scale_mm;
        if ellipse.major_axis.z.abs() * self.scale_mm > PLANE_TOLERANCE_MM {
            return Err(DxfError::NotPlanar {
                file: self.file.into(),
                entity: source.clone(),
                detail: "its major axis leaves the drawing's XY plane".into(),
            });
        }
        // The minor axis: the normal cross the major axis, scaled by the ratio (the normal
        // -Z reverses it, and with it the sense of the parameter).
        let ratio = ellipse.minor_axis_ratio;
        let (t0, mut t1) = (ellipse.start_parameter, ellipse.end_parameter);
        let length_mm = major.norm();
        let valid = length_mm.is_finite()
            && length_mm > 0.0
            && ratio.is_finite()
            && ratio > 0.0
            && ratio <= 1.0
            && t0.is_finite()
            && t1.is_finite();
        if !valid {
            return Err(DxfError::BadCurve {
                file: self.file.into(),
                entity: source.clone(),
                detail: format!(
                    "major axis ({}, {}), ratio {ratio}, parameters {t0} .. {t1}; accepted: a finite major axis of some length, 0 < ratio <= 1, finite parameters",
                    major.x, major.y
                ),
            });
        }
        let minor = Vector2::new(-major.y, major.x) * (ratio * mirror);
        if t1 <= t0 {
            t1 += 2.0 * PI;
        }
        let point_at = |t: f64| centre + major * t.cos() + minor * t.sin();
        Ok(approximate(
            &point_at,
            t0,
            t1,
            self.options.curve_tolerance_mm,
        ))
    }

    fn spline(
        &self,
        source: &EntityRef,
        spline: &dxf::entities::Spline,
    ) -> Result<Vec<Shape>, DxfError> {
        let invalid = |detail: String| DxfError::BadCurve {
            file: self.file.into(),
            entity: source.clone(),
            detail,
        };
        self.mirror(source, &spline.normal)?;
        if spline.control_points.is_empty() {
            return Err(invalid(
                "it is given by fit points only; accepted: a spline with control points (save it with its control vertices)".into(),
            ));
        }
        let degree = usize::try_from(spline.degree_of_curve)
            .ok()
            .filter(|d| (1..=11).contains(d))
            .ok_or_else(|| {
                invalid(format!(
                    "degree {}; accepted: 1 ..= 11",
                    spline.degree_of_curve
                ))
            })?;
        let control = spline
            .control_points
            .iter()
            .map(|p| self.world(source, p, 1.0))
            .collect::<Result<Vec<_>, _>>()?;
        let n = control.len();
        let knots = &spline.knot_values;
        if n <= degree || knots.len() != n + degree + 1 {
            return Err(invalid(format!(
                "{n} control points and {} knots for degree {degree}; accepted: more control points than the degree, and control points + degree + 1 knots",
                knots.len()
            )));
        }
        if knots.windows(2).any(|w| w[1] < w[0]) || knots.iter().any(|k| !k.is_finite()) {
            return Err(invalid(
                "its knots are not a non-decreasing sequence of numbers".into(),
            ));
        }
        let weights = if spline.weight_values.is_empty() {
            vec![1.0; n]
        } else if spline.weight_values.len() == n
            && spline
                .weight_values
                .iter()
                .all(|w| w.is_finite() && *w > 0.0)
        {
            spline.weight_values.clone()
        } else {
            return Err(invalid(format!(
                "{} weights for {n} control points; accepted: none, or one > 0 per control point",
                spline.weight_values.len()
            )));
        };
        let (t0, t1) = (knots[degree], knots[n]);
        if t1 <= t0 {
            return Err(invalid("its knots span no parameter range".into()));
        }
        let point_at = |t: f64| nurbs_point(degree, knots, &control, &weights, t.clamp(t0, t1));
        Ok(approximate(
            &point_at,
            t0,
            t1,
            self.options.curve_tolerance_mm,
        ))
    }
}
