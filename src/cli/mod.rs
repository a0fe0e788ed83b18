//! The command line: argument structs (clap), validated settings, and one file per command.

pub mod plan;
pub mod render;
pub mod run;
pub mod serve;
pub mod trace;

use clap::{Parser, Subcommand};

/// geoloop: closed tool paths on curved parts, guided by uncalibrated cameras and a laser grid.
#[derive(Debug, Parser)]
#[command(name = "geoloop", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the twin's RMI controller alone, for any RMI client.
    Serve(serve::ServeArgs),
    /// Map a CAD path onto an analytic surface and report the closure.
    Plan(plan::PlanArgs),
    /// Write the twin's camera frames of a scene, laser off and on, as PNG.
    Render(render::RenderArgs),
    /// Trace one geodesic on a mesh file (STL or OBJ) and print where it ends.
    Trace(trace::TraceArgs),
    /// Run the whole maneuver on the twin of a scene and report the metrics (the default).
    Run(run::RunArgs),
}

/// Run the command line: the binary's only call into the library.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => run::run(&run::RunArgs::default()),
        Some(command) => match command {
            Command::Serve(args) => serve::run(&args),
            Command::Plan(args) => plan::run(&args),
            Command::Render(args) => render::run(&args),
            Command::Trace(args) => trace::run(&args),
            Command::Run(args) => run::run(&args),
        },
    }
}
