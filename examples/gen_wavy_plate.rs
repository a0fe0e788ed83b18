//! Writes `scenes/meshes/wavy_plate.stl`, the wavy plate of `scenes/wavy_plate.toml`, from
//! [`geoloop::sim::world::wavy::WavyPlate::default`]. Run: `cargo run --example gen_wavy_plate`.

use geoloop::sim::world::mesh_file::stl_binary_bytes;
use geoloop::sim::world::wavy::{WAVY_PLATE_STL_HEADER, WavyPlate};

fn main() -> std::io::Result<()> {
    let mesh = WavyPlate::default().mesh();
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/wavy_plate.stl");
    std::fs::write(&out, stl_binary_bytes(&mesh, WAVY_PLATE_STL_HEADER))?;
    println!("{}: {} triangles", out.display(), mesh.triangles.len());
    Ok(())
}
