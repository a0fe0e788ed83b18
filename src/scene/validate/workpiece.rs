//! The workpiece of a scene file: exactly one shape (a sphere, a bent plate, a mesh), its
//! pose (given, or drawn from a seeded placement box) and its surface finish.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Check, fmt3, pose_from_rpy};
use crate::scene::realism::{DEFAULT_MATERIAL, Material};
use crate::scene::schema::{CylinderPlateFile, DoublePlateFile, MeshFile, WorkpieceFile};
use crate::scene::{SceneError, WorkpieceShape, WorkpieceSpec};

/// The validated `[workpiece]`: its shape, then its pose, then its finish.
pub(super) fn workpiece(
    c: &Check,
    w: &WorkpieceFile,
    folder: &Path,
) -> Result<WorkpieceSpec, SceneError> {
    let shape = workpiece_shape(c, w, folder)?;
    let world_from_workpiece = workpiece_pose(c, w)?;
    let (albedo, specular, shininess) = surface_finish(c, w)?;
    Ok(WorkpieceSpec {
        shape,
        world_from_workpiece,
        albedo,
        specular,
        shininess,
    })
}

/// The one shape the workpiece gives.
fn workpiece_shape(
    c: &Check,
    w: &WorkpieceFile,
    folder: &Path,
) -> Result<WorkpieceShape, SceneError> {
    let given: Vec<&str> = [
        ("sphere", w.sphere.is_some()),
        ("cylinder_plate", w.cylinder_plate.is_some()),
        ("dome_plate", w.dome_plate.is_some()),
        ("saddle_plate", w.saddle_plate.is_some()),
        ("mesh", w.mesh.is_some()),
    ]
    .into_iter()
    .filter_map(|(n, g)| g.then_some(n))
    .collect();
    let wrong_count = || {
        c.err(
            "workpiece",
            format!("{} shapes ({})", given.len(), given.join(", ")),
            "exactly one of sphere, cylinder_plate, dome_plate, saddle_plate, mesh must be given",
        )
    };
    if given.len() != 1 {
        return Err(wrong_count());
    }
    if let Some(s) = &w.sphere {
        Ok(WorkpieceShape::Sphere {
            radius_mm: c.range(
                "workpiece.sphere.radius_mm",
                s.radius_mm,
                1.0,
                5000.0,
                false,
            )?,
        })
    } else if let Some(p) = &w.cylinder_plate {
        cylinder_plate(c, p)
    } else if let Some(p) = &w.dome_plate {
        double_plate(c, "workpiece.dome_plate", p, true)
    } else if let Some(p) = &w.saddle_plate {
        double_plate(c, "workpiece.saddle_plate", p, false)
    } else if let Some(m) = &w.mesh {
        mesh(c, m, folder)
    } else {
        Err(wrong_count())
    }
}

/// `workpiece.cylinder_plate`: a plate bent about one axis.
fn cylinder_plate(c: &Check, p: &CylinderPlateFile) -> Result<WorkpieceShape, SceneError> {
    let f = "workpiece.cylinder_plate";
    let width_mm = c.range(&format!("{f}.width_mm"), p.width_mm, 0.0, 5000.0, true)?;
    let length_mm = c.range(&format!("{f}.length_mm"), p.length_mm, 0.0, 5000.0, true)?;
    let thickness_mm = c.range(
        &format!("{f}.thickness_mm"),
        p.thickness_mm,
        0.0,
        100.0,
        true,
    )?;
    let r = p.bend_radius_mm;
    if !(r.is_finite()
        && r.abs() > 2.0 * thickness_mm
        && r.abs() <= 1e6
        && length_mm <= std::f64::consts::PI * r.abs())
    {
        return Err(c.err(
            &format!("{f}.bend_radius_mm"),
            r,
            &format!(
                "its magnitude must exceed twice the thickness ({}) and length_mm / pi ({:.3}) and be at most 1e6 (sign: + bulges up, - hollow)",
                2.0 * thickness_mm,
                length_mm / std::f64::consts::PI
            ),
        ));
    }
    Ok(WorkpieceShape::CylinderPlate {
        width_mm,
        length_mm,
        thickness_mm,
        bend_radius_mm: r,
    })
}

/// `workpiece.mesh`: an STL or OBJ file, relative to the scene file's `folder`.
fn mesh(c: &Check, m: &MeshFile, folder: &Path) -> Result<WorkpieceShape, SceneError> {
    if m.file.trim().is_empty() {
        return Err(c.err(
            "workpiece.mesh.file",
            "\"\"",
            "must name an STL or OBJ file relative to the scene file",
        ));
    }
    let lower = m.file.to_ascii_lowercase();
    if !(lower.ends_with(".stl") || lower.ends_with(".obj")) {
        return Err(c.err(
            "workpiece.mesh.file",
            format!("{:?}", m.file),
            "must end in .stl or .obj",
        ));
    }
    Ok(WorkpieceShape::Mesh {
        file: folder.join(&m.file),
    })
}

/// `world_from_workpiece`: from `position_mm` and `rpy_deg`, or drawn from the seeded
/// `placement` box (a position in the box, a yaw in a full turn).
fn workpiece_pose(c: &Check, w: &WorkpieceFile) -> Result<Isometry3<f64>, SceneError> {
    let world_from_workpiece = match (&w.position_mm, &w.placement) {
        (Some(p), None) => {
            let t = c.point("workpiece.position_mm", *p)?;
            let rpy = c.angles("workpiece.rpy_deg", w.rpy_deg.unwrap_or([0.0; 3]))?;
            pose_from_rpy(t, rpy)
        }
        (None, Some(pl)) => {
            if w.rpy_deg.is_some() {
                return Err(c.err(
                    "workpiece.rpy_deg",
                    fmt3(w.rpy_deg.unwrap_or_default()),
                    "must not be given with placement (the placement draws the yaw)",
                ));
            }
            let lo = c.point("workpiece.placement.reach_box_min_mm", pl.reach_box_min_mm)?;
            let hi = c.point("workpiece.placement.reach_box_max_mm", pl.reach_box_max_mm)?;
            if (0..3).any(|k| hi[k] < lo[k]) {
                return Err(c.err(
                    "workpiece.placement.reach_box_max_mm",
                    fmt3(pl.reach_box_max_mm),
                    &format!(
                        "must be at least reach_box_min_mm {} in every coordinate",
                        fmt3(pl.reach_box_min_mm)
                    ),
                ));
            }
            let mut rng = ChaCha8Rng::seed_from_u64(pl.seed);
            let mut t = Point3::origin();
            for k in 0..3 {
                t[k] = lo[k] + rng.random::<f64>() * (hi[k] - lo[k]);
            }
            let yaw = rng.random::<f64>() * std::f64::consts::TAU;
            pose_from_rpy(t, Vector3::new(0.0, 0.0, yaw))
        }
        (Some(_), Some(_)) => {
            return Err(c.err(
                "workpiece.placement",
                "given with position_mm",
                "give either position_mm (and rpy_deg) or placement, not both",
            ));
        }
        (None, None) => {
            return Err(c.err("workpiece.position_mm", "missing", "give either position_mm (and rpy_deg) or placement = { seed, reach_box_min_mm, reach_box_max_mm }"));
        }
    };
    Ok(world_from_workpiece)
}

/// (albedo, specular, shininess): the material's preset, each overridden where given.
fn surface_finish(c: &Check, w: &WorkpieceFile) -> Result<(f64, f64, f64), SceneError> {
    let material_name = w.material.as_deref().unwrap_or(DEFAULT_MATERIAL);
    let material = Material::preset(material_name).ok_or_else(|| {
        c.err(
            "workpiece.material",
            format!("{material_name:?}"),
            &format!("one of {}", Material::names()),
        )
    })?;
    let albedo = c.range(
        "workpiece.albedo",
        w.albedo.unwrap_or(material.albedo),
        0.0,
        1.0,
        false,
    )?;
    let specular = c.range(
        "workpiece.specular",
        w.specular.unwrap_or(material.specular),
        0.0,
        1.0,
        false,
    )?;
    let shininess = c.range(
        "workpiece.shininess",
        w.shininess.unwrap_or(material.shininess),
        1.0,
        1000.0,
        false,
    )?;
    Ok((albedo, specular, shininess))
}

fn double_plate(
    c: &Check,
    f: &str,
    p: &DoublePlateFile,
    dome: bool,
) -> Result<WorkpieceShape, SceneError> {
    let width_mm = c.range(&format!("{f}.width_mm"), p.width_mm, 0.0, 5000.0, true)?;
    let length_mm = c.range(&format!("{f}.length_mm"), p.length_mm, 0.0, 5000.0, true)?;
    let thickness_mm = c.range(
        &format!("{f}.thickness_mm"),
        p.thickness_mm,
        0.0,
        100.0,
        true,
    )?;
    let (rx, ry) = (p.radius_x_mm, p.radius_y_mm);
    let pi = std::f64::consts::PI;
    if !(rx.is_finite()
        && rx.abs() > 2.0 * thickness_mm
        && rx.abs() <= 1e6
        && length_mm <= pi * rx.abs())
    {
        return Err(c.err(
            &format!("{f}.radius_x_mm"),
            rx,
            &format!("its magnitude must exceed twice the thickness ({}) and length_mm / pi ({:.3}) and be at most 1e6", 2.0 * thickness_mm, length_mm / pi),
        ));
    }
    if !(ry.is_finite()
        && ry.abs() > 2.0 * thickness_mm
        && ry.abs() <= 1e6
        && width_mm <= pi * ry.abs())
    {
        return Err(c.err(
            &format!("{f}.radius_y_mm"),
            ry,
            &format!("its magnitude must exceed twice the thickness ({}) and width_mm / pi ({:.3}) and be at most 1e6", 2.0 * thickness_mm, width_mm / pi),
        ));
    }
    if dome != (rx.signum() == ry.signum()) {
        let accepted = if dome {
            "must have the sign of radius_x_mm for a dome (use saddle_plate for opposite signs)"
        } else {
            "must have the opposite sign of radius_x_mm for a saddle (use dome_plate for equal signs)"
        };
        return Err(c.err(&format!("{f}.radius_y_mm"), ry, accepted));
    }
    // The torus must not pinch across the width: the radius along x at the plate's edge keeps
    // the sign of radius_x_mm and at least half its size.
    let beta = width_mm / (2.0 * ry.abs());
    let rho_edge = rx - ry + ry * beta.cos();
    if rho_edge * rx.signum() < 0.5 * rx.abs() {
        return Err(c.err(
            &format!("{f}.width_mm"),
            width_mm,
            &format!("too wide for these radii: the x radius at the plate's edge ({rho_edge:.1} mm) must keep at least half of radius_x_mm ({rx})"),
        ));
    }
    Ok(WorkpieceShape::DoublePlate {
        width_mm,
        length_mm,
        thickness_mm,
        radius_x_mm: rx,
        radius_y_mm: ry,
    })
}
