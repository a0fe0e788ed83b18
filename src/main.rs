use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = geoloop::cli::Cli::parse();
    match geoloop::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {}", geoloop::cli::error_report(&error));
            ExitCode::from(1)
        }
    }
}
