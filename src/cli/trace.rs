//! `geoloop trace MESH --from X,Y,Z --dir DX,DY,DZ --length L [--json]`: one polyhedral
//! geodesic on a mesh file (STL or OBJ, mm), for users who want to check a path on their part
//!. The start is projected onto the mesh, the direction onto the tangent plane of the
//! face there; the geodesic is traced exactly by unfolding (`sim::truth::mesh_geodesic`).
//!
//! `--json` prints one object: `end_mm` ([x, y, z]), `end_dir` (unit vector), `points_mm` (the
//! polyline: start, every edge crossing, end), and `start_mm`, `end_face`, `length_mm`.

use std::path::PathBuf;

use anyhow::Context;
use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::sim::truth::mesh_geodesic::MeshSurface;
use crate::sim::world::mesh_file::load_mesh_file;

/// Arguments of `geoloop trace`.
#[derive(Debug, clap::Args)]
pub struct TraceArgs {
    /// Mesh file (STL binary or ASCII, or OBJ), mm.
    pub mesh: PathBuf,
    /// Start point X,Y,Z (mm), projected onto the mesh.
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub from: [f64; 3],
    /// Start direction DX,DY,DZ, projected onto the tangent plane at the start.
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub dir: [f64; 3],
    /// Geodesic length, mm (>= 0).
    #[arg(long)]
    pub length: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// "X,Y,Z" to three finite numbers.
fn parse_triple(text: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let bad =
        || format!("`{text}`: expected three finite numbers separated by commas, e.g. 1.5,-2,30");
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (slot, part) in out.iter_mut().zip(parts) {
        *slot = part.parse::<f64>().map_err(|_| bad())?;
        if !slot.is_finite() {
            return Err(bad());
        }
    }
    Ok(out)
}

/// The JSON report.
#[derive(Debug, Serialize)]
struct TraceReport {
    mesh: String,
    start_mm: [f64; 3],
    end_mm: [f64; 3],
    end_dir: [f64; 3],
    end_face: u32,
    length_mm: f64,
    points_mm: Vec<[f64; 3]>,
}

fn xyz(p: &Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

/// Run `geoloop trace`.
pub fn run(args: &TraceArgs) -> anyhow::Result<()> {
    let name = args.mesh.display().to_string();
    let mesh = load_mesh_file(&args.mesh)?;
    let surface = MeshSurface::new(&mesh, &name)?;
    let from = Point3::from(args.from);
    let start = surface.project(&from);
    let trace = surface
        .trace(&start, &Vector3::from(args.dir), args.length)
        .with_context(|| format!("{name}: tracing from ({}, {}, {})", from.x, from.y, from.z))?;
    let d = trace.end_dir;
    let report = TraceReport {
        mesh: name,
        start_mm: xyz(&trace.start.point),
        end_mm: xyz(&trace.end.point),
        end_dir: [d.x, d.y, d.z],
        end_face: trace.end.face,
        length_mm: trace.length_mm,
        points_mm: trace.points.iter().map(xyz).collect(),
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let [sx, sy, sz] = report.start_mm;
        let [ex, ey, ez] = report.end_mm;
        println!("mesh       {}", report.mesh);
        println!("start      ({sx:.4}, {sy:.4}, {sz:.4}) mm (projected onto the mesh)");
        println!("length     {:.4} mm", report.length_mm);
        println!(
            "end        ({ex:.4}, {ey:.4}, {ez:.4}) mm on face {}",
            report.end_face
        );
        println!("end dir    ({:.6}, {:.6}, {:.6})", d.x, d.y, d.z);
        println!("crossings  {}", report.points_mm.len().saturating_sub(2));
    }
    Ok(())
}
