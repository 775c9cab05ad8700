#![forbid(unsafe_code)]

use clap::Parser;

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    let cli = deadend_actor::cli::Cli::parse();
    match deadend_actor::cli::main_with(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("deadend-actor: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
