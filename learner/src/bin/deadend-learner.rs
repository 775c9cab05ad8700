//! `deadend-learner`: the SAC learner. `pendulum` trains SAC on the Rust Pendulum-v1
//! (the proof that the learner learns); `probe` proves libtorch loads and reports the
//! device.

#![forbid(unsafe_code)]

use anyhow::Result;
use clap::{Parser, Subcommand};
use deadend_common::net::lifecycle::{self, LearnerEvent, LearnerReady, LearnerStopped};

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
    /// Train from the replay shards: sample, update, broadcast weights, checkpoint.
    /// Prints {"event":"ready",...} with the metrics address, then runs until SIGTERM /
    /// Ctrl-C or --max-updates, and checkpoints before it exits.
    Train(Box<TrainArgs>),
    /// Write the policy of a checkpoint alone (actor tensors and meta.json) into a
    /// folder that deadend-eval --checkpoint takes: the form a trained policy ships in.
    ExportPolicy {
        /// A checkpoint folder (step-N).
        #[arg(long)]
        checkpoint: std::path::PathBuf,
        /// The folder to write model.safetensors and meta.json into.
        #[arg(long)]
        out: std::path::PathBuf,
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

#[derive(clap::Args, serde::Serialize)]
struct TrainArgs {
    /// TOML file with a LearnerConfig (docs/learner.md), laid over the preset: its
    /// `[sac]` keys replace the preset's one by one; the flags below override both.
    #[arg(long)]
    #[serde(skip)]
    config: Option<std::path::PathBuf>,
    /// Hyperparameter preset: `default` (2×256, batch 256, lr 3e-4) or `paper` (2×1024, batch 40, lr 1e-4).
    #[arg(long, value_enum)]
    #[serde(skip)]
    preset: Option<deadend_common::config::learner::Preset>,
    /// Replay shards to sample from (0..S).
    #[arg(long)]
    shards: Option<u32>,
    #[command(flatten)]
    #[serde(flatten)]
    transport: deadend_common::config::transport::TransportFlags,
    /// Folder for checkpoints.
    #[arg(long)]
    #[serde(rename = "checkpoint.dir")]
    checkpoint_dir: Option<std::path::PathBuf>,
    /// Updates between checkpoints (0: only on shutdown).
    #[arg(long)]
    #[serde(rename = "checkpoint.every_updates")]
    checkpoint_every: Option<u64>,
    /// Serve checkpoints to evaluators on a zenoh queryable listening here, e.g.
    /// tcp/127.0.0.1:7448 (NAMESPACE/checkpoints/latest, best, step/N; repeatable).
    #[arg(long)]
    #[serde(
        rename = "checkpoint.serve.listen",
        skip_serializing_if = "Vec::is_empty"
    )]
    serve_checkpoints: Vec<String>,
    /// Continue from a checkpoint folder, or from the newest checkpoint in a folder.
    #[arg(long)]
    resume: Option<std::path::PathBuf>,
    /// Stop after this many updates.
    #[arg(long)]
    max_updates: Option<u64>,
    /// Updates between weight broadcasts.
    #[arg(long)]
    #[serde(rename = "sac.publish_every")]
    publish_every: Option<u64>,
    /// libtorch intra-op threads on the CPU (0: time 1 and 2 threads on the updates,
    /// beside the actors, keep the faster, and time them again every 3,000 updates).
    #[arg(long)]
    #[serde(rename = "sac.threads")]
    threads: Option<i32>,
    /// `auto` (CUDA when available), `cpu` or `cuda`.
    #[arg(long, value_enum)]
    #[serde(rename = "sac.device")]
    device: Option<deadend_learner::sac::DeviceChoice>,
    /// Address of /metrics (default 127.0.0.1 with a free port).
    #[arg(long)]
    metrics_addr: Option<String>,
    /// Seed of initial weights and actor noise.
    #[arg(long)]
    #[serde(rename = "sac.seed")]
    seed: Option<u64>,
    /// The observation layout the actors send: `paper` (the default), `odometry` (both
    /// 45 inputs) or `contact` (46); the networks take that many inputs.
    #[arg(long, value_enum)]
    observation: Option<deadend_common::sim::observation::Variant>,
}

fn train_config(a: &TrainArgs) -> Result<deadend_learner::service::LearnerConfig> {
    // The preset first, the file's keys over it, then the flags.
    let base = deadend_learner::service::LearnerConfig::with_preset(a.preset.unwrap_or_default());
    let cfg: deadend_learner::service::LearnerConfig =
        deadend_common::config::file::load_layered(&base, a.config.as_deref(), a)?;
    cfg.validate()?;
    Ok(cfg)
}

fn main() -> Result<()> {
    deadend_common::init_logging();
    match Cli::parse().command {
        Command::Train(args) => {
            let cfg = train_config(&args)?;
            let stop = lifecycle::stop_on_signals()?;
            let summary = deadend_learner::service::run(
                cfg,
                stop,
                Some(Box::new(|metrics, updates| {
                    lifecycle::announce(&LearnerEvent::Ready(LearnerReady { metrics, updates }));
                })),
            )?;
            lifecycle::announce(&LearnerEvent::Stopped(LearnerStopped {
                updates: summary.updates,
                policy_version: summary.policy_version,
                checkpoint: summary.checkpoint,
                threads: Some(summary.threads),
            }));
        }
        Command::ExportPolicy { checkpoint, out } => {
            let bytes = deadend_learner::checkpoint::export_policy(&checkpoint, &out)?;
            println!(
                "policy of {} written to {} ({bytes} bytes)",
                checkpoint.display(),
                out.display()
            );
        }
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
            if preset == "default" {
                sac.lr = deadend_learner::pendulum_run::PENDULUM_LR;
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn train_args(args: &[&str]) -> TrainArgs {
        let mut argv = vec!["deadend-learner", "train"];
        argv.extend_from_slice(args);
        match Cli::try_parse_from(argv).unwrap().command {
            Command::Train(a) => *a,
            _ => unreachable!(),
        }
    }

    #[test]
    fn preset_then_file_then_flags() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("learner.toml");
        std::fs::write(&file, "shards = 3\n[sac]\nlr = 1e-3\nthreads = 4\n").unwrap();
        let cfg = train_config(&train_args(&[
            "--preset",
            "paper",
            "--config",
            file.to_str().unwrap(),
            "--threads",
            "2",
            "--serve-checkpoints",
            "tcp/127.0.0.1:7448",
            "--resume",
            "ck",
            "--max-updates",
            "5",
            "--checkpoint-every",
            "50",
            "--device",
            "cpu",
            "--observation",
            "contact",
        ]))
        .unwrap();
        assert_eq!(cfg.observation.dim(), 46);
        assert_eq!(cfg.sac.hidden, vec![1024, 1024], "the preset");
        assert_eq!((cfg.sac.lr, cfg.shards), (1e-3, 3), "the file over it");
        assert_eq!(cfg.sac.threads, 2, "the flag over both");
        assert_eq!(cfg.sac.device, deadend_learner::sac::DeviceChoice::Cpu);
        let serve = cfg.checkpoint.serve.expect("served");
        assert_eq!(serve.listen, vec!["tcp/127.0.0.1:7448"]);
        assert_eq!(cfg.resume, Some(std::path::PathBuf::from("ck")));
        assert_eq!(
            (cfg.max_updates, cfg.checkpoint.every_updates),
            (Some(5), 50)
        );
        let e = train_config(&train_args(&["--publish-every", "0"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("publish_every"), "{e}");
    }
}
