//! Writes `scenes/meshes/ridged_panel.stl`, `scenes/meshes/pipe_elbow.stl` and
//! `scenes/meshes/panel_large.stl`, the parts of `scenes/ridged_panel.toml`,
//! `scenes/pipe_elbow.toml` and `scenes/panel_large.toml`, from
//! [`geoloop::sim::truth::parts`]. Run: `cargo run --example gen_truth_parts`.

use geoloop::sim::truth::parts::{
    PANEL_LARGE_STL_HEADER, PIPE_ELBOW_STL_HEADER, PanelLarge, PipeElbow, RIDGED_PANEL_STL_HEADER,
    RidgedPanel,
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
        (
            "panel_large.stl",
            PanelLarge::default().mesh(),
            PANEL_LARGE_STL_HEADER,
        ),
    ] {
        let out = dir.join(name);
        std::fs::write(&out, stl_binary_bytes(&mesh, header))?;
        println!("{}: {} triangles", out.display(), mesh.triangles.len());
    }
    Ok(())
}
