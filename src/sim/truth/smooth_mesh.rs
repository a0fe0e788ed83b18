//! A mesh workpiece's true surface as a smooth graph z = f(x, y): the moving least-squares
//! cubic through the mesh's vertices, for the ideal paths of the trace and placement errors.
//!
//! Why not the mesh itself: a geodesic on a polyhedron jumps where it passes a vertex (by the
//! vertex's angle defect times the length still to go: [`super::mesh_walker`]), so a path's
//! closure is not smooth in its parameters. Shooting and `balanced` drive that closure to
//! zero by Newton steps; on the 500 x 350 mm panel's 3 mm facets a 700 mm outline's closure
//! jumps by several hundredths of a millimetre, and `balanced` stalled there at 0.084 mm. The
//! part the mesh was made from is smooth, and its vertices lie on it; this surface passes
//! through them within the cubic's misfit and is as smooth as its weights.
//!
//! - Frame: origin and z axis given (the ideal path's start and the mesh's normal there), so
//!   the surface is a graph over the tangent plane of the start.
//! - Vertices: those whose normal (the area-weighted mean of their faces') lies within
//!   [`FACING_DEG`] of the frame's z (a plate's underside and walls, a pipe's inner wall, are
//!   not the surface traced on), and, at each query, within [`SHEET_GAP_RADII`] support radii
//!   below the highest vertex found there (a sheet further down, such as the far wall of a
//!   pipe seen through its bore, is another surface).
//! - At (x, y): the cubic in (x' - x, y' - y) fitted by weighted least squares to the vertices
//!   within the support radius `R` ([`SUPPORT_EDGES`] times the median edge of the facing
//!   faces), with the weight (1 - d² / R²)⁴, which falls to zero with its first three
//!   derivatives at `R`: the coefficients are C³ in (x, y), and the jet is read from them
//!   (z the constant term, p, q the linear ones, r, s, t twice, once and twice the quadratic
//!   ones).
//! - Fewer than [`MIN_VERTICES`] vertices within `R`: outside the support.
//!
//! On a mesh of an exact surface (`tests`) the height is within a micrometre and the normal
//! within a thousandth of a degree of the analytic one, and the ideal path within a
//! micrometre of the analytic surface's.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, SMatrix, SVector, Translation3, Unit, UnitQuaternion, Vector3};

use super::mesh_geodesic::MeshSurface;
use crate::surface::{SurfaceError, SurfaceJet, SurfaceModel};

/// A vertex counts as on the traced side within this angle of the frame's z, degrees.
pub const FACING_DEG: f64 = 70.0;

/// The support radius in median edges of the facing faces.
pub const SUPPORT_EDGES: f64 = 3.5;

/// Fewest vertices a query fits its cubic to (ten coefficients).
pub const MIN_VERTICES: usize = 16;

/// Vertices further below the highest one within the support than this many support radii
/// belong to another sheet (the far wall of a pipe seen through its bore). A sheet sloping up
/// to 56 degrees from the frame's plane rises at most 3 radii across the support's diameter,
/// so it keeps all its vertices; a plate's underside, a few millimetres down, faces away and is
/// left out by [`FACING_DEG`].
pub const SHEET_GAP_RADII: f64 = 3.0;

/// The cubic's ten monomials in scaled offsets.
const TERMS: usize = 10;

/// The smooth surface through a mesh's vertices (module doc).
#[derive(Debug, Clone)]
pub struct SmoothMesh {
    base_from_local: Isometry3<f64>,
    radius_mm: f64,
    /// The facing vertices, local frame.
    points: Vec<Point3<f64>>,
    /// Their indices by grid cell of side `radius_mm` over (x, y).
    cells: HashMap<(i64, i64), Vec<u32>>,
}

impl SmoothMesh {
    /// The surface of `mesh` (placed by `base_from_mesh`) in the frame with origin
    /// `origin_in_base` and z along `normal_in_base`. Refused where no face faces that way.
    pub fn new(
        mesh: &MeshSurface,
        base_from_mesh: &Isometry3<f64>,
        origin_in_base: &Point3<f64>,
        normal_in_base: &Unit<Vector3<f64>>,
    ) -> Result<SmoothMesh, SurfaceError> {
        let rotation = UnitQuaternion::rotation_between(&Vector3::z(), normal_in_base)
            .unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
            });
        let base_from_local =
            Isometry3::from_parts(Translation3::from(origin_in_base.coords), rotation);
        let local_from_mesh = base_from_local.inverse() * base_from_mesh;
        let vertices: Vec<Point3<f64>> = mesh
            .vertices()
            .iter()
            .map(|v| local_from_mesh * v)
            .collect();
        // Area-weighted vertex normals, and the edges of the facing faces.
        let mut normals = vec![Vector3::zeros(); vertices.len()];
        let mut edges_mm = Vec::new();
        let facing_cos = FACING_DEG.to_radians().cos();
        for triangle in mesh.triangles() {
            let [a, b, c] = triangle.map(|i| vertices[i as usize]);
            let area_normal = (b - a).cross(&(c - a));
            for &i in triangle {
                normals[i as usize] += area_normal;
            }
            if area_normal.norm() > 0.0 && area_normal.normalize().z > facing_cos {
                edges_mm.extend([(b - a).norm(), (c - b).norm(), (a - c).norm()]);
            }
        }
        if edges_mm.is_empty() {
            return Err(SurfaceError::TooFewPoints {
                what: "smooth mesh surface: faces facing the start's normal".into(),
                got: 0,
                needed: 1,
            });
        }
        edges_mm.sort_by(f64::total_cmp);
        let radius_mm = SUPPORT_EDGES * edges_mm[edges_mm.len() / 2];
        let points: Vec<Point3<f64>> = vertices
            .iter()
            .zip(&normals)
            .filter(|(_, n)| n.norm() > 0.0 && n.normalize().z > facing_cos)
            .map(|(p, _)| *p)
            .collect();
        let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (i, p) in points.iter().enumerate() {
            cells
                .entry(cell_of(p.x, p.y, radius_mm))
                .or_default()
                .push(i as u32);
        }
        Ok(SmoothMesh {
            base_from_local,
            radius_mm,
            points,
            cells,
        })
    }

    /// The support radius, mm.
    pub fn radius_mm(&self) -> f64 {
        self.radius_mm
    }

    fn outside(&self, x_mm: f64, y_mm: f64, found: usize) -> SurfaceError {
        SurfaceError::OutsideSupport {
            x_mm,
            y_mm,
            support: format!(
                "the mesh's vertices facing the frame's z: {found} within {:.2} mm, at least \
                 {MIN_VERTICES} needed",
                self.radius_mm
            ),
        }
    }
}

/// The grid cell of (x, y).
fn cell_of(x_mm: f64, y_mm: f64, cell_mm: f64) -> (i64, i64) {
    (
        (x_mm / cell_mm).floor() as i64,
        (y_mm / cell_mm).floor() as i64,
    )
}

/// The cubic's monomials at the scaled offset (u, v): 1, u, v, u², u v, v², u³, u² v, u v²,
/// v³.
fn monomials(u: f64, v: f64) -> SVector<f64, TERMS> {
    SVector::from([
        1.0,
        u,
        v,
        u * u,
        u * v,
        v * v,
        u * u * u,
        u * u * v,
        u * v * v,
        v * v * v,
    ])
}

impl SurfaceModel for SmoothMesh {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.base_from_local
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        if !(x_mm.is_finite() && y_mm.is_finite()) {
            return Err(self.outside(x_mm, y_mm, 0));
        }
        let r = self.radius_mm;
        let (cx, cy) = cell_of(x_mm, y_mm, r);
        let mut near: Vec<(f64, f64, f64, f64)> = Vec::with_capacity(64);
        for i in cx - 1..=cx + 1 {
            for j in cy - 1..=cy + 1 {
                for &k in self.cells.get(&(i, j)).map_or(&[][..], Vec::as_slice) {
                    let p = self.points[k as usize];
                    let (u, v) = ((p.x - x_mm) / r, (p.y - y_mm) / r);
                    let d2 = u * u + v * v;
                    if d2 < 1.0 {
                        near.push((u, v, p.z, (1.0 - d2).powi(4)));
                    }
                }
            }
        }
        let top = near.iter().map(|n| n.2).fold(f64::NEG_INFINITY, f64::max);
        near.retain(|n| n.2 > top - SHEET_GAP_RADII * r);
        if near.len() < MIN_VERTICES {
            return Err(self.outside(x_mm, y_mm, near.len()));
        }
        let mut normal = SMatrix::<f64, TERMS, TERMS>::zeros();
        let mut right = SVector::<f64, TERMS>::zeros();
        for &(u, v, z, w) in &near {
            let m = monomials(u, v);
            normal += m * m.transpose() * w;
            right += m * (w * z);
        }
        let Some(c) = normal.cholesky().map(|ch| ch.solve(&right)) else {
            return Err(self.outside(x_mm, y_mm, near.len()));
        };
        let r2 = r * r;
        Ok(SurfaceJet {
            z_mm: c[0],
            p: c[1] / r,
            q: c[2] / r,
            r: 2.0 * c[3] / r2,
            s: c[4] / r2,
            t: 2.0 * c[5] / r2,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cad::CadPath;
    use crate::geodesic::ChartWalker;
    use crate::plan::{PlanSettings, Strategy, map_path_on_in_base};
    use crate::scene::Scene;
    use crate::sim::truth::evaluate::two_way_max_mm;
    use crate::sim::truth::exact_surface::exact_surface_in_base;
    use crate::sim::world::World;

    /// The shipped dome plate's tessellation (a torus patch, radii 400 and 300 mm, its vertices
    /// on the analytic surface) and its exact surface, base frame, with the smooth surface
    /// through the tessellation's vertices in the frame of the exact surface's apex.
    fn dome() -> (Box<dyn SurfaceModel>, SmoothMesh, Scene) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let scene = Scene::load(root.join("scenes/plate_dome.toml")).unwrap();
        let world = World::from_scene(&scene).unwrap();
        let exact = exact_surface_in_base(&scene).unwrap().unwrap();
        let mesh = MeshSurface::new(&world.workpiece.mesh_in_workpiece, "dome").unwrap();
        let base_from_mesh =
            scene.robot.world_from_base.inverse() * scene.workpiece.world_from_workpiece;
        let apex = exact.point_in_base(0.0, 0.0).unwrap();
        let normal = exact.normal_in_base(0.0, 0.0).unwrap();
        let smooth = SmoothMesh::new(&mesh, &base_from_mesh, &apex, &normal).unwrap();
        (exact, smooth, scene)
    }

    #[test]
    fn through_an_exact_surfaces_vertices_it_is_that_surface() {
        let (exact, smooth, _) = dome();
        let (mut height_mm, mut normal_deg, mut curvature): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for i in -6..=6 {
            for j in -6..=6 {
                let (x, y) = (5.0 * f64::from(i) + 0.37, 5.0 * f64::from(j) - 0.21);
                let point = smooth.point_in_base(x, y).unwrap();
                let normal = smooth.normal_in_base(x, y).unwrap();
                let local = exact.local_from_base_point(&point);
                let truth = exact.jet(local.x, local.y).unwrap();
                height_mm = height_mm.max((local.z - truth.z_mm).abs());
                normal_deg = normal_deg.max(
                    normal
                        .angle(&exact.normal_in_base(local.x, local.y).unwrap())
                        .to_degrees(),
                );
                // The curvatures at the apex's frame are the exact ones (the frames agree to
                // within the slope there: a few degrees at 30 mm, so compare at the centre).
                if i == 0 && j == 0 {
                    let jet = smooth.jet(x, y).unwrap();
                    curvature = curvature
                        .max((jet.r - truth.r).abs() / truth.r.abs())
                        .max((jet.t - truth.t).abs() / truth.t.abs());
                }
            }
        }
        println!(
            "radius {:.2} mm: height {height_mm:.2e} mm, normal {normal_deg:.2e} deg, \
             curvature {curvature:.2e}",
            smooth.radius_mm()
        );
        assert!(height_mm < 1e-3, "{height_mm}");
        assert!(normal_deg < 1e-2, "{normal_deg}");
        assert!(curvature < 0.02, "{curvature}");
    }

    #[test]
    fn its_ideal_paths_are_the_exact_surfaces_and_balanced_closes_on_it() {
        let (exact, smooth, scene) = dome();
        let cad = CadPath::load(&scene.job.path_file).unwrap();
        let plan = PlanSettings::default();
        let start = exact.point_in_base(-12.0, 9.0).unwrap();
        let reference = nalgebra::Vector3::new(0.8, 0.6, 0.0);
        for strategy in [Strategy::Paper, Strategy::Balanced] {
            let map = |model: &dyn SurfaceModel| {
                map_path_on_in_base(
                    &ChartWalker::new(model, plan.integrator),
                    &start,
                    &reference,
                    &cad,
                    strategy,
                    &plan,
                )
                .unwrap()
            };
            let (on_exact, on_smooth) = (map(exact.as_ref()), map(&smooth));
            let points = |m: &crate::plan::MappedPath| -> Vec<Point3<f64>> {
                m.points.iter().map(|p| p.in_base).collect()
            };
            let apart_mm = two_way_max_mm(&points(&on_exact), &points(&on_smooth));
            println!(
                "{strategy}: {apart_mm:.2e} mm apart, closure {:.2e} mm",
                on_smooth.closure_gap_mm
            );
            assert!(apart_mm < 2e-3, "{strategy}: {apart_mm}");
            assert!(on_smooth.closure_gap_mm < 1e-3, "{strategy}");
        }
    }

    #[test]
    fn beyond_the_facing_vertices_it_says_outside() {
        let (_, smooth, _) = dome();
        let error = smooth.jet(1e4, 0.0).unwrap_err();
        assert!(error.to_string().contains("0 within"), "{error}");
        assert!(smooth.jet(f64::NAN, 0.0).is_err());
    }
}
