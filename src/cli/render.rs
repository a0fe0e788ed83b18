//! `geoloop render SCENE --out DIR`: the twin's camera frames of a scene, with the arm at its
//! home pose, as PNG: `cam{i}_laser_off.png` and `cam{i}_laser_on.png` for each camera i (from
//! 0), gray with the scene's sensor noise, exactly what the planner would get. The laser is
//! switched through its digital output over RMI, as on a real cell.

use std::path::PathBuf;

use anyhow::Context;

use crate::cell::{CellSession, SimCell};

/// Arguments of `geoloop render`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// Scene file (TOML), e.g. scenes/sphere_square30.toml.
    pub scene: PathBuf,
    /// Folder the PNG files are written to (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Render every camera with the laser off and on and write the PNGs.
pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output folder {}", args.out.display()))?;
    let cell = SimCell::load(&args.scene)
        .with_context(|| format!("cannot build the twin of {}", args.scene.display()))?;
    eprintln!("rendering on {}", cell.adapter());
    let mut session = CellSession::connect(cell)?
        .activate()
        .map_err(|(_, error)| error)?;
    let cameras = session.describe().camera_sizes_px.len();
    for (laser_on, suffix) in [(false, "laser_off"), (true, "laser_on")] {
        session.set_laser(laser_on)?;
        for camera in 0..cameras {
            let frame = session.capture(camera)?;
            let file = args.out.join(format!("cam{camera}_{suffix}.png"));
            frame
                .save(&file)
                .with_context(|| format!("cannot write {}", file.display()))?;
            println!("{}", file.display());
        }
    }
    session.set_laser(false)?;
    session.deactivate()?.disconnect()?;
    Ok(())
}
