#![forbid(unsafe_code)]

use clap::Parser;

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    let cli = deadend_replay::cli::Cli::parse();
    match deadend_replay::cli::main_with(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("deadend-replay: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
