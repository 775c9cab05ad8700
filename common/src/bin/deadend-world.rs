//! `deadend-world`: see `deadend_common::world::world_cli` (and `--help`).

#![forbid(unsafe_code)]
fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    std::process::exit(deadend_common::world::world_cli::run(std::env::args_os()));
}
