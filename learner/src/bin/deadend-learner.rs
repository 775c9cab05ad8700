//! `deadend-learner`: the SAC learner process. Training arrives with issue 4; today the
//! binary offers `probe`, which proves libtorch loads and reports the device.

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "deadend-learner", version, about = "SAC learner for deadend")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Load libtorch, run one matrix product and print the device it would train on.
    Probe {
        /// Intra-op threads for libtorch (set explicitly: libtorch's threads contend with
        /// actors for the same cores).
        #[arg(long, default_value_t = 1)]
        threads: i32,
    },
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    match Cli::parse().command {
        Command::Probe { threads } => {
            let rt = deadend_learner::probe_runtime(threads)?;
            println!(
                "libtorch ok: device {:?}, cuda devices {}, threads {}",
                rt.device, rt.cuda_devices, rt.threads
            );
        }
    }
    Ok(())
}
