//! `deadend-plot RUN_DIR`: see deploy/fleet/src/plot.rs.

use clap::Parser;
use std::path::PathBuf;

/// Draws a training run's curves as PNG (goal and crash rate, mean return and the
/// validation score against wall time and against env steps, tier changes marked)
/// from RUN_DIR/progress.jsonl into RUN_DIR/curves-time.png and curves-steps.png.
/// `deadend-fleet` draws them itself when a run ends; this redraws any run folder.
#[derive(Debug, Parser)]
#[command(name = "deadend-plot", version)]
struct Cli {
    /// A run folder written by deadend-fleet (holds progress.jsonl).
    run_dir: PathBuf,
}

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    match deadend_fleet::plot::plot_run(&Cli::parse().run_dir) {
        Ok(paths) => {
            for p in paths {
                println!("{}", p.display());
            }
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("deadend-plot: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
