//! Writes `scenes/meshes/ridged_panel.stl` and `scenes/meshes/pipe_elbow.stl`, the parts of
//! `scenes/ridged_panel.toml` and `scenes/pipe_elbow.toml`, from
//! [`geoloop::sim::truth::parts`]. Run: `cargo run --example gen_truth_parts`.

use geoloop::sim::truth::parts::{
    PIPE_ELBOW_STL_HEADER, PipeElbow, RIDGED_PANEL_STL_HEADER, RidgedPanel,
};
use geoloop::sim::world::mesh_file::stl_binary_bytes;

fn main() -> std::io::Result<()> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes");
    for (name, mesh, header) in [
        (
            "ridged_panel.stl",
            RidgedPanel::default().mesh(),
            RIDGED_PANEL_STL_HEADER,
        ),
        (
            "pipe_elbow.stl",
            PipeElbow::default().mesh(),
            PIPE_ELBOW_STL_HEADER,
        ),
    ] {
        let out = dir.join(name);
        std::fs::write(&out, stl_binary_bytes(&mesh, header))?;
        println!("{}: {} triangles", out.display(), mesh.triangles.len());
    }
    Ok(())
}
