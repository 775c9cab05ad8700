//! `deadend-router`: the zenoh router of a fleet across hosts (docs/hosts.md).

#![forbid(unsafe_code)]

use clap::Parser;
use deadend_common::config::router::{RouterConfig, RouterFlags};

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    let flags = RouterFlags::parse();
    let run = || -> anyhow::Result<()> {
        let cfg: RouterConfig = deadend_common::config::file::load_layered(
            &RouterConfig::default(),
            flags.config.as_deref(),
            &flags,
        )?;
        let stop = deadend_common::net::lifecycle::stop_on_signals()?;
        deadend_common::net::router::run(cfg, stop)?;
        Ok(())
    };
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("deadend-router: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
