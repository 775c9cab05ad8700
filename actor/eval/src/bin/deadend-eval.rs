#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    match deadend_eval::cli::main_with(deadend_eval::cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("deadend-eval: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
