//! `deadend-learner`: the SAC learner. `pendulum` trains SAC on the Rust Pendulum-v1
//! (the proof that the learner learns); `probe` proves libtorch loads and reports the
//! device.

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
    /// Train SAC on Pendulum-v1 through the learner's update code and print the
    /// evaluation curve (mean deterministic return of 10 episodes every 2,000 steps).
    Pendulum {
        /// Env steps in all (one update per step after --learning-starts).
        #[arg(long, default_value_t = 20_000)]
        steps: usize,
        /// Random-action steps before learning starts.
        #[arg(long, default_value_t = 1_000)]
        learning_starts: usize,
        /// Seed of env, exploration and libtorch.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// libtorch intra-op threads.
        #[arg(long, default_value_t = 1)]
        threads: i32,
        /// Hyperparameter preset: `default` (2×256, batch 256, lr 3e-4) or `paper`.
        #[arg(long, default_value = "default")]
        preset: String,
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
        Command::Pendulum {
            steps,
            learning_starts,
            seed,
            threads,
            preset,
        } => {
            let mut sac = deadend_learner::sac::SacConfig::preset(&preset).ok_or_else(|| {
                anyhow::anyhow!("unknown preset {preset:?}: use default or paper")
            })?;
            sac.threads = threads;
            sac.seed = seed;
            let run = deadend_learner::pendulum_run::PendulumRun {
                sac,
                steps,
                learning_starts,
                seed,
                ..Default::default()
            };
            let start = std::time::Instant::now();
            let report = deadend_learner::pendulum_run::run(&run);
            for (step, ret) in &report.evals {
                println!("step {step:>6}  eval return {ret:>8.1}");
            }
            println!(
                "final eval return {:.1} after {} steps; {} updates at {:.0} updates/s; alpha {:.3}; {:.0} s",
                report.evals.last().map_or(f64::NAN, |e| e.1),
                steps,
                report.updates,
                report.updates_per_second,
                report.final_alpha,
                start.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
