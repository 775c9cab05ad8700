//! `deadend-plot RUN_DIR...` and `deadend-plot --compare PNG RUN_DIR[=LABEL]...`: see
//! deploy/fleet/src/plot.rs.

#![forbid(unsafe_code)]

use clap::Parser;
use std::path::PathBuf;

/// Draws a training run's curves as PNG (goal and crash rate, mean return and the
/// validation score against wall time and against env steps, tier changes marked)
/// from RUN_DIR/progress.jsonl into RUN_DIR/curves-time.png and curves-steps.png.
/// `deadend-fleet` draws them itself when a run ends; this redraws any run folder.
/// With --compare, draws several runs' validation scores side by side into one PNG.
#[derive(Debug, Parser)]
#[command(name = "deadend-plot", version)]
struct Cli {
    /// Run folders written by deadend-fleet (each holds progress.jsonl). With
    /// --compare, each may be DIR=LABEL to name its line in the key (default: DIR).
    #[arg(required = true, value_name = "RUN_DIR")]
    run_dirs: Vec<String>,
    /// Instead of each run's own curves, draw the validation score of every RUN_DIR
    /// against wall time and env steps into this PNG, one line per run.
    #[arg(long, value_name = "PNG")]
    compare: Option<PathBuf>,
}

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    let cli = Cli::parse();
    match deadend_fleet::plot::plot_command(&cli.run_dirs, cli.compare.as_deref()) {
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
