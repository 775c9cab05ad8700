//! `deadend-fleet [run] --config deploy/local.toml`: see deploy/fleet/src/cli.rs.

#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    match deadend_fleet::cli::main_with(deadend_fleet::cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("deadend-fleet: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
